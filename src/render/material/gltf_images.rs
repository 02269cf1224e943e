//! glTF images as textures: the bytes from a buffer view, a base64 data URI or a file beside
//! the glTF (its URI checked as buffers' are), the image's header read and its size checked
//! before it is decoded, then uploaded unflipped (glTF's UV origin is the image's top-left) with
//! the texture's sampler (wrap modes, filters, mipmaps).

use glow::HasContext;

use crate::mesh::gltf::container::{decode_data_uri, resolve_uri};
use crate::mesh::gltf::GltfFile;
use crate::render::core::{ColorSpace, Texture};

/// The largest image side read (GL 4.5 guarantees 16384) and the texels decoded at most.
pub const MAX_SIDE: u32 = 16384;
pub const MAX_TEXELS: u64 = 1 << 26;

/// Loads texture `tex` of the file; an error names the JSON pointer of the image and the fix.
pub fn load(
    gl: &glow::Context,
    file: &GltfFile<'_>,
    tex: &gltf::Texture<'_>,
    space: ColorSpace,
) -> Result<Texture, String> {
    let img = tex.source();
    let at = format!("/images/{}", img.index());
    let owned;
    let bytes: &[u8] = match img.source() {
        gltf::image::Source::View { view, .. } => {
            let buffer = file.buffers.get(view.buffer().index()).ok_or_else(|| {
                format!("{at}: bufferView {} names a missing buffer", view.index())
            })?;
            let end = view.offset().checked_add(view.length());
            end.and_then(|e| buffer.get(view.offset()..e))
                .ok_or_else(|| {
                    format!(
                    "{at}: bufferView {} (offset {}, length {}) runs past its buffer of {} bytes",
                    view.index(),
                    view.offset(),
                    view.length(),
                    buffer.len()
                )
                })?
        }
        gltf::image::Source::Uri { uri, .. } => {
            owned = match uri.strip_prefix("data:") {
                Some(rest) => {
                    decode_data_uri(rest, 0, &at, &file.path).map_err(|e| e.to_string())?
                }
                None => {
                    let p = resolve_uri(uri, &at, &file.path).map_err(|e| e.to_string())?;
                    crate::input::read_bounded(&p, "image", crate::input::IMAGE_CAP)
                        .map_err(|e| format!("{at}: {e}"))?
                }
            };
            &owned
        }
    };
    let rgba = decode_checked(bytes).map_err(|e| format!("{at}: {e}"))?;
    let (w, h) = rgba.dimensions();
    let t =
        Texture::from_rgba8(gl, w, h, rgba.as_raw(), space).map_err(|e| format!("{at}: {e}"))?;
    sampler(gl, &t, &tex.sampler());
    Ok(t)
}

/// Decodes PNG or JPEG after reading the header: a side over [`MAX_SIDE`] or more than
/// [`MAX_TEXELS`] texels is refused before any texel is allocated.
pub fn decode_checked(bytes: &[u8]) -> Result<image::RgbaImage, String> {
    let fix = "fix: resize the image (e.g. `gltf-transform resize --width 4096 in.glb out.glb`)";
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| e.to_string())?;
    let (w, h) = reader
        .into_dimensions()
        .map_err(|e| format!("cannot read the image header: {e}"))?;
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE || w as u64 * h as u64 > MAX_TEXELS {
        return Err(format!(
            "a {w}×{h} image (at most {MAX_SIDE} a side and {MAX_TEXELS} texels)\n  {fix}"
        ));
    }
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| e.to_string())?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_SIDE);
    limits.max_image_height = Some(MAX_SIDE);
    limits.max_alloc = Some(MAX_TEXELS * 16);
    reader.limits(limits);
    let img = reader
        .decode()
        .map_err(|e| format!("cannot decode the image: {e}"))?;
    Ok(img.to_rgba8())
}

/// Applies a glTF sampler (the spec's defaults: repeat, linear, trilinear mipmaps).
fn sampler(gl: &glow::Context, t: &Texture, s: &gltf::texture::Sampler<'_>) {
    use gltf::texture::{MagFilter, MinFilter, WrappingMode};
    let wrap = |w: WrappingMode| match w {
        WrappingMode::ClampToEdge => glow::CLAMP_TO_EDGE,
        WrappingMode::MirroredRepeat => glow::MIRRORED_REPEAT,
        WrappingMode::Repeat => glow::REPEAT,
    };
    let min = match s.min_filter() {
        Some(MinFilter::Nearest) => glow::NEAREST,
        Some(MinFilter::Linear) => glow::LINEAR,
        Some(MinFilter::NearestMipmapNearest) => glow::NEAREST_MIPMAP_NEAREST,
        Some(MinFilter::LinearMipmapNearest) => glow::LINEAR_MIPMAP_NEAREST,
        Some(MinFilter::NearestMipmapLinear) => glow::NEAREST_MIPMAP_LINEAR,
        Some(MinFilter::LinearMipmapLinear) | None => glow::LINEAR_MIPMAP_LINEAR,
    };
    let mag = match s.mag_filter() {
        Some(MagFilter::Nearest) => glow::NEAREST,
        _ => glow::LINEAR,
    };
    // SAFETY: a texture of the current context, bound while its parameters are set.
    unsafe {
        gl.bind_texture(glow::TEXTURE_2D, Some(t.texture));
        gl.tex_parameter_i32(
            glow::TEXTURE_2D,
            glow::TEXTURE_WRAP_S,
            wrap(s.wrap_s()) as i32,
        );
        gl.tex_parameter_i32(
            glow::TEXTURE_2D,
            glow::TEXTURE_WRAP_T,
            wrap(s.wrap_t()) as i32,
        );
        gl.tex_parameter_i32(glow::TEXTURE_2D, glow::TEXTURE_MIN_FILTER, min as i32);
        gl.tex_parameter_i32(glow::TEXTURE_2D, glow::TEXTURE_MAG_FILTER, mag as i32);
        gl.bind_texture(glow::TEXTURE_2D, None);
    }
}
