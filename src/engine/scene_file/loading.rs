//! A checked scene turned into actors: meshes read and uploaded once per path, materials
//! and their maps, the environment, cameras. The only part of the scene file that needs GL
//! (except [`read_mesh`] and [`plane`], which `compute SCENE` uses without it).

use std::collections::HashMap;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use anyhow::{anyhow, bail, Context};

use super::schema::{ActorDef, EnvironmentDef, MaterialDef, SceneDef};
use super::validation::{setup, ActorSetup};
use super::{parse, DEFAULT_SCENE};
use crate::compute::user::UserKernelSpec;
use crate::engine::actor::Actor;
use crate::engine::components::{ComputeRequest, MeshRenderer, MeshSource};
use crate::engine::scene::Scene;
use crate::mesh::{generate, Mesh};
use crate::render::material::{MaterialConstants, MaterialMaps};
use crate::render::{Environment, EnvironmentSettings, EquirectImage, GpuMesh, Material};

/// The Stanford bunny (npm `bunny@1.0.1`), for `embedded:bunny`.
const BUNNY_OBJ: &[u8] = include_bytes!("../../../assets/bunny.obj");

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

pub(super) struct Loader<'a> {
    gl: &'a glow::Context,
    base: PathBuf,
    meshes: HashMap<String, Rc<GpuMesh>>,
    warnings: Vec<String>,
}

impl<'a> Loader<'a> {
    pub(super) fn new(gl: &'a glow::Context, base: &Path) -> Loader<'a> {
        Loader {
            gl,
            base: base.to_path_buf(),
            meshes: HashMap::new(),
            warnings: Vec::new(),
        }
    }

    pub(super) fn build(mut self, def: &SceneDef) -> anyhow::Result<Scene> {
        // Every value is checked before anything is loaded or allocated.
        let setup = setup(def)?;
        self.warnings.extend(setup.warnings);
        let mut root = Actor::new("scene");
        for (a, s) in def.actor.iter().zip(setup.actors) {
            root.children.push(self.actor(a, s)?);
        }
        for g in &def.gltf {
            let g = crate::engine::gltf_scene::entry(self.gl, g, &self.base)?;
            self.warnings.extend(g.warnings);
            root.children.push(g.root);
        }
        let mut scene = Scene::new(root, setup.settings);
        // Only a scene that names an environment allocates any IBL object.
        if let (Some(e), Some(settings)) = (&def.environment, setup.environment) {
            scene.environment = Some(Rc::new(self.environment(e, settings)?));
        }
        scene.post = setup.post;
        scene.ground =
            crate::render::passes::shadow::Ground::new(self.gl, setup.settings.shadow.ground)?;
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
            let g = crate::engine::gltf_scene::mesh_entry(self.gl, &path, which, m.fit, kernels)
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
        "builtin:plane" => crate::mesh::generate::plane(),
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
