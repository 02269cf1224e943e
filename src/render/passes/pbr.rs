//! The PBR pass: Cook-Torrance direct light per the thesis' equations (glsl/brdf.glsl), an
//! ambient term darkened by AO (a sky/ground hemisphere, or image-based lighting from an
//! environment map, src/render/passes/ibl.rs), exposure, ACES and sRGB output, into any target;
//! optionally through the post pass (src/render/passes/post.rs).

use std::cell::RefCell;

use glam::{DMat3, DMat4, DVec3, Vec3};
use glow::HasContext;

use super::ibl::Environment;
use super::post::{PostProcessor, PostSettings};
use crate::render::camera::Projection;
use crate::render::core::GpuMesh;
use crate::render::core::RenderTarget;
use crate::render::core::{Blend, GlState};
use crate::render::core::{Shader, ShaderError};
use crate::render::material::Material;
use crate::render::tonemap;
use crate::render::RenderError;

/// As many lights as `glsl/pbr.frag` has slots for.
pub use crate::render::defines::MAX_LIGHTS;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LightKind {
    Directional,
    Point,
    /// A point light inside a cone (KHR_lights_punctual's smooth falloff between the angles).
    Spot(SpotCone),
}

/// A spot light's cone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotCone {
    /// Half-angles in radians, 0 ≤ inner < outer ≤ π/2 (glTF's defaults: 0 and π/4).
    pub inner: f32,
    pub outer: f32,
    /// The unit vector it shines along: the actor's −z in the Light component; world space
    /// in [`LightData`] (filled by `Light::data`).
    pub direction: DVec3,
}

impl LightKind {
    /// The shader's code for the kind (`LIGHT_DIRECTIONAL`, `LIGHT_POINT`, `LIGHT_SPOT` in
    /// glsl/pbr.frag, defined from this through [`crate::render::core::glsl::DEFINES`]).
    pub const fn glsl(self) -> u32 {
        match self {
            LightKind::Directional => crate::render::defines::LIGHT_DIRECTIONAL,
            LightKind::Point => crate::render::defines::LIGHT_POINT,
            LightKind::Spot(_) => crate::render::defines::LIGHT_SPOT,
        }
    }
}

/// A light in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightData {
    pub kind: LightKind,
    /// Directional: unit vector towards the light; point: its position.
    pub vector: DVec3,
    /// Colour × intensity (irradiance at normal incidence for directional lights, intensity
    /// in W/sr-like units for point lights, divided by d² in the shader).
    pub radiance: Vec3,
    /// Point and spot: where the light ends (KHR_lights_punctual's `range`, world units);
    /// 0 for none.
    pub range: f32,
    /// Casts shadows (a scene light's `shadows = true`; src/render/passes/shadow/mod.rs).
    pub shadows: bool,
}

/// The lights of a frame.
pub type FrameLights = Vec<LightData>;

/// Where the frame is seen from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointOfView {
    /// View-from-world (the inverse of the camera's world transform).
    pub view: DMat4,
    pub projection: Projection,
}

/// Frame-wide settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderSettings {
    /// Linear scale on radiance before tone mapping.
    pub exposure: f32,
    /// Background radiance (linear); tone-mapped like the scene.
    pub background: Vec3,
    /// Ambient radiance from above and below.
    pub ambient_sky: Vec3,
    pub ambient_ground: Vec3,
    /// World up, for the ambient hemisphere.
    pub up: DVec3,
    /// Filament's multiple-scattering compensation, `1 + F0 (1/dfg.y − 1)`, on every specular
    /// lobe: the direct lights' and the ambient's (an environment's IBL gets it from
    /// [`super::ibl::EnvironmentSettings::energy_compensation`], which the scene file sets to
    /// the same value). Off by default: the thesis' single-scatter GGX.
    pub energy_compensation: bool,
    /// How metallic blends the dielectric and metal lobes (the diffuse weight).
    pub metallic_blend: MetallicBlend,
    /// The direct lights' diffuse lobe; the ambient/IBL diffuse stays Lambertian.
    pub diffuse: DiffuseModel,
    /// Shadow-map size, the ground and screen-space AO (`[settings] shadow_resolution`,
    /// `ground`, `ao`, `ao_distance`).
    pub shadow: super::shadow::ShadowSettings,
}

