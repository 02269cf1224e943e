//! Where a frame goes: the default framebuffer (a window) or an offscreen framebuffer object,
//! optionally multisampled, and the readback of its pixels (PNG output, tests).

use glow::HasContext;

/// Colour attachment format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColorFormat {
    /// Display values (the PBR pass writes sRGB-encoded colour itself).
    Rgba8,
    /// Raw floats, for tests that read shader results back.
    Rgba32f,
}

impl ColorFormat {
    fn internal(self) -> u32 {
        match self {
            ColorFormat::Rgba8 => glow::RGBA8,
            ColorFormat::Rgba32f => glow::RGBA32F,
        }
    }
}

// The limits and the error live with the GL context (platform), which queries them for a
// window too; the renderer re-exports them under their old path.
pub use crate::platform::limits::{SizeLimits, TargetError};

/// Why a framebuffer could not be completed, in terms a user can act on: its size, the
/// memory it needs, and the GL error (an allocation the driver refused gives
/// GL_FRAMEBUFFER_INCOMPLETE_ATTACHMENT, 0x8cd6, and often GL_OUT_OF_MEMORY).
pub fn incomplete(
    gl: &glow::Context,
    what: &str,
    status: u32,
    (width, height, samples): (u32, u32, u32),
    bytes_per_sample: u64,
) -> TargetError {
    // SAFETY: a plain query on the current context.
    let error = unsafe { gl.get_error() };
    TargetError::Incomplete {
        what: what.to_string(),
        width,
        height,
        samples,
        status,
        out_of_memory: error == glow::OUT_OF_MEMORY,
        bytes: width as u64 * height as u64 * samples.max(1) as u64 * bytes_per_sample,
    }
}

/// An offscreen framebuffer: colour attachments plus depth. With `samples > 1` it draws into
/// multisampled renderbuffers and [`Framebuffer::resolve`] blits into single-sampled ones.
pub struct Framebuffer {
    pub width: u32,
    pub height: u32,
    pub samples: u32,
    pub format: ColorFormat,
    draw: glow::Framebuffer,
    draw_color: Vec<glow::Renderbuffer>,
    depth: glow::Renderbuffer,
    resolved: Option<(glow::Framebuffer, Vec<glow::Renderbuffer>)>,
}

/// The target a pass renders into.
#[derive(Clone, Copy)]
pub enum RenderTarget<'a> {
    /// The context's default framebuffer (a window's back buffer) of this size.
    Default {
        width: u32,
        height: u32,
    },
    Offscreen(&'a Framebuffer),
}

impl RenderTarget<'_> {
    pub fn size(&self) -> (u32, u32) {
        match self {
            RenderTarget::Default { width, height } => (*width, *height),
            RenderTarget::Offscreen(f) => (f.width, f.height),
        }
    }

    /// Binds it for drawing and sets the viewport.
    pub fn bind(&self, gl: &glow::Context) {
        let (w, h) = self.size();
        // SAFETY: framebuffer names of this context.
        unsafe {
            match self {
                RenderTarget::Default { .. } => gl.bind_framebuffer(glow::FRAMEBUFFER, None),
                RenderTarget::Offscreen(f) => gl.bind_framebuffer(glow::FRAMEBUFFER, Some(f.draw)),
            }
            gl.viewport(0, 0, w as i32, h as i32);
        }
    }

    /// Ends a frame: resolves multisampling for an offscreen target.
    pub fn finish(&self, gl: &glow::Context) {
        if let RenderTarget::Offscreen(f) = self {
            f.resolve(gl);
        }
    }
}

