//! The CL half of the external-memory backend: `clCreateBufferWithProperties` and the
//! `cl_khr_external_memory` acquire/release pair (not in cl-sys), and the device queries
//! (`cl_khr_device_uuid`, the import handle types).

use std::ffi::{c_void, CStr};
use std::os::fd::{IntoRawFd, OwnedFd};
use std::ptr;

use cl_sys::{cl_command_queue, cl_context, cl_device_id, cl_event, cl_int, cl_mem, cl_uint};
use ocl::core::{Event, Mem};

use super::super::vulkan::Uuid;
use super::InteropError;
use crate::compute::DeviceInfoSummary;

/// Why the CL half of external-memory cannot work: what is missing, or the CL status.
#[derive(Debug, thiserror::Error)]
pub enum ClRefusal {
    #[error(
        "the OpenCL loader has no clCreateBufferWithProperties (OpenCL 3.0): install ocl-icd ≥ 2.3"
    )]
    NoCreateWithProperties,
    #[error("the CL platform returns no clEnqueueAcquire/ReleaseExternalMemObjectsKHR")]
    NoAcquireRelease,
    #[error("clCreateBufferWithProperties(CL_EXTERNAL_MEMORY_HANDLE_OPAQUE_FD_KHR): {}", cl_status_name(*.0))]
    Import(cl_int),
    /// `device`: its label; `missing`: the extensions it does not list.
    #[error("{device} lacks {}", .missing.join(", "))]
    Lacks {
        device: String,
        missing: Vec<&'static str>,
    },
    #[error("{device}: CL_DEVICE_EXTERNAL_MEMORY_IMPORT_HANDLE_TYPES_KHR: {}", cl_status_name(*.status))]
    HandleTypes { device: String, status: cl_int },
    #[error(
        "{device} does not list CL_EXTERNAL_MEMORY_HANDLE_OPAQUE_FD_KHR among its import types"
    )]
    NoOpaqueFd { device: String },
}

// ---- enums (CL/cl_ext.h)
pub const CL_DEVICE_UUID_KHR: u32 = 0x106A;
pub const CL_DEVICE_EXTERNAL_MEMORY_IMPORT_HANDLE_TYPES_KHR: u32 = 0x204F;
pub const CL_EXTERNAL_MEMORY_HANDLE_OPAQUE_FD_KHR: u64 = 0x2060;
pub const CL_DEVICE_HANDLE_LIST_KHR: u64 = 0x2051;
pub const CL_DEVICE_HANDLE_LIST_END_KHR: u64 = 0;
const CL_MEM_READ_WRITE: u64 = 1;

/// The extensions this backend needs on the CL side.
pub const CL_EXTENSIONS: [&str; 3] = [
    "cl_khr_external_memory",
    "cl_khr_external_memory_opaque_fd",
    "cl_khr_device_uuid",
];

/// The property list of one CL import: the opaque fd, then the one device that may use it.
pub fn import_properties(fd: i32, device: cl_device_id) -> [u64; 6] {
    [
        CL_EXTERNAL_MEMORY_HANDLE_OPAQUE_FD_KHR,
        fd as u64,
        CL_DEVICE_HANDLE_LIST_KHR,
        device as usize as u64,
        CL_DEVICE_HANDLE_LIST_END_KHR,
        0,
    ]
}

// ---- CL entry points not in cl-sys

type CreateBufferWithProperties = unsafe extern "system" fn(
    cl_context,
    *const u64,
    u64,
    usize,
    *mut c_void,
    *mut cl_int,
) -> cl_mem;
pub(super) type EnqueueExternalMemObjects = unsafe extern "system" fn(
    cl_command_queue,
    cl_uint,
    *const cl_mem,
    cl_uint,
    *const cl_event,
    *mut cl_event,
) -> cl_int;

/// `clCreateBufferWithProperties` (OpenCL 3.0) and the acquire/release pair of
/// `cl_khr_external_memory`.
#[derive(Clone, Copy)]
pub struct ClExternalFns {
    create_buffer_with_properties: CreateBufferWithProperties,
    pub(super) acquire: EnqueueExternalMemObjects,
    pub(super) release: EnqueueExternalMemObjects,
}