/// The diffuse lobe under direct lights.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DiffuseModel {
    /// The thesis' Lambert, albedo/π, weighted by k_d (see [`MetallicBlend`]).
    #[default]
    Lambert,
    /// Burley's ("Physically-Based Shading at Disney", 2012), as Filament's `Fd_Burley` and
    /// Blender's Principled BSDF: Fresnel-like factors for light and view with
    /// FD90 = 0.5 + 2 r (l·h)², weighted by 1 − metallic alone.
    Burley,
}

/// The diffuse weight of a partly metallic surface. The specular term is the same in both:
/// F(mix(0.04, albedo, metallic)), Schlick being linear in F0.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MetallicBlend {
    /// The thesis': k_d = (1 − F(F0))(1 − metallic) with the blended F0, which tints a
    /// half-metal's diffuse by 1 − albedo.
    #[default]
    Thesis,
    /// glTF 2.0 (Appendix B, `mix(dielectric_brdf, metal_brdf, metallic)`), as Blender's
    /// Principled BSDF and Filament do: the diffuse belongs to the dielectric lobe, weighted by
    /// its own Fresnel, k_d = (1 − F(0.04))(1 − metallic).
    Gltf,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            exposure: 1.0,
            background: Vec3::new(0.18, 0.19, 0.21),
            ambient_sky: Vec3::new(0.30, 0.32, 0.36),
            ambient_ground: Vec3::new(0.08, 0.07, 0.06),
            up: DVec3::Y,
            energy_compensation: false,
            metallic_blend: MetallicBlend::Thesis,
            diffuse: DiffuseModel::Lambert,
            shadow: super::shadow::ShadowSettings::default(),
        }
    }
}

/// One mesh to draw.
pub struct DrawItem<'a> {
    pub mesh: &'a GpuMesh,
    pub material: &'a Material,
    /// World-from-buffer: includes the translation by the mesh centre.
    pub model: DMat4,
}

/// What a frame has beyond lights and meshes; the default is the plain pass.
#[derive(Clone, Copy, Default)]
pub struct FrameOptions<'a> {
    /// Image-based lighting (replaces the ambient hemisphere) and optionally the skybox.
    pub environment: Option<&'a Environment>,
    /// Bloom and white balance; when active the frame is rendered in RGBA16F first.
    pub post: PostSettings,
    /// Write radiance × exposure instead of display values (a float target; tests).
    pub output_linear: bool,
    /// `[settings] ground`: drawn under the items' bounds, after them.
    pub ground: Option<&'a super::shadow::Ground>,
}

/// What [`PbrPass::draw_scene`] draws: the lights, the items and which lights cast.
#[derive(Clone, Copy)]
struct SceneDraw<'a> {
    lights: &'a [LightData],
    items: &'a [DrawItem<'a>],
    casting: &'a [super::shadow::CastingLight],
    /// The frame's screen-space AO is bound on `UNIT_SSAO` (src/render/passes/ssao.rs).
    ssao: bool,
}

/// `u_frame` of glsl/pbr.frag: what every draw of a frame shares.
struct FrameUniforms {
    ambient_sky: Vec3,
    ambient_ground: Vec3,
    /// View-space up, for the ambient hemisphere.
    up: Vec3,
    exposure: f32,
    orthographic: bool,
    output_linear: bool,
    energy_compensation: bool,
    gltf_blend: bool,
    burley_diffuse: bool,
}

