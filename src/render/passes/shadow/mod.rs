//! Shadow maps (issue 25): one depth layer per shadow-casting light, drawn from the meshes'
//! own GL vertex buffers (the ones the smoothing kernels write, so shadows follow the
//! smoothed mesh every frame with no copy), sampled with PCF in glsl/shadow.glsl.
//!
//! A directional light gets an orthographic frustum around the bounding sphere of the
//! casters (one cascade: the scenes here span less than a few map texels of depth per
//! screen pixel); a spot light a perspective one, its cone or the cone of that sphere seen
//! from the light, whichever is narrower. Point lights cast none (their cube maps are not
//! done; the scene file refuses `shadows = true` on them). Nothing here is allocated until
//! a frame has a light with `shadows = true`.

pub mod ground;
pub mod settings;

use glam::{DMat4, DVec3};
use glow::HasContext;

use super::pbr::{DrawItem, LightData, LightKind};
use crate::render::core::{GlState, Shader, ShaderError};
use crate::render::defines::{MAX_LIGHTS, MAX_SHADOWS};
use crate::render::material::surface::AlphaMode;
use crate::render::RenderError;

pub use ground::{Ground, GroundMode};
pub use settings::{AoMode, AoSettings, ShadowSettings};

/// The normal offset, in texels of the map at the receiver.
pub const NORMAL_OFFSET_TEXELS: f64 = 1.5;
/// The PCF kernel's radius, in texels.
pub const PCF_RADIUS_TEXELS: f32 = 1.5;

/// The casters' depth: clamped rather than clipped at the frustum's planes (a caster in front
/// of the near plane still casts), both sides drawn, and offset by a slope-scaled amount (the
/// depth moves back by about one texel's slope) against acne.
const DEPTH_STATE: GlState = GlState {
    depth_clamp: true,
    polygon_offset: Some((2.0, 2.0)),
    ..GlState::OPAQUE
};

/// An axis-aligned box in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    pub min: DVec3,
    pub max: DVec3,
}

impl Bounds {
    /// The world boxes of `items` (each mesh's box as uploaded through its model matrix),
    /// joined; `None` for no items.
    pub fn of_items(items: &[DrawItem]) -> Option<Bounds> {
        let mut b: Option<Bounds> = None;
        for item in items {
            let h = item.mesh.half_extent;
            for k in 0..8 {
                let corner = DVec3::new(
                    if k & 1 == 0 { -h.x } else { h.x },
                    if k & 2 == 0 { -h.y } else { h.y },
                    if k & 4 == 0 { -h.z } else { h.z },
                );
                let p = item.model.transform_point3(corner);
                b = Some(match b {
                    None => Bounds { min: p, max: p },
                    Some(b) => Bounds {
                        min: b.min.min(p),
                        max: b.max.max(p),
                    },
                });
            }
        }
        b
    }

    pub fn centre(&self) -> DVec3 {
        0.5 * (self.min + self.max)
    }

    /// Half the diagonal, at least a small positive length (a single point still has a
    /// frustum).
    pub fn radius(&self) -> f64 {
        (0.5 * (self.max - self.min).length()).max(1e-6)
    }
}

/// Where one light's map is seen from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightFrustum {
    /// Light clip space from world space.
    pub clip_from_world: DMat4,
    /// The normal offset in world units (per unit of distance to the light for a spot).
    pub offset: f64,
    pub perspective: bool,
    /// A spot's position.
    pub origin: DVec3,
}

/// The frustum of `light` around the casters `b` at `resolution`² texels; `None` for a
/// point light (no cube maps) or a degenerate light.
pub fn frustum(light: &LightData, b: &Bounds, resolution: u32) -> Option<LightFrustum> {
    let (c, r) = (b.centre(), b.radius());
    let res = resolution.max(1) as f64;
    match light.kind {
        LightKind::Directional => {
            let l = light.vector.try_normalize()?;
            let eye = c + l * (2.0 * r);
            let view = DMat4::look_at_rh(eye, c, up_for(l));
            // Depth from r to 3r covers the sphere; texel = 2r / res.
            let proj = DMat4::orthographic_rh_gl(-r, r, -r, r, r, 3.0 * r);
            Some(LightFrustum {
                clip_from_world: proj * view,
                offset: NORMAL_OFFSET_TEXELS * 2.0 * r / res,
                perspective: false,
                origin: eye,
            })
        }
        LightKind::Spot(cone) => {
            let p = light.vector;
            let to_centre = c - p;
            let dist = to_centre.length();
            let cone_dir = cone.direction.try_normalize()?;
            let outer = (cone.outer as f64).min(80f64.to_radians());
            let (dir, half) = if dist > r * 1.0001 {
                let sphere_half = (r / dist).asin();
                if sphere_half < outer {
                    (to_centre / dist, sphere_half)
                } else {
                    (cone_dir, outer)
                }
            } else {
                (cone_dir, outer)
            };
            // A little margin so the PCF kernel at the edge stays inside.
            let half = (half * 1.02 + 2.0 * PCF_RADIUS_TEXELS as f64 / res).min(85f64.to_radians());
            let near = (dist - r).max(r * 1e-3);
            let far = (dist + r).max(near * 2.0);
            let view = DMat4::look_at_rh(p, p + dir, up_for(dir));
            let proj = DMat4::perspective_rh_gl(2.0 * half, 1.0, near, far);
            Some(LightFrustum {
                clip_from_world: proj * view,
                offset: NORMAL_OFFSET_TEXELS * 2.0 * half.tan() / res,
                perspective: true,
                origin: p,
            })
        }
        LightKind::Point => None,
    }
}