impl Framebuffer {
    /// `attachments` colour buffers of `format`, a 24-bit depth buffer; `samples` ≤ 1 means none.
    pub fn new(
        gl: &glow::Context,
        width: u32,
        height: u32,
        samples: u32,
        format: ColorFormat,
        attachments: usize,
    ) -> Result<Framebuffer, TargetError> {
        if width == 0 || height == 0 {
            return Err(TargetError::Empty { width, height });
        }
        let limits = SizeLimits::query(gl);
        limits.check_size(width, height)?;
        // SAFETY: objects created and attached on the current context; completeness checked.
        unsafe {
            let samples = if samples > 1 {
                samples.min(limits.max_samples)
            } else {
                1
            };
            let (draw, draw_color, depth) =
                make_fbo(gl, width, height, samples, format, attachments, true)?;
            let resolved = if samples > 1 {
                let (fbo, color, _) = make_fbo(gl, width, height, 1, format, attachments, false)?;
                Some((fbo, color))
            } else {
                None
            };
            let depth = depth.ok_or(TargetError::NoDepth)?;
            gl.bind_framebuffer(glow::FRAMEBUFFER, None);
            Ok(Framebuffer {
                width,
                height,
                samples,
                format,
                draw,
                draw_color,
                depth,
                resolved,
            })
        }
    }

    /// Blits the multisampled buffers into the single-sampled ones (no-op without MSAA).
    pub fn resolve(&self, gl: &glow::Context) {
        let Some((fbo, _)) = &self.resolved else {
            return;
        };
        let (w, h) = (self.width as i32, self.height as i32);
        // SAFETY: both framebuffers are complete and the same size.
        unsafe {
            for i in 0..self.draw_color.len() as u32 {
                gl.bind_framebuffer(glow::READ_FRAMEBUFFER, Some(self.draw));
                gl.read_buffer(glow::COLOR_ATTACHMENT0 + i);
                gl.bind_framebuffer(glow::DRAW_FRAMEBUFFER, Some(*fbo));
                gl.draw_buffers(&[glow::COLOR_ATTACHMENT0 + i]);
                gl.blit_framebuffer(
                    0,
                    0,
                    w,
                    h,
                    0,
                    0,
                    w,
                    h,
                    glow::COLOR_BUFFER_BIT,
                    glow::NEAREST,
                );
            }
            gl.bind_framebuffer(glow::FRAMEBUFFER, Some(*fbo));
            let all: Vec<u32> = (0..self.draw_color.len() as u32)
                .map(|i| glow::COLOR_ATTACHMENT0 + i)
                .collect();
            gl.draw_buffers(&all);
            gl.bind_framebuffer(glow::FRAMEBUFFER, None);
        }
    }

    fn read_fbo(&self) -> glow::Framebuffer {
        self.resolved.as_ref().map(|r| r.0).unwrap_or(self.draw)
    }

    /// Reads attachment 0 as 8-bit RGBA, top row first (as image files store it).
    pub fn read_rgba8(&self, gl: &glow::Context) -> image::RgbaImage {
        read_rgba8_from(
            gl,
            Some(self.read_fbo()),
            glow::COLOR_ATTACHMENT0,
            self.width,
            self.height,
        )
    }

    /// Reads attachment `index` as floats, bottom row first (GL order).
    pub fn read_rgba32f(&self, gl: &glow::Context, index: u32) -> Vec<[f32; 4]> {
        let n = self.width as usize * self.height as usize;
        let mut px = vec![0f32; n * 4];
        // SAFETY: the buffer holds exactly w×h RGBA f32 texels.
        unsafe {
            gl.bind_framebuffer(glow::READ_FRAMEBUFFER, Some(self.read_fbo()));
            gl.read_buffer(glow::COLOR_ATTACHMENT0 + index);
            gl.pixel_store_i32(glow::PACK_ALIGNMENT, 4);
            let bytes = std::slice::from_raw_parts_mut(px.as_mut_ptr().cast::<u8>(), n * 16);
            gl.read_pixels(
                0,
                0,
                self.width as i32,
                self.height as i32,
                glow::RGBA,
                glow::FLOAT,
                glow::PixelPackData::Slice(Some(bytes)),
            );
            gl.bind_framebuffer(glow::READ_FRAMEBUFFER, None);
        }
        px.chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect()
    }

    pub fn destroy(&self, gl: &glow::Context) {
        // SAFETY: names this value created on the current context; nothing draws with them after.
        unsafe {
            gl.delete_framebuffer(self.draw);
            for r in &self.draw_color {
                gl.delete_renderbuffer(*r);
            }
            gl.delete_renderbuffer(self.depth);
            if let Some((f, rs)) = &self.resolved {
                gl.delete_framebuffer(*f);
                for r in rs {
                    gl.delete_renderbuffer(*r);
                }
            }
        }
    }
}

