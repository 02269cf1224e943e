//! 2D textures from image files (the image crate), with mipmaps. Albedo is sRGB (the GPU
//! decodes it to linear when sampling); metallic, roughness, AO and normal maps are linear data.

use std::path::{Path, PathBuf};

use glow::HasContext;

/// How the texels are to be read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColorSpace {
    /// Colour authored for display (albedo): stored `SRGB8_ALPHA8`, sampled as linear.
    Srgb,
    /// Data (metallic, roughness, AO, normals): stored and sampled as is.
    Linear,
}

#[derive(Debug, thiserror::Error)]
pub enum TextureError {
    #[error("{}: cannot read the image: {message}", path.display())]
    Read { path: PathBuf, message: String },
    #[error("GL: {0}")]
    Gl(String),
}

/// The image at `path`, read up to [`crate::input::IMAGE_CAP`] (a device or an endless
/// stream is refused, not buffered) and decoded by its content.
pub fn decode_bounded(path: &Path) -> Result<image::DynamicImage, TextureError> {
    let read = |message: String| TextureError::Read {
        path: path.to_path_buf(),
        message,
    };
    let bytes = crate::input::read_bounded(path, "image", crate::input::IMAGE_CAP)
        .map_err(|e| read(e.to_string()))?;
    image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| read(e.to_string()))?
        .decode()
        .map_err(|e| read(e.to_string()))
}

/// A GL texture name and its size.
#[derive(Debug)]
pub struct Texture {
    pub texture: glow::Texture,
    pub width: u32,
    pub height: u32,
    pub color_space: ColorSpace,
}

impl Texture {
    /// Loads an image file (PNG, JPEG, HDR as 8-bit) into a mipmapped texture.
    pub fn load(
        gl: &glow::Context,
        path: &Path,
        color_space: ColorSpace,
    ) -> Result<Texture, TextureError> {
        let img = decode_bounded(path)?;
        // GL's first row is the bottom one; images store the top first.
        let img = img.flipv().to_rgba8();
        let (w, h) = img.dimensions();
        log::debug!("texture {} {w}×{h} {color_space:?}", path.display());
        Texture::from_rgba8(gl, w, h, img.as_raw(), color_space)
    }

    /// Uploads tightly packed RGBA8 texels, bottom row first, and builds the mip chain.
    pub fn from_rgba8(
        gl: &glow::Context,
        width: u32,
        height: u32,
        texels: &[u8],
        color_space: ColorSpace,
    ) -> Result<Texture, TextureError> {
        if texels.len() != (width * height * 4) as usize || width == 0 || height == 0 {
            return Err(TextureError::Gl(format!(
                "{} bytes given for a {width}×{height} RGBA8 texture",
                texels.len()
            )));
        }
        let internal = match color_space {
            ColorSpace::Srgb => glow::SRGB8_ALPHA8,
            ColorSpace::Linear => glow::RGBA8,
        };
        // SAFETY: sizes checked above; the texture is bound while it is filled.
        unsafe {
            let texture = gl.create_texture().map_err(TextureError::Gl)?;
            gl.bind_texture(glow::TEXTURE_2D, Some(texture));
            gl.pixel_store_i32(glow::UNPACK_ALIGNMENT, 1);
            gl.tex_image_2d(
                glow::TEXTURE_2D,
                0,
                internal as i32,
                width as i32,
                height as i32,
                0,
                glow::RGBA,
                glow::UNSIGNED_BYTE,
                glow::PixelUnpackData::Slice(Some(texels)),
            );
            gl.generate_mipmap(glow::TEXTURE_2D);
            gl.tex_parameter_i32(
                glow::TEXTURE_2D,
                glow::TEXTURE_MIN_FILTER,
                glow::LINEAR_MIPMAP_LINEAR as i32,
            );
            gl.tex_parameter_i32(
                glow::TEXTURE_2D,
                glow::TEXTURE_MAG_FILTER,
                glow::LINEAR as i32,
            );
            gl.tex_parameter_i32(glow::TEXTURE_2D, glow::TEXTURE_WRAP_S, glow::REPEAT as i32);
            gl.tex_parameter_i32(glow::TEXTURE_2D, glow::TEXTURE_WRAP_T, glow::REPEAT as i32);
            gl.bind_texture(glow::TEXTURE_2D, None);
            Ok(Texture {
                texture,
                width,
                height,
                color_space,
            })
        }
    }

    /// Binds to texture unit `unit`.
    pub fn bind(&self, gl: &glow::Context, unit: u32) {
        // SAFETY: a texture name of the current context; the unit is below the 16 GL 4.5
        // guarantees (the PBR pass uses 0–7).
        unsafe {
            gl.active_texture(glow::TEXTURE0 + unit);
            gl.bind_texture(glow::TEXTURE_2D, Some(self.texture));
        }
    }

    pub fn destroy(&self, gl: &glow::Context) {
        // SAFETY: a texture name of the current context, not sampled after this.
        unsafe { gl.delete_texture(self.texture) }
    }
}