/// An up vector not parallel to `d`.
fn up_for(d: DVec3) -> DVec3 {
    if d.y.abs() > 0.99 {
        DVec3::Z
    } else {
        DVec3::Y
    }
}

/// The depth array and its framebuffer.
struct ShadowMaps {
    texture: glow::Texture,
    fbo: glow::Framebuffer,
    resolution: u32,
    layers: usize,
}

impl ShadowMaps {
    fn new(gl: &glow::Context, resolution: u32, layers: usize) -> Result<ShadowMaps, RenderError> {
        let max = crate::render::core::target::SizeLimits::query(gl).max_texture_size;
        if resolution > max {
            return Err(RenderError::Gl(format!(
                "[settings] shadow_resolution = {resolution}: this GL allows at most {max} \
                 (GL_MAX_TEXTURE_SIZE)\n  fix: use shadow_resolution = {} or less",
                max
            )));
        }
        let (res, n) = (resolution as i32, layers as i32);
        // SAFETY: a texture array and a framebuffer created, filled and checked on the current
        // context; the texture is bound while its storage and parameters are set.
        unsafe {
            let texture = gl.create_texture().map_err(RenderError::Gl)?;
            gl.bind_texture(glow::TEXTURE_2D_ARRAY, Some(texture));
            gl.tex_image_3d(
                glow::TEXTURE_2D_ARRAY,
                0,
                glow::DEPTH_COMPONENT24 as i32,
                res,
                res,
                n,
                0,
                glow::DEPTH_COMPONENT,
                glow::UNSIGNED_INT,
                glow::PixelUnpackData::Slice(None),
            );
            for (p, v) in [
                (glow::TEXTURE_MIN_FILTER, glow::LINEAR),
                (glow::TEXTURE_MAG_FILTER, glow::LINEAR),
                (glow::TEXTURE_WRAP_S, glow::CLAMP_TO_BORDER),
                (glow::TEXTURE_WRAP_T, glow::CLAMP_TO_BORDER),
                (glow::TEXTURE_COMPARE_MODE, glow::COMPARE_REF_TO_TEXTURE),
                (glow::TEXTURE_COMPARE_FUNC, glow::LEQUAL),
            ] {
                gl.tex_parameter_i32(glow::TEXTURE_2D_ARRAY, p, v as i32);
            }
            // Past the map's edge: depth 1, lit.
            gl.tex_parameter_f32_slice(
                glow::TEXTURE_2D_ARRAY,
                glow::TEXTURE_BORDER_COLOR,
                &[1.0; 4],
            );
            gl.bind_texture(glow::TEXTURE_2D_ARRAY, None);
            let fbo = gl.create_framebuffer().map_err(RenderError::Gl)?;
            gl.bind_framebuffer(glow::FRAMEBUFFER, Some(fbo));
            gl.framebuffer_texture_layer(
                glow::FRAMEBUFFER,
                glow::DEPTH_ATTACHMENT,
                Some(texture),
                0,
                0,
            );
            gl.draw_buffers(&[glow::NONE]);
            gl.read_buffer(glow::NONE);
            let status = gl.check_framebuffer_status(glow::FRAMEBUFFER);
            gl.bind_framebuffer(glow::FRAMEBUFFER, None);
            if status != glow::FRAMEBUFFER_COMPLETE {
                gl.delete_framebuffer(fbo);
                gl.delete_texture(texture);
                return Err(RenderError::Target(
                    crate::render::core::target::incomplete(
                        gl,
                        "the shadow map array",
                        status,
                        (resolution, resolution * layers as u32, 1),
                        4,
                    ),
                ));
            }
            Ok(ShadowMaps {
                texture,
                fbo,
                resolution,
                layers,
            })
        }
    }

    fn destroy(&self, gl: &glow::Context) {
        // SAFETY: names this value created on the current context.
        unsafe {
            gl.delete_framebuffer(self.fbo);
            gl.delete_texture(self.texture);
        }
    }
}

/// One light's map of a frame: which light, its layer and frustum.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CastingLight {
    pub light: usize,
    pub layer: usize,
    pub frustum: LightFrustum,
}

/// The depth program and the maps, made the first time a frame casts shadows.
pub struct ShadowPass {
    depth: Shader,
    maps: Option<ShadowMaps>,
}

impl ShadowPass {
    pub fn new(gl: &glow::Context) -> Result<ShadowPass, ShaderError> {
        Ok(ShadowPass {
            depth: Shader::from_embedded(gl, "shadow_depth.vert", "shadow_depth.frag")?,
            maps: None,
        })
    }