impl FrameUniforms {
    fn set(&self, gl: &glow::Context, s: &Shader) {
        s.set_vec3(gl, "u_frame.ambient_sky", self.ambient_sky);
        s.set_vec3(gl, "u_frame.ambient_ground", self.ambient_ground);
        s.set_vec3(gl, "u_frame.up", self.up);
        s.set_f32(gl, "u_frame.exposure", self.exposure);
        s.set_bool(gl, "u_frame.orthographic", self.orthographic);
        s.set_bool(gl, "u_frame.output_linear", self.output_linear);
        s.set_bool(gl, "u_frame.energy_compensation", self.energy_compensation);
        s.set_bool(gl, "u_frame.gltf_blend", self.gltf_blend);
        s.set_bool(gl, "u_frame.burley_diffuse", self.burley_diffuse);
    }
}

/// [`PbrPass`]'s program variants, as bits.
pub const VARIANT_FIELD: usize = 1;
pub const VARIANT_SHADOWS: usize = 2;
pub const VARIANT_SSAO: usize = 4;

/// The PBR program and its state.
pub struct PbrPass {
    pub shader: Shader,
    /// The same program with any of `PBRCL_FIELD_MAP` (a user kernel's field as colour),
    /// `PBRCL_SHADOWS` (glsl/shadow.glsl) and `PBRCL_SSAO` (screen-space AO) defined, indexed
    /// by [`VARIANT_FIELD`] | [`VARIANT_SHADOWS`] | [`VARIANT_SSAO`] − 1, each linked the first
    /// time a frame needs it: a scene without fields, shadows or AO draws with `shader`, which
    /// has none of their code.
    variants: [std::cell::OnceCell<Shader>; 7],
    /// The shadow maps' depth program and array, made the first time a light casts.
    shadow: RefCell<Option<super::shadow::ShadowPass>>,
    /// Screen-space AO's programs and targets, made the first time a frame asks for AO.
    ssao: RefCell<Option<super::ssao::Ssao>>,
    /// When set, the shadow and AO passes are timed on the host between two glFinish calls
    /// (`bench frame`); [`PbrPass::last_shadow_ms`] and [`PbrPass::last_ao_ms`] have the last
    /// frame's.
    pub measure_phases: std::cell::Cell<bool>,
    last_shadow_ms: std::cell::Cell<Option<f64>>,
    last_ao_ms: std::cell::Cell<Option<f64>>,
    /// Created the first time a frame needs post-processing.
    post: RefCell<Option<PostProcessor>>,
    /// The DFG table for energy compensation without an environment (which brings its own),
    /// uploaded the first time such a frame is drawn: other scenes allocate none.
    dfg: std::cell::OnceCell<glow::Texture>,
}

impl PbrPass {
    pub fn new(gl: &glow::Context) -> Result<PbrPass, ShaderError> {
        Ok(PbrPass {
            shader: Shader::from_embedded(gl, "pbr.vert", "pbr.frag")?,
            variants: Default::default(),
            shadow: RefCell::new(None),
            ssao: RefCell::new(None),
            measure_phases: std::cell::Cell::new(false),
            last_shadow_ms: std::cell::Cell::new(None),
            last_ao_ms: std::cell::Cell::new(None),
            post: RefCell::new(None),
            dfg: std::cell::OnceCell::new(),
        })
    }

    /// The variant of `flags` ([`VARIANT_FIELD`] | [`VARIANT_SHADOWS`] | [`VARIANT_SSAO`], not
    /// 0), linked on first use.
    fn variant(&self, gl: &glow::Context, flags: usize) -> Result<&Shader, ShaderError> {
        let cell = &self.variants[flags - 1];
        if cell.get().is_none() {
            let defines: Vec<&str> = [
                (VARIANT_FIELD, "PBRCL_FIELD_MAP"),
                (VARIANT_SHADOWS, "PBRCL_SHADOWS"),
                (VARIANT_SSAO, "PBRCL_SSAO"),
            ]
            .iter()
            .filter(|(bit, _)| flags & bit != 0)
            .map(|(_, name)| *name)
            .collect();
            let shader = Shader::embedded_variant(gl, "pbr.vert", "pbr.frag", &defines)?;
            let _ = cell.set(shader);
        }
        Ok(cell.get().expect("set above"))
    }

