//! A window with a GL 4.5 core context (glutin 0.32 + glutin-winit 0.5, GLX or EGL).
//!
//! The viewer's [`GlContext`]: the renderer draws into its default framebuffer through the
//! same `Scene::render` the headless path uses; only creation, resizing and `swap_buffers`
//! are window-specific. [`GlContext::raw_handles`] gives CL/GL sharing the GLX or EGL display
//! and context (`CL_GL_CONTEXT_KHR` with `CL_GLX_DISPLAY_KHR` or `CL_EGL_DISPLAY_KHR`).

use std::ffi::CString;
use std::num::NonZeroU32;

use glutin::config::{Api, Config, ConfigTemplateBuilder, GlConfig};
use glutin::context::{
    AsRawContext, ContextApi, ContextAttributesBuilder, GlProfile, PossiblyCurrentContext,
    RawContext, Version,
};
use glutin::display::{AsRawDisplay, GetGlDisplay, GlDisplay, RawDisplay};
use glutin::prelude::{GlSurface, NotCurrentGlContext, PossiblyCurrentGlContext};
use glutin::surface::{Surface, SurfaceAttributesBuilder, SwapInterval, WindowSurface};
use glutin_winit::{ApiPreference, DisplayBuilder, GlWindow};
use raw_window_handle::HasWindowHandle;
use winit::event_loop::ActiveEventLoop;
use winit::window::{Window, WindowAttributes};

use super::{version, GlBackend, GlContext, GlInfo, PlatformError, RawGlHandles, REQUIRED_GL};

/// The largest window side in physical pixels: X11 sizes are 16-bit (winit panics past it).
pub const MAX_WINDOW_SIDE: u32 = u16::MAX as u32;

/// The physical size `attributes` asks for, at the largest scale factor of any monitor
/// (winit picks one of them), against [`MAX_WINDOW_SIDE`]: refused before winit sees it.
fn check_requested_size(
    event_loop: &ActiveEventLoop,
    attributes: &WindowAttributes,
) -> Result<(), PlatformError> {
    let Some(size) = attributes.inner_size else {
        return Ok(());
    };
    let scale = event_loop
        .available_monitors()
        .map(|m| m.scale_factor())
        .fold(1.0f64, f64::max);
    let p = size.to_physical::<f64>(scale);
    let max = f64::from(MAX_WINDOW_SIDE);
    if p.width.is_finite() && p.height.is_finite() && p.width <= max && p.height <= max {
        return Ok(());
    }
    Err(PlatformError::WindowTooLarge {
        width: p.width,
        height: p.height,
        scale,
        max_side: MAX_WINDOW_SIDE,
    })
}

/// Which window-system GL API glutin opened.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WindowApi {
    Glx,
    Egl,
}

/// What the window's framebuffer should have.
#[derive(Clone, Copy, Debug)]
pub struct WindowOptions {
    /// Wanted MSAA samples of the default framebuffer (1 = off); the closest config below wins.
    pub samples: u8,
    /// Wait for vertical blank on swap.
    pub vsync: bool,
}

/// A window, its surface and a current GL 4.5 core context.
pub struct WindowContext {
    gl: glow::Context,
    info: GlInfo,
    api: WindowApi,
    samples: u8,
    // Declaration order is drop order: the surface and context go before their window.
    surface: Surface<WindowSurface>,
    context: PossiblyCurrentContext,
    window: Window,
}

fn werr(msg: impl Into<String>) -> PlatformError {
    PlatformError::Window(msg.into())
}

