//! Headless GL through the EGL device platform (`EGL_EXT_platform_device`), via glutin.
//!
//! One code path for Mesa's software device (llvmpipe) and for NVIDIA GPUs: enumerate the EGL
//! devices, open a display on one, and make a GL 4.5 core context current without any surface.

use std::ffi::CString;

use glutin::api::egl::{context::PossiblyCurrentContext, device::Device, display::Display};
use glutin::config::{Api, ConfigSurfaceTypes, ConfigTemplateBuilder};
use glutin::context::{ContextApi, ContextAttributesBuilder, GlProfile, Version};
use glutin::prelude::*;

use super::{GlInfo, PlatformError};

/// A surfaceless EGL context and the display it lives on.
pub struct EglHeadless {
    gl: glow::Context,
    context: PossiblyCurrentContext,
    info: GlInfo,
    // Kept alive with the context; glutin terminates the display when the last user drops it.
    _display: Display,
}

fn err(what: &str, e: impl std::fmt::Display) -> PlatformError {
    PlatformError::Egl(format!("{what}: {e}"))
}

impl EglHeadless {
    /// Picks a device (a hardware one first, Mesa's software device otherwise), creates a
    /// GL 4.5 core context and makes it current on this thread.
    pub fn new() -> Result<EglHeadless, PlatformError> {
        let devices: Vec<Device> = Device::query_devices()
            .map_err(|e| err("querying EGL devices (EGL_EXT_device_enumeration)", e))?
            .collect();
        if devices.is_empty() {
            return Err(PlatformError::Egl("no EGL device found".into()));
        }
        for d in &devices {
            log::debug!(
                "EGL device: {:?} (vendor {:?}, software {})",
                d.name(),
                d.vendor(),
                is_software(d)
            );
        }
        // Prefer hardware; stable order otherwise.
        let mut ordered: Vec<&Device> = devices.iter().filter(|d| !is_software(d)).collect();
        ordered.extend(devices.iter().filter(|d| is_software(d)));
        let mut last = String::new();
        for device in ordered {
            match Self::on_device(device) {
                Ok(c) => return Ok(c),
                Err(e) => {
                    log::debug!("EGL device {:?} failed: {e}", device.name());
                    last = e.to_string();
                }
            }
        }
        Err(PlatformError::Egl(format!(
            "no EGL device gave a GL 4.5 core context ({last})"
        )))
    }

    fn on_device(device: &Device) -> Result<EglHeadless, PlatformError> {
        // SAFETY: no DRM handle is passed; glutin owns the display it opens.
        let display = unsafe { Display::with_device(device, None) }
            .map_err(|e| err("opening a display on the device", e))?;
        let template = ConfigTemplateBuilder::new()
            .with_api(Api::OPENGL)
            .with_surface_type(ConfigSurfaceTypes::empty())
            .build();
        // SAFETY: the template carries no window handle, so no raw window pointer must stay
        // valid (glutin's only precondition).
        let config = unsafe { display.find_configs(template) }
            .map_err(|e| err("finding an EGL config", e))?
            .next()
            .ok_or_else(|| PlatformError::Egl("no EGL config for desktop OpenGL".into()))?;
        let attributes = ContextAttributesBuilder::new()
            .with_context_api(ContextApi::OpenGl(Some(Version::new(4, 5))))
            .with_profile(GlProfile::Core)
            .build(None);
        // SAFETY: the config comes from this display, and no window handle is involved (glutin's
        // preconditions for create_context).
        let not_current = unsafe { display.create_context(&config, &attributes) }
            .map_err(|e| err("creating a GL 4.5 core context", e))?;
        let context = not_current
            .make_current_surfaceless()
            .map_err(|e| err("making the context current without a surface", e))?;
        // SAFETY: the context is current; glutin's loader returns entry points of this display.
        let gl = unsafe {
            glow::Context::from_loader_function(|name| {
                let name = CString::new(name).unwrap_or_default();
                display.get_proc_address(&name)
            })
        };
        let info = GlInfo::query(&gl);
        Ok(EglHeadless {
            gl,
            context,
            info,
            _display: display,
        })
    }

    pub fn gl(&self) -> &glow::Context {
        &self.gl
    }

    pub fn info(&self) -> &GlInfo {
        &self.info
    }

    /// The `EGLDisplay` and `EGLContext`, for CL gl-sharing properties.
    pub fn raw_handles(&self) -> super::RawGlHandles {
        use glutin::context::{AsRawContext, RawContext};
        use glutin::display::{AsRawDisplay, RawDisplay};
        match (self._display.raw_display(), self.context.raw_context()) {
            (RawDisplay::Egl(display), RawContext::Egl(context)) => {
                super::RawGlHandles::Egl { display, context }
            }
            _ => super::RawGlHandles::Unknown,
        }
    }

    pub fn make_current(&self) -> Result<(), PlatformError> {
        self.context
            .make_current_surfaceless()
            .map_err(|e| err("making the context current", e))
    }
}

/// Mesa's software device carries `EGL_MESA_device_software`.
fn is_software(d: &Device) -> bool {
    d.extensions().contains("EGL_MESA_device_software")
}
