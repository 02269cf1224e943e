//! The `external-memory` interop backend: zero-copy CL ↔ GL without `cl_khr_gl_sharing`.
//!
//! Vulkan ([`super::vulkan`]) allocates device-local memory on the GPU whose UUID GL
//! (`GL_DEVICE_UUID_EXT`) and CL (`CL_DEVICE_UUID_KHR`) both report, and exports it twice as an
//! opaque fd. GL imports one fd (`glCreateMemoryObjectsEXT`, `glImportMemoryFdEXT`) as the
//! storage of a new VBO (`glNamedBufferStorageMemEXT`) and the old VBO's contents are copied
//! in; CL imports the other (`clCreateBufferWithProperties` with
//! `CL_EXTERNAL_MEMORY_HANDLE_OPAQUE_FD_KHR` and `CL_DEVICE_HANDLE_LIST_KHR`). Each frame CL
//! brackets its use with `clEnqueueAcquire/ReleaseExternalMemObjectsKHR`; GL and CL are
//! ordered by `glFinish` before acquire and a wait on the release event after it.
//!
//! The call sequence is the one `shared/device/probe/external_memory_probe.c` proved on the
//! H100 (driver 580). Every refusal (no Vulkan loader, no UUID match, a missing GL or CL
//! extension or entry point) is an [`InteropError::Unavailable`] that names the reason.
//!
//! File descriptors: a successful GL import owns its fd (EXT_memory_object_fd). OpenCL's
//! extension does not say whether an import takes the fd, and NVIDIA's CUDA-based import does
//! take it (as `cudaImportExternalMemory` does), so after a successful CL import pbrcl neither
//! closes nor reuses it; failed imports close theirs.

use std::ffi::{c_char, c_void, CStr};
use std::mem::ManuallyDrop;
use std::os::fd::{IntoRawFd, OwnedFd};
use std::ptr;

use cl_sys::{cl_command_queue, cl_context, cl_device_id, cl_event, cl_int, cl_mem, cl_uint};
use glow::HasContext;
use ocl::core::{Event, Mem};

use super::vulkan::{uuid_hex, ExportableBuffer, Uuid, VulkanDevice};
use super::{Interop, InteropError, InteropKind};
use crate::compute::{device, smoother::ClContext, DeviceChoice, DeviceInfoSummary};
use crate::platform::{GlBackend, GlContext};
use crate::render::gpu_mesh::{GpuMesh, VertexBuffers};

const KIND: InteropKind = InteropKind::ExternalMemory;

// ---- enums (CL/cl_ext.h, GL/glext.h)
pub const CL_DEVICE_UUID_KHR: u32 = 0x106A;
pub const CL_DEVICE_EXTERNAL_MEMORY_IMPORT_HANDLE_TYPES_KHR: u32 = 0x204F;
pub const CL_EXTERNAL_MEMORY_HANDLE_OPAQUE_FD_KHR: u64 = 0x2060;
pub const CL_DEVICE_HANDLE_LIST_KHR: u64 = 0x2051;
pub const CL_DEVICE_HANDLE_LIST_END_KHR: u64 = 0;
const CL_MEM_READ_WRITE: u64 = 1;
pub const GL_NUM_DEVICE_UUIDS_EXT: u32 = 0x9596;
pub const GL_DEVICE_UUID_EXT: u32 = 0x9597;
pub const GL_HANDLE_TYPE_OPAQUE_FD_EXT: u32 = 0x9586;
pub const GL_DEDICATED_MEMORY_OBJECT_EXT: u32 = 0x9581;

/// The extensions this backend needs on each side.
pub const GL_EXTENSIONS: [&str; 2] = ["GL_EXT_memory_object", "GL_EXT_memory_object_fd"];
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

fn unavailable(reason: impl Into<String>) -> InteropError {
    InteropError::unavailable(KIND, reason)
}

// ---- GL entry points not in glow

type CreateMemoryObjects = unsafe extern "system" fn(i32, *mut u32);
type DeleteMemoryObjects = unsafe extern "system" fn(i32, *const u32);
type MemoryObjectParameteriv = unsafe extern "system" fn(u32, u32, *const i32);
type ImportMemoryFd = unsafe extern "system" fn(u32, u64, u32, i32);
type NamedBufferStorageMem = unsafe extern "system" fn(u32, isize, u32, u64);
type GetUnsignedBytei = unsafe extern "system" fn(u32, u32, *mut u8);