    /// The last shadow pass's host time (glFinish to glFinish) while
    /// [`PbrPass::measure_phases`] is set; `None` when that frame cast no shadow.
    pub fn last_shadow_ms(&self) -> Option<f64> {
        self.last_shadow_ms.get()
    }

    /// The last AO passes' host time, as [`PbrPass::last_shadow_ms`]; `None` when that frame
    /// had no screen-space AO.
    pub fn last_ao_ms(&self) -> Option<f64> {
        self.last_ao_ms.get()
    }

    /// Bytes the screen-space AO targets hold (0 until a frame asks for AO).
    pub fn ao_bytes(&self) -> u64 {
        self.ssao.borrow().as_ref().map_or(0, |s| s.bytes())
    }

    /// The frame's screen-space AO, bound on `UNIT_SSAO`; `false` (nothing made or bound)
    /// when the scene has none.
    fn ao_pass(
        &self,
        gl: &glow::Context,
        size: (u32, u32),
        pov: &PointOfView,
        settings: &RenderSettings,
        items: &[DrawItem],
        ground: Option<&super::shadow::Ground>,
    ) -> Result<bool, RenderError> {
        self.last_ao_ms.set(None);
        if settings.shadow.ao.mode != super::shadow::AoMode::Ssao {
            return Ok(false);
        }
        let run = || {
            let mut slot = self.ssao.borrow_mut();
            if slot.is_none() {
                *slot = Some(super::ssao::Ssao::new(gl)?);
            }
            let ao = &settings.shadow.ao;
            let made = slot.as_mut().expect("created above");
            made.render(gl, size, pov, ao, items, ground)
        };
        self.timed(gl, &self.last_ao_ms, run, |on| *on)
    }

    /// Runs a pass and, while [`PbrPass::measure_phases`] is set, times it on the host between
    /// two glFinish calls into `last` when `drew` says it drew anything.
    fn timed<T>(
        &self,
        gl: &glow::Context,
        last: &std::cell::Cell<Option<f64>>,
        pass: impl FnOnce() -> Result<T, RenderError>,
        drew: impl FnOnce(&T) -> bool,
    ) -> Result<T, RenderError> {
        let measure = self.measure_phases.get();
        let finish = || {
            // SAFETY: glFinish takes no pointers; `gl` is the current context.
            unsafe { gl.finish() }
        };
        if measure {
            finish();
        }
        let t0 = std::time::Instant::now();
        let out = pass()?;
        if measure && drew(&out) {
            finish();
            last.set(Some(t0.elapsed().as_secs_f64() * 1e3));
        }
        Ok(out)
    }

    /// Bytes the shadow maps hold (0 until a light casts).
    pub fn shadow_bytes(&self) -> u64 {
        self.shadow.borrow().as_ref().map_or(0, |s| s.bytes())
    }

    /// Draws the shadow maps of the frame's casting lights (none: nothing is allocated).
    fn shadow_pass(
        &self,
        gl: &glow::Context,
        settings: &RenderSettings,
        lights: &[LightData],
        items: &[DrawItem],
    ) -> Result<Vec<super::shadow::CastingLight>, RenderError> {
        self.last_shadow_ms.set(None);
        if !lights.iter().take(MAX_LIGHTS).any(|l| l.shadows) {
            return Ok(Vec::new());
        }
        let run = || {
            let mut slot = self.shadow.borrow_mut();
            if slot.is_none() {
                *slot = Some(super::shadow::ShadowPass::new(gl)?);
            }
            let res = settings.shadow.resolution;
            let made = slot.as_mut().expect("created above");
            made.render(gl, lights, items, res)
        };
        self.timed(gl, &self.last_shadow_ms, run, |c| !c.is_empty())
    }

