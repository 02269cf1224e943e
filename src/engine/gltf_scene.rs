//! A glTF file's default scene as actors (issue 21 items 1 and 4): one actor a node, with the
//! node's transform and children; on it a [`MeshRenderer`] for every triangle primitive of its
//! mesh (drawn unsmoothed: the file's normals, tangents, UV sets and colours), its camera and
//! its `KHR_lights_punctual` light. Meshes and materials are uploaded once however many nodes
//! use them. Used by `[[gltf]]` scene entries, `mesh = { path, mesh }` and a bare
//! `pbrcl render x.glb`.

use std::collections::HashMap;
use std::path::Path;
use std::rc::Rc;

use anyhow::{anyhow, bail};
use glam::{DMat4, DQuat, DVec3, Vec3};

use super::actor::{Actor, Transform};
use super::components::{Camera, Light, MeshRenderer};
use crate::mesh::gltf::{container, primitives, GltfFile};
use crate::render::core::gpu_extra::ExtraAttributes;
use crate::render::material::gltf as gltf_material;
use crate::render::{GpuMesh, Material, Projection};

/// The actors of a file's scene and what the caller frames or completes them with.
pub struct GltfScene {
    pub root: Actor,
    /// World-space bounds of every primitive drawn (min, max).
    pub bounds: (DVec3, DVec3),
    pub lights: usize,
    pub cameras: usize,
    pub warnings: Vec<String>,
}

/// Nodes deeper than this are refused (a hostile file cannot overflow the stack).
const MAX_DEPTH: usize = 256;

type Uploaded = (Rc<GpuMesh>, Option<usize>, ([f64; 3], [f64; 3]));

struct Builder<'g, 'f> {
    gl: &'g glow::Context,
    file: &'g GltfFile<'f>,
    /// Per glTF mesh: each primitive's upload, material index and bounds (mesh frame).
    meshes: HashMap<usize, Vec<Uploaded>>,
    materials: HashMap<Option<usize>, Rc<Material>>,
    seen: Vec<bool>,
    out: GltfScene,
}

/// Loads `path`'s default scene (the first when none is marked; every mesh at the origin when
/// the file has no scene).
pub fn load(gl: &glow::Context, path: &Path) -> anyhow::Result<GltfScene> {
    let bytes = container::read_file(path)?;
    let file = container::parse(&bytes, path)?;
    let mut b = Builder::new(gl, &file);
    let doc = &file.document;
    match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(scene) => {
            for node in scene.nodes() {
                let a = b.node(&node, DMat4::IDENTITY, 0)?;
                b.out.root.children.push(a);
            }
        }
        None => {
            for m in doc.meshes() {
                let mut a = Actor::new(m.name().unwrap_or("mesh").to_string());
                b.renderers(&mut a, m.index(), DMat4::IDENTITY)?;
                b.out.root.children.push(a);
            }
        }
    }
    b.finish()
}

/// One mesh of the file (by name, or by index when `which` is a number) as an actor at the
/// origin, all its primitives with their materials.
pub fn load_mesh(gl: &glow::Context, path: &Path, which: &str) -> anyhow::Result<GltfScene> {
    let bytes = container::read_file(path)?;
    let file = container::parse(&bytes, path)?;
    let doc = &file.document;
    let found = doc.meshes().find(|m| m.name() == Some(which)).or_else(|| {
        which
            .parse::<usize>()
            .ok()
            .and_then(|i| doc.meshes().nth(i))
    });
    let Some(m) = found else {
        let names: Vec<String> = doc
            .meshes()
            .map(|m| match m.name() {
                Some(n) => format!("\"{n}\""),
                None => m.index().to_string(),
            })
            .collect();
        bail!(
            "{}: no mesh \"{which}\" in /meshes\n  fix: name one of {}",
            path.display(),
            names.join(", ")
        );
    };
    let mut b = Builder::new(gl, &file);
    let mut a = Actor::new(m.name().unwrap_or("mesh").to_string());
    b.renderers(&mut a, m.index(), DMat4::IDENTITY)?;
    b.out.root.children.push(a);
    b.finish()
}

