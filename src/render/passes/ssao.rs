//! Screen-space ambient occlusion (`[settings] ao = "ssao"`, `pbrcl render --ao ssao`; issue
//! 25): three passes before the main one, their targets made the first time a frame asks for
//! AO (a scene without it allocates nothing and draws with the very program it had before).
//!
//! All three run at half the frame's size each way (a quarter of its pixels).
//!
//! 1. **Prepass** (glsl/ssao_prepass.frag through pbr.vert): each pixel's view-space depth and
//!    normal, drawn from the meshes' own GL vertex buffers (the ones the smoothing kernels
//!    write, so the AO follows the smoothed mesh with no copy), and the ground.
//! 2. **GTAO** (glsl/ssao.frag): horizon-based, cosine-weighted visibility in closed form
//!    per slice (Jimenez et al. 2016), one slice × 2 × 4 depth samples a pixel (the 4 × 4 pattern turns it over 16 angles) within a world
//!    radius of [`AoSettings::distance`] × the items' bounding diagonal.
//! 3. **Bilateral blur** (glsl/ssao_blur.frag), x then y: 5 taps (1 2 2 2 1) that average the
//!    estimator's 4 × 4 pattern away, weighted by each tap's distance to the centre's tangent
//!    plane.
//!
//! The main pass (glsl/pbr.frag, variant `PBRCL_SSAO`) multiplies its ambient/IBL term, and only
//! that, by the result at its own pixel, as it does the AO map.

use glam::{DMat3, Vec2};
use glow::HasContext;

use super::pbr::{DrawItem, PointOfView};
use super::shadow::{AoSettings, Bounds, Ground, GroundMode};
use crate::render::camera::Projection;
use crate::render::core::{draw_full_screen, GlState, Shader};
use crate::render::material::surface::AlphaMode;
use crate::render::RenderError;

/// A blur tap this share of the AO radius off the centre's tangent plane weighs nothing.
pub const BLUR_PLANE_SHARE: f64 = 0.1;
/// Bytes a pixel: depth R32F, normal RGBA16F, the prepass' depth buffer, two R16F AO images.
/// (of the half-size targets: a quarter of this a frame pixel).
pub const BYTES_PER_PIXEL: u64 = 4 + 8 + 4 + 2 + 2;

/// The frame-sized textures and framebuffers.
struct Targets {
    size: (u32, u32),
    textures: [glow::Texture; 4],
    depth_buffer: glow::Renderbuffer,
    /// The prepass (depth + normal), the raw AO (then the final one), the x-blurred AO.
    fbos: [glow::Framebuffer; 3],
}

const DEPTH: usize = 0;
const NORMAL: usize = 1;
const AO: usize = 2;
const BLURRED_X: usize = 3;

impl Targets {
    fn new(gl: &glow::Context, (w, h): (u32, u32)) -> Result<Targets, RenderError> {
        // SAFETY: objects created, sized and attached on the current context; each texture is
        // bound while its storage and parameters are set; completeness is checked.
        unsafe {
            let mut textures = Vec::new();
            for format in [glow::R32F, glow::RGBA16F, glow::R16F, glow::R16F] {
                let t = gl.create_texture().map_err(RenderError::Gl)?;
                gl.bind_texture(glow::TEXTURE_2D, Some(t));
                gl.tex_storage_2d(glow::TEXTURE_2D, 1, format, w as i32, h as i32);
                for p in [glow::TEXTURE_MIN_FILTER, glow::TEXTURE_MAG_FILTER] {
                    gl.tex_parameter_i32(glow::TEXTURE_2D, p, glow::NEAREST as i32);
                }
                for p in [glow::TEXTURE_WRAP_S, glow::TEXTURE_WRAP_T] {
                    gl.tex_parameter_i32(glow::TEXTURE_2D, p, glow::CLAMP_TO_EDGE as i32);
                }
                textures.push(t);
            }
            gl.bind_texture(glow::TEXTURE_2D, None);
            let textures: [glow::Texture; 4] = textures.try_into().expect("four formats");
            let depth_buffer = gl.create_renderbuffer().map_err(RenderError::Gl)?;
            gl.bind_renderbuffer(glow::RENDERBUFFER, Some(depth_buffer));
            gl.renderbuffer_storage(
                glow::RENDERBUFFER,
                glow::DEPTH_COMPONENT24,
                w as i32,
                h as i32,
            );
            gl.bind_renderbuffer(glow::RENDERBUFFER, None);
            let mut fbos = Vec::new();
            for colors in [&[DEPTH, NORMAL][..], &[AO], &[BLURRED_X]] {
                let f = gl.create_framebuffer().map_err(RenderError::Gl)?;
                fbos.push(f);
                gl.bind_framebuffer(glow::FRAMEBUFFER, Some(f));
                let attachments: Vec<u32> = (0..colors.len() as u32)
                    .map(|i| glow::COLOR_ATTACHMENT0 + i)
                    .collect();
                for (a, &t) in attachments.iter().zip(colors) {
                    let tex = Some(textures[t]);
                    gl.framebuffer_texture_2d(glow::FRAMEBUFFER, *a, glow::TEXTURE_2D, tex, 0);
                }
                if colors.len() == 2 {
                    gl.framebuffer_renderbuffer(
                        glow::FRAMEBUFFER,
                        glow::DEPTH_ATTACHMENT,
                        glow::RENDERBUFFER,
                        Some(depth_buffer),
                    );
                }
                gl.draw_buffers(&attachments);
                let status = gl.check_framebuffer_status(glow::FRAMEBUFFER);
                if status != glow::FRAMEBUFFER_COMPLETE {
                    gl.bind_framebuffer(glow::FRAMEBUFFER, None);
                    let err = crate::render::core::target::incomplete(
                        gl,
                        "the screen-space AO buffers",
                        status,
                        (w, h, 1),
                        BYTES_PER_PIXEL,
                    );
                    Targets::delete(gl, &textures, depth_buffer, &fbos);
                    return Err(RenderError::Target(err));
                }
            }
            gl.bind_framebuffer(glow::FRAMEBUFFER, None);
            Ok(Targets {
                size: (w, h),
                textures,
                depth_buffer,
                fbos: fbos.try_into().expect("three framebuffers"),
            })
        }
    }