    /// Renders `items` seen from `pov` into `target` (cleared to the background first). A GL
    /// failure (a program that will not link, a framebuffer the driver will not complete) is
    /// the caller's to report: the frame is then incomplete.
    pub fn render(
        &self,
        gl: &glow::Context,
        target: &RenderTarget,
        pov: &PointOfView,
        settings: &RenderSettings,
        lights: &[LightData],
        items: &[DrawItem],
    ) -> Result<(), RenderError> {
        let plain = FrameOptions::default();
        self.render_with(gl, target, pov, settings, lights, items, &plain)
    }

    /// [`PbrPass::render`] with an environment, post-processing or linear output.
    #[allow(clippy::too_many_arguments)]
    pub fn render_with(
        &self,
        gl: &glow::Context,
        target: &RenderTarget,
        pov: &PointOfView,
        settings: &RenderSettings,
        lights: &[LightData],
        items: &[DrawItem],
        frame: &FrameOptions,
    ) -> Result<(), RenderError> {
        let (w, h) = target.size();
        if settings.energy_compensation && frame.environment.is_none() && self.dfg.get().is_none() {
            // Before any target is bound: the table may be rendered on the GPU first.
            let _ = self.dfg.set(super::ibl::dfg_texture(gl)?);
        }
        // Before any target is bound: the shadow pass binds its own framebuffer.
        let casting = self.shadow_pass(gl, settings, lights, items)?;
        let ssao = self.ao_pass(gl, (w, h), pov, settings, items, frame.ground)?;
        if frame.post.active() {
            let samples = match target {
                RenderTarget::Offscreen(f) => f.samples,
                RenderTarget::Default { .. } => 1,
            };
            let mut slot = self.post.borrow_mut();
            if slot.is_none() {
                *slot = Some(PostProcessor::new(gl)?);
            }
            let post = slot.as_mut().expect("created above");
            post.begin(gl, w, h, samples)?;
            let scene = SceneDraw {
                lights,
                items,
                casting: &casting,
                ssao,
            };
            self.draw_scene(gl, (w, h), pov, settings, &scene, frame, true)?;
            post.finish(gl, target, &frame.post)?;
        } else {
            target.bind(gl);
            let scene = SceneDraw {
                lights,
                items,
                casting: &casting,
                ssao,
            };
            self.draw_scene(
                gl,
                (w, h),
                pov,
                settings,
                &scene,
                frame,
                frame.output_linear,
            )?;
            target.finish(gl);
        }
        // Whatever draws next (a caller's own full-screen pass) starts from the default.
        GlState::OPAQUE.apply(gl);
        Ok(())
    }