    /// Bytes the maps hold now (0 before the first shadowed frame).
    pub fn bytes(&self) -> u64 {
        self.maps.as_ref().map_or(0, |m| {
            m.resolution as u64 * m.resolution as u64 * m.layers as u64 * 4
        })
    }

    /// Draws the depth of `items` from each shadow-casting light among the first
    /// [`MAX_LIGHTS`] (at most [`MAX_SHADOWS`] of them) and leaves the array bound on
    /// `UNIT_SHADOW`; the framebuffer binding is left to the caller to restore.
    pub fn render(
        &mut self,
        gl: &glow::Context,
        lights: &[LightData],
        items: &[DrawItem],
        resolution: u32,
    ) -> Result<Vec<CastingLight>, RenderError> {
        let Some(bounds) = Bounds::of_items(items) else {
            return Ok(Vec::new());
        };
        let mut casting = Vec::new();
        for (i, l) in lights.iter().take(MAX_LIGHTS).enumerate() {
            if !l.shadows {
                continue;
            }
            if casting.len() == MAX_SHADOWS {
                log::warn!("more than {MAX_SHADOWS} lights cast shadows; light {i} casts none");
                continue;
            }
            if let Some(frustum) = frustum(l, &bounds, resolution) {
                casting.push(CastingLight {
                    light: i,
                    layer: casting.len(),
                    frustum,
                });
            }
        }
        if casting.is_empty() {
            return Ok(casting);
        }
        let layers = MAX_SHADOWS.min(casting.len().next_power_of_two());
        if self
            .maps
            .as_ref()
            .is_none_or(|m| m.resolution != resolution || m.layers < casting.len())
        {
            if let Some(m) = self.maps.take() {
                m.destroy(gl);
            }
            self.maps = Some(ShadowMaps::new(gl, resolution, layers)?);
        }
        let maps = self.maps.as_ref().expect("allocated above");
        let s = &self.depth;
        DEPTH_STATE.apply(gl);
        // SAFETY: objects of the current context; the attached layer is below the array's
        // layer count.
        unsafe {
            gl.bind_framebuffer(glow::FRAMEBUFFER, Some(maps.fbo));
            gl.viewport(0, 0, resolution as i32, resolution as i32);
            s.bind(gl);
            for c in &casting {
                gl.framebuffer_texture_layer(
                    glow::FRAMEBUFFER,
                    glow::DEPTH_ATTACHMENT,
                    Some(maps.texture),
                    0,
                    c.layer as i32,
                );
                gl.clear_depth_f64(1.0);
                gl.clear(glow::DEPTH_BUFFER_BIT);
                for item in items {
                    let m = c.frustum.clip_from_world * item.model;
                    s.set_mat4(gl, "u_clip_from_model", m.as_mat4());
                    if item.material.surface.gltf
                        && item.material.surface.alpha != AlphaMode::Opaque
                    {
                        item.material.apply(gl, s);
                    } else {
                        s.set_bool(gl, "u_material.gltf", false);
                    }
                    item.mesh.draw(gl);
                }
            }
        }
        GlState::OPAQUE.apply(gl);
        // SAFETY: the array this pass created, on the unit glsl/shadow.glsl reads it from.
        unsafe {
            gl.active_texture(glow::TEXTURE0 + crate::render::defines::UNIT_SHADOW);
            gl.bind_texture(glow::TEXTURE_2D_ARRAY, Some(maps.texture));
            gl.active_texture(glow::TEXTURE0);
        }
        Ok(casting)
    }

    /// Sets glsl/shadow.glsl's uniforms on `s` (bound) for a camera at `world_from_view`.
    pub fn apply(
        gl: &glow::Context,
        s: &Shader,
        casting: &[CastingLight],
        world_from_view: DMat4,
        resolution: u32,
    ) {
        for i in 0..MAX_LIGHTS {
            let layer = casting
                .iter()
                .find(|c| c.light == i)
                .map_or(-1, |c| c.layer as i32);
            s.set_i32(gl, &format!("u_light_shadow[{i}]"), layer);
        }
        let view_from_world = world_from_view.inverse();
        for c in casting {
            let k = c.layer;
            let f = &c.frustum;
            s.set_mat4(
                gl,
                &format!("u_shadows[{k}].clip_from_view"),
                (f.clip_from_world * world_from_view).as_mat4(),
            );
            s.set_f32(gl, &format!("u_shadows[{k}].offset"), f.offset as f32);
            s.set_bool(gl, &format!("u_shadows[{k}].perspective"), f.perspective);
            s.set_vec3(
                gl,
                &format!("u_shadows[{k}].origin"),
                view_from_world.transform_point3(f.origin).as_vec3(),
            );
            s.set_f32(
                gl,
                &format!("u_shadows[{k}].radius"),
                PCF_RADIUS_TEXELS / resolution.max(1) as f32,
            );
        }
        s.set_bool(gl, "u_ground_catcher", false);
    }

    pub fn destroy(&self, gl: &glow::Context) {
        self.depth.destroy(gl);
        if let Some(m) = &self.maps {
            m.destroy(gl);
        }
    }
}
