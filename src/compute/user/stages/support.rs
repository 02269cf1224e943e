//! The host's helper launches around the user kernels (kernels/user_support.cl): the
//! snapshot and restore of a frame's state, the NaN/Inf scan after each stage, and the
//! field's pack into `normals.w` before the chain's publish.

use ocl::core::{Mem, Program};

use super::super::{UserKernelError, SCAN_GROUP, SUPPORT};
use super::UserStages;
use crate::compute::bind::NamedKernel;
use crate::compute::{Chain, ClContext};

/// The host's helper kernels (kernels/user_support.cl).
pub(super) struct Support {
    _program: Program,
    pub scan: NamedKernel,
    pub pack: NamedKernel,
    pub copy4: NamedKernel,
    pub copy1: NamedKernel,
    /// The scan's CPU form (one work-item a group of vertices, kernels/user_support.cl).
    serial_scan: bool,
}

/// Names of the helper launches in the chain's profile ([`Timings::external_ms`]).
pub(super) const SNAPSHOT: &str = "pbrcl_snapshot";
pub(super) const SCAN: &str = "pbrcl_scan";
pub(super) const RESTORE: &str = "pbrcl_restore";
pub(super) const PACK: &str = "pbrcl_pack_field";

/// Enqueues `copy` (a `(src, dst, n)` copy kernel) over `n` elements as a chain stage named
/// `name`: the one copy launch of the stages and of the weights' check.
pub fn enqueue_copy(
    chain: &mut Chain,
    name: &'static str,
    copy: &NamedKernel,
    src: &Mem,
    dst: &Mem,
    n: usize,
) -> Result<(), UserKernelError> {
    copy.set("src", src)?;
    copy.set("dst", dst)?;
    copy.set("n", n as u32)?;
    chain.enqueue_external(name, copy.kernel(), n)?;
    Ok(())
}

impl UserStages {
    /// Enqueues a copy of `len` words from `src` to `dst` as a chain stage named `name`.
    fn copy(
        &self,
        chain: &mut Chain,
        name: &'static str,
        src: &Mem,
        dst: &Mem,
        vec4: bool,
    ) -> Result<(), UserKernelError> {
        let k = if vec4 {
            &self.support.copy4
        } else {
            &self.support.copy1
        };
        enqueue_copy(chain, name, k, src, dst, self.welded)
    }

    /// Copies the current state into the _prev buffers that exist.
    pub(super) fn snapshot(&self, chain: &mut Chain) -> Result<(), UserKernelError> {
        self.copy_state(chain, false)
    }

    /// Puts the snapshot back (a kernel wrote NaN/Inf).
    pub(super) fn restore(&self, chain: &mut Chain) -> Result<(), UserKernelError> {
        self.copy_state(chain, true)
    }

    /// The current positions, normals, field and weights into their _prev buffers, or
    /// (`back`) the _prev buffers into them, in that order.
    fn copy_state(&self, chain: &mut Chain, back: bool) -> Result<(), UserKernelError> {
        let o = &self.owned;
        let (pos, nrm) = (
            chain.current_positions().clone(),
            chain.normals_buffer().clone(),
        );
        let name = if back { RESTORE } else { SNAPSHOT };
        let pairs: [(Option<&Mem>, Option<&Mem>, bool); 3] = [
            (Some(pos.mem()), o.positions_prev.as_ref(), true),
            (Some(nrm.mem()), o.normals_prev.as_ref(), true),
            (o.field.as_ref(), o.field_prev.as_ref(), false),
        ];
        for (current, prev, vec4) in pairs {
            if let (Some(current), Some(prev)) = (current, prev) {
                let (src, dst) = if back {
                    (prev, current)
                } else {
                    (current, prev)
                };
                self.copy(chain, name, src, dst, vec4)?;
            }
        }
        match (&o.weights, back) {
            (Some(w), false) => w.snapshot(chain)?,
            (Some(w), true) => w.restore(chain)?,
            (None, _) => {}
        }
        Ok(())
    }

    /// The scan after a stage, into its slot's buffers; `geometry`: the stage could change
    /// positions or normals, so they are scanned too.
    pub(super) fn scan(
        &self,
        chain: &mut Chain,
        slot: usize,
        geometry: bool,
    ) -> Result<(), UserKernelError> {
        let o = &self.owned;
        let k = &self.support.scan;
        let pos = chain.current_positions().clone();
        let field = o.field.as_ref();
        k.set("pos", &pos)?;
        k.set("nrm", chain.normals_buffer())?;
        // Without a field any buffer stands in; has_field = 0 keeps it unread.
        k.set("field", field.unwrap_or(&pos))?;
        k.set("n", self.welded as u32)?;
        k.set("has_field", field.is_some() as u32)?;
        k.set("has_geometry", geometry as u32)?;
        k.set("range", &o.scan_range[slot])?;
        k.set("first_bad", &o.scan_bad[slot])?;
        // The chain rounds the global size up to its work group, the scan's group size; the
        // CPU form takes one work-item a group.
        let items = if self.support.serial_scan {
            self.welded.div_ceil(SCAN_GROUP)
        } else {
            self.welded
        };
        chain.enqueue_external(SCAN, k.kernel(), items)?;
        Ok(())
    }

    /// The field into normals.w (for the renderer; not for a run without one), then the
    /// chain's publish (the UV-seam gather).
    pub(super) fn publish(&self, chain: &mut Chain) -> Result<(), UserKernelError> {
        if let Some(f) = self.owned.field.as_ref().filter(|_| self.pack_field) {
            let s = &self.support;
            s.pack.set("normals", chain.normals_buffer())?;
            s.pack.set("field", f)?;
            s.pack.set("n", self.welded as u32)?;
            chain.enqueue_external(PACK, s.pack.kernel(), self.welded)?;
        }
        chain.publish()?;
        Ok(())
    }
}

pub(super) fn build_support(cl: &ClContext) -> Result<Support, UserKernelError> {
    let text = format!("// ---- kernels/user_support.cl\n{SUPPORT}");
    let serial_scan = !cl.device.is_gpu();
    let opts = format!(
        "{} -D PBRCL_SCAN_GROUP={SCAN_GROUP}{}",
        crate::compute::program::BASE_OPTIONS,
        if serial_scan {
            " -D PBRCL_SCAN_SERIAL"
        } else {
            ""
        }
    );
    let program = crate::compute::program::build_text(cl, &text, &opts).map_err(|e| match e {
        crate::compute::ComputeError::Build { device, log } => UserKernelError::Build {
            path: "kernels/user_support.cl".into(),
            device,
            log,
        },
        other => UserKernelError::Compute(other),
    })?;
    let k = |name, args: &[&str]| NamedKernel::with_args(&program, name, args);
    let copy = ["src", "dst", "n"];
    Ok(Support {
        scan: k(
            "pbrcl_scan",
            &[
                "pos",
                "nrm",
                "field",
                "n",
                "has_field",
                "has_geometry",
                "range",
                "first_bad",
            ],
        )?,
        pack: k("pbrcl_pack_field", &["normals", "field", "n"])?,
        copy4: k("pbrcl_copy4", &copy)?,
        copy1: k("pbrcl_copy1", &copy)?,
        serial_scan,
        _program: program,
    })
}