/// `GL_EXT_memory_object(_fd)` entry points, loaded through the context's get_proc_address.
#[derive(Clone, Copy)]
pub struct GlMemoryFns {
    create_memory_objects: CreateMemoryObjects,
    delete_memory_objects: DeleteMemoryObjects,
    memory_object_parameteriv: MemoryObjectParameteriv,
    import_memory_fd: ImportMemoryFd,
    named_buffer_storage_mem: NamedBufferStorageMem,
    get_unsigned_bytei_v: GetUnsignedBytei,
}

/// A loader for GL entry points: `name` → address, null when unknown.
pub type GlLoader<'a> = &'a dyn Fn(&CStr) -> *const c_void;

impl GlMemoryFns {
    /// Checks the extensions and loads every entry point; any missing one is a refusal.
    pub fn load(gl: &glow::Context, loader: GlLoader) -> Result<GlMemoryFns, String> {
        let exts = gl.supported_extensions();
        let missing: Vec<&str> = GL_EXTENSIONS
            .iter()
            .copied()
            .filter(|e| !exts.contains(*e))
            .collect();
        if !missing.is_empty() {
            return Err(format!("the GL driver lacks {}", missing.join(" and ")));
        }
        let get = |name: &CStr| -> Result<*const c_void, String> {
            let p = loader(name);
            if p.is_null() {
                Err(format!(
                    "the GL driver lists the extensions but returns no {}",
                    name.to_string_lossy()
                ))
            } else {
                Ok(p)
            }
        };
        // SAFETY: each pointer is the driver's non-null entry point of that name, whose C
        // signature (GL/glext.h) the target type spells; `extern "system"` is GL's APIENTRY.
        unsafe {
            Ok(GlMemoryFns {
                create_memory_objects: std::mem::transmute::<*const c_void, CreateMemoryObjects>(
                    get(c"glCreateMemoryObjectsEXT")?,
                ),
                delete_memory_objects: std::mem::transmute::<*const c_void, DeleteMemoryObjects>(
                    get(c"glDeleteMemoryObjectsEXT")?,
                ),
                memory_object_parameteriv: std::mem::transmute::<
                    *const c_void,
                    MemoryObjectParameteriv,
                >(get(c"glMemoryObjectParameterivEXT")?),
                import_memory_fd: std::mem::transmute::<*const c_void, ImportMemoryFd>(get(
                    c"glImportMemoryFdEXT",
                )?),
                named_buffer_storage_mem: std::mem::transmute::<*const c_void, NamedBufferStorageMem>(
                    get(c"glNamedBufferStorageMemEXT")?,
                ),
                get_unsigned_bytei_v: std::mem::transmute::<*const c_void, GetUnsignedBytei>(get(
                    c"glGetUnsignedBytei_vEXT",
                )?),
            })
        }
    }

    /// The UUIDs of the devices behind the current context (`GL_DEVICE_UUID_EXT`, one per
    /// `GL_NUM_DEVICE_UUIDS_EXT`).
    pub fn device_uuids(&self, gl: &glow::Context) -> Vec<Uuid> {
        // SAFETY: a current context with GL_EXT_memory_object (checked in `load`); each query
        // writes exactly GL_UUID_SIZE_EXT (16) bytes into a 16-byte array.
        unsafe {
            let n = gl.get_parameter_i32(GL_NUM_DEVICE_UUIDS_EXT).clamp(0, 16) as u32;
            (0..n)
                .map(|i| {
                    let mut u = [0u8; 16];
                    (self.get_unsigned_bytei_v)(GL_DEVICE_UUID_EXT, i, u.as_mut_ptr());
                    u
                })
                .collect()
        }
    }

    /// Deletes memory objects (names of this context's memory-object namespace).
    pub fn delete_memory_object(&self, object: u32) {
        // SAFETY: one name from a slice of one; unknown names are ignored by GL.
        unsafe { (self.delete_memory_objects)(1, &object) };
    }
}

/// A GL buffer whose storage is an imported memory object.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GlImportedBuffer {
    pub buffer: glow::Buffer,
    pub memory_object: u32,
}