    /// Clears and draws into the bound framebuffer.
    #[allow(clippy::too_many_arguments)]
    fn draw_scene(
        &self,
        gl: &glow::Context,
        (w, h): (u32, u32),
        pov: &PointOfView,
        settings: &RenderSettings,
        scene: &SceneDraw,
        frame: &FrameOptions,
        linear: bool,
    ) -> Result<(), RenderError> {
        let SceneDraw {
            lights,
            items,
            casting,
            ssao,
        } = *scene;
        let bg = settings.background * settings.exposure;
        let display = |c: f32| {
            if linear {
                c
            } else {
                tonemap::linear_to_srgb(tonemap::tonemap_aces(c as f64)) as f32
            }
        };
        // Depth writes on for the clear.
        GlState::OPAQUE.apply(gl);
        // SAFETY: clearing the bound framebuffer of the current context.
        unsafe {
            gl.clear_color(display(bg.x), display(bg.y), display(bg.z), 1.0);
            gl.clear_depth_f64(1.0);
            gl.clear(glow::COLOR_BUFFER_BIT | glow::DEPTH_BUFFER_BIT);
        }
        let projection = pov.projection.matrix(w as f64 / h.max(1) as f64);
        let world_from_view = DMat3::from_mat4(pov.view).inverse().as_mat3();
        if let Some(env) = frame.environment {
            if env.settings.skybox {
                env.draw_skybox(
                    gl,
                    projection.inverse().as_mat4(),
                    world_from_view,
                    settings.exposure,
                    linear,
                )?;
            }
        }
        let fields: Vec<Option<crate::render::legend::FieldDisplay>> = items
            .iter()
            .map(|i| crate::render::legend::peek(&i.mesh.field))
            .collect();
        let shadowed = !casting.is_empty();
        let shadow_bit =
            if shadowed { VARIANT_SHADOWS } else { 0 } | if ssao { VARIANT_SSAO } else { 0 };
        let main = match shadow_bit {
            0 => &self.shader,
            bits => self.variant(gl, bits)?,
        };
        let field_shader = match fields.iter().any(Option::is_some) {
            true => Some(self.variant(gl, VARIANT_FIELD | shadow_bit)?),
            false => None,
        };
        if settings.energy_compensation && frame.environment.is_none() {
            // SAFETY: a texture of this context, on the unit the PBR shader reads it from.
            unsafe {
                gl.active_texture(glow::TEXTURE0 + super::ibl::UNIT_DFG);
                gl.bind_texture(glow::TEXTURE_2D, self.dfg.get().copied());
                gl.active_texture(glow::TEXTURE0);
            }
        }
        if lights.len() > MAX_LIGHTS {
            log::warn!(
                "{} lights; the shader takes the first {MAX_LIGHTS}",
                lights.len()
            );
        }
        // The frame's uniforms, on each program the frame draws with (the field variant last,
        // so the plain one is bound when the items start).
        for s in field_shader.iter().copied().chain([main]) {
            s.bind(gl);
            s.set_mat4(gl, "u_projection", projection.as_mat4());
            FrameUniforms {
                ambient_sky: settings.ambient_sky,
                ambient_ground: settings.ambient_ground,
                up: pov
                    .view
                    .transform_vector3(settings.up)
                    .normalize_or_zero()
                    .as_vec3(),
                exposure: settings.exposure,
                orthographic: matches!(pov.projection, Projection::Orthographic { .. }),
                output_linear: linear,
                energy_compensation: settings.energy_compensation,
                gltf_blend: settings.metallic_blend == MetallicBlend::Gltf,
                burley_diffuse: settings.diffuse == DiffuseModel::Burley,
            }
            .set(gl, s);
            match frame.environment {
                Some(env) => env.apply(gl, s, world_from_view),
                None => s.set_bool(gl, "u_env.present", false),
            }
            let n = lights.len().min(MAX_LIGHTS);
            s.set_i32(gl, "u_light_count", n as i32);
            for (i, l) in lights.iter().take(n).enumerate() {
                let v = match l.kind {
                    LightKind::Directional => {
                        pov.view.transform_vector3(l.vector).normalize_or_zero()
                    }
                    LightKind::Point | LightKind::Spot(_) => pov.view.transform_point3(l.vector),
                };
                s.set_i32(gl, &format!("u_lights[{i}].kind"), l.kind.glsl() as i32);
                s.set_vec3(gl, &format!("u_lights[{i}].vector"), v.as_vec3());
                s.set_vec3(gl, &format!("u_lights[{i}].radiance"), l.radiance);
                s.set_f32(gl, &format!("u_lights[{i}].range"), l.range);
                if let LightKind::Spot(c) = l.kind {
                    let d = pov.view.transform_vector3(c.direction).normalize_or_zero();
                    s.set_vec3(gl, &format!("u_lights[{i}].direction"), d.as_vec3());
                    s.set_f32(gl, &format!("u_lights[{i}].cos_outer"), c.outer.cos());
                    s.set_f32(gl, &format!("u_lights[{i}].cos_inner"), c.inner.cos());
                }
            }
            if ssao {
                s.set_vec2(
                    gl,
                    "u_ssao_texel",
                    glam::Vec2::new(1.0 / w as f32, 1.0 / h as f32),
                );
            }
            if shadowed {
                let world_from_view = pov.view.inverse();
                let res = settings.shadow.resolution;
                super::shadow::ShadowPass::apply(gl, s, casting, world_from_view, res);
            }
        }
        let mut bound: &Shader = main;
        for k in super::alpha_order::draw_order(items, pov.view) {
            let (item, field) = (&items[k], &fields[k]);
            let s = match (field, field_shader) {
                (Some(_), Some(fs)) => fs,
                _ => main,
            };
            if !std::ptr::eq(s, bound) {
                s.bind(gl);
                bound = s;
            }
            // Composed in float64 so a mesh far from the origin keeps its precision.
            let model_view = pov.view * item.model;
            let normal_matrix = DMat3::from_mat4(model_view).inverse().transpose();
            s.set_mat4(gl, "u_model_view", model_view.as_mat4());
            s.set_mat3(gl, "u_normal_matrix", normal_matrix.as_mat3());
            item.material.apply(gl, s);
            super::alpha_order::state(&item.material.surface).apply(gl);
            if let Some(f) = field {
                s.set_f32(gl, "u_field.lo", f.lo);
                s.set_f32(gl, "u_field.hi", f.hi);
            }
            item.mesh.draw(gl);
        }
        if let Some(g) = frame.ground {
            self.draw_ground(gl, pov, g, items, shadowed, main, bound);
        }
        Ok(())
    }

