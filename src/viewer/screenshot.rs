//! Screenshots: the default framebuffer's back buffer read back before the swap (so the
//! picture is exactly the frame just drawn), written as a PNG.

use std::path::{Path, PathBuf};

use anyhow::Context;
use glow::HasContext;

/// Reads the back buffer of the default framebuffer (`width`×`height` physical pixels) as
/// RGBA8, top row first. Call after rendering and before `swap_buffers`.
pub fn read_back_buffer(gl: &glow::Context, width: u32, height: u32) -> image::RgbaImage {
    let mut px = vec![0u8; width as usize * height as usize * 4];
    // SAFETY: the buffer holds exactly width×height RGBA8 texels with PACK_ALIGNMENT 1; the
    // default framebuffer is resolved on read when it is multisampled.
    unsafe {
        gl.bind_framebuffer(glow::READ_FRAMEBUFFER, None);
        gl.read_buffer(glow::BACK);
        gl.pixel_store_i32(glow::PACK_ALIGNMENT, 1);
        gl.read_pixels(
            0,
            0,
            width as i32,
            height as i32,
            glow::RGBA,
            glow::UNSIGNED_BYTE,
            glow::PixelPackData::Slice(Some(&mut px)),
        );
    }
    let mut img = image::RgbaImage::from_raw(width, height, px)
        .unwrap_or_else(|| image::RgbaImage::new(width, height));
    // The window is opaque: whatever alpha the config stores, the picture has none.
    for p in img.pixels_mut() {
        p.0[3] = 255;
    }
    image::imageops::flip_vertical(&img)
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