impl WindowContext {
    /// Opens a window with `attributes` and makes a GL 4.5 core context current on it.
    /// GLX first on X11 (EGL as glutin-winit's fallback), EGL on Wayland.
    pub fn new(
        event_loop: &ActiveEventLoop,
        attributes: WindowAttributes,
        options: WindowOptions,
    ) -> Result<WindowContext, PlatformError> {
        let template = ConfigTemplateBuilder::new()
            .with_api(Api::OPENGL)
            .with_depth_size(24);
        check_requested_size(event_loop, &attributes)?;
        let wanted = options.samples.max(1);
        let (window, config) = DisplayBuilder::new()
            .with_preference(ApiPreference::FallbackEgl)
            .with_window_attributes(Some(attributes))
            .build(event_loop, template, |configs| pick_config(configs, wanted))
            .map_err(|e| {
                werr(format!(
                    "no GL framebuffer config with desktop OpenGL and a 24-bit depth buffer \
                     ({e}); pbrcl needs OpenGL {REQUIRED_GL} core"
                ))
            })?;
        let window = window.ok_or_else(|| werr("glutin-winit created no window"))?;
        let display = config.display();
        let api = match display.raw_display() {
            RawDisplay::Glx(_) => WindowApi::Glx,
            RawDisplay::Egl(_) => WindowApi::Egl,
        };
        let platform = display.version_string();
        let raw_window = window
            .window_handle()
            .map_err(|e| werr(format!("the window has no native handle: {e}")))?
            .as_raw();
        let attributes = ContextAttributesBuilder::new()
            .with_context_api(ContextApi::OpenGl(Some(Version::new(
                REQUIRED_GL.major as u8,
                REQUIRED_GL.minor as u8,
            ))))
            .with_profile(GlProfile::Core)
            .build(Some(raw_window));
        // SAFETY: the config comes from this display and the handle from a live window.
        let not_current = unsafe { display.create_context(&config, &attributes) }.map_err(|e| {
            werr(format!(
                "{platform} gave no OpenGL {REQUIRED_GL} core context ({e}); pbrcl needs \
                 OpenGL {REQUIRED_GL} core (GLSL 450): Mesa ≥ 20 (llvmpipe included) or a \
                 vendor driver has it"
            ))
        })?;
        let surface_attributes = window
            .build_surface_attributes(SurfaceAttributesBuilder::<WindowSurface>::new())
            .map_err(|e| werr(format!("surface attributes: {e}")))?;
        // SAFETY: the attributes carry the handle of `window`, which outlives the surface.
        let surface = unsafe { display.create_window_surface(&config, &surface_attributes) }
            .map_err(|e| werr(format!("creating the window surface ({platform}): {e}")))?;
        let context = not_current
            .make_current(&surface)
            .map_err(|e| werr(format!("making the context current ({platform}): {e}")))?;
        let interval = if options.vsync {
            SwapInterval::Wait(NonZeroU32::MIN)
        } else {
            SwapInterval::DontWait
        };
        if let Err(e) = surface.set_swap_interval(&context, interval) {
            log::info!("swap interval {interval:?} not set: {e}");
        }
        // SAFETY: the context is current; the loader returns entry points of this display.
        let gl = unsafe {
            glow::Context::from_loader_function(|name| {
                let name = CString::new(name).unwrap_or_default();
                display.get_proc_address(&name)
            })
        };
        let info = GlInfo::query(&gl);
        log::info!(
            "window GL context ({platform}, {} samples): {} | {} | {}",
            config.num_samples(),
            info.vendor,
            info.renderer,
            info.version_string
        );
        version::require(&info, REQUIRED_GL)?;
        let size = window.inner_size();
        let limits = crate::platform::limits::SizeLimits::query(&gl);
        limits
            .check_size(size.width, size.height)
            .map_err(|limit| PlatformError::DrawableTooLarge {
                limit,
                max: limits.max_size(),
                scale: window.scale_factor(),
            })?;
        Ok(WindowContext {
            gl,
            info,
            api,
            samples: config.num_samples(),
            surface,
            context,
            window,
        })
    }

    pub fn window(&self) -> &Window {
        &self.window
    }

    /// The drawable size in physical pixels (what the viewport and readback use).
    pub fn size(&self) -> (u32, u32) {
        let s = self.window.inner_size();
        (s.width, s.height)
    }

    /// MSAA samples of the default framebuffer (0 or 1: none).
    pub fn samples(&self) -> u8 {
        self.samples
    }

    /// Resizes the surface to the window's physical size (a no-op while minimised to 0×0).
    pub fn resize(&self, width: u32, height: u32) {
        if let (Some(w), Some(h)) = (NonZeroU32::new(width), NonZeroU32::new(height)) {
            self.surface.resize(&self.context, w, h);
        }
    }

    /// Presents the back buffer.
    pub fn swap_buffers(&self) -> Result<(), PlatformError> {
        self.surface
            .swap_buffers(&self.context)
            .map_err(|e| werr(format!("swap_buffers: {e}")))
    }

    pub fn api(&self) -> WindowApi {
        self.api
    }
}

/// Prefers hardware acceleration, then the sample count closest to `wanted` without going
/// over, then fewer samples above it; glutin only calls this with at least one config.
fn pick_config(configs: Box<dyn Iterator<Item = Config> + '_>, wanted: u8) -> Config {
    let score = |c: &Config| {
        let s = c.num_samples().max(1);
        let fit = if s <= wanted {
            (1u8, s)
        } else {
            (0u8, u8::MAX - s)
        };
        (c.hardware_accelerated(), fit, c.depth_size())
    };
    configs
        .reduce(|best, c| if score(&c) > score(&best) { c } else { best })
        .expect("glutin reports an empty config list as an error before picking")
}

impl GlContext for WindowContext {
    fn gl(&self) -> &glow::Context {
        &self.gl
    }

    fn make_current(&self) -> Result<(), PlatformError> {
        self.context
            .make_current(&self.surface)
            .map_err(|e| werr(format!("making the context current: {e}")))
    }

    fn info(&self) -> &GlInfo {
        &self.info
    }

    fn backend(&self) -> GlBackend {
        match self.api {
            WindowApi::Glx => GlBackend::Glx,
            WindowApi::Egl => GlBackend::Egl,
        }
    }

    fn raw_handles(&self) -> RawGlHandles {
        match (
            self.context.display().raw_display(),
            self.context.raw_context(),
        ) {
            (RawDisplay::Glx(display), RawContext::Glx(context)) => {
                RawGlHandles::Glx { display, context }
            }
            (RawDisplay::Egl(display), RawContext::Egl(context)) => {
                RawGlHandles::Egl { display, context }
            }
            _ => RawGlHandles::Unknown,
        }
    }
}