    /// The ground under `items`: a tiled floor shaded like them, or (with shadows to show)
    /// the shadow catcher, blended over what is behind it without writing depth.
    #[allow(clippy::too_many_arguments)]
    fn draw_ground(
        &self,
        gl: &glow::Context,
        pov: &PointOfView,
        g: &super::shadow::Ground,
        items: &[DrawItem],
        shadowed: bool,
        s: &Shader,
        bound: &Shader,
    ) {
        use super::shadow::{Bounds, Ground, GroundMode};
        let catcher = g.mode == GroundMode::Shadow;
        let Some(bounds) = Bounds::of_items(items) else {
            return;
        };
        if g.mode == GroundMode::None || (catcher && !shadowed) {
            return;
        }
        if !std::ptr::eq(s, bound) {
            s.bind(gl);
        }
        let model_view = pov.view * Ground::model(&bounds);
        let normal_matrix = DMat3::from_mat4(model_view).inverse().transpose();
        s.set_mat4(gl, "u_model_view", model_view.as_mat4());
        s.set_mat3(gl, "u_normal_matrix", normal_matrix.as_mat3());
        g.material.apply(gl, s);
        let mut state = super::alpha_order::state(&g.material.surface);
        if catcher {
            s.set_bool(gl, "u_ground_catcher", true);
            // Over what is behind it, the background's alpha kept, no depth written.
            state.blend = Blend::OverKeepAlpha;
            state.depth_write = false;
        }
        state.apply(gl);
        g.mesh.draw(gl);
        if catcher {
            s.set_bool(gl, "u_ground_catcher", false);
        }
    }

    /// Whether a frame has needed the post pass (its RGBA16F buffers exist): a scene without
    /// `[post]` never allocates them.
    pub fn post_allocated(&self) -> bool {
        self.post.borrow().is_some()
    }

    pub fn destroy(&self, gl: &glow::Context) {
        self.shader.destroy(gl);
        for s in self.variants.iter().filter_map(|v| v.get()) {
            s.destroy(gl);
        }
        if let Some(s) = self.shadow.borrow_mut().take() {
            s.destroy(gl);
        }
        if let Some(s) = self.ssao.borrow_mut().take() {
            s.destroy(gl);
        }
        if let Some(p) = self.post.borrow_mut().take() {
            p.destroy(gl);
        }
        if let Some(t) = self.dfg.get() {
            // SAFETY: a texture this pass created on the current context.
            unsafe { gl.delete_texture(*t) };
        }
    }
}
