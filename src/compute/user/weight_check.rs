//! `smooth_weight` written by a user kernel (ABI 2): the weights live in the chain
//! ([`Chain::enable_smooth_weight`]); here, what the stages add once a kernel writes them:
//! a snapshot (restored with the frame's other state when a kernel is stopped) and a check
//! after each such kernel that marks the first weight that is NaN or outside [0, 1] as a bad
//! vertex of that kernel's scan, so it is stopped and its frame undone as for a NaN write.

use ocl::core::{self, Mem, Program};

use super::stages::enqueue_copy;
use super::{UserKernelError, SCAN_GROUP};
use crate::compute::bind::NamedKernel;
use crate::compute::buffers::DeviceBuffer;
use crate::compute::Chain;

/// The check's kernels (kernels/user_weight.cl).
const SOURCE: &str = include_str!("../../../kernels/user_weight.cl");
/// Profile names of its launches.
const SNAPSHOT: &str = "pbrcl_snapshot";
const RESTORE: &str = "pbrcl_restore";
const SCAN: &str = "pbrcl_scan_weight";

/// The weights' snapshot and the kernels that check and copy them.
pub(super) struct WeightCheck {
    prev: DeviceBuffer<f32>,
    scan: NamedKernel,
    copy: NamedKernel,
    _program: Program,
    n: usize,
}

impl WeightCheck {
    /// Turns the chain's weights on (all 1 the first time) and makes the snapshot.
    pub fn new(chain: &mut Chain) -> Result<WeightCheck, UserKernelError> {
        let n = chain.vertex_count();
        chain.enable_smooth_weight()?;
        let cl = chain.cl();
        let text = format!("// ---- kernels/user_weight.cl\n{SOURCE}");
        let opts = format!(
            "{} -D PBRCL_SCAN_GROUP={SCAN_GROUP}",
            crate::compute::program::BASE_OPTIONS
        );
        let program = crate::compute::program::build_text(cl, &text, &opts)?;
        let prev = crate::compute::buffers::empty::<f32>(&cl.context, n)?;
        Ok(WeightCheck {
            prev,
            scan: NamedKernel::with_args(
                &program,
                "pbrcl_scan_weight",
                &["weight", "n", "first_bad"],
            )?,
            copy: NamedKernel::with_args(&program, "pbrcl_copy_weight", &["src", "dst", "n"])?,
            _program: program,
            n,
        })
    }

    /// Device bytes of the snapshot.
    pub fn device_bytes(&self) -> u64 {
        crate::compute::buffers::mem_size(&self.prev)
    }

    fn weights(chain: &Chain) -> Result<Mem, UserKernelError> {
        chain
            .smooth_weight_buffer()
            .map(|b| b.mem().clone())
            .ok_or_else(|| {
                UserKernelError::Cl(core::Error::from(
                    "the chain has no smooth_weight buffer (enable_smooth_weight)".to_string(),
                ))
            })
    }

    /// The weights at the start of the frame into the snapshot.
    pub fn snapshot(&self, chain: &mut Chain) -> Result<(), UserKernelError> {
        let w = Self::weights(chain)?;
        enqueue_copy(chain, SNAPSHOT, &self.copy, &w, &self.prev, self.n)
    }

    /// The snapshot back (the frame is undone).
    pub fn restore(&self, chain: &mut Chain) -> Result<(), UserKernelError> {
        let w = Self::weights(chain)?;
        enqueue_copy(chain, RESTORE, &self.copy, &self.prev, &w, self.n)
    }

    /// After a kernel that writes the weights: its first bad weight into `first_bad` (the
    /// kernel's pbrcl_scan result, one u32 a work group; the smaller vertex wins).
    pub fn scan(&self, chain: &mut Chain, first_bad: &Mem) -> Result<(), UserKernelError> {
        let w = Self::weights(chain)?;
        self.scan.set("weight", &w)?;
        self.scan.set("n", self.n as u32)?;
        self.scan.set("first_bad", first_bad)?;
        chain.enqueue_external(SCAN, self.scan.kernel(), self.n)?;
        Ok(())
    }

    /// Profile names of its launches (not user kernels).
    pub const NAMES: [&'static str; 3] = [SNAPSHOT, RESTORE, SCAN];
}
