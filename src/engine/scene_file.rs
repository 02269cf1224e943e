//! Scenes as data: a small TOML format (actors, transforms, meshes, materials, lights,
//! cameras). Only what a scene names is loaded or allocated; a mesh named twice is loaded once.
//!
//! ```toml
//! [settings]                  # all optional
//! exposure = 1.0
//! background = [0.18, 0.19, 0.21]
//! energy_compensation = false # Filament's multiple-scattering term on every specular lobe
//! metallic_blend = "thesis"   # or "gltf": the diffuse weighted by F(0.04), not F(F0)
//! diffuse = "lambert"         # or "burley" (Disney 2012) for the direct lights
//! shadow_resolution = 2048    # shadow maps' texels a side (lights with shadows = true)
//! ground = "none"             # or "shadow" (a shadow catcher) or "tile", under the scene
//!
//! [environment]              # optional: image-based lighting from an equirectangular HDR
//! path = "studio.hdr"         # relative to the scene; "builtin:uniform" = radiance 1 everywhere
//! intensity = 1.0
//! skybox = true               # draw the map as the background
//! energy_compensation = false # the same as [settings] energy_compensation (give it once)
//!
//! [post]                      # optional, all off by default
//! bloom = false
//! bloom_strength = 0.04
//! white_balance_k = 6504.0    # the light temperature to render neutral
//!
//! [[actor]]
//! name = "camera"
//! position = [0.0, 0.5, 4.0]
//! look_at = [0.0, 0.0, 0.0]   # or rotation_deg = [x, y, z] (applied X, then Y, then Z)
//! camera = { projection = "perspective", fov_deg = 35.0 }
//!
//! [[actor]]
//! name = "bunny"
//! mesh = { path = "embedded:bunny", fit = 2.0 }   # a file (relative to the scene), builtin:icosphere, builtin:plane
//! material = { albedo = [0.8, 0.5, 0.3], roughness = 0.4, normal_map = "maps/n.png" }
//!
//! [[actor]]
//! light = { kind = "directional", color = [1.0, 1.0, 1.0], intensity = 3.0 }
//! rotation_deg = [-45.0, 30.0, 0.0]   # a spot: kind = "spot", inner_deg = 20.0, outer_deg = 30.0
//!                                     # shadows = true: casts shadow maps (directional, spot)
//!
//! [[gltf]]                    # a glTF file's default scene as actors (src/engine/gltf_scene.rs)
//! path = "helmet.glb"         # and in a mesh table: mesh = { path = "x.glb", mesh = "name" }
//!
//! [[actor.compute]]           # after a mesh actor: a user kernel run on its buffers every
//! kernel = "curv.cl"          # frame (docs/USER_KERNELS.md); several run in order
//! entry = "mean_curvature"    # optional when the file has one kernel
//! params = { cotangent = 1 }  # the kernel's non-ABI arguments by name
//! normals = false             # recompute vertex normals after it
//! field_range = [0.0, 2.0]    # the colour map's range, or "auto" (each frame's min..max)
//! max_ms = 1000.0             # a slower launch stops the kernel
//! timeout_s = 11.0            # a frame still running then ends the run (10 × max_ms + 1 s)
//! ```
//!
//! Every value is checked by [`setup`] before anything is loaded: NaN and ±inf nowhere;
//! distances within [`MIN_DISTANCE`]…[`MAX_DISTANCE`]; light quantities 0…[`MAX_RADIANCE`];
//! material values and albedo 0…1; `fov_deg` 0.001…179.999; perspective far/near ≤
//! [`MAX_DEPTH_RATIO`]. An error names the table or actor, the field, the value, the allowed
//! range and a fix; a second camera (only the first renders) is a warning.

use std::collections::HashMap;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use anyhow::{anyhow, bail, Context};
use glam::{DMat4, DQuat, DVec3, EulerRot, Vec3};
use serde::Deserialize;

use super::actor::{Actor, Transform};
use super::components::{Camera, ComputeRequest, Light, MeshRenderer, MeshSource, OrbitController};
use super::scene::Scene;
use crate::compute::user::{FieldRange, ParamValue, UserKernelSpec};
use crate::mesh::{generate, Mesh};
use crate::params::num;
use crate::render::material::{MaterialConstants, MaterialMaps};
use crate::render::{
    DiffuseModel, Environment, EnvironmentSettings, EquirectImage, GpuMesh, Material,
    MetallicBlend, PostSettings, Projection, RenderSettings,
};