type FboParts = (
    glow::Framebuffer,
    Vec<glow::Renderbuffer>,
    Option<glow::Renderbuffer>,
);

unsafe fn make_fbo(
    gl: &glow::Context,
    w: u32,
    h: u32,
    samples: u32,
    format: ColorFormat,
    attachments: usize,
    with_depth: bool,
) -> Result<FboParts, TargetError> {
    let fbo = gl.create_framebuffer()?;
    gl.bind_framebuffer(glow::FRAMEBUFFER, Some(fbo));
    let storage = |internal: u32| -> Result<glow::Renderbuffer, TargetError> {
        let rb = gl.create_renderbuffer()?;
        gl.bind_renderbuffer(glow::RENDERBUFFER, Some(rb));
        if samples > 1 {
            gl.renderbuffer_storage_multisample(
                glow::RENDERBUFFER,
                samples as i32,
                internal,
                w as i32,
                h as i32,
            );
        } else {
            gl.renderbuffer_storage(glow::RENDERBUFFER, internal, w as i32, h as i32);
        }
        Ok(rb)
    };
    let mut colors = Vec::new();
    for i in 0..attachments as u32 {
        let rb = storage(format.internal())?;
        gl.framebuffer_renderbuffer(
            glow::FRAMEBUFFER,
            glow::COLOR_ATTACHMENT0 + i,
            glow::RENDERBUFFER,
            Some(rb),
        );
        colors.push(rb);
    }
    let depth = if with_depth {
        let rb = storage(glow::DEPTH_COMPONENT24)?;
        gl.framebuffer_renderbuffer(
            glow::FRAMEBUFFER,
            glow::DEPTH_ATTACHMENT,
            glow::RENDERBUFFER,
            Some(rb),
        );
        Some(rb)
    } else {
        None
    };
    let all: Vec<u32> = (0..attachments as u32)
        .map(|i| glow::COLOR_ATTACHMENT0 + i)
        .collect();
    gl.draw_buffers(&all);
    let status = gl.check_framebuffer_status(glow::FRAMEBUFFER);
    gl.bind_renderbuffer(glow::RENDERBUFFER, None);
    if status != glow::FRAMEBUFFER_COMPLETE {
        let colour = match format {
            ColorFormat::Rgba8 => 4,
            ColorFormat::Rgba32f => 16,
        } * attachments as u64;
        let depth = if with_depth { 4 } else { 0 };
        return Err(incomplete(
            gl,
            "the framebuffer",
            status,
            (w, h, samples),
            colour + depth,
        ));
    }
    Ok((fbo, colors, depth))
}

/// Reads colour buffer `buffer` of framebuffer `fbo` (`None`: the default one, e.g.
/// `glow::BACK` of a window) as 8-bit RGBA, `width`×`height`, top row first (as image files
/// store it). Leaves the default framebuffer bound for reading.
pub fn read_rgba8_from(
    gl: &glow::Context,
    fbo: Option<glow::Framebuffer>,
    buffer: u32,
    width: u32,
    height: u32,
) -> image::RgbaImage {
    // usize: 32768² RGBA8 (NVIDIA's limit) is 4 GiB, past u32.
    let mut px = vec![0u8; width as usize * height as usize * 4];
    // SAFETY: the buffer holds exactly width×height RGBA8 texels with PACK_ALIGNMENT 1; a
    // multisampled default framebuffer is resolved on read.
    unsafe {
        gl.bind_framebuffer(glow::READ_FRAMEBUFFER, fbo);
        gl.read_buffer(buffer);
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
        gl.bind_framebuffer(glow::READ_FRAMEBUFFER, None);
    }
    let img = image::RgbaImage::from_raw(width, height, px)
        .unwrap_or_else(|| image::RgbaImage::new(width, height));
    image::imageops::flip_vertical(&img)
}
