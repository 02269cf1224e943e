//! The host's helper launches around the user kernels (kernels/user_support.cl): the
//! snapshot and restore of a frame's state, the NaN/Inf scan after each stage, and the
//! field's pack into `normals.w` before the chain's publish.

use ocl::core::{self, ArgVal, Kernel, Mem, Program};

use super::super::{UserKernelError, SCAN_GROUP, SUPPORT};
use super::UserStages;
use crate::compute::{Chain, ClContext};

/// The host's helper kernels (kernels/user_support.cl).
pub(super) struct Support {
    _program: Program,
    pub scan: Kernel,
    pub pack: Kernel,
    pub copy4: Kernel,
    pub copy1: Kernel,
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
    copy: &Kernel,
    src: &Mem,
    dst: &Mem,
    n: usize,
) -> Result<(), UserKernelError> {
    core::set_kernel_arg(copy, 0, ArgVal::mem(src))?;
    core::set_kernel_arg(copy, 1, ArgVal::mem(dst))?;
    core::set_kernel_arg(copy, 2, ArgVal::scalar(&(n as u32)))?;
    chain.enqueue_external(name, copy, n)?;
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
        let o = &self.owned;
        let (pos, nrm) = (
            chain.current_positions().clone(),
            chain.normals_buffer().clone(),
        );
        if let Some(p) = &o.positions_prev {
            self.copy(chain, SNAPSHOT, &pos, p, true)?;
        }
        if let Some(p) = &o.normals_prev {
            self.copy(chain, SNAPSHOT, &nrm, p, true)?;
        }
        if let (Some(f), Some(fp)) = (&o.field, &o.field_prev) {
            self.copy(chain, SNAPSHOT, f, fp, false)?;
        }
        if let Some(w) = &o.weights {
            w.snapshot(chain)?;
        }
        Ok(())
    }

    /// Puts the snapshot back (a kernel wrote NaN/Inf).
    pub(super) fn restore(&self, chain: &mut Chain) -> Result<(), UserKernelError> {
        let o = &self.owned;
        let (pos, nrm) = (
            chain.current_positions().clone(),
            chain.normals_buffer().clone(),
        );
        if let Some(p) = &o.positions_prev {
            self.copy(chain, RESTORE, p, &pos, true)?;
        }
        if let Some(p) = &o.normals_prev {
            self.copy(chain, RESTORE, p, &nrm, true)?;
        }
        if let (Some(f), Some(fp)) = (&o.field, &o.field_prev) {
            self.copy(chain, RESTORE, fp, f, false)?;
        }
        if let Some(w) = &o.weights {
            w.restore(chain)?;
        }
        Ok(())
    }

    /// The scan after a stage, into its slot's buffers.
    pub(super) fn scan(&self, chain: &mut Chain, slot: usize) -> Result<(), UserKernelError> {
        let o = &self.owned;
        let k = &self.support.scan;
        let pos = chain.current_positions().clone();
        let field = o.field.as_ref();
        core::set_kernel_arg(k, 0, ArgVal::mem(&pos))?;
        core::set_kernel_arg(k, 1, ArgVal::mem(chain.normals_buffer()))?;
        // Without a field any buffer stands in; has_field = 0 keeps it unread.
        core::set_kernel_arg(k, 2, ArgVal::mem(field.unwrap_or(&pos)))?;
        core::set_kernel_arg(k, 3, ArgVal::scalar(&(self.welded as u32)))?;
        core::set_kernel_arg(k, 4, ArgVal::scalar(&(field.is_some() as u32)))?;
        core::set_kernel_arg(k, 5, ArgVal::mem(&o.scan_range[slot]))?;
        core::set_kernel_arg(k, 6, ArgVal::mem(&o.scan_bad[slot]))?;
        // The chain rounds the global size up to its work group, the scan's group size.
        chain.enqueue_external(SCAN, k, self.welded)?;
        Ok(())
    }

    /// The field into normals.w, then the chain's publish (the UV-seam gather).
    pub(super) fn publish(&self, chain: &mut Chain) -> Result<(), UserKernelError> {
        if let Some(f) = &self.owned.field {
            let s = &self.support;
            core::set_kernel_arg(&s.pack, 0, ArgVal::mem(chain.normals_buffer()))?;
            core::set_kernel_arg(&s.pack, 1, ArgVal::mem(f))?;
            core::set_kernel_arg(&s.pack, 2, ArgVal::scalar(&(self.welded as u32)))?;
            chain.enqueue_external(PACK, &s.pack, self.welded)?;
        }
        chain.publish()?;
        Ok(())
    }
}

pub(super) fn build_support(cl: &ClContext) -> Result<Support, UserKernelError> {
    let text = format!("// ---- kernels/user_support.cl\n{SUPPORT}");
    let opts = format!("-cl-std=CL1.2 -D PBRCL_SCAN_GROUP={SCAN_GROUP}");
    let program = crate::compute::program::build_text(cl, &text, &opts).map_err(|e| match e {
        crate::compute::ComputeError::Build { device, log } => UserKernelError::Build {
            path: "kernels/user_support.cl".into(),
            device,
            log,
        },
        other => UserKernelError::Compute(other),
    })?;
    Ok(Support {
        scan: core::create_kernel(&program, "pbrcl_scan")?,
        pack: core::create_kernel(&program, "pbrcl_pack_field")?,
        copy4: core::create_kernel(&program, "pbrcl_copy4")?,
        copy1: core::create_kernel(&program, "pbrcl_copy1")?,
        _program: program,
    })
}
