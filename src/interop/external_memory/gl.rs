//! The GL half of the external-memory backend: `GL_EXT_memory_object(_fd)` entry points (not
//! in glow), loaded through the context's get_proc_address, and the import of an opaque fd
//! as the storage of a new buffer.

use std::ffi::{c_char, c_void, CStr};
use std::os::fd::{IntoRawFd, OwnedFd};

use glow::HasContext;

use super::super::vulkan::Uuid;
use crate::platform::{GlBackend, GlContext};

// ---- enums (GL/glext.h)
pub const GL_NUM_DEVICE_UUIDS_EXT: u32 = 0x9596;
pub const GL_DEVICE_UUID_EXT: u32 = 0x9597;
pub const GL_HANDLE_TYPE_OPAQUE_FD_EXT: u32 = 0x9586;
pub const GL_DEDICATED_MEMORY_OBJECT_EXT: u32 = 0x9581;

/// The extensions this backend needs on the GL side.
pub const GL_EXTENSIONS: [&str; 2] = ["GL_EXT_memory_object", "GL_EXT_memory_object_fd"];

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

/// Why the GL half of external-memory cannot work: what is missing, or the GL error.
#[derive(Debug, thiserror::Error)]
pub enum GlRefusal {
    #[error("the GL driver lacks {}", .0.join(" and "))]
    Lacks(Vec<&'static str>),
    #[error("the GL driver lists the extensions but returns no {0}")]
    NoEntryPoint(String),
    #[error("glCreateMemoryObjectsEXT returned no object")]
    NoMemoryObject,
    #[error("glImportMemoryFdEXT: GL error {0:#x}")]
    Import(u32),
    /// glow's message.
    #[error("glCreateBuffers: {0}")]
    CreateBuffer(String),
    #[error("glNamedBufferStorageMemEXT: GL error {0:#x}")]
    Storage(u32),
    /// `why`: "LIBRARY: error" per library tried.
    #[error("no get_proc_address for this {backend} context ({})", .why.join("; "))]
    NoLoader {
        backend: GlBackend,
        why: Vec<String>,
    },
}

/// A loader for GL entry points: `name` → address, null when unknown.
pub type GlLoader<'a> = &'a dyn Fn(&CStr) -> *const c_void;

impl GlMemoryFns {
    /// Checks the extensions and loads every entry point; any missing one is a refusal.
    pub fn load(gl: &glow::Context, loader: GlLoader) -> Result<GlMemoryFns, GlRefusal> {
        let exts = gl.supported_extensions();
        let missing: Vec<&str> = GL_EXTENSIONS
            .iter()
            .copied()
            .filter(|e| !exts.contains(*e))
            .collect();
        if !missing.is_empty() {
            return Err(GlRefusal::Lacks(missing));
        }
        let get = |name: &CStr| -> Result<*const c_void, GlRefusal> {
            let p = loader(name);
            if p.is_null() {
                Err(GlRefusal::NoEntryPoint(name.to_string_lossy().into_owned()))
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
) -> Result<GlImportedBuffer, GlRefusal> {
    // SAFETY: a current context with the extensions (see `GlMemoryFns::load`); the memory
    // object and buffer are fresh names of it; `fd` is a valid opaque-fd payload of at least
    // `allocation_size` bytes; on failure every object made here is deleted again.
    unsafe {
        while gl.get_error() != glow::NO_ERROR {}
        let mut memory_object = 0u32;
        (fns.create_memory_objects)(1, &mut memory_object);
        if memory_object == 0 {
            return Err(GlRefusal::NoMemoryObject);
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
            return Err(GlRefusal::Import(e));
        }
        let buffer = match gl.create_named_buffer() {
            Ok(b) => b,
            Err(e) => {
                fns.delete_memory_object(memory_object);
                return Err(GlRefusal::CreateBuffer(e));
            }
        };
        (fns.named_buffer_storage_mem)(buffer.0.get(), bytes as isize, memory_object, 0);
        let e = gl.get_error();
        if e != glow::NO_ERROR {
            gl.delete_buffer(buffer);
            fns.delete_memory_object(memory_object);
            return Err(GlRefusal::Storage(e));
        }
        Ok(GlImportedBuffer {
            buffer,
            memory_object,
        })
    }
}

/// A GL loader for `ctx`: the EGL/GLX/OSMesa get_proc_address of the library that made it,
/// found in the already loaded libraries (glutin and the OSMesa module open them).
pub fn gl_loader_for(ctx: &dyn GlContext) -> Result<impl Fn(&CStr) -> *const c_void, GlRefusal> {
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
    Err(GlRefusal::NoLoader {
        backend: ctx.backend(),
        why,
    })
}
