//! Screenshots: the default framebuffer's back buffer read back before the swap (so the
//! picture is exactly the frame just drawn), written as a PNG.

use std::path::{Path, PathBuf};

use crate::render::core::target::read_rgba8_from;
use anyhow::Context;

/// Reads the back buffer of the default framebuffer (`width`×`height` physical pixels) as
/// RGBA8, top row first. Call after rendering and before `swap_buffers`.
pub fn read_back_buffer(gl: &glow::Context, width: u32, height: u32) -> image::RgbaImage {
    let mut img = read_rgba8_from(gl, None, glow::BACK, width, height);
    // The window is opaque: whatever alpha the config stores, the picture has none.
    for p in img.pixels_mut() {
        p.0[3] = 255;
    }
    img
}

/// Writes `img` to `path` (PNG or JPEG by the extension), atomically.
pub fn save(img: &image::RgbaImage, path: &Path) -> anyhow::Result<()> {
    crate::output::save_image(path, img)
        .with_context(|| format!("{}: cannot write the screenshot", path.display()))
}

/// A fresh name in the working directory for the P key: `pbrcl-<unix ms>.png`.
pub fn default_path() -> PathBuf {
    let ms = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis())
        .unwrap_or(0);
    PathBuf::from(format!("pbrcl-{ms}.png"))
}