impl ClExternalFns {
    /// Loads them for `platform`: the 3.0 core function from the ICD loader (it is exported
    /// by ocl-icd ≥ 2.3), or from the platform; the KHR pair from the platform.
    pub fn load(platform: &ocl::core::PlatformId) -> Result<ClExternalFns, ClRefusal> {
        let platform = platform.as_ptr();
        let ext = |name: &CStr| -> *mut c_void {
            // SAFETY: a platform id the ICD listed (ocl's PlatformId) and a NUL-terminated name.
            unsafe { cl_sys::clGetExtensionFunctionAddressForPlatform(platform, name.as_ptr()) }
        };
        let this = libloading::os::unix::Library::this();
        // SAFETY: looks up a symbol in the already loaded libraries; the type is the
        // signature of clCreateBufferWithProperties in CL/cl.h.
        let create: *const c_void = unsafe {
            this.get::<*const c_void>(b"clCreateBufferWithProperties\0")
                .map(|s| *s)
                .unwrap_or(ptr::null())
        };
        let create = if create.is_null() {
            ext(c"clCreateBufferWithProperties") as *const c_void
        } else {
            create
        };
        if create.is_null() {
            return Err(ClRefusal::NoCreateWithProperties);
        }
        let acquire = ext(c"clEnqueueAcquireExternalMemObjectsKHR");
        let release = ext(c"clEnqueueReleaseExternalMemObjectsKHR");
        if acquire.is_null() || release.is_null() {
            return Err(ClRefusal::NoAcquireRelease);
        }
        // SAFETY: non-null entry points of these names; the types spell their C signatures.
        unsafe {
            Ok(ClExternalFns {
                create_buffer_with_properties: std::mem::transmute::<
                    *const c_void,
                    CreateBufferWithProperties,
                >(create),
                acquire: std::mem::transmute::<*mut c_void, EnqueueExternalMemObjects>(acquire),
                release: std::mem::transmute::<*mut c_void, EnqueueExternalMemObjects>(release),
            })
        }
    }

    /// Imports `fd` as a read-write buffer of `bytes` for `device` only. On failure the fd is
    /// closed; on success it is left to the implementation (see the module docs).
    pub fn import(
        &self,
        context: &ocl::core::Context,
        device: cl_device_id,
        fd: OwnedFd,
        bytes: usize,
    ) -> Result<Mem, ClRefusal> {
        let raw = fd.into_raw_fd();
        let props = import_properties(raw, device);
        let mut status: cl_int = 0;
        // SAFETY: a valid context; `props` is a 0-terminated list that lives across the call;
        // no host pointer.
        let mem = unsafe {
            (self.create_buffer_with_properties)(
                context.as_ptr(),
                props.as_ptr(),
                CL_MEM_READ_WRITE,
                bytes,
                ptr::null_mut(),
                &mut status,
            )
        };
        if status != 0 || mem.is_null() {
            // SAFETY: the import failed, so the descriptor is still ours.
            drop(unsafe { <OwnedFd as std::os::fd::FromRawFd>::from_raw_fd(raw) });
            return Err(ClRefusal::Import(status));
        }
        // SAFETY: a fresh cl_mem from a create call: ocl's Mem takes over its one reference.
        Ok(unsafe { Mem::from_raw_create_ptr(mem) })
    }

    /// Enqueues `f` (acquire or release) on both buffers after `after`.
    pub(super) fn enqueue(
        &self,
        f: EnqueueExternalMemObjects,
        queue: &ocl::core::CommandQueue,
        mems: &[Mem; 2],
        after: Option<&Event>,
    ) -> Result<Event, cl_int> {
        let raw = [mems[0].as_ptr(), mems[1].as_ptr()];
        let wait: Vec<cl_event> = after
            .filter(|e| !e.is_null())
            // SAFETY: reads the raw handle of a live event; no reference count changes.
            .map(|e| vec![unsafe { *e.as_ptr_ref() }])
            .unwrap_or_default();
        let mut ev: cl_event = ptr::null_mut();
        // SAFETY: a live queue and two live buffers of its context; the wait list holds live
        // events (or is empty with a null pointer); `ev` receives a new event.
        let status = unsafe {
            f(
                queue.as_ptr(),
                2,
                raw.as_ptr(),
                wait.len() as cl_uint,
                if wait.is_empty() {
                    ptr::null()
                } else {
                    wait.as_ptr()
                },
                &mut ev,
            )
        };
        if status != 0 {
            return Err(status);
        }
        if ev.is_null() {
            return Ok(Event::null());
        }
        // SAFETY: a fresh event from an enqueue call: Event takes its one reference.
        Ok(unsafe { Event::from_raw_create_ptr(ev) })
    }
}

