//! GL contexts without a window: the EGL device platform (through glutin) and OSMesa.
//!
//! Everything above this module only sees [`GlContext`]: a current context and its
//! [`glow::Context`]. A windowed context (glutin-winit, for the viewer) becomes one more
//! implementor of the same trait, so the renderer never knows where its frames go.
//!
//! What may import it: interop, the engine, the viewer, the benchmarks and the command line.
//! It imports nothing of the renderer: the frame size limits and their error
//! ([`limits`]) live here, and `render::core::target` re-exports them.

pub mod egl;
pub mod limits;
pub mod osmesa;
pub mod version;
pub mod window;

use std::fmt;

pub use version::{GlInfo, GlVersion, REQUIRED_GL};

/// Which headless GL implementation to use (`--gl`).
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GlBackend {
    /// EGL device platform first, then OSMesa.
    #[default]
    Auto,
    /// EGL device platform (`EGL_EXT_platform_device`) with a surfaceless context.
    Egl,
    /// Mesa's off-screen library, `libOSMesa.so.8`, loaded at run time.
    Osmesa,
    /// GLX on an X11 window (the viewer's window context; not a headless choice).
    #[cfg_attr(feature = "clap", value(skip))]
    Glx,
}

impl fmt::Display for GlBackend {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            GlBackend::Auto => "auto",
            GlBackend::Egl => "egl",
            GlBackend::Osmesa => "osmesa",
            GlBackend::Glx => "glx",
        })
    }
}

/// Why no usable GL context could be had.
#[derive(Debug, thiserror::Error)]
pub enum PlatformError {
    #[error("EGL: {0}")]
    Egl(String),
    #[error("OSMesa: {0}")]
    OsMesa(String),
    /// A window's context (GLX or EGL on a window surface): see [`window::WindowContext`].
    #[error("window GL context: {0}")]
    Window(String),
    /// The window asked for is beyond the window system's side ([`window::MAX_WINDOW_SIDE`]),
    /// in physical px. The CLI adds the fix in terms of its flags.
    #[error(
        "window GL context: a window of {width:.0}×{height:.0} physical px (scale factor \
         {scale}): the window system allows 1 to {max_side} px a side"
    )]
    WindowTooLarge {
        width: f64,
        height: f64,
        scale: f64,
        max_side: u32,
    },
    /// The window's drawable is beyond what this GL can render into. The CLI adds the fix.
    #[error("window GL context: the window's drawable is {limit}")]
    DrawableTooLarge {
        limit: crate::platform::limits::TargetError,
        /// The largest drawable, physical px.
        max: (u32, u32),
        scale: f64,
    },
    /// The CLI adds the fix (another driver, or `--gl`).
    #[error("OpenGL {found} ({renderer}) is too old: pbrcl needs OpenGL {needed} core (GLSL 450)")]
    VersionTooLow {
        found: GlVersion,
        needed: GlVersion,
        renderer: String,
    },
    #[error("no headless OpenGL context could be created:\n  egl: {egl}\n  osmesa: {osmesa}\n  fix: install Mesa's EGL (libegl-mesa0) or OSMesa (libosmesa6)")]
    NoneAvailable { egl: String, osmesa: String },
}

/// A current GL context the renderer can draw with.
pub trait GlContext {
    /// The function table, loaded for this context.
    fn gl(&self) -> &glow::Context;
    /// Makes the context current on the calling thread (contexts are per thread in GL).
    fn make_current(&self) -> Result<(), PlatformError>;
    /// Vendor, renderer and version as the driver reports them.
    fn info(&self) -> &GlInfo;
    /// Which backend made it.
    fn backend(&self) -> GlBackend;
    /// Native context and display handles, for CL's `CL_GL_CONTEXT_KHR` + `CL_*_DISPLAY_KHR`
    /// (gl-sharing interop). Default: none known.
    fn raw_handles(&self) -> RawGlHandles {
        RawGlHandles::Unknown
    }
}

/// The native handles behind a GL context (pointers owned by the context; valid while it is).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RawGlHandles {
    /// `EGLDisplay` and `EGLContext`.
    Egl {
        display: *const std::ffi::c_void,
        context: *const std::ffi::c_void,
    },
    /// X11 `Display*` and `GLXContext`.
    Glx {
        display: *const std::ffi::c_void,
        context: *const std::ffi::c_void,
    },
    /// `OSMesaContext`: no display kind that a CL ICD could pair it with.
    OsMesa { context: *const std::ffi::c_void },
    /// The implementor does not say.
    Unknown,
}

/// A context with no window: draws only into framebuffer objects.
pub enum HeadlessContext {
    Egl(egl::EglHeadless),
    OsMesa(osmesa::OsMesaHeadless),
}

impl HeadlessContext {
    /// Creates a GL 4.5 core context with the chosen backend (`Auto`: EGL, then OSMesa) and
    /// checks the version the driver really gave.
    pub fn new(backend: GlBackend) -> Result<HeadlessContext, PlatformError> {
        let ctx = match backend {
            GlBackend::Egl => HeadlessContext::Egl(egl::EglHeadless::new()?),
            GlBackend::Osmesa => HeadlessContext::OsMesa(osmesa::OsMesaHeadless::new()?),
            GlBackend::Glx => {
                return Err(PlatformError::Window(
                    "GLX needs a window: headless rendering uses --gl egl or osmesa".into(),
                ))
            }
            GlBackend::Auto => match egl::EglHeadless::new() {
                Ok(c) => HeadlessContext::Egl(c),
                Err(e) => {
                    log::info!("EGL device platform unavailable ({e}); trying OSMesa");
                    match osmesa::OsMesaHeadless::new() {
                        Ok(c) => HeadlessContext::OsMesa(c),
                        Err(o) => {
                            return Err(PlatformError::NoneAvailable {
                                egl: e.to_string(),
                                osmesa: o.to_string(),
                            })
                        }
                    }
                }
            },
        };
        let info = ctx.info();
        log::info!(
            "GL context ({}): {} | {} | {}",
            ctx.backend(),
            info.vendor,
            info.renderer,
            info.version_string
        );
        version::require(info, REQUIRED_GL)?;
        Ok(ctx)
    }
}

impl GlContext for HeadlessContext {
    fn gl(&self) -> &glow::Context {
        match self {
            HeadlessContext::Egl(c) => c.gl(),
            HeadlessContext::OsMesa(c) => c.gl(),
        }
    }
    fn make_current(&self) -> Result<(), PlatformError> {
        match self {
            HeadlessContext::Egl(c) => c.make_current(),
            HeadlessContext::OsMesa(c) => c.make_current(),
        }
    }
    fn info(&self) -> &GlInfo {
        match self {
            HeadlessContext::Egl(c) => c.info(),
            HeadlessContext::OsMesa(c) => c.info(),
        }
    }
    fn backend(&self) -> GlBackend {
        match self {
            HeadlessContext::Egl(_) => GlBackend::Egl,
            HeadlessContext::OsMesa(_) => GlBackend::Osmesa,
        }
    }
    fn raw_handles(&self) -> RawGlHandles {
        match self {
            HeadlessContext::Egl(c) => c.raw_handles(),
            HeadlessContext::OsMesa(c) => c.raw_handles(),
        }
    }
}