impl<'g, 'f> Builder<'g, 'f> {
    fn new(gl: &'g glow::Context, file: &'g GltfFile<'f>) -> Self {
        let name = file
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "gltf".into());
        Builder {
            gl,
            file,
            meshes: HashMap::new(),
            materials: HashMap::new(),
            seen: vec![false; file.document.nodes().len()],
            out: GltfScene {
                root: Actor::new(name),
                bounds: (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
                lights: 0,
                cameras: 0,
                warnings: Vec::new(),
            },
        }
    }

    fn finish(self) -> anyhow::Result<GltfScene> {
        if self.meshes.values().all(|v| v.is_empty()) {
            bail!(
                "{}: the scene has no triangles (no mesh, or only points and lines)\n  fix: give a glTF file whose scene places at least one triangle mesh",
                self.file.path.display()
            );
        }
        Ok(self.out)
    }

    fn node(
        &mut self,
        node: &gltf::Node<'_>,
        parent: DMat4,
        depth: usize,
    ) -> anyhow::Result<Actor> {
        let at = format!("/nodes/{}", node.index());
        if depth > MAX_DEPTH || std::mem::replace(&mut self.seen[node.index()], true) {
            bail!(
                "{}: {at}: appears twice in the scene's hierarchy or deeper than {MAX_DEPTH}\n  fix: give every node one parent (glTF 2.0 §3.5.3); re-export the file",
                self.file.path.display()
            );
        }
        let (t, r, s) = node.transform().decomposed();
        let transform = Transform {
            translation: DVec3::from(t.map(f64::from)),
            rotation: DQuat::from_xyzw(r[0] as f64, r[1] as f64, r[2] as f64, r[3] as f64)
                .normalize(),
            scale: DVec3::from(s.map(f64::from)),
        };
        let world = parent * transform.matrix();
        let name = node
            .name()
            .map(str::to_string)
            .unwrap_or_else(|| format!("node {}", node.index()));
        let mut actor = Actor::new(name).with_transform(transform);
        if let Some(m) = node.mesh() {
            self.renderers(&mut actor, m.index(), world)?;
        }
        if let Some(c) = node.camera() {
            actor.components.push(Box::new(camera(&c)));
            self.out.cameras += 1;
        }
        if let Some(l) = node.light() {
            actor.components.push(Box::new(light(&l)));
            self.out.lights += 1;
        }
        for child in node.children() {
            let c = self.node(&child, world, depth + 1)?;
            actor.children.push(c);
        }
        Ok(actor)
    }

    /// A MeshRenderer on `actor` for each triangle primitive of mesh `index`.
    fn renderers(&mut self, actor: &mut Actor, index: usize, world: DMat4) -> anyhow::Result<()> {
        if !self.meshes.contains_key(&index) {
            let mut uploaded = Vec::new();
            for p in primitives::read(self.file, index)? {
                uploaded.push((Rc::new(self.upload(&p)?), p.material, p.mesh.bounds()));
            }
            self.meshes.insert(index, uploaded);
        }
        for (mesh, material, (lo, hi)) in self.meshes[&index].clone() {
            let material = self.material(material);
            let (lo, hi) = (DVec3::from(lo), DVec3::from(hi));
            for k in 0..8 {
                let c = DVec3::new(
                    if k & 1 == 0 { lo.x } else { hi.x },
                    if k & 2 == 0 { lo.y } else { hi.y },
                    if k & 4 == 0 { lo.z } else { hi.z },
                );
                let w = world.transform_point3(c);
                self.out.bounds.0 = self.out.bounds.0.min(w);
                self.out.bounds.1 = self.out.bounds.1.max(w);
            }
            actor
                .components
                .push(Box::new(MeshRenderer::new(mesh, material)));
        }
        Ok(())
    }