pub(super) fn cl_error(call: &str, status: cl_int) -> InteropError {
    InteropError::Cl(ocl::core::Error::from(format!(
        "{call}: {}",
        cl_status_name(status)
    )))
}

/// `CL_INVALID_…` names for the codes an import or enqueue returns.
pub fn cl_status_name(status: cl_int) -> String {
    let name = match status {
        -5 => "CL_OUT_OF_RESOURCES",
        -6 => "CL_OUT_OF_HOST_MEMORY",
        -30 => "CL_INVALID_VALUE",
        -34 => "CL_INVALID_CONTEXT",
        -36 => "CL_INVALID_COMMAND_QUEUE",
        -38 => "CL_INVALID_MEM_OBJECT",
        -59 => "CL_INVALID_OPERATION",
        -61 => "CL_INVALID_BUFFER_SIZE",
        -64 => "CL_INVALID_PROPERTY",
        -1058 => "CL_INVALID_SEMAPHORE_KHR",
        _ => "",
    };
    if name.is_empty() {
        format!("error {status}")
    } else {
        format!("{name} ({status})")
    }
}

/// `CL_DEVICE_UUID_KHR` of `device`, when it has `cl_khr_device_uuid`.
pub fn cl_device_uuid(device: &DeviceInfoSummary) -> Option<Uuid> {
    if !device.has_extension("cl_khr_device_uuid") {
        return None;
    }
    let mut u = [0u8; 16];
    let (status, size) = device_info(device, CL_DEVICE_UUID_KHR, &mut u);
    (status == 0 && size == 16).then_some(u)
}

/// `clGetDeviceInfo(param)` of `device` into `out` (at most its size written); returns the
/// status and the size the device reports.
fn device_info<T: Copy>(
    device: &DeviceInfoSummary,
    param: cl_sys::cl_device_info,
    out: &mut [T],
) -> (cl_int, usize) {
    let mut size = 0usize;
    // SAFETY: a valid device id; the query writes at most `size_of_val(out)` bytes into it.
    let status = unsafe {
        cl_sys::clGetDeviceInfo(
            device.device_id.as_raw(),
            param,
            std::mem::size_of_val(out),
            out.as_mut_ptr().cast(),
            &mut size,
        )
    };
    (status, size)
}

/// Whether `device` imports opaque fds (extension strings and the handle-type query).
pub fn cl_imports_opaque_fd(device: &DeviceInfoSummary) -> Result<(), ClRefusal> {
    let missing: Vec<&str> = CL_EXTENSIONS
        .iter()
        .copied()
        .filter(|e| !device.has_extension(e))
        .collect();
    if !missing.is_empty() {
        return Err(ClRefusal::Lacks {
            device: device.label(),
            missing,
        });
    }
    let mut types = [0u32; 16];
    let param = CL_DEVICE_EXTERNAL_MEMORY_IMPORT_HANDLE_TYPES_KHR;
    let (status, size) = device_info(device, param, &mut types);
    let n = (size / 4).min(types.len());
    if status != 0 {
        return Err(ClRefusal::HandleTypes {
            device: device.label(),
            status,
        });
    }
    if !types[..n]
        .iter()
        .any(|&t| t as u64 == CL_EXTERNAL_MEMORY_HANDLE_OPAQUE_FD_KHR)
    {
        return Err(ClRefusal::NoOpaqueFd {
            device: device.label(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn property_list_names_the_fd_then_one_device_and_ends_twice() {
        let dev = 0x1234_5678usize as cl_device_id;
        let p = import_properties(7, dev);
        assert_eq!(p, [0x2060, 7, 0x2051, 0x1234_5678, 0, 0]);
    }

    #[test]
    fn status_names() {
        assert_eq!(cl_status_name(-59), "CL_INVALID_OPERATION (-59)");
        assert_eq!(cl_status_name(-9999), "error -9999");
    }
}
