//! Optional post-processing, off by default (a scene's `[post]` table): bloom and white
//! balance, the last of the features the thesis' §6.2 names as missing. When neither is on, the
//! PBR pass writes display values straight into the target and nothing here is allocated; when
//! one is, it renders linear radiance into an RGBA16F buffer owned here, and `glsl/post.frag`
//! tone-maps it into the target.

use glam::{DMat3, DVec3, Mat3};
use glow::HasContext;

use crate::render::core::Shader;
use crate::render::core::{draw_full_screen, RenderTarget};
use crate::render::RenderError;

/// What the post pass does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PostSettings {
    pub bloom: bool,
    /// Share of the blurred image mixed in (energy preserving), e.g. 0.04.
    pub bloom_strength: f32,
    /// Colour temperature (kelvin) of the light to be rendered neutral, as a camera's white
    /// balance setting: 3200 makes tungsten light white (and daylight blue). `None` = off.
    pub white_balance_k: Option<f32>,
}

impl Default for PostSettings {
    fn default() -> Self {
        PostSettings {
            bloom: false,
            bloom_strength: 0.04,
            white_balance_k: None,
        }
    }
}

impl PostSettings {
    /// Whether the frame goes through the post pass at all.
    pub fn active(&self) -> bool {
        self.bloom || self.white_balance_k.is_some()
    }
}

/// Mip levels the bloom sums (1 = half size … 6 = 1/64).
const BLOOM_LEVELS: i32 = 6;

/// CIE 1931 xy chromaticity of a white of colour temperature `t` kelvin: the CIE daylight locus
/// from 4000 K (so 6504 K is D65, the sRGB white), Kim et al.'s cubic fit of the Planckian locus
/// below it. Clamped to 1667–25000 K.
pub fn white_xy(t: f64) -> (f64, f64) {
    let t = t.clamp(1667.0, 25_000.0);
    if t >= 4000.0 {
        let x = if t <= 7000.0 {
            -4.6070e9 / t.powi(3) + 2.9678e6 / (t * t) + 0.09911e3 / t + 0.244063
        } else {
            -2.0064e9 / t.powi(3) + 1.9018e6 / (t * t) + 0.24748e3 / t + 0.237040
        };
        (x, -3.0 * x * x + 2.87 * x - 0.275)
    } else {
        let x =
            -0.266_123_9e9 / t.powi(3) - 0.234_358_9e6 / (t * t) + 0.877_695_6e3 / t + 0.179_910;
        let y = if t <= 2222.0 {
            -1.106_381_4 * x.powi(3) - 1.348_110_20 * x * x + 2.185_558_32 * x - 0.202_196_83
        } else {
            -0.954_947_6 * x.powi(3) - 1.374_185_93 * x * x + 2.091_370_15 * x - 0.167_488_67
        };
        (x, y)
    }
}

/// The linear-sRGB matrix that maps the white of `t` kelvin to the sRGB white (Bradford von
/// Kries adaptation to D65), normalised to keep luminance of that white.
pub fn white_balance_matrix(t: f64) -> DMat3 {
    // Columns, as glam stores them.
    let rgb_to_xyz = DMat3::from_cols(
        DVec3::new(0.412_456_4, 0.212_672_9, 0.019_333_9),
        DVec3::new(0.357_576_1, 0.715_152_2, 0.119_192),
        DVec3::new(0.180_437_5, 0.072_175, 0.950_304_1),
    );
    let bradford = DMat3::from_cols(
        DVec3::new(0.8951, -0.7502, 0.0389),
        DVec3::new(0.2664, 1.7135, -0.0685),
        DVec3::new(-0.1614, 0.0367, 1.0296),
    );
    let xyz = |(x, y): (f64, f64)| DVec3::new(x / y, 1.0, (1.0 - x - y) / y);
    let src = bradford * xyz(white_xy(t));
    let dst = bradford * rgb_to_xyz * DVec3::ONE;
    let scale = DMat3::from_diagonal(dst / src);
    let m = rgb_to_xyz.inverse() * bradford.inverse() * scale * bradford * rgb_to_xyz;
    // Keep the luminance of the adapted white what the target white's is.
    let white_in = rgb_to_xyz.inverse() * xyz(white_xy(t));
    let y_out = (rgb_to_xyz * (m * white_in)).y;
    m * (1.0 / y_out)
}