/// Imports `fd` (taken: GL owns it after success; it is closed on failure) as a memory object
/// of `allocation_size` bytes and makes a new buffer of `bytes` whose storage it is.
pub fn gl_import(
    gl: &glow::Context,
    fns: &GlMemoryFns,
    fd: OwnedFd,
    allocation_size: u64,
    bytes: usize,
    dedicated: bool,
) -> Result<GlImportedBuffer, String> {
    // SAFETY: a current context with the extensions (see `GlMemoryFns::load`); the memory
    // object and buffer are fresh names of it; `fd` is a valid opaque-fd payload of at least
    // `allocation_size` bytes; on failure every object made here is deleted again.
    unsafe {
        while gl.get_error() != glow::NO_ERROR {}
        let mut memory_object = 0u32;
        (fns.create_memory_objects)(1, &mut memory_object);
        if memory_object == 0 {
            return Err("glCreateMemoryObjectsEXT returned no object".into());
        }
        if dedicated {
            let yes: i32 = 1;
            (fns.memory_object_parameteriv)(memory_object, GL_DEDICATED_MEMORY_OBJECT_EXT, &yes);
        }
        let raw = fd.into_raw_fd();
        (fns.import_memory_fd)(
            memory_object,
            allocation_size,
            GL_HANDLE_TYPE_OPAQUE_FD_EXT,
            raw,
        );
        let e = gl.get_error();
        if e != glow::NO_ERROR {
            // The import failed, so the fd is still ours to close.
            drop(<OwnedFd as std::os::fd::FromRawFd>::from_raw_fd(raw));
            fns.delete_memory_object(memory_object);
            return Err(format!("glImportMemoryFdEXT: GL error {e:#x}"));
        }
        let buffer = match gl.create_named_buffer() {
            Ok(b) => b,
            Err(e) => {
                fns.delete_memory_object(memory_object);
                return Err(format!("glCreateBuffers: {e}"));
            }
        };
        (fns.named_buffer_storage_mem)(buffer.0.get(), bytes as isize, memory_object, 0);
        let e = gl.get_error();
        if e != glow::NO_ERROR {
            gl.delete_buffer(buffer);
            fns.delete_memory_object(memory_object);
            return Err(format!("glNamedBufferStorageMemEXT: GL error {e:#x}"));
        }
        Ok(GlImportedBuffer {
            buffer,
            memory_object,
        })
    }
}

/// Copies the first `bytes` of `from` into `to` on the GL side.
pub fn gl_copy(gl: &glow::Context, from: glow::Buffer, to: glow::Buffer, bytes: usize) {
    // SAFETY: both buffers are at least `bytes` long (VertexBuffers::bytes); the copy targets
    // are unbound again afterwards.
    unsafe {
        gl.bind_buffer(glow::COPY_READ_BUFFER, Some(from));
        gl.bind_buffer(glow::COPY_WRITE_BUFFER, Some(to));
        gl.copy_buffer_sub_data(
            glow::COPY_READ_BUFFER,
            glow::COPY_WRITE_BUFFER,
            0,
            0,
            bytes as i32,
        );
        gl.bind_buffer(glow::COPY_READ_BUFFER, None);
        gl.bind_buffer(glow::COPY_WRITE_BUFFER, None);
    }
}