    fn upload(&self, p: &primitives::Primitive) -> anyhow::Result<GpuMesh> {
        let what = |e: &dyn std::fmt::Display| {
            anyhow!(
                "{}: {}: uploading to the GPU: {e}",
                self.file.path.display(),
                p.at
            )
        };
        let mut gpu =
            GpuMesh::upload_with_normals(self.gl, &p.mesh, &p.normals).map_err(|e| what(&e))?;
        gpu.attach_extra(
            self.gl,
            &ExtraAttributes {
                tangents: p.tangents.as_deref(),
                colors: p.colors.as_deref(),
                uv1: p.uv1.as_deref(),
            },
        )
        .map_err(|e| what(&e))?;
        Ok(gpu)
    }

    fn material(&mut self, index: Option<usize>) -> Rc<Material> {
        if let Some(m) = self.materials.get(&index) {
            return m.clone();
        }
        let m = Rc::new(match index {
            Some(i) => gltf_material::load(self.gl, self.file, i, &mut self.out.warnings),
            None => gltf_material::default_material(),
        });
        self.materials.insert(index, m.clone());
        m
    }
}

/// A glTF camera (it looks down its node's −z, as ours do). An infinite far plane becomes
/// 10⁴ × near.
fn camera(c: &gltf::Camera<'_>) -> Camera {
    let projection = match c.projection() {
        gltf::camera::Projection::Perspective(p) => {
            let near = (p.znear() as f64).max(1e-6);
            Projection::Perspective {
                fov_y: p.yfov() as f64,
                near,
                far: p.zfar().map_or(near * 1e4, f64::from),
            }
        }
        gltf::camera::Projection::Orthographic(o) => Projection::Orthographic {
            height: 2.0 * o.ymag().abs() as f64,
            near: o.znear() as f64,
            far: o.zfar() as f64,
        },
    };
    Camera {
        projection,
        exposure: 1.0,
    }
}

/// A `KHR_lights_punctual` light. Its intensity is used as the renderer's (directional: lux as
/// irradiance, point and spot: candela as radiant intensity, both × colour); `range` is not
/// read (the inverse square law everywhere).
fn light(l: &gltf::khr_lights_punctual::Light<'_>) -> Light {
    use gltf::khr_lights_punctual::Kind;
    let color = Vec3::from(l.color());
    let i = l.intensity();
    // The spec asks range > 0; anything else is read as no range (the inverse square alone).
    let range = l.range().filter(|r| *r > 0.0 && r.is_finite());
    if range.is_none() && l.range().is_some() {
        log::warn!(
            "/extensions/KHR_lights_punctual/lights/{}: range {:?} is not > 0; ignored",
            l.index(),
            l.range()
        );
    }
    let light = match l.kind() {
        Kind::Directional => Light::directional(color, i),
        Kind::Point => Light::point(color, i),
        Kind::Spot {
            inner_cone_angle,
            outer_cone_angle,
        } => Light::spot(color, i, inner_cone_angle, outer_cone_angle),
    };
    light.with_range(range)
}

/// `pbrcl render x.glb` (unsmoothed): the default scene's camera and settings, the file's
/// scene scaled to the default mesh's size (bounding-box diagonal 2, centred) in place of the
/// bunny, and the default lights only when the file brings none.
pub fn scene_for_file(gl: &glow::Context, path: &Path) -> anyhow::Result<super::scene::Scene> {
    use super::scene_file;
    let g = load(gl, path)?;
    let mut def = scene_file::parse(scene_file::DEFAULT_SCENE, "embedded default scene")?;
    def.actor
        .retain(|a| a.mesh.is_none() && (g.lights == 0 || a.light.is_none()));
    let mut scene = scene_file::build(gl, &def, Path::new("."))?;
    let mut root = g.root;
    root.transform = fit(g.bounds, 2.0);
    scene.root.children.push(root);
    scene.warnings.extend(g.warnings);
    Ok(scene)
}