/// The HDR buffers (resized on demand) and the post shader.
pub struct PostProcessor {
    shader: Shader,
    size: (u32, u32, u32),
    draw_fbo: glow::Framebuffer,
    draw_color: glow::Renderbuffer,
    draw_depth: glow::Renderbuffer,
    resolve_fbo: glow::Framebuffer,
    hdr: glow::Texture,
}

impl PostProcessor {
    pub fn new(gl: &glow::Context) -> Result<PostProcessor, RenderError> {
        let shader = Shader::from_embedded(gl, "fullscreen.vert", "post.frag")?;
        // SAFETY: object creation on the current context.
        unsafe {
            Ok(PostProcessor {
                shader,
                size: (0, 0, 0),
                draw_fbo: gl.create_framebuffer().map_err(RenderError::Gl)?,
                draw_color: gl.create_renderbuffer().map_err(RenderError::Gl)?,
                draw_depth: gl.create_renderbuffer().map_err(RenderError::Gl)?,
                resolve_fbo: gl.create_framebuffer().map_err(RenderError::Gl)?,
                hdr: gl.create_texture().map_err(RenderError::Gl)?,
            })
        }
    }

    /// Binds a `samples`-fold multisampled RGBA16F + depth framebuffer of this size for the
    /// scene to draw linear radiance into.
    pub fn begin(
        &mut self,
        gl: &glow::Context,
        width: u32,
        height: u32,
        samples: u32,
    ) -> Result<(), RenderError> {
        let (w, h) = (width as i32, height as i32);
        // SAFETY: names of this context; the textures are re-allocated at the new size before
        // any attachment or blit uses them.
        unsafe {
            if self.size != (width, height, samples) {
                gl.delete_texture(self.hdr);
                self.hdr = gl.create_texture().map_err(RenderError::Gl)?;
                let levels = 32 - width.max(height).leading_zeros();
                gl.bind_texture(glow::TEXTURE_2D, Some(self.hdr));
                gl.tex_storage_2d(glow::TEXTURE_2D, levels as i32, glow::RGBA16F, w, h);
                for (p, v) in [
                    (glow::TEXTURE_MIN_FILTER, glow::LINEAR_MIPMAP_LINEAR),
                    (glow::TEXTURE_MAG_FILTER, glow::LINEAR),
                    (glow::TEXTURE_WRAP_S, glow::CLAMP_TO_EDGE),
                    (glow::TEXTURE_WRAP_T, glow::CLAMP_TO_EDGE),
                ] {
                    gl.tex_parameter_i32(glow::TEXTURE_2D, p, v as i32);
                }
                gl.bind_texture(glow::TEXTURE_2D, None);
                gl.bind_framebuffer(glow::FRAMEBUFFER, Some(self.resolve_fbo));
                gl.framebuffer_texture_2d(
                    glow::FRAMEBUFFER,
                    glow::COLOR_ATTACHMENT0,
                    glow::TEXTURE_2D,
                    Some(self.hdr),
                    0,
                );
                // 0 = single-sampled: a 1-sample multisample buffer is rasterised with
                // multisample rules, which moved silhouettes against the plain pass.
                let s = if samples > 1 { samples as i32 } else { 0 };
                gl.bind_renderbuffer(glow::RENDERBUFFER, Some(self.draw_color));
                gl.renderbuffer_storage_multisample(glow::RENDERBUFFER, s, glow::RGBA16F, w, h);
                gl.bind_renderbuffer(glow::RENDERBUFFER, Some(self.draw_depth));
                gl.renderbuffer_storage_multisample(
                    glow::RENDERBUFFER,
                    s,
                    glow::DEPTH_COMPONENT24,
                    w,
                    h,
                );
                gl.bind_renderbuffer(glow::RENDERBUFFER, None);
                gl.bind_framebuffer(glow::FRAMEBUFFER, Some(self.draw_fbo));
                gl.framebuffer_renderbuffer(
                    glow::FRAMEBUFFER,
                    glow::COLOR_ATTACHMENT0,
                    glow::RENDERBUFFER,
                    Some(self.draw_color),
                );
                gl.framebuffer_renderbuffer(
                    glow::FRAMEBUFFER,
                    glow::DEPTH_ATTACHMENT,
                    glow::RENDERBUFFER,
                    Some(self.draw_depth),
                );
                let status = gl.check_framebuffer_status(glow::FRAMEBUFFER);
                if status != glow::FRAMEBUFFER_COMPLETE {
                    // RGBA16F colour and 24-bit depth per sample.
                    return Err(RenderError::Target(
                        crate::render::core::target::incomplete(
                            gl,
                            "the HDR framebuffer",
                            status,
                            (width, height, samples),
                            12,
                        ),
                    ));
                }
                self.size = (width, height, samples);
            }
            gl.bind_framebuffer(glow::FRAMEBUFFER, Some(self.draw_fbo));
            gl.viewport(0, 0, w, h);
        }
        Ok(())
    }

