//! Headless GL through Mesa's off-screen library, loaded at run time (Debian `libosmesa6`).
//!
//! dlopen rather than linking, so the binary starts on machines without it. The context is a
//! GL 4.5 core profile (`OSMesaCreateContextAttribs`); glow loads its functions with
//! `OSMesaGetProcAddress`. The tiny colour buffer only satisfies `OSMesaMakeCurrent`: the
//! renderer always draws into its own framebuffer objects.

use std::cell::RefCell;
use std::ffi::{c_char, c_int, c_uint, c_void, CString};

use libloading::Library;

use super::{GlInfo, PlatformError};

type OsMesaContext = *mut c_void;
type CreateContextAttribs = unsafe extern "C" fn(*const c_int, OsMesaContext) -> OsMesaContext;
type MakeCurrent = unsafe extern "C" fn(OsMesaContext, *mut c_void, c_uint, c_int, c_int) -> u8;
type DestroyContext = unsafe extern "C" fn(OsMesaContext);
type GetProcAddress = unsafe extern "C" fn(*const c_char) -> *const c_void;

// From Mesa's GL/osmesa.h.
const OSMESA_FORMAT: c_int = 0x22;
const OSMESA_RGBA: c_int = 0x1908;
const OSMESA_DEPTH_BITS: c_int = 0x30;
const OSMESA_STENCIL_BITS: c_int = 0x31;
const OSMESA_PROFILE: c_int = 0x33;
const OSMESA_CORE_PROFILE: c_int = 0x34;
const OSMESA_CONTEXT_MAJOR_VERSION: c_int = 0x36;
const OSMESA_CONTEXT_MINOR_VERSION: c_int = 0x37;
const GL_UNSIGNED_BYTE: c_uint = 0x1401;

/// The library names tried, in order.
pub const LIBRARY_NAMES: [&str; 2] = ["libOSMesa.so.8", "libOSMesa.so"];

/// Side of the placeholder colour buffer.
const BUFFER_SIDE: c_int = 4;

/// An OSMesa context and the library it came from.
pub struct OsMesaHeadless {
    gl: glow::Context,
    info: GlInfo,
    context: OsMesaContext,
    make_current_fn: MakeCurrent,
    destroy_fn: DestroyContext,
    buffer: RefCell<Vec<u8>>,
    // Last: the function pointers above point into it.
    _library: Library,
}

fn err(msg: impl Into<String>) -> PlatformError {
    PlatformError::OsMesa(msg.into())
}

impl OsMesaHeadless {
    /// Loads `libOSMesa.so.8`, creates a GL 4.5 core context and makes it current.
    pub fn new() -> Result<OsMesaHeadless, PlatformError> {
        let mut tried = Vec::new();
        let library = LIBRARY_NAMES
            .iter()
            .find_map(|name| {
                // SAFETY: loading Mesa runs its constructors only; no Rust invariants involved.
                match unsafe { Library::new(name) } {
                    Ok(l) => Some(l),
                    Err(e) => {
                        tried.push(format!("{name}: {e}"));
                        None
                    }
                }
            })
            .ok_or_else(|| {
                err(format!(
                    "cannot load the library ({}); install libosmesa6",
                    tried.join("; ")
                ))
            })?;
        // SAFETY: each symbol is looked up by its exact name and the target types spell their
        // GL/osmesa.h signatures; `library` is stored in the returned value, so the pointers stay
        // valid as long as they can be called.
        let (create, make_current_fn, destroy_fn, get_proc) = unsafe {
            let sym = |name: &[u8]| -> Result<*const c_void, PlatformError> {
                library
                    .get::<*const c_void>(name)
                    .map(|s| *s)
                    .map_err(|e| err(format!("missing {}: {e}", String::from_utf8_lossy(name))))
            };
            (
                std::mem::transmute::<*const c_void, CreateContextAttribs>(sym(
                    b"OSMesaCreateContextAttribs\0",
                )?),
                std::mem::transmute::<*const c_void, MakeCurrent>(sym(b"OSMesaMakeCurrent\0")?),
                std::mem::transmute::<*const c_void, DestroyContext>(sym(
                    b"OSMesaDestroyContext\0",
                )?),
                std::mem::transmute::<*const c_void, GetProcAddress>(sym(
                    b"OSMesaGetProcAddress\0",
                )?),
            )
        };
        let attributes: [c_int; 15] = [
            OSMESA_FORMAT,
            OSMESA_RGBA,
            OSMESA_DEPTH_BITS,
            24,
            OSMESA_STENCIL_BITS,
            8,
            OSMESA_PROFILE,
            OSMESA_CORE_PROFILE,
            OSMESA_CONTEXT_MAJOR_VERSION,
            4,
            OSMESA_CONTEXT_MINOR_VERSION,
            5,
            0,
            0,
            0,
        ];
        // SAFETY: a zero-terminated attribute list and no share context.
        let context = unsafe { create(attributes.as_ptr(), std::ptr::null_mut()) };
        if context.is_null() {
            return Err(err(
                "OSMesaCreateContextAttribs gave no GL 4.5 core context (is this Mesa built with llvmpipe?)",
            ));
        }
        let buffer = RefCell::new(vec![0u8; (BUFFER_SIDE * BUFFER_SIDE * 4) as usize]);
        // SAFETY: the buffer outlives the context (both are fields of the value returned).
        let ok = unsafe {
            make_current_fn(
                context,
                buffer.borrow_mut().as_mut_ptr().cast(),
                GL_UNSIGNED_BYTE,
                BUFFER_SIDE,
                BUFFER_SIDE,
            )
        };
        if ok == 0 {
            // SAFETY: created above, not current anywhere.
            unsafe { destroy_fn(context) };
            return Err(err("OSMesaMakeCurrent failed"));
        }
        // SAFETY: the context is current; OSMesaGetProcAddress returns its entry points.
        let gl = unsafe {
            glow::Context::from_loader_function(|name| {
                let name = CString::new(name).unwrap_or_default();
                get_proc(name.as_ptr())
            })
        };
        let info = GlInfo::query(&gl);
        Ok(OsMesaHeadless {
            gl,
            info,
            context,
            make_current_fn,
            destroy_fn,
            buffer,
            _library: library,
        })
    }

    /// The `OSMesaContext` (CL has no property to share with it).
    pub fn raw_handles(&self) -> super::RawGlHandles {
        super::RawGlHandles::OsMesa {
            context: self.context as *const c_void,
        }
    }

    pub fn gl(&self) -> &glow::Context {
        &self.gl
    }

    pub fn info(&self) -> &GlInfo {
        &self.info
    }

    pub fn make_current(&self) -> Result<(), PlatformError> {
        // SAFETY: context and buffer are fields of `self`, so both are alive; the buffer holds
        // BUFFER_SIDE² RGBA8 texels, the size passed.
        let ok = unsafe {
            (self.make_current_fn)(
                self.context,
                self.buffer.borrow_mut().as_mut_ptr().cast(),
                GL_UNSIGNED_BYTE,
                BUFFER_SIDE,
                BUFFER_SIDE,
            )
        };
        if ok == 0 {
            Err(err("OSMesaMakeCurrent failed"))
        } else {
            Ok(())
        }
    }
}

impl Drop for OsMesaHeadless {
    fn drop(&mut self) {
        // SAFETY: the context was created by this library, which is still loaded.
        unsafe { (self.destroy_fn)(self.context) };
    }
}