/// A GL loader for `ctx`: the EGL/GLX/OSMesa get_proc_address of the library that made it,
/// found in the already loaded libraries (glutin and the OSMesa module open them).
pub fn gl_loader_for(ctx: &dyn GlContext) -> Result<impl Fn(&CStr) -> *const c_void, String> {
    type GetProc = unsafe extern "C" fn(*const c_char) -> *const c_void;
    let candidates: &[(&str, &[u8])] = match ctx.backend() {
        GlBackend::Egl => &[("libEGL.so.1", b"eglGetProcAddress\0")],
        GlBackend::Osmesa => &[("libOSMesa.so.8", b"OSMesaGetProcAddress\0")],
        GlBackend::Glx => &[
            ("libGLX.so.0", b"glXGetProcAddressARB\0"),
            ("libGL.so.1", b"glXGetProcAddressARB\0"),
        ],
        GlBackend::Auto => &[("libEGL.so.1", b"eglGetProcAddress\0")],
    };
    let mut why = Vec::new();
    for (lib, sym) in candidates {
        // SAFETY: these are the system GL/EGL libraries the context itself was made with; they
        // are already loaded, so dlopen only adds a reference and runs no new initialisers.
        let library = match unsafe { libloading::Library::new(lib) } {
            Ok(l) => l,
            Err(e) => {
                why.push(format!("{lib}: {e}"));
                continue;
            }
        };
        // SAFETY: the symbol has the C signature `void *(*)(const char *)` in all three APIs.
        match unsafe { library.get::<GetProc>(sym) } {
            Ok(f) => {
                let f: GetProc = *f;
                return Ok(move |name: &CStr| {
                    // Keeps the library loaded as long as the loader lives.
                    let _keep = &library;
                    // SAFETY: `name` is NUL-terminated; get_proc_address only reads it.
                    unsafe { f(name.as_ptr()) }
                });
            }
            Err(e) => why.push(format!("{lib}: {e}")),
        }
    }
    Err(format!(
        "no get_proc_address for this {} context ({})",
        ctx.backend(),
        why.join("; ")
    ))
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
type EnqueueExternalMemObjects = unsafe extern "system" fn(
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
    acquire: EnqueueExternalMemObjects,
    release: EnqueueExternalMemObjects,
}

impl ClExternalFns {
    /// Loads them for `platform`: the 3.0 core function from the ICD loader (it is exported
    /// by ocl-icd ≥ 2.3), or from the platform; the KHR pair from the platform.
    pub fn load(platform: &ocl::core::PlatformId) -> Result<ClExternalFns, String> {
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
            return Err(
                "the OpenCL loader has no clCreateBufferWithProperties (OpenCL 3.0): install ocl-icd ≥ 2.3".into(),
            );
        }
        let acquire = ext(c"clEnqueueAcquireExternalMemObjectsKHR");
        let release = ext(c"clEnqueueReleaseExternalMemObjectsKHR");
        if acquire.is_null() || release.is_null() {
            return Err(
                "the CL platform returns no clEnqueueAcquire/ReleaseExternalMemObjectsKHR".into(),
            );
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
    ) -> Result<Mem, String> {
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
            return Err(format!(
                "clCreateBufferWithProperties(CL_EXTERNAL_MEMORY_HANDLE_OPAQUE_FD_KHR): {}",
                cl_status_name(status)
            ));
        }
        // SAFETY: a fresh cl_mem from a create call: ocl's Mem takes over its one reference.
        Ok(unsafe { Mem::from_raw_create_ptr(mem) })
    }

    fn enqueue(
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

fn cl_error(call: &str, status: cl_int) -> InteropError {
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
    let mut size = 0usize;
    // SAFETY: a valid device id; the query writes at most 16 bytes (CL_UUID_SIZE_KHR).
    let status = unsafe {
        cl_sys::clGetDeviceInfo(
            device.device_id.as_raw(),
            CL_DEVICE_UUID_KHR,
            16,
            u.as_mut_ptr().cast(),
            &mut size,
        )
    };
    (status == 0 && size == 16).then_some(u)
}

/// Whether `device` imports opaque fds (extension strings and the handle-type query).
pub fn cl_imports_opaque_fd(device: &DeviceInfoSummary) -> Result<(), String> {
    let missing: Vec<&str> = CL_EXTENSIONS
        .iter()
        .copied()
        .filter(|e| !device.has_extension(e))
        .collect();
    if !missing.is_empty() {
        return Err(format!("{} lacks {}", device.label(), missing.join(", ")));
    }
    let mut types = [0u32; 16];
    let mut size = 0usize;
    // SAFETY: a valid device id; at most 64 bytes written into a 64-byte array.
    let status = unsafe {
        cl_sys::clGetDeviceInfo(
            device.device_id.as_raw(),
            CL_DEVICE_EXTERNAL_MEMORY_IMPORT_HANDLE_TYPES_KHR,
            std::mem::size_of_val(&types),
            types.as_mut_ptr().cast(),
            &mut size,
        )
    };
    let n = (size / 4).min(types.len());
    if status != 0 {
        return Err(format!(
            "{}: CL_DEVICE_EXTERNAL_MEMORY_IMPORT_HANDLE_TYPES_KHR: {}",
            device.label(),
            cl_status_name(status)
        ));
    }
    if !types[..n]
        .iter()
        .any(|&t| t as u64 == CL_EXTERNAL_MEMORY_HANDLE_OPAQUE_FD_KHR)
    {
        return Err(format!(
            "{} does not list CL_EXTERNAL_MEMORY_HANDLE_OPAQUE_FD_KHR among its import types",
            device.label()
        ));
    }
    Ok(())
}

/// The CL device for `choice` that is the GL device (same UUID) and imports opaque fds.
pub fn pick_device(
    choice: DeviceChoice,
    gl_uuids: &[Uuid],
    devices: &[DeviceInfoSummary],
) -> Result<DeviceInfoSummary, String> {
    match choice {
        DeviceChoice::Cpu => {
            return Err("--device cpu runs no OpenCL, so nothing can import the memory".into())
        }
        DeviceChoice::Pocl => {
            return Err(
                "PoCL has no cl_khr_external_memory_opaque_fd (use --device gpu or auto)".into(),
            )
        }
        DeviceChoice::Auto | DeviceChoice::Gpu => {}
    }
    let mut why = Vec::new();
    for d in devices {
        match cl_device_uuid(d) {
            None => why.push(format!("{}: no cl_khr_device_uuid", d.label())),
            Some(u) if !gl_uuids.contains(&u) => why.push(format!(
                "{}: UUID {} is not the GL device's",
                d.label(),
                uuid_hex(&u)
            )),
            Some(_) => match cl_imports_opaque_fd(d) {
                Ok(()) => return Ok(d.clone()),
                Err(e) => why.push(e),
            },
        }
    }
    Err(format!(
        "no OpenCL device is the GL device (GL UUID {}) with opaque-fd import: {}",
        gl_uuids.iter().map(uuid_hex).collect::<Vec<_>>().join(", "),
        if why.is_empty() {
            "no OpenCL devices".to_string()
        } else {
            why.join("; ")
        }
    ))
}

/// Whether the backend would work with this context, without allocating: the CL device's
/// label, or why not (for `pbrcl info`).
pub fn probe(gl_ctx: &dyn GlContext, choice: DeviceChoice) -> Result<String, String> {
    let gl = gl_ctx.gl();
    let loader = gl_loader_for(gl_ctx)?;
    let fns = GlMemoryFns::load(gl, &loader)?;
    let uuids = fns.device_uuids(gl);
    let devices = device::list().map_err(|e| e.to_string())?;
    let dev = pick_device(choice, &uuids, &devices)?;
    let uuid = cl_device_uuid(&dev).unwrap_or_default();
    let vk = VulkanDevice::with_uuid(&uuid)?;
    Ok(format!("{} (Vulkan: {})", dev.label(), vk.summary().name))
}

/// One shared buffer: the Vulkan allocation and its GL and CL imports.
struct Shared {
    vk: ExportableBuffer,
    gl: GlImportedBuffer,
}

/// The backend: imported position and normal VBOs, their CL twins, and the Vulkan memory.
pub struct ExternalMemory {
    /// `[positions, normals]`, dropped first (see `Drop`).
    mems: ManuallyDrop<[Mem; 2]>,
    cl: ClContext,
    cl_fns: ClExternalFns,
    gl_fns: GlMemoryFns,
    shared: Vec<Shared>,
    buffers: VertexBuffers,
    acquired: bool,
    gl_destroyed: bool,
    vulkan: VulkanDevice,
}

impl ExternalMemory {
    /// Makes shared storage for `buffers`' position and normal VBOs and copies their current
    /// contents in. The caller points the mesh at [`ExternalMemory::buffers`] (see
    /// [`attach`]); the old VBOs are left alone.
    pub fn new(
        gl_ctx: &dyn GlContext,
        choice: DeviceChoice,
        buffers: VertexBuffers,
    ) -> Result<ExternalMemory, InteropError> {
        let loader = gl_loader_for(gl_ctx).map_err(unavailable)?;
        Self::with_loader(gl_ctx.gl(), &loader, choice, buffers)
    }

    /// As [`ExternalMemory::new`] with an explicit GL loader.
    pub fn with_loader(
        gl: &glow::Context,
        loader: GlLoader,
        choice: DeviceChoice,
        buffers: VertexBuffers,
    ) -> Result<ExternalMemory, InteropError> {
        // Cheapest refusals first: the CL device, then GL, then Vulkan.
        if let DeviceChoice::Cpu | DeviceChoice::Pocl = choice {
            return Err(unavailable(pick_device(choice, &[], &[]).unwrap_err()));
        }
        let devices = device::list().map_err(|e| unavailable(e.to_string()))?;
        if !devices.iter().any(|d| cl_imports_opaque_fd(d).is_ok()) {
            let why: Vec<String> = devices
                .iter()
                .filter_map(|d| cl_imports_opaque_fd(d).err())
                .collect();
            return Err(unavailable(format!(
                "no OpenCL device imports opaque fds ({})",
                why.join("; ")
            )));
        }
        let gl_fns = GlMemoryFns::load(gl, loader).map_err(unavailable)?;
        let uuids = gl_fns.device_uuids(gl);
        let dev = pick_device(choice, &uuids, &devices).map_err(unavailable)?;
        let uuid = cl_device_uuid(&dev).unwrap_or_default();
        let cl_fns = ClExternalFns::load(&dev.platform_id).map_err(unavailable)?;
        let vulkan = VulkanDevice::with_uuid(&uuid).map_err(unavailable)?;
        let cl = ClContext::new(&dev)?;
        log::info!(
            "external-memory: GL, CL ({}) and Vulkan ({}) share UUID {}",
            dev.label(),
            vulkan.summary().name,
            uuid_hex(&uuid)
        );

        let bytes = buffers.bytes.max(16);
        let mut shared: Vec<Shared> = Vec::with_capacity(2);
        let mut mems: Vec<Mem> = Vec::with_capacity(2);
        let result = (|| -> Result<(), String> {
            for old in [buffers.position, buffers.normal] {
                let vk = vulkan.allocate_exportable(bytes as u64)?;
                let (gl_fd, cl_fd) = match (vulkan.export_fd(&vk), vulkan.export_fd(&vk)) {
                    (Ok(a), Ok(b)) => (a, b),
                    (Err(e), _) | (_, Err(e)) => {
                        vulkan.free(vk);
                        return Err(e);
                    }
                };
                let imported =
                    match gl_import(gl, &gl_fns, gl_fd, vk.allocation_size, bytes, vk.dedicated) {
                        Ok(i) => i,
                        Err(e) => {
                            vulkan.free(vk);
                            return Err(e);
                        }
                    };
                if buffers.bytes > 0 {
                    gl_copy(gl, old, imported.buffer, buffers.bytes);
                }
                shared.push(Shared { vk, gl: imported });
                mems.push(cl_fns.import(&cl.context, dev.device_id.as_raw(), cl_fd, bytes)?);
            }
            // SAFETY: a current context; the copies must land before CL first reads.
            unsafe { gl.finish() };
            Ok(())
        })();
        if let Err(e) = result {
            drop(mems);
            for s in shared {
                // SAFETY: names made above on this (current) context.
                unsafe { gl.delete_buffer(s.gl.buffer) };
                gl_fns.delete_memory_object(s.gl.memory_object);
                vulkan.free(s.vk);
            }
            return Err(unavailable(e));
        }
        let mut it = mems.into_iter();
        let (Some(p), Some(n)) = (it.next(), it.next()) else {
            return Err(InteropError::Misuse("two imports expected".into()));
        };
        Ok(ExternalMemory {
            mems: ManuallyDrop::new([p, n]),
            buffers: VertexBuffers {
                position: shared[0].gl.buffer,
                normal: shared[1].gl.buffer,
                ..buffers
            },
            cl,
            cl_fns,
            gl_fns,
            shared,
            acquired: false,
            gl_destroyed: false,
            vulkan,
        })
    }

    /// The Vulkan device the memory lives on.
    pub fn vulkan_device_name(&self) -> &str {
        &self.vulkan.summary().name
    }
}

/// Creates the backend for `mesh`, points the mesh's VAO at the imported buffers and deletes
/// the old position and normal VBOs (nothing else uses them).
pub fn attach(
    gl_ctx: &dyn GlContext,
    choice: DeviceChoice,
    mesh: &mut GpuMesh,
) -> Result<ExternalMemory, InteropError> {
    let old = mesh.vertex_buffers();
    let em = ExternalMemory::new(gl_ctx, choice, old)?;
    let gl = gl_ctx.gl();
    let new = em.buffers;
    mesh.set_vertex_buffers(gl, new.position, new.normal);
    // SAFETY: the VAO no longer references the old VBOs; they are this context's names.
    unsafe {
        gl.delete_buffer(old.position);
        gl.delete_buffer(old.normal);
    }
    Ok(em)
}

impl Interop for ExternalMemory {
    fn kind(&self) -> InteropKind {
        KIND
    }
    fn cl(&self) -> &ClContext {
        &self.cl
    }
    fn buffers(&self) -> VertexBuffers {
        self.buffers
    }
    fn cl_positions(&self) -> &Mem {
        &self.mems[0]
    }
    fn cl_normals(&self) -> &Mem {
        &self.mems[1]
    }

    /// `glFinish` (GL is done with the buffers), then `clEnqueueAcquireExternalMemObjectsKHR`.
    fn acquire(&mut self, gl: &glow::Context) -> Result<Option<Event>, InteropError> {
        if self.acquired {
            return Err(InteropError::Misuse("acquire twice without release".into()));
        }
        // SAFETY: a current context; glFinish has no preconditions.
        unsafe { gl.finish() };
        let ev = self
            .cl_fns
            .enqueue(self.cl_fns.acquire, &self.cl.queue, &self.mems, None)
            .map_err(|s| cl_error("clEnqueueAcquireExternalMemObjectsKHR", s))?;
        self.acquired = true;
        Ok((!ev.is_null()).then_some(ev))
    }

    /// `clEnqueueReleaseExternalMemObjectsKHR` after `after`, then waits for it: GL commands
    /// issued after this see every CL write.
    fn release(
        &mut self,
        _gl: &glow::Context,
        after: Option<&Event>,
    ) -> Result<Option<Event>, InteropError> {
        if !self.acquired {
            return Err(InteropError::Misuse("release without acquire".into()));
        }
        self.acquired = false;
        let ev = self
            .cl_fns
            .enqueue(self.cl_fns.release, &self.cl.queue, &self.mems, after)
            .map_err(|s| cl_error("clEnqueueReleaseExternalMemObjectsKHR", s))?;
        ocl::core::finish(&self.cl.queue)?;
        Ok((!ev.is_null()).then_some(ev))
    }

    /// Deletes the imported buffers and their memory objects (the mesh must not draw them
    /// afterwards).
    fn destroy(&mut self, gl: &glow::Context) {
        if self.gl_destroyed {
            return;
        }
        self.gl_destroyed = true;
        for s in &self.shared {
            // SAFETY: names of this context, deleted once (guarded by `gl_destroyed`).
            unsafe { gl.delete_buffer(s.gl.buffer) };
            self.gl_fns.delete_memory_object(s.gl.memory_object);
        }
    }
}

impl Drop for ExternalMemory {
    /// CL first (finish, release if still acquired, drop the mems), then the GL memory objects
    /// if `destroy` did not run (buffers are left to their owner: the mesh), then Vulkan.
    fn drop(&mut self) {
        let _ = ocl::core::finish(&self.cl.queue);
        if self.acquired {
            let _ = self
                .cl_fns
                .enqueue(self.cl_fns.release, &self.cl.queue, &self.mems, None);
            let _ = ocl::core::finish(&self.cl.queue);
        }
        // SAFETY: dropped exactly once, here; never used afterwards.
        unsafe { ManuallyDrop::drop(&mut self.mems) };
        if !self.gl_destroyed {
            log::debug!("external-memory dropped without destroy(gl): deleting memory objects");
            for s in &self.shared {
                self.gl_fns.delete_memory_object(s.gl.memory_object);
            }
        }
        for s in self.shared.drain(..) {
            self.vulkan.free(s.vk);
        }
        // `cl` (queue, context) then `vulkan` (device, instance, loader) drop after this.
    }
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
    fn cpu_and_pocl_choices_are_refused_by_name() {
        let e = pick_device(DeviceChoice::Pocl, &[], &[]).unwrap_err();
        assert!(e.contains("cl_khr_external_memory_opaque_fd"), "{e}");
        let e = pick_device(DeviceChoice::Cpu, &[], &[]).unwrap_err();
        assert!(e.contains("--device cpu"), "{e}");
        let e = pick_device(DeviceChoice::Auto, &[[1; 16]], &[]).unwrap_err();
        assert!(e.contains("01010101"), "{e}");
    }

    #[test]
    fn status_names() {
        assert_eq!(cl_status_name(-59), "CL_INVALID_OPERATION (-59)");
        assert_eq!(cl_status_name(-9999), "error -9999");
    }
}
