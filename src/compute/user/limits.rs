//! What a built user kernel may ask of a launch (issue 24 item 2): its private memory per
//! work-item (`CL_KERNEL_PRIVATE_MEM_SIZE`, checked against a per-platform limit we set:
//! CPU OpenCL puts it on a worker thread's stack, where a 4 MB array crashes the process),
//! and its `reqd_work_group_size`, which must be the chain's work-group size (the chain
//! launches every stage with it).

use ocl::core::{self, Kernel, KernelWorkGroupInfo, KernelWorkGroupInfoResult};

use super::{UserKernelError, SCAN_GROUP};
use crate::compute::ClContext;

/// Private memory a work-item may use on a CPU device (PoCL runs work-items on thread
/// stacks of a few MB shared by a work-group).
pub const CPU_PRIVATE_LIMIT: u64 = 64 << 10;
/// Private memory a work-item may use on a GPU (spilled to local memory beyond registers).
pub const GPU_PRIVATE_LIMIT: u64 = 512 << 10;

/// Refuses `kernel` when its private memory is over the device's limit or its
/// `reqd_work_group_size` is not the chain's, with the value and the fix.
pub fn check(
    cl: &ClContext,
    kernel: &Kernel,
    path: &str,
    entry: &str,
) -> Result<(), UserKernelError> {
    let device = cl.device.device_id;
    let refuse = |problem: String, fix: String| UserKernelError::Entry {
        path: path.into(),
        problem: format!("kernel {entry}: {problem}"),
        fix,
    };
    if let Ok(KernelWorkGroupInfoResult::CompileWorkGroupSize(g)) =
        core::get_kernel_work_group_info(kernel, device, KernelWorkGroupInfo::CompileWorkGroupSize)
    {
        if g != [0, 0, 0] && g != [SCAN_GROUP, 1, 1] {
            return Err(refuse(
                format!(
                    "reqd_work_group_size({}, {}, {}) cannot be launched: the chain runs every kernel in work-groups of ({SCAN_GROUP}, 1, 1)",
                    g[0], g[1], g[2]
                ),
                format!("drop the attribute, or declare __attribute__((reqd_work_group_size({SCAN_GROUP}, 1, 1)))"),
            ));
        }
    }
    let limit = if cl.device.is_gpu() {
        GPU_PRIVATE_LIMIT
    } else {
        CPU_PRIVATE_LIMIT
    };
    let private =
        core::get_kernel_work_group_info(kernel, device, KernelWorkGroupInfo::PrivateMemSize);
    log::debug!("{path}: kernel {entry}: private memory {private:?}");
    if let Ok(KernelWorkGroupInfoResult::PrivateMemSize(bytes)) = private {
        if bytes > limit {
            return Err(refuse(
                format!(
                    "uses {} KiB of private memory a work-item, more than the {} KiB allowed on {}",
                    bytes.div_ceil(1024),
                    limit >> 10,
                    cl.device.label()
                ),
                "make the private arrays smaller, or keep the data in a __global buffer".into(),
            ));
        }
    }
    Ok(())
}
