//! The desktop viewer (`pbrcl view`): the PBR scene in a window, with live smoothing.
//!
//! The window is one more render target: each frame runs `Scene::update` and then
//! `Scene::render` into [`crate::render::RenderTarget::Default`], the same path headless
//! rendering takes into an FBO. Modules: [`app`] (the winit event loop), [`input`] (keys and
//! gestures), [`controls`] (smoothing parameters kept valid), [`rig`] (orbit camera),
//! [`title`] (frame statistics), [`screenshot`], [`smoothing`] (the MeshSmoothing hook).
//!
//! It may import anything in the library; only the command line (`pbrcl view`) imports it.

pub mod app;
pub mod controls;
pub mod input;
pub mod rig;
pub mod screenshot;
pub mod smoothing;
pub mod title;

use std::path::PathBuf;

use winit::event_loop::EventLoop;

pub use controls::{ControlError, MethodKind, SmoothingControls};
pub use smoothing::SmoothingSetup;

/// The message for a machine without a display server.
pub const NO_DISPLAY: &str = "no X11/Wayland display: use `pbrcl render` for headless PNG \
output, or run under Xvfb (xvfb-run -a pbrcl view)";

/// What `pbrcl view` was asked to show and how.
#[derive(Clone, Debug)]
pub struct ViewerOptions {
    /// A scene (.toml) or a mesh; `None` shows the embedded default scene.
    pub input: Option<PathBuf>,
    /// Initial window size in logical pixels.
    pub width: u32,
    pub height: u32,
    /// Wanted MSAA samples of the window's framebuffer.
    pub samples: u8,
    pub vsync: bool,
    /// Exit after this many frames (tests, scripted screenshots).
    pub frames: Option<u64>,
    /// Save the last frame here.
    pub screenshot: Option<PathBuf>,
    /// `--save-mesh`: the shown mesh after the last frame (or at exit) and on the M key.
    pub save_mesh: Option<PathBuf>,
    /// Initial smoothing parameters (`running`: `--smooth`).
    pub controls: SmoothingControls,
    pub setup: SmoothingSetup,
    /// `--kernel`: user kernels on every mesh (a scene's `[[actor.compute]]` run too),
    /// rebuilt when their files are saved.
    pub kernels: Option<crate::engine::components::ComputeRequest>,
    /// `--kernel-timeout`: over every kernel's own (the scene's `timeout_s`).
    pub kernel_timeout: Option<f64>,
}

/// Opens the window and runs until it is closed, Esc/Q, `--frames` or an error.
pub fn run(options: ViewerOptions) -> anyhow::Result<()> {
    if !has_display() {
        anyhow::bail!("{NO_DISPLAY}");
    }
    if let Err(why) = xkb_data() {
        anyhow::bail!("{why}");
    }
    let event_loop = EventLoop::new().map_err(|e| anyhow::anyhow!("{NO_DISPLAY}\n  ({e})"))?;
    let mut app = app::App::new(options);
    event_loop
        .run_app(&mut app)
        .map_err(|e| anyhow::anyhow!("the window's event loop failed: {e}"))?;
    match app.error.take() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// The keyboard data xkbcommon will read (winit's X11 and Wayland keyboards both load a keymap
/// from it, and panic when there is none): `XKB_CONFIG_ROOT` where set (xkbcommon then looks
/// nowhere else), else the system's `/usr/share/X11/xkb`. The error says what to install or set.
pub fn xkb_data() -> Result<PathBuf, String> {
    let (root, from_env) = match std::env::var_os("XKB_CONFIG_ROOT") {
        Some(r) if !r.is_empty() => (PathBuf::from(r), true),
        _ => (PathBuf::from("/usr/share/X11/xkb"), false),
    };
    if root.join("rules").is_dir() {
        return Ok(root);
    }
    Err(if from_env {
        format!(
            "no XKB keyboard data under XKB_CONFIG_ROOT={} (it has no rules/ folder), which the \
             window's keyboard needs\n  fix: point XKB_CONFIG_ROOT at an xkb folder (Debian's \
             xkb-data installs /usr/share/X11/xkb), or unset it",
            root.display()
        )
    } else {
        format!(
            "no XKB keyboard data at {}, which the window's keyboard needs\n  fix: install the \
             xkb-data package, or set XKB_CONFIG_ROOT to a copy of that folder",
            root.display()
        )
    })
}

/// Whether `DISPLAY`, `WAYLAND_DISPLAY` or `WAYLAND_SOCKET` names a display server (empty
/// values count as unset, as winit treats them).
pub fn has_display() -> bool {
    ["DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"]
        .iter()
        .any(|v| std::env::var_os(v).is_some_and(|s| !s.is_empty()))
}