    fn delete(
        gl: &glow::Context,
        textures: &[glow::Texture],
        depth_buffer: glow::Renderbuffer,
        fbos: &[glow::Framebuffer],
    ) {
        // SAFETY: names created on the current context, not used after this.
        unsafe {
            for f in fbos {
                gl.delete_framebuffer(*f);
            }
            for t in textures {
                gl.delete_texture(*t);
            }
            gl.delete_renderbuffer(depth_buffer);
        }
    }

    fn destroy(&self, gl: &glow::Context) {
        Targets::delete(gl, &self.textures, self.depth_buffer, &self.fbos);
    }
}

/// The world radius the AO of `items` reaches: `settings.distance` × their bounding diagonal.
pub fn radius(settings: &AoSettings, items: &[DrawItem]) -> Option<f64> {
    Bounds::of_items(items).map(|b| settings.distance * 2.0 * b.radius())
}

/// The three programs and the frame-sized targets.
pub struct Ssao {
    prepass: Shader,
    estimate: Shader,
    blur: Shader,
    targets: Option<Targets>,
}

impl Ssao {
    pub fn new(gl: &glow::Context) -> Result<Ssao, RenderError> {
        Ok(Ssao {
            prepass: Shader::from_embedded(gl, "pbr.vert", "ssao_prepass.frag")?,
            estimate: Shader::from_embedded(gl, "fullscreen.vert", "ssao.frag")?,
            blur: Shader::from_embedded(gl, "fullscreen.vert", "ssao_blur.frag")?,
            targets: None,
        })
    }

    /// Bytes its targets hold (0 before the first AO frame).
    pub fn bytes(&self) -> u64 {
        self.targets
            .as_ref()
            .map_or(0, |t| t.size.0 as u64 * t.size.1 as u64 * BYTES_PER_PIXEL)
    }