    /// Resolves the HDR frame, builds its mip pyramid and draws bloom, white balance and the
    /// tone curve into `target`.
    pub fn finish(
        &self,
        gl: &glow::Context,
        target: &RenderTarget,
        settings: &PostSettings,
    ) -> Result<(), RenderError> {
        let (w, h) = (self.size.0 as i32, self.size.1 as i32);
        // SAFETY: both framebuffers are complete and the same size.
        unsafe {
            gl.bind_framebuffer(glow::READ_FRAMEBUFFER, Some(self.draw_fbo));
            gl.bind_framebuffer(glow::DRAW_FRAMEBUFFER, Some(self.resolve_fbo));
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
            gl.bind_texture(glow::TEXTURE_2D, Some(self.hdr));
            gl.generate_mipmap(glow::TEXTURE_2D);
        }
        target.bind(gl);
        let s = &self.shader;
        s.bind(gl);
        s.set_bool(gl, "u_bloom", settings.bloom);
        s.set_f32(
            gl,
            "u_bloom_strength",
            settings.bloom_strength.clamp(0.0, 1.0),
        );
        let levels = (31 - self.size.0.max(self.size.1).leading_zeros()) as i32;
        s.set_i32(gl, "u_bloom_levels", BLOOM_LEVELS.min(levels));
        let wb = settings
            .white_balance_k
            .map(|t| white_balance_matrix(t as f64).as_mat3())
            .unwrap_or(Mat3::IDENTITY);
        s.set_mat3(gl, "u_white_balance", wb);
        // SAFETY: the HDR texture this value owns, on the unit post.frag reads.
        unsafe {
            gl.active_texture(glow::TEXTURE0);
            gl.bind_texture(glow::TEXTURE_2D, Some(self.hdr));
        }
        draw_full_screen(gl)?;
        // SAFETY: unbinding on the current context.
        unsafe { gl.bind_texture(glow::TEXTURE_2D, None) };
        target.finish(gl);
        Ok(())
    }

    pub fn destroy(&self, gl: &glow::Context) {
        // SAFETY: names this value created on the current context; nothing draws with them after.
        unsafe {
            gl.delete_framebuffer(self.draw_fbo);
            gl.delete_framebuffer(self.resolve_fbo);
            gl.delete_renderbuffer(self.draw_color);
            gl.delete_renderbuffer(self.draw_depth);
            gl.delete_texture(self.hdr);
        }
        self.shader.destroy(gl);
    }
}