/// The default scene, embedded so `pbrcl render` needs no files.
pub const DEFAULT_SCENE: &str = include_str!("../../assets/scenes/default.toml");
/// The material chart (metallic × roughness spheres).
pub const MATERIAL_GRID_SCENE: &str = include_str!("../../assets/scenes/material_grid.toml");
/// The Stanford bunny (npm `bunny@1.0.1`), for `embedded:bunny`.
const BUNNY_OBJ: &[u8] = include_bytes!("../../assets/bunny.obj");

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneDef {
    #[serde(default)]
    pub settings: SettingsDef,
    pub environment: Option<EnvironmentDef>,
    #[serde(default)]
    pub post: PostDef,
    #[serde(default)]
    pub actor: Vec<ActorDef>,
    /// `[[gltf]]`: a glTF file's default scene as actors (src/engine/gltf_scene.rs).
    #[serde(default)]
    pub gltf: Vec<super::gltf_scene::GltfDef>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentDef {
    pub path: String,
    pub intensity: Option<f32>,
    pub skybox: Option<bool>,
    pub energy_compensation: Option<bool>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PostDef {
    pub bloom: Option<bool>,
    pub bloom_strength: Option<f32>,
    pub white_balance_k: Option<f32>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SettingsDef {
    pub exposure: Option<f32>,
    pub background: Option<[f32; 3]>,
    pub ambient_sky: Option<[f32; 3]>,
    pub ambient_ground: Option<[f32; 3]>,
    pub energy_compensation: Option<bool>,
    pub metallic_blend: Option<String>,
    pub diffuse: Option<String>,
    /// Shadow maps' texels a side and the ground (src/render/shadow/settings.rs).
    pub shadow_resolution: Option<i64>,
    pub ground: Option<String>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActorDef {
    pub name: Option<String>,
    pub position: Option<[f64; 3]>,
    pub rotation_deg: Option<[f64; 3]>,
    pub look_at: Option<[f64; 3]>,
    pub scale: Option<ScaleDef>,
    pub camera: Option<CameraDef>,
    pub orbit: Option<OrbitDef>,
    pub light: Option<LightDef>,
    pub mesh: Option<MeshDef>,
    pub material: Option<MaterialDef>,
    /// `[[actor.compute]]`: user kernels on this actor's mesh, in order.
    #[serde(default)]
    pub compute: Vec<ComputeDef>,
    #[serde(default)]
    pub children: Vec<ActorDef>,
}

/// One `[[actor.compute]]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComputeDef {
    pub kernel: String,
    pub entry: Option<String>,
    #[serde(default)]
    pub params: toml::Table,
    #[serde(default)]
    pub normals: bool,
    pub field_range: Option<toml::Value>,
    pub max_ms: Option<f64>,
    /// `--kernel-timeout` for this kernel; a command line's wins.
    pub timeout_s: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum ScaleDef {
    Uniform(f64),
    Axes([f64; 3]),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDef {
    #[serde(default = "perspective")]
    pub projection: String,
    pub fov_deg: Option<f64>,
    pub height: Option<f64>,
    pub near: Option<f64>,
    pub far: Option<f64>,
    pub exposure: Option<f32>,
}

fn perspective() -> String {
    "perspective".into()
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrbitDef {
    pub target: Option<[f64; 3]>,
    pub yaw_speed_deg: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightDef {
    pub kind: String,
    pub color: Option<[f32; 3]>,
    pub intensity: Option<f32>,
    /// Spot lights: the cone's half-angles in degrees (default 0 and 45, as glTF's).
    pub inner_deg: Option<f32>,
    pub outer_deg: Option<f32>,
    /// Casts shadows (default false).
    pub shadows: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshDef {
    pub path: String,
    /// Centre the mesh on its actor and scale it to this bounding-box diagonal.
    pub fit: Option<f64>,
    /// A glTF file's mesh by name or index, drawn with the file's own materials.
    pub mesh: Option<super::gltf_scene::MeshSelector>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialDef {
    pub albedo: Option<[f32; 3]>,
    pub metallic: Option<f32>,
    pub roughness: Option<f32>,
    pub ao: Option<f32>,
    pub albedo_map: Option<String>,
    pub metallic_map: Option<String>,
    pub roughness_map: Option<String>,
    pub ao_map: Option<String>,
    pub normal_map: Option<String>,
}

/// Parses scene TOML; `origin` names it in messages.
pub fn parse(text: &str, origin: &str) -> anyhow::Result<SceneDef> {
    // The parser quotes the offending line: a 2.8 MB line is cut, escapes are shown escaped.
    toml::from_str(text).map_err(|e| {
        anyhow!(
            "{origin}: {}",
            crate::params::cut_lines(&e.to_string(), 200)
        )
    })
}

/// Reads and builds a scene file; relative paths inside resolve against its folder.
pub fn load_file(gl: &glow::Context, path: &Path) -> anyhow::Result<Scene> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the scene", path.display()))?;
    let def = parse(&text, &path.display().to_string())?;
    build(gl, &def, path.parent().unwrap_or(Path::new(".")))
        .with_context(|| path.display().to_string())
}

/// The embedded default scene.
pub fn default_scene(gl: &glow::Context) -> anyhow::Result<Scene> {
    build(
        gl,
        &parse(DEFAULT_SCENE, "embedded default scene")?,
        Path::new("."),
    )
}

/// The embedded material grid.
pub fn material_grid(gl: &glow::Context) -> anyhow::Result<Scene> {
    build(
        gl,
        &parse(MATERIAL_GRID_SCENE, "embedded material grid")?,
        Path::new("."),
    )
}

/// A scene for one mesh file: the mesh fitted to a 2-unit diagonal, its MTL material if any,
/// the default scene's camera and lights.
pub fn scene_for_mesh(gl: &glow::Context, mesh_path: &Path) -> anyhow::Result<Scene> {
    let mut def = parse(DEFAULT_SCENE, "embedded default scene")?;
    let mesh = Mesh::load(mesh_path)?;
    let mut warnings = Vec::new();
    let mut material = MaterialDef::default();
    if let Some(m) = &mesh.material {
        // An MTL is another program's file: out-of-range values are clamped with a warning
        // (a scene file's own values are refused instead).
        let mut unit = |what: &str, v: f32| -> Option<f32> {
            let c = if v.is_finite() {
                v.clamp(0.0, 1.0)
            } else {
                f32::NAN
            };
            if c != v {
                warnings.push(format!(
                    "{}: MTL {what} {v} is outside 0–1; using {}",
                    mesh_path.display(),
                    if c.is_nan() {
                        "the default".to_string()
                    } else {
                        c.to_string()
                    }
                ));
            }
            (!c.is_nan()).then_some(c)
        };
        material.albedo = m
            .diffuse
            .and_then(|[r, g, b]| Some([unit("Kd", r)?, unit("Kd", g)?, unit("Kd", b)?]));
        material.metallic = m.metallic.and_then(|v| unit("Pm", v));
        material.roughness = m.roughness.and_then(|v| unit("Pr", v));
        let s = |p: &Option<PathBuf>| p.as_ref().map(|p| p.display().to_string());
        material.albedo_map = s(&m.diffuse_texture);
        material.metallic_map = s(&m.metallic_texture);
        material.roughness_map = s(&m.roughness_texture);
        material.normal_map = s(&m.normal_texture);
    }
    for a in &mut def.actor {
        if let Some(md) = &mut a.mesh {
            md.path = mesh_path.display().to_string();
            // Named after the file, so logs and the title say which mesh this is.
            if let Some(stem) = mesh_path.file_name() {
                a.name = Some(stem.to_string_lossy().into_owned());
            }
            a.material = Some(std::mem::take(&mut material));
            break;
        }
    }
    let mut cache = Loader::new(gl, Path::new("."));
    cache
        .meshes
        .insert(mesh_path.display().to_string(), Rc::new(upload(gl, &mesh)?));
    let mut scene = cache.build(&def)?;
    scene.warnings.splice(0..0, warnings);
    Ok(scene)
}

/// Builds a parsed scene; paths resolve against `base`.
pub fn build(gl: &glow::Context, def: &SceneDef, base: &Path) -> anyhow::Result<Scene> {
    Loader::new(gl, base).build(def)
}

/// The largest distance (world units) a scene may name: positions, targets, camera planes,
/// heights and fit sizes. Beyond it float32 view-space coordinates lose the scene.
pub const MAX_DISTANCE: f64 = 1e9;
/// The largest light quantity (intensity, colour component, exposure, ambient): radiance ×
/// exposure must stay far from float32's 3.4e38 in the shader.
pub const MAX_RADIANCE: f64 = 1e6;
/// The smallest distance: near planes, heights and fit sizes below it reach float32's
/// denormals in the projection and model matrices.
pub const MIN_DISTANCE: f64 = 1e-9;
/// The largest entry an actor's world matrix (its parents' transforms times its own) may
/// have: float32 holds it with room for the view and projection products.
pub const MAX_WORLD: f64 = 1e12;
/// The largest far/near ratio of a perspective camera: a 24-bit depth buffer resolves depth
/// ~ near·2²⁴, so beyond 10⁶ distant surfaces z-fight.
pub const MAX_DEPTH_RATIO: f64 = 1e6;

/// Everything a scene file sets that needs no GL, validated: what [`build`] uses, and what
/// a test can check for finiteness without rendering.
#[derive(Debug)]
pub struct SceneSetup {
    pub settings: RenderSettings,
    pub post: PostSettings,
    pub environment: Option<EnvironmentSettings>,
    pub actors: Vec<ActorSetup>,
    /// Legal but suspicious (a second camera, rotation_deg next to look_at, …).
    pub warnings: Vec<String>,
}

/// One actor of a [`SceneSetup`].
#[derive(Debug)]
pub struct ActorSetup {
    pub name: String,
    pub transform: Transform,
    pub camera: Option<Camera>,
    pub orbit: Option<OrbitController>,
    pub light: Option<Light>,
    /// `mesh.fit`, when the actor has a mesh.
    pub fit: Option<Option<f64>>,
    pub material: Option<MaterialConstants>,
    /// User kernels (paths as written; the loader resolves them against the scene).
    pub compute: Vec<UserKernelSpec>,
    /// The colour map's range for this actor's field.
    pub field_range: FieldRange,
    pub children: Vec<ActorSetup>,
}

/// A rejected value: where, which field, the value, the allowed range, and the fix.
fn bad(at: &str, field: &str, value: &str, allowed: &str, fix: &str) -> anyhow::Error {
    anyhow!("{at} {field} = {value}: allowed {allowed}\n  fix: {fix}")
}

/// `v` if finite and within `[lo, hi]` (`lo` excluded when `lo_open`), else an error naming it.
fn in_range(
    at: &str,
    field: &str,
    v: f64,
    (lo, lo_open): (f64, bool),
    hi: f64,
    fix: &str,
) -> anyhow::Result<f64> {
    let ok = v.is_finite() && (if lo_open { v > lo } else { v >= lo }) && v <= hi;
    if ok {
        return Ok(v);
    }
    let op = if lo_open { "<" } else { "≤" };
    Err(bad(
        at,
        field,
        &num(v),
        &format!(
            "a finite number with {} {op} {field} ≤ {}",
            num(lo),
            num(hi)
        ),
        fix,
    ))
}

/// Each component of a 3-vector within `[lo, hi]` (finite).
fn vec3_in(
    at: &str,
    field: &str,
    v: [f64; 3],
    lo: f64,
    hi: f64,
    fix: &str,
) -> anyhow::Result<[f64; 3]> {
    if v.iter().all(|x| x.is_finite() && (lo..=hi).contains(x)) {
        return Ok(v);
    }
    Err(bad(
        at,
        field,
        &format!("[{}, {}, {}]", num(v[0]), num(v[1]), num(v[2])),
        &format!("three finite numbers from {} to {} each", num(lo), num(hi)),
        fix,
    ))
}

/// A float32 from the file as the float64 it was written as (0.1, not 0.10000000149011612),
/// so messages quote the user's number.
fn f32_num(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

fn f32x3(v: [f32; 3]) -> [f64; 3] {
    v.map(f32_num)
}

fn colour(at: &str, field: &str, v: [f32; 3], hi: f64) -> anyhow::Result<Vec3> {
    let fix = if hi <= 1.0 {
        "give linear values from 0 to 1 (divide 8-bit values by 255), e.g. [0.8, 0.5, 0.3]"
    } else {
        "give linear RGB ≥ 0, e.g. [1.0, 0.95, 0.9]"
    };
    vec3_in(at, field, f32x3(v), 0.0, hi, fix)?;
    Ok(Vec3::from(v))
}

fn position(at: &str, field: &str, v: [f64; 3]) -> anyhow::Result<DVec3> {
    let m = MAX_DISTANCE;
    vec3_in(
        at,
        field,
        v,
        -m,
        m,
        "give world coordinates within ±1e9, e.g. [0.0, 0.5, 4.0]",
    )
    .map(DVec3::from)
}

/// Validates every value of `def` and derives the GL-free part of the scene; errors name the
/// table or actor, the field, the value and the allowed range.
pub fn setup(def: &SceneDef) -> anyhow::Result<SceneSetup> {
    let d = RenderSettings::default();
    let s = &def.settings;
    let radiance = |field: &str, v: Option<[f32; 3]>, default: Vec3| match v {
        Some(v) => colour("[settings]", field, v, MAX_RADIANCE),
        None => Ok(default),
    };
    let settings = RenderSettings {
        exposure: match s.exposure {
            Some(e) => in_range(
                "[settings]",
                "exposure",
                f32_num(e),
                (0.0, true),
                MAX_RADIANCE,
                "give a linear scale > 0, e.g. exposure = 1.0",
            )? as f32,
            None => d.exposure,
        },
        background: radiance("background", s.background, d.background)?,
        ambient_sky: radiance("ambient_sky", s.ambient_sky, d.ambient_sky)?,
        ambient_ground: radiance("ambient_ground", s.ambient_ground, d.ambient_ground)?,
        up: d.up,
        energy_compensation: match (
            s.energy_compensation,
            def.environment.as_ref().and_then(|e| e.energy_compensation),
        ) {
            (Some(a), Some(b)) if a != b => bail!(
                "[settings] energy_compensation = {a} and [environment] energy_compensation = {b} disagree\n  fix: give it once, in [settings] (it applies to the direct lights and the environment alike)"
            ),
            (a, b) => a.or(b).unwrap_or(d.energy_compensation),
        },
        metallic_blend: match s.metallic_blend.as_deref() {
            None => d.metallic_blend,
            Some("thesis") => MetallicBlend::Thesis,
            Some("gltf") => MetallicBlend::Gltf,
            Some(v) => {
                return Err(bad(
                    "[settings]",
                    "metallic_blend",
                    &format!("{v:?}"),
                    "\"thesis\" or \"gltf\"",
                    "use metallic_blend = \"thesis\" (the default) or \"gltf\"",
                ))
            }
        },
        diffuse: match s.diffuse.as_deref() {
            None => d.diffuse,
            Some("lambert") => DiffuseModel::Lambert,
            Some("burley") => DiffuseModel::Burley,
            Some(v) => {
                return Err(bad(
                    "[settings]",
                    "diffuse",
                    &format!("{v:?}"),
                    "\"lambert\" or \"burley\"",
                    "use diffuse = \"lambert\" (the default) or \"burley\"",
                ))
            }
        },
        shadow: crate::render::shadow::settings::parse(s.shadow_resolution, s.ground.as_deref())?,
    };
    let environment = match &def.environment {
        None => None,
        Some(e) => {
            let d = EnvironmentSettings::default();
            let intensity = match e.intensity {
                Some(i) => in_range(
                    "[environment]",
                    "intensity",
                    f32_num(i),
                    (0.0, false),
                    MAX_RADIANCE,
                    "use a finite number ≥ 0 (1.0 = the map as stored)",
                )? as f32,
                None => d.intensity,
            };
            Some(EnvironmentSettings {
                intensity,
                skybox: e.skybox.unwrap_or(d.skybox),
                energy_compensation: settings.energy_compensation,
            })
        }
    };
    let p = &def.post;
    let dp = PostSettings::default();
    let post = PostSettings {
        bloom: p.bloom.unwrap_or(dp.bloom),
        bloom_strength: match p.bloom_strength {
            Some(b) => in_range(
                "[post]",
                "bloom_strength",
                f32_num(b),
                (0.0, false),
                1.0,
                "use a share between 0 and 1, e.g. bloom_strength = 0.04",
            )? as f32,
            None => dp.bloom_strength,
        },
        white_balance_k: match p.white_balance_k {
            Some(t) => Some(in_range(
                "[post]",
                "white_balance_k",
                f32_num(t),
                (1000.0, false),
                40_000.0,
                "use a colour temperature in kelvin, e.g. white_balance_k = 6504.0 (D65)",
            )? as f32),
            None => None,
        },
    };
    let mut walk = Walk::default();
    let mut actors = Vec::with_capacity(def.actor.len());
    for (i, a) in def.actor.iter().enumerate() {
        actors.push(walk.actor(a, &format!("actor[{i}]"), DMat4::IDENTITY)?);
    }
    Ok(SceneSetup {
        settings,
        post,
        environment,
        actors,
        warnings: walk.warnings,
    })
}

/// The actor tree walk of [`setup`]: remembers the first camera (the one that renders).
#[derive(Default)]
struct Walk {
    first_camera: Option<String>,
    warnings: Vec<String>,
}

impl Walk {
    fn actor(&mut self, a: &ActorDef, index: &str, parent: DMat4) -> anyhow::Result<ActorSetup> {
        // Control characters (a terminal escape, a newline) are shown escaped, never obeyed.
        let shown = a.name.as_deref().map(crate::params::printable);
        let name = shown.clone().unwrap_or_else(|| index.to_string());
        let at = match &shown {
            Some(n) => format!("{index} \"{n}\":"),
            None => format!("{index}:"),
        };
        let at = at.as_str();
        let position = position(at, "position", a.position.unwrap_or([0.0; 3]))?;
        let mut t = Transform {
            translation: position,
            ..Default::default()
        };
        if let Some(r) = a.rotation_deg {
            let [x, y, z] = vec3_in(
                at,
                "rotation_deg",
                r,
                -1e6,
                1e6,
                "give angles in degrees, e.g. [-35.0, 40.0, 0.0]",
            )?;
            t.rotation = DQuat::from_euler(
                EulerRot::ZYX,
                z.to_radians(),
                y.to_radians(),
                x.to_radians(),
            );
        }
        if let Some(target) = a.look_at {
            let target = self::position(at, "look_at", target)?;
            if (target - position).length() < 1e-9 * (1.0 + position.length()) {
                return Err(bad(
                    at,
                    "look_at",
                    &format!("[{}, {}, {}]", num(target.x), num(target.y), num(target.z)),
                    "a point other than position",
                    "move look_at or position apart, or give rotation_deg instead",
                ));
            }
            if a.rotation_deg.is_some() {
                self.warnings.push(format!(
                    "{at} rotation_deg is ignored: look_at sets the rotation"
                ));
            }
            let up = if (target - position).normalize().cross(DVec3::Y).length() < 1e-6 {
                DVec3::Z
            } else {
                DVec3::Y
            };
            t = Transform::looking_at(position, target, up);
        }
        let scale_fix = "give a scale with 1e-9 ≤ |scale| ≤ 1e9 (negative mirrors), e.g. 1.0";
        let scale_ok = |s: f64| s.is_finite() && (1e-9..=1e9).contains(&s.abs());
        t.scale = match a.scale {
            None => DVec3::ONE,
            Some(ScaleDef::Uniform(s)) if scale_ok(s) => DVec3::splat(s),
            Some(ScaleDef::Axes(s)) if s.iter().all(|&x| scale_ok(x)) => DVec3::from(s),
            Some(ScaleDef::Uniform(s)) => {
                return Err(bad(at, "scale", &num(s), "1e-9 ≤ |scale| ≤ 1e9", scale_fix))
            }
            Some(ScaleDef::Axes(s)) => {
                return Err(bad(
                    at,
                    "scale",
                    &format!("[{}, {}, {}]", num(s[0]), num(s[1]), num(s[2])),
                    "1e-9 ≤ |scale| ≤ 1e9 on each axis",
                    scale_fix,
                ))
            }
        };
        let world = parent * t.matrix();
        let largest = world
            .to_cols_array()
            .iter()
            .fold(0.0f64, |m, x| m.max(x.abs()));
        if largest > MAX_WORLD || !largest.is_finite() {
            return Err(bad(
                at,
                "world transform",
                &format!("an entry of {}", num(largest)),
                &format!(
                    "entries up to {} (its parents' scale and position times its own)",
                    num(MAX_WORLD)
                ),
                "smaller scales or positions along this actor's chain of parents",
            ));
        }
        let camera = match &a.camera {
            Some(c) => {
                match &self.first_camera {
                    None => self.first_camera = Some(name.clone()),
                    Some(first) => self.warnings.push(format!(
                        "{at} a second camera: only the first one (\"{first}\") renders"
                    )),
                }
                Some(camera(c, at)?)
            }
            None => None,
        };
        let orbit = match &a.orbit {
            Some(o) => {
                let target = self::position(at, "orbit.target", o.target.unwrap_or([0.0; 3]))?;
                let yaw_speed = in_range(
                    at,
                    "orbit.yaw_speed_deg",
                    o.yaw_speed_deg.unwrap_or(0.0),
                    (-1e6, false),
                    1e6,
                    "give degrees per second, e.g. 10.0",
                )?;
                let d = position - target;
                let distance = d.length().max(1e-6);
                Some(OrbitController {
                    target,
                    distance,
                    yaw: d.x.atan2(d.z),
                    pitch: (d.y / distance).clamp(-1.0, 1.0).asin(),
                    yaw_speed: yaw_speed.to_radians(),
                })
            }
            None => None,
        };
        let light = match &a.light {
            Some(l) => {
                let color = colour(at, "light.color", l.color.unwrap_or([1.0; 3]), MAX_RADIANCE)?;
                let intensity = in_range(
                    at,
                    "light.intensity",
                    f32_num(l.intensity.unwrap_or(1.0)),
                    (0.0, false),
                    MAX_RADIANCE,
                    "give a finite intensity ≥ 0, e.g. intensity = 3.0",
                )? as f32;
                Some(match l.kind.as_str() {
                    "directional" => Light::directional(color, intensity),
                    "point" => Light::point(color, intensity),
                    "spot" => {
                        let deg = |field: &str, v: Option<f32>, d: f64| {
                            in_range(
                                at,
                                field,
                                v.map_or(d, f32_num),
                                (0.0, false),
                                90.0,
                                "give degrees, 0 ≤ inner_deg < outer_deg ≤ 90",
                            )
                        };
                        let inner = deg("light.inner_deg", l.inner_deg, 0.0)?;
                        let outer = deg("light.outer_deg", l.outer_deg, 45.0)?;
                        if inner >= outer {
                            return Err(bad(
                                at,
                                "light.inner_deg",
                                &num(inner),
                                "less than outer_deg",
                                "e.g. inner_deg = 20.0, outer_deg = 30.0",
                            ));
                        }
                        Light::spot(
                            color,
                            intensity,
                            inner.to_radians() as f32,
                            outer.to_radians() as f32,
                        )
                    }
                    k => {
                        return Err(bad(
                            at,
                            "light.kind",
                            &format!("\"{k}\""),
                            "\"directional\", \"point\" or \"spot\"",
                            "kind = \"directional\"",
                        ))
                    }
                })
            }
            None => None,
        };
        let light = crate::render::shadow::settings::light(
            at,
            light,
            a.light.as_ref().and_then(|l| l.shadows),
        )?;
        let fit = match &a.mesh {
            Some(m) => Some(match m.fit {
                Some(f) => Some(in_range(
                    at,
                    "mesh.fit",
                    f,
                    (MIN_DISTANCE, false),
                    MAX_DISTANCE,
                    "give the bounding-box diagonal in world units, e.g. fit = 2.0",
                )?),
                None => None,
            }),
            None => None,
        };
        let material = match (&a.material, &a.mesh) {
            (Some(_), None) => {
                return Err(anyhow!(
                    "{at} a material without a mesh\n  fix: add mesh = {{ path = … }} or drop the material"
                ))
            }
            (m, Some(_)) => Some(material_constants(m.as_ref(), at)?),
            (None, None) => None,
        };
        if !a.compute.is_empty() && a.mesh.is_none() {
            return Err(anyhow!(
                "{at} [[actor.compute]] without a mesh: a kernel runs on its actor's mesh\n  fix: add mesh = {{ path = … }} to this actor, or move the table under a mesh actor"
            ));
        }
        let mut compute = Vec::with_capacity(a.compute.len());
        let mut field_range = FieldRange::Auto;
        for (k, c) in a.compute.iter().enumerate() {
            let (spec, range) = compute_spec(c, &format!("{at} compute[{k}]"))?;
            compute.push(spec);
            if let Some(r) = range {
                field_range = r;
            }
        }
        let mut children = Vec::with_capacity(a.children.len());
        for (i, c) in a.children.iter().enumerate() {
            children.push(self.actor(c, &format!("{index}.children[{i}]"), world)?);
        }
        Ok(ActorSetup {
            name,
            transform: t,
            camera,
            orbit,
            light,
            fit,
            material,
            compute,
            field_range,
            children,
        })
    }
}

/// Validates one `[[actor.compute]]` table: the spec (path as written) and the range it
/// names, if any.
fn compute_spec(c: &ComputeDef, at: &str) -> anyhow::Result<(UserKernelSpec, Option<FieldRange>)> {
    if c.kernel.trim().is_empty() {
        return Err(bad(
            at,
            "kernel",
            "\"\"",
            "a path to an OpenCL C file",
            "kernel = \"kernels/examples/mean_curvature.cl\"",
        ));
    }
    let ident = |s: &str| {
        !s.is_empty()
            && !s.starts_with(|c: char| c.is_ascii_digit())
            && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    };
    if let Some(e) = &c.entry {
        if !ident(e) {
            return Err(bad(
                at,
                "entry",
                &format!("\"{e}\""),
                "a C identifier (letters, digits, _)",
                "entry = \"mean_curvature\", the name after __kernel void",
            ));
        }
    }
    let mut params = std::collections::BTreeMap::new();
    for (name, v) in &c.params {
        let field = format!("params.{name}");
        if !ident(name) {
            return Err(bad(
                at,
                &field,
                &v.to_string(),
                "a parameter named like a C identifier",
                "name it as the kernel's argument is named",
            ));
        }
        let number = |x: &toml::Value| match x {
            toml::Value::Integer(i) => Some(*i as f64),
            toml::Value::Float(f) => Some(*f),
            _ => None,
        };
        let value = match v {
            toml::Value::Integer(i) => ParamValue::Int(*i),
            toml::Value::Float(f) if f.is_finite() => ParamValue::Float(*f),
            toml::Value::Boolean(b) => ParamValue::Int(*b as i64),
            toml::Value::Array(a)
                if (1..=4).contains(&a.len())
                    && a.iter().all(|x| number(x).is_some_and(f64::is_finite)) =>
            {
                ParamValue::Vector(a.iter().filter_map(number).collect())
            }
            other => {
                return Err(bad(
                    at,
                    &field,
                    &other.to_string(),
                    "a finite number, a boolean, or 1 to 4 finite numbers",
                    "e.g. params = { amplitude = 0.05, seed = 0, axis = [0.0, 1.0, 0.0] }",
                ))
            }
        };
        params.insert(name.clone(), value);
    }
    let max_ms = match c.max_ms {
        Some(m) => in_range(
            at,
            "max_ms",
            m,
            (0.0, true),
            600_000.0,
            "give milliseconds a launch may take, e.g. max_ms = 1000.0",
        )?,
        None => crate::compute::user::DEFAULT_MAX_MS,
    };
    let timeout_s = match c.timeout_s {
        Some(t) => Some(in_range(
            at,
            "timeout_s",
            t,
            (0.0, true),
            crate::compute::user::MAX_TIMEOUT_S,
            "give the seconds a frame may run before the run ends, e.g. timeout_s = 5.0",
        )?),
        None => None,
    };
    let range = match &c.field_range {
        None => None,
        Some(toml::Value::String(s)) if s == "auto" => Some(FieldRange::Auto),
        Some(toml::Value::Array(a)) if a.len() == 2 => {
            let f = |x: &toml::Value| match x {
                toml::Value::Integer(i) => Some(*i as f64),
                toml::Value::Float(f) => Some(*f),
                _ => None,
            };
            match (f(&a[0]), f(&a[1])) {
                (Some(lo), Some(hi))
                    if lo.is_finite()
                        && hi.is_finite()
                        && lo < hi
                        && lo.abs() < 1e30
                        && hi.abs() < 1e30 =>
                {
                    Some(FieldRange::Fixed(lo as f32, hi as f32))
                }
                _ => {
                    return Err(bad(
                        at,
                        "field_range",
                        &c.field_range
                            .as_ref()
                            .map(|v| v.to_string())
                            .unwrap_or_default(),
                        "[lo, hi] with finite lo < hi (|x| < 1e30), or \"auto\"",
                        "field_range = [0.0, 1.0]",
                    ))
                }
            }
        }
        Some(other) => {
            return Err(bad(
                at,
                "field_range",
                &other.to_string(),
                "[lo, hi] or \"auto\"",
                "field_range = [0.0, 1.0], or leave it out for auto",
            ))
        }
    };
    Ok((
        UserKernelSpec {
            path: PathBuf::from(&c.kernel),
            entry: c.entry.clone(),
            params,
            normals_after: c.normals,
            max_ms,
            timeout_s,
        },
        range,
    ))
}

fn material_constants(m: Option<&MaterialDef>, at: &str) -> anyhow::Result<MaterialConstants> {
    let d = MaterialConstants::default();
    let Some(m) = m else {
        return Ok(d);
    };
    let unit = |field: &str, v: Option<f32>, default: f32| -> anyhow::Result<f32> {
        match v {
            Some(v) => Ok(in_range(
                at,
                field,
                f32_num(v),
                (0.0, false),
                1.0,
                "give a value from 0 to 1",
            )? as f32),
            None => Ok(default),
        }
    };
    Ok(MaterialConstants {
        albedo: match m.albedo {
            Some(a) => colour(at, "material.albedo", a, 1.0)?,
            None => d.albedo,
        },
        metallic: unit("material.metallic", m.metallic, d.metallic)?,
        roughness: unit("material.roughness", m.roughness, d.roughness)?,
        ao: unit("material.ao", m.ao, d.ao)?,
    })
}

struct Loader<'a> {
    gl: &'a glow::Context,
    base: PathBuf,
    meshes: HashMap<String, Rc<GpuMesh>>,
    warnings: Vec<String>,
}

impl<'a> Loader<'a> {
    fn new(gl: &'a glow::Context, base: &Path) -> Loader<'a> {
        Loader {
            gl,
            base: base.to_path_buf(),
            meshes: HashMap::new(),
            warnings: Vec::new(),
        }
    }

    fn build(mut self, def: &SceneDef) -> anyhow::Result<Scene> {
        // Every value is checked before anything is loaded or allocated.
        let setup = setup(def)?;
        self.warnings.extend(setup.warnings);
        let mut root = Actor::new("scene");
        for (a, s) in def.actor.iter().zip(setup.actors) {
            root.children.push(self.actor(a, s)?);
        }
        for g in &def.gltf {
            let g = super::gltf_scene::entry(self.gl, g, &self.base)?;
            self.warnings.extend(g.warnings);
            root.children.push(g.root);
        }
        let mut scene = Scene::new(root, setup.settings);
        // Only a scene that names an environment allocates any IBL object.
        if let (Some(e), Some(settings)) = (&def.environment, setup.environment) {
            scene.environment = Some(Rc::new(self.environment(e, settings)?));
        }
        scene.post = setup.post;
        scene.ground = crate::render::shadow::Ground::new(self.gl, setup.settings.shadow.ground)?;
        scene.warnings = self.warnings;
        Ok(scene)
    }

    fn actor(&mut self, a: &ActorDef, s: ActorSetup) -> anyhow::Result<Actor> {
        let mut actor = Actor::new(s.name.clone());
        actor.transform = s.transform;
        if let Some(c) = s.camera {
            actor.components.push(Box::new(c));
        }
        if let Some(o) = s.orbit {
            actor.components.push(Box::new(o));
        }
        if let Some(l) = s.light {
            actor.components.push(Box::new(l));
        }
        if let (Some(m), Some(which)) = (&a.mesh, a.mesh.as_ref().and_then(|m| m.mesh.as_ref())) {
            let (path, kernels) = (self.resolve(&m.path), !s.compute.is_empty());
            let g = super::gltf_scene::mesh_entry(self.gl, &path, which, m.fit, kernels)
                .with_context(|| format!("{}: mesh {}", s.name, m.path))?;
            if a.material.is_some() {
                self.warnings.push(format!(
                    "{}: a glTF mesh is drawn with the file's materials; the material table is not used",
                    s.name
                ));
            }
            self.warnings.extend(g.warnings);
            actor.children.push(g.root);
        } else if let (Some(m), Some(fit)) = (&a.mesh, s.fit) {
            let mesh = self
                .mesh(&m.path)
                .with_context(|| format!("{}: mesh {}", s.name, m.path))?;
            let constants = s.material.unwrap_or_default();
            let material = Rc::new(self.material(constants, a.material.as_ref()));
            let renderer = match fit {
                Some(size) => MeshRenderer::fitted(mesh, material, size),
                None => MeshRenderer::new(mesh, material),
            };
            actor.components.push(Box::new(renderer));
            actor.components.push(Box::new(MeshSource {
                path: m.path.clone(),
                base: self.base.clone(),
            }));
            if !s.compute.is_empty() {
                let specs = s
                    .compute
                    .iter()
                    .map(|spec| UserKernelSpec {
                        path: self.resolve(&spec.path.display().to_string()),
                        ..spec.clone()
                    })
                    .collect();
                actor.components.push(Box::new(ComputeRequest {
                    specs,
                    field_range: s.field_range,
                }));
            }
        }
        for (c, cs) in a.children.iter().zip(s.children) {
            actor.children.push(self.actor(c, cs)?);
        }
        Ok(actor)
    }

    fn environment(
        &self,
        e: &EnvironmentDef,
        settings: EnvironmentSettings,
    ) -> anyhow::Result<Environment> {
        let env = match e.path.as_str() {
            "builtin:uniform" => {
                Environment::new(self.gl, &EquirectImage::uniform([1.0; 3]), settings)
            }
            p if p.starts_with("builtin:") => {
                bail!("[environment] unknown built-in \"{p}\": use builtin:uniform or a file")
            }
            p => Environment::load(self.gl, &self.resolve(p), settings),
        };
        env.with_context(|| {
            format!(
                "[environment] path = \"{}\": give an equirectangular Radiance .hdr file \
                 (relative to the scene file) or builtin:uniform",
                e.path
            )
        })
    }

    fn resolve(&self, p: &str) -> PathBuf {
        resolve(&self.base, p)
    }

    fn mesh(&mut self, path: &str) -> anyhow::Result<Rc<GpuMesh>> {
        if let Some(m) = self.meshes.get(path) {
            return Ok(m.clone());
        }
        let mesh = read_mesh(path, &self.base)?;
        let gpu = Rc::new(upload(self.gl, &mesh)?);
        self.meshes.insert(path.to_string(), gpu.clone());
        Ok(gpu)
    }

    fn material(&mut self, constants: MaterialConstants, m: Option<&MaterialDef>) -> Material {
        let Some(m) = m else {
            return Material::constant(constants);
        };
        let r = |p: &Option<String>| p.as_deref().map(|p| self.resolve(p));
        let maps = MaterialMaps {
            albedo: r(&m.albedo_map),
            metallic: r(&m.metallic_map),
            roughness: r(&m.roughness_map),
            ao: r(&m.ao_map),
            normal: r(&m.normal_map),
        };
        Material::load(self.gl, constants, &maps, &mut self.warnings)
    }
}

/// A scene's `mesh.path`: a built-in name, or a file relative to `base` (the scene's folder).
/// No GL: `compute SCENE` and `--save-mesh` read the same mesh the renderer uploads.
pub fn read_mesh(path: &str, base: &Path) -> anyhow::Result<Mesh> {
    Ok(match path {
        "embedded:bunny" => crate::mesh::obj::parse(
            &mut BufReader::new(BUNNY_OBJ),
            Path::new("embedded:bunny.obj"),
            None,
        )?,
        "builtin:icosphere" => generate::icosphere(4, 1.0),
        "builtin:plane" => plane(),
        p if p.starts_with("builtin:") || p.starts_with("embedded:") => {
            bail!("unknown built-in mesh \"{p}\": use embedded:bunny, builtin:icosphere or builtin:plane")
        }
        p => Mesh::load(&resolve(base, p))?,
    })
}

/// `p` as written, or under `base` when relative.
fn resolve(base: &Path, p: &str) -> PathBuf {
    let p = Path::new(p);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    }
}

fn upload(gl: &glow::Context, mesh: &Mesh) -> anyhow::Result<GpuMesh> {
    if mesh.triangles.is_empty() {
        bail!("{}: no triangles to draw", mesh.source);
    }
    GpuMesh::upload(gl, mesh).map_err(|e| anyhow!("{}: uploading to the GPU: {e}", mesh.source))
}

/// The camera of `c`; `at` names the actor in messages.
fn camera(c: &CameraDef, at: &str) -> anyhow::Result<Camera> {
    let near = in_range(
        at,
        "camera.near",
        c.near.unwrap_or(0.05),
        (MIN_DISTANCE, false),
        MAX_DISTANCE,
        "give 0 < near < far, e.g. near = 0.1",
    )?;
    let far = in_range(
        at,
        "camera.far",
        c.far.unwrap_or(100.0),
        (near, true),
        MAX_DISTANCE,
        "give a far plane beyond near, e.g. far = 100.0",
    )?;
    let projection = match c.projection.as_str() {
        "perspective" => {
            if far / near > MAX_DEPTH_RATIO {
                return Err(bad(
                    at,
                    "camera.far / camera.near",
                    &format!("{} / {} = {}", num(far), num(near), num(far / near)),
                    &format!(
                        "at most {} (a 24-bit depth buffer cannot separate surfaces beyond it)",
                        num(MAX_DEPTH_RATIO)
                    ),
                    "raise near or lower far, e.g. near = 0.1, far = 100.0",
                ));
            }
            let fov = in_range(
                at,
                "camera.fov_deg",
                c.fov_deg.unwrap_or(45.0),
                (1e-3, false),
                179.999,
                "give the vertical field of view in degrees, e.g. fov_deg = 35.0",
            )?;
            Projection::Perspective {
                fov_y: fov.to_radians(),
                near,
                far,
            }
        }
        "orthographic" => Projection::Orthographic {
            height: in_range(
                at,
                "camera.height",
                c.height.unwrap_or(2.0),
                (MIN_DISTANCE, false),
                MAX_DISTANCE,
                "give the view's height in world units, e.g. height = 2.0",
            )?,
            near,
            far,
        },
        p => {
            return Err(bad(
                at,
                "camera.projection",
                &format!("\"{p}\""),
                "\"perspective\" or \"orthographic\"",
                "projection = \"perspective\"",
            ))
        }
    };
    let exposure = match c.exposure {
        Some(e) => in_range(
            at,
            "camera.exposure",
            f32_num(e),
            (0.0, true),
            MAX_RADIANCE,
            "give a linear scale > 0, e.g. exposure = 1.0",
        )? as f32,
        None => 1.0,
    };
    Ok(Camera {
        projection,
        exposure,
    })
}

/// A 2×2 square in the xz plane facing +y, UVs 0–1 (for textured materials).
pub fn plane() -> Mesh {
    Mesh {
        source: "builtin:plane".into(),
        positions: vec![
            [-1.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [1.0, 0.0, -1.0],
            [-1.0, 0.0, -1.0],
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        texcoords: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        triangle_texcoords: Some(vec![[0, 1, 2], [0, 2, 3]]),
        material: None,
        vertex_properties: Vec::new(),
    }
}
