//! Scenes as data: a small TOML format (actors, transforms, meshes, materials, lights,
//! cameras). Only what a scene names is loaded or allocated; a mesh named twice is loaded once.
//!
//! ```toml
//! [settings]                  # all optional
//! exposure = 1.0
//! background = [0.18, 0.19, 0.21]
//!
//! [environment]              # optional: image-based lighting from an equirectangular HDR
//! path = "studio.hdr"         # relative to the scene; "builtin:uniform" = radiance 1 everywhere
//! intensity = 1.0
//! skybox = true               # draw the map as the background
//! energy_compensation = false # Filament's multiple-scattering term on the IBL specular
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
//! rotation_deg = [-45.0, 30.0, 0.0]
//! ```

use std::collections::HashMap;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use anyhow::{anyhow, bail, Context};
use glam::{DQuat, DVec3, EulerRot, Vec3};
use serde::Deserialize;

use super::actor::{Actor, Transform};
use super::components::{Camera, Light, MeshRenderer, OrbitController};
use super::scene::Scene;
use crate::mesh::{generate, Mesh};
use crate::render::material::{MaterialConstants, MaterialMaps};
use crate::render::{
    Environment, EnvironmentSettings, EquirectImage, GpuMesh, Material, PostSettings, Projection,
    RenderSettings,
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
    #[serde(default)]
    pub children: Vec<ActorDef>,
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
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshDef {
    pub path: String,
    /// Centre the mesh on its actor and scale it to this bounding-box diagonal.
    pub fit: Option<f64>,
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
    toml::from_str(text).map_err(|e| anyhow!("{origin}: {e}"))
}

/// Reads and builds a scene file; relative paths inside resolve against its folder.
pub fn load_file(gl: &glow::Context, path: &Path) -> anyhow::Result<Scene> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the scene", path.display()))?;
    let def = parse(&text, &path.display().to_string())?;
    build(gl, &def, path.parent().unwrap_or(Path::new(".")))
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
    let mut material = MaterialDef::default();
    if let Some(m) = &mesh.material {
        material.albedo = m.diffuse;
        material.metallic = m.metallic;
        material.roughness = m.roughness;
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
    cache.build(&def)
}

/// Builds a parsed scene; paths resolve against `base`.
pub fn build(gl: &glow::Context, def: &SceneDef, base: &Path) -> anyhow::Result<Scene> {
    Loader::new(gl, base).build(def)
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
        let d = RenderSettings::default();
        let s = &def.settings;
        let settings = RenderSettings {
            exposure: s.exposure.unwrap_or(d.exposure),
            background: s.background.map(Vec3::from).unwrap_or(d.background),
            ambient_sky: s.ambient_sky.map(Vec3::from).unwrap_or(d.ambient_sky),
            ambient_ground: s.ambient_ground.map(Vec3::from).unwrap_or(d.ambient_ground),
            up: d.up,
        };
        let mut root = Actor::new("scene");
        for (i, a) in def.actor.iter().enumerate() {
            root.children.push(self.actor(a, &format!("actor[{i}]"))?);
        }
        let mut scene = Scene::new(root, settings);
        // Only a scene that names an environment allocates any IBL object.
        if let Some(e) = &def.environment {
            scene.environment = Some(Rc::new(self.environment(e)?));
        }
        let p = &def.post;
        let dp = PostSettings::default();
        scene.post = PostSettings {
            bloom: p.bloom.unwrap_or(dp.bloom),
            bloom_strength: p.bloom_strength.unwrap_or(dp.bloom_strength),
            white_balance_k: p.white_balance_k,
        };
        if !(0.0..=1.0).contains(&scene.post.bloom_strength) {
            bail!(
                "[post] bloom_strength = {}: use a share between 0 and 1 (e.g. 0.04)",
                scene.post.bloom_strength
            );
        }
        if let Some(t) = scene.post.white_balance_k {
            if !(1000.0..=40_000.0).contains(&t) {
                bail!(
                    "[post] white_balance_k = {t}: use a colour temperature in kelvin (1667–25000)"
                );
            }
        }
        scene.warnings = self.warnings;
        Ok(scene)
    }

    fn actor(&mut self, a: &ActorDef, at: &str) -> anyhow::Result<Actor> {
        let name = a.name.clone().unwrap_or_else(|| at.to_string());
        let mut actor = Actor::new(name.clone());
        let position = DVec3::from(a.position.unwrap_or([0.0; 3]));
        let mut t = Transform {
            translation: position,
            ..Default::default()
        };
        if let Some([x, y, z]) = a.rotation_deg {
            t.rotation = DQuat::from_euler(
                EulerRot::ZYX,
                z.to_radians(),
                y.to_radians(),
                x.to_radians(),
            );
        }
        if let Some(target) = a.look_at {
            let target = DVec3::from(target);
            if (target - position).length() < 1e-12 {
                bail!("{name}: look_at equals position");
            }
            let up = if (target - position).normalize().cross(DVec3::Y).length() < 1e-6 {
                DVec3::Z
            } else {
                DVec3::Y
            };
            t = Transform::looking_at(position, target, up);
        }
        t.scale = match a.scale {
            None => DVec3::ONE,
            Some(ScaleDef::Uniform(s)) => DVec3::splat(s),
            Some(ScaleDef::Axes(s)) => DVec3::from(s),
        };
        actor.transform = t;
        if let Some(c) = &a.camera {
            actor.components.push(Box::new(camera(c, &name)?));
        }
        if let Some(o) = &a.orbit {
            let target = DVec3::from(o.target.unwrap_or([0.0; 3]));
            let d = position - target;
            let distance = d.length().max(1e-6);
            actor.components.push(Box::new(OrbitController {
                target,
                distance,
                yaw: d.x.atan2(d.z),
                pitch: (d.y / distance).clamp(-1.0, 1.0).asin(),
                yaw_speed: o.yaw_speed_deg.unwrap_or(0.0).to_radians(),
            }));
        }
        if let Some(l) = &a.light {
            let color = Vec3::from(l.color.unwrap_or([1.0; 3]));
            let intensity = l.intensity.unwrap_or(1.0);
            let light = match l.kind.as_str() {
                "directional" => Light::directional(color, intensity),
                "point" => Light::point(color, intensity),
                k => bail!("{name}: light kind \"{k}\": use \"directional\" or \"point\""),
            };
            actor.components.push(Box::new(light));
        }
        if let Some(m) = &a.mesh {
            let mesh = self
                .mesh(&m.path)
                .with_context(|| format!("{name}: mesh {}", m.path))?;
            let material = Rc::new(self.material(a.material.as_ref()));
            let renderer = match m.fit {
                Some(size) => MeshRenderer::fitted(mesh, material, size),
                None => MeshRenderer::new(mesh, material),
            };
            actor.components.push(Box::new(renderer));
        } else if a.material.is_some() {
            bail!("{name}: a material without a mesh");
        }
        for (i, c) in a.children.iter().enumerate() {
            actor
                .children
                .push(self.actor(c, &format!("{at}.children[{i}]"))?);
        }
        Ok(actor)
    }

    fn environment(&self, e: &EnvironmentDef) -> anyhow::Result<Environment> {
        let d = EnvironmentSettings::default();
        let settings = EnvironmentSettings {
            intensity: e.intensity.unwrap_or(d.intensity),
            skybox: e.skybox.unwrap_or(d.skybox),
            energy_compensation: e.energy_compensation.unwrap_or(d.energy_compensation),
        };
        if !(settings.intensity.is_finite() && settings.intensity >= 0.0) {
            bail!(
                "[environment] intensity = {}: use a finite number ≥ 0 (1.0 = the map as stored)",
                settings.intensity
            );
        }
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
        let p = Path::new(p);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base.join(p)
        }
    }

    fn mesh(&mut self, path: &str) -> anyhow::Result<Rc<GpuMesh>> {
        if let Some(m) = self.meshes.get(path) {
            return Ok(m.clone());
        }
        let mesh = match path {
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
            p => Mesh::load(&self.resolve(p))?,
        };
        let gpu = Rc::new(upload(self.gl, &mesh)?);
        self.meshes.insert(path.to_string(), gpu.clone());
        Ok(gpu)
    }

    fn material(&mut self, m: Option<&MaterialDef>) -> Material {
        let Some(m) = m else {
            return Material::constant(MaterialConstants::default());
        };
        let d = MaterialConstants::default();
        let constants = MaterialConstants {
            albedo: m.albedo.map(Vec3::from).unwrap_or(d.albedo),
            metallic: m.metallic.unwrap_or(d.metallic),
            roughness: m.roughness.unwrap_or(d.roughness),
            ao: m.ao.unwrap_or(d.ao),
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

fn upload(gl: &glow::Context, mesh: &Mesh) -> anyhow::Result<GpuMesh> {
    if mesh.triangles.is_empty() {
        bail!("{}: no triangles to draw", mesh.source);
    }
    GpuMesh::upload(gl, mesh).map_err(|e| anyhow!("{}: uploading to the GPU: {e}", mesh.source))
}

fn camera(c: &CameraDef, name: &str) -> anyhow::Result<Camera> {
    let near = c.near.unwrap_or(0.05);
    let far = c.far.unwrap_or(100.0);
    if !(near > 0.0 && far > near) {
        bail!("{name}: camera planes need 0 < near < far (got near {near}, far {far})");
    }
    let projection = match c.projection.as_str() {
        "perspective" => Projection::Perspective {
            fov_y: c.fov_deg.unwrap_or(45.0).clamp(1.0, 179.0).to_radians(),
            near,
            far,
        },
        "orthographic" => Projection::Orthographic {
            height: c.height.unwrap_or(2.0),
            near,
            far,
        },
        p => bail!("{name}: projection \"{p}\": use \"perspective\" or \"orthographic\""),
    };
    Ok(Camera {
        projection,
        exposure: c.exposure.unwrap_or(1.0),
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
    }
}