/// The transform that centres `bounds` on the origin and scales its diagonal to `size`.
pub fn fit((lo, hi): (DVec3, DVec3), size: f64) -> Transform {
    let d = (hi - lo).length();
    let s = if d.is_finite() && d > 0.0 {
        size / d
    } else {
        1.0
    };
    let centre = if d.is_finite() {
        0.5 * (lo + hi)
    } else {
        DVec3::ZERO
    };
    Transform {
        translation: -centre * s,
        rotation: DQuat::IDENTITY,
        scale: DVec3::splat(s),
    }
}

/// A scene file's `[[gltf]]` entry: the file's default scene as actors under one actor.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GltfDef {
    /// Relative to the scene file.
    pub path: String,
    /// Where the file's origin goes (default: the scene's origin).
    #[serde(default, deserialize_with = "super::scene_file::three")]
    pub position: Option<[f64; 3]>,
    /// A uniform scale on the file's scene (default 1).
    pub scale: Option<f64>,
    /// Instead of `scale`: centre the file's scene and scale its diagonal to this.
    pub fit: Option<f64>,
}

/// `mesh = { path = "x.glb", mesh = "name" }` or `mesh = 2`: which glTF mesh.
#[derive(Clone, Debug, serde::Deserialize)]
#[serde(untagged)]
pub enum MeshSelector {
    Name(String),
    Index(usize),
}

impl std::fmt::Display for MeshSelector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MeshSelector::Name(n) => f.write_str(n),
            MeshSelector::Index(i) => write!(f, "{i}"),
        }
    }
}

/// The actor of a `[[gltf]]` entry; `base` is the scene file's folder.
pub fn entry(gl: &glow::Context, def: &GltfDef, base: &Path) -> anyhow::Result<GltfScene> {
    let at = format!("[[gltf]] path = \"{}\"", def.path);
    let bad = |what: &str| anyhow!("{at}: {what}");
    for v in def.position.iter().flatten() {
        if !v.is_finite() {
            return Err(bad(
                "position must be finite\n  fix: e.g. position = [0.0, 0.0, 0.0]",
            ));
        }
    }
    for (name, v) in [("scale", def.scale), ("fit", def.fit)] {
        if v.is_some_and(|v| !(v.is_finite() && v > 0.0 && v < 1e9)) {
            return Err(bad(&format!(
                "{name} must be a positive finite number\n  fix: e.g. {name} = 1.0"
            )));
        }
    }
    if def.scale.is_some() && def.fit.is_some() {
        return Err(bad("give scale or fit, not both"));
    }
    let p = Path::new(&def.path);
    let path = if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    };
    let mut g = load(gl, &path).map_err(|e| anyhow!("{at}: {e:#}"))?;
    let mut t = match def.fit {
        Some(size) => fit(g.bounds, size),
        None => Transform {
            scale: DVec3::splat(def.scale.unwrap_or(1.0)),
            ..Transform::default()
        },
    };
    if let Some(p) = def.position {
        t.translation += DVec3::from(p);
    }
    g.root.transform = t;
    Ok(g)
}

/// An actor's `mesh = { path = "x.glb", mesh = … }`: that mesh's primitives, at the actor's
/// origin in the file's units, or centred and scaled to `fit`.
pub fn mesh_entry(
    gl: &glow::Context,
    path: &Path,
    which: &MeshSelector,
    fit_to: Option<f64>,
    kernels: bool,
) -> anyhow::Result<GltfScene> {
    if kernels {
        bail!(
            "user kernels run on one welded mesh, not on a glTF mesh's primitives\n  fix: drop `mesh = …` from the mesh table (the whole file is then read welded)"
        );
    }
    if !crate::mesh::gltf::is_gltf_path(path) {
        bail!(
            "{}: `mesh = {which}` picks a mesh of a glTF file, and this is not one\n  fix: drop `mesh = …` from the mesh table, or give a .glb or .gltf path",
            path.display()
        );
    }
    let mut g = load_mesh(gl, path, &which.to_string())?;
    if let Some(size) = fit_to {
        g.root.transform = fit(g.bounds, size);
    }
    Ok(g)
}