    /// Renders the AO of `items` (and the ground) seen from `pov` at `size` and binds it on
    /// `UNIT_SSAO`; `false` when there is nothing to occlude (no items), with nothing bound.
    /// The framebuffer binding is left to the caller to restore.
    pub fn render(
        &mut self,
        gl: &glow::Context,
        size: (u32, u32),
        pov: &PointOfView,
        settings: &AoSettings,
        items: &[DrawItem],
        ground: Option<&Ground>,
    ) -> Result<bool, RenderError> {
        let Some(radius) = radius(settings, items) else {
            return Ok(false);
        };
        // Half the frame's size each way: a quarter of the pixels to estimate and blur (the
        // frame's AO is a low-frequency term; pbr.frag filters it back up bilinearly).
        let full = size;
        let size = (full.0.div_ceil(2), full.1.div_ceil(2));
        if self.targets.as_ref().is_none_or(|t| t.size != size) {
            if let Some(t) = self.targets.take() {
                t.destroy(gl);
            }
            self.targets = Some(Targets::new(gl, size)?);
        }
        let t = self.targets.as_ref().expect("made above");
        let (w, h) = size;
        let projection = pov.projection.matrix(full.0 as f64 / full.1.max(1) as f64);
        let orthographic = matches!(pov.projection, Projection::Orthographic { .. });
        let ndc_to_view = Vec2::new(
            (1.0 / projection.x_axis.x) as f32,
            (1.0 / projection.y_axis.y) as f32,
        );
        // 1. Depth and normals.
        GlState::OPAQUE.apply(gl);
        // SAFETY: framebuffers of this value on the current context; clears and draws only.
        unsafe {
            gl.bind_framebuffer(glow::FRAMEBUFFER, Some(t.fbos[0]));
            gl.viewport(0, 0, w as i32, h as i32);
            gl.clear_color(0.0, 0.0, 0.0, 0.0);
            gl.clear_depth_f64(1.0);
            gl.clear(glow::COLOR_BUFFER_BIT | glow::DEPTH_BUFFER_BIT);
        }
        let s = &self.prepass;
        s.bind(gl);
        s.set_mat4(gl, "u_projection", projection.as_mat4());
        s.set_bool(gl, "u_orthographic", orthographic);
        let draw = |model: glam::DMat4| {
            let model_view = pov.view * model;
            let normal_matrix = DMat3::from_mat4(model_view).inverse().transpose();
            s.set_mat4(gl, "u_model_view", model_view.as_mat4());
            s.set_mat3(gl, "u_normal_matrix", normal_matrix.as_mat3());
        };
        for item in items {
            if item.material.surface.alpha == AlphaMode::Blend {
                continue;
            }
            draw(item.model);
            item.material.apply(gl, s);
            item.mesh.draw(gl);
        }
        if let (Some(g), Some(b)) = (ground, Bounds::of_items(items)) {
            if g.mode != GroundMode::None {
                draw(Ground::model(&b));
                s.set_bool(gl, "u_material.gltf", false);
                g.mesh.draw(gl);
            }
        }
        // 2. The estimator, into AO.
        let bind = |unit: u32, texture: usize| {
            // SAFETY: a texture of this value on a unit below GL's minimum of 16.
            unsafe {
                gl.active_texture(glow::TEXTURE0 + unit);
                gl.bind_texture(glow::TEXTURE_2D, Some(t.textures[texture]));
            }
        };
        let target = |fbo: usize| {
            // SAFETY: a complete framebuffer of this value; none of its attachments is bound
            // for sampling by the draw that follows.
            unsafe { gl.bind_framebuffer(glow::FRAMEBUFFER, Some(t.fbos[fbo])) }
        };
        target(1);
        let e = &self.estimate;
        e.bind(gl);
        e.set_f32(gl, "u_radius", radius as f32);
        e.set_f32(
            gl,
            "u_pixels_per_unit",
            (projection.y_axis.y * 0.5 * h as f64) as f32,
        );
        e.set_vec2(gl, "u_ndc_to_view", ndc_to_view);
        e.set_bool(gl, "u_orthographic", orthographic);
        bind(0, DEPTH);
        bind(1, NORMAL);
        draw_full_screen(gl)?;
        // 3. Blur along x into BLURRED_X, then along y back into AO.
        let b = &self.blur;
        b.bind(gl);
        b.set_f32(
            gl,
            "u_plane_scale",
            (1.0 / (BLUR_PLANE_SHARE * radius)) as f32,
        );
        b.set_vec2(gl, "u_ndc_to_view", ndc_to_view);
        b.set_bool(gl, "u_orthographic", orthographic);
        bind(1, DEPTH);
        bind(2, NORMAL);
        for (fbo, src, vertical) in [(2, AO, false), (1, BLURRED_X, true)] {
            target(fbo);
            bind(0, src);
            b.set_bool(gl, "u_vertical", vertical);
            draw_full_screen(gl)?;
        }
        // SAFETY: unbinding this pass' inputs, then the result on the main pass' unit.
        unsafe {
            for unit in [0, 1, 2] {
                gl.active_texture(glow::TEXTURE0 + unit);
                gl.bind_texture(glow::TEXTURE_2D, None);
            }
            gl.active_texture(glow::TEXTURE0 + crate::render::defines::UNIT_SSAO);
            gl.bind_texture(glow::TEXTURE_2D, Some(t.textures[AO]));
            // The main pass reads it bilinearly at its own (twice as fine) pixels.
            for p in [glow::TEXTURE_MIN_FILTER, glow::TEXTURE_MAG_FILTER] {
                gl.tex_parameter_i32(glow::TEXTURE_2D, p, glow::LINEAR as i32);
            }
            gl.active_texture(glow::TEXTURE0);
        }
        GlState::OPAQUE.apply(gl);
        Ok(true)
    }

    pub fn destroy(&self, gl: &glow::Context) {
        for s in [&self.prepass, &self.estimate, &self.blur] {
            s.destroy(gl);
        }
        if let Some(t) = &self.targets {
            t.destroy(gl);
        }
    }
}
