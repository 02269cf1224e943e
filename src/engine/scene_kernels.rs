//! A scene file's user kernels without GL (`pbrcl compute SCENE.toml`): the one actor whose
//! `[[actor.compute]]` tables name kernels, its mesh as the scene loads it and those kernels
//! with their paths resolved against the scene's folder. The scene is validated as `render`
//! validates it ([`scene_file::setup`]); cameras, lights and transforms are left out (the
//! output is in the mesh file's own frame).

use std::path::Path;

use anyhow::{bail, Context};

use super::scene_file::{self, ActorDef, ActorSetup};
use crate::compute::user::UserKernelSpec;
use crate::mesh::Mesh;

/// What `compute` runs from a scene.
pub struct SceneKernels {
    pub actor: String,
    /// The scene's `mesh.path`, as written.
    pub mesh_path: String,
    pub mesh: Mesh,
    /// The actor's kernels in order (an empty list where `extra` kernels come from the
    /// command line and the scene has one mesh and no tables).
    pub specs: Vec<UserKernelSpec>,
}

/// Reads `path` and picks the actor: the one with `[[actor.compute]]` tables, or with
/// `extra` (--kernel given) and none anywhere, the scene's one mesh. Several candidates are
/// refused with their names.
pub fn read(path: &Path, extra: bool) -> anyhow::Result<SceneKernels> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the scene", path.display()))?;
    let origin = path.display().to_string();
    let def = scene_file::parse(&text, &origin)?;
    let setup = scene_file::setup(&def).with_context(|| origin.clone())?;
    let mut meshes = Vec::new();
    for (a, s) in def.actor.iter().zip(&setup.actors) {
        collect(a, s, &mut meshes);
    }
    let with_kernels: Vec<_> = meshes
        .iter()
        .filter(|(_, s)| !s.compute.is_empty())
        .cloned()
        .collect();
    let names = |v: &[(&ActorDef, &ActorSetup)]| {
        v.iter()
            .map(|(_, s)| format!("\"{}\"", s.name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let (a, s) = match (with_kernels.as_slice(), meshes.as_slice()) {
        ([one], _) => *one,
        ([], [one]) if extra => *one,
        ([], []) => bail!(
            "{origin}: no actor has a mesh\n  fix: give the scene an actor with mesh = {{ path = \"…\" }} and [[actor.compute]]"
        ),
        ([], _) if !extra => bail!(
            "{origin}: no actor has [[actor.compute]] kernels\n  fix: add a [[actor.compute]] table (docs/USER_KERNELS.md) or give --kernel FILE.cl"
        ),
        ([], many) => bail!(
            "{origin}: --kernel on a scene of {} meshes ({}); compute writes one\n  fix: put the kernel in one actor's [[actor.compute]], or give the mesh file",
            many.len(),
            names(many)
        ),
        (many, _) => bail!(
            "{origin}: {} actors have [[actor.compute]] kernels ({}); compute writes one mesh\n  fix: keep the kernels on one actor, or run compute on each mesh file",
            many.len(),
            names(many)
        ),
    };
    let base = path.parent().unwrap_or(Path::new("."));
    let mesh_path = a.mesh.as_ref().map(|m| m.path.clone()).unwrap_or_default();
    let mesh = scene_file::read_mesh(&mesh_path, base)
        .with_context(|| format!("{origin}: actor \"{}\": mesh {mesh_path}", s.name))?;
    let specs = s
        .compute
        .iter()
        .map(|spec| UserKernelSpec {
            path: if spec.path.is_absolute() {
                spec.path.clone()
            } else {
                base.join(&spec.path)
            },
            ..spec.clone()
        })
        .collect();
    Ok(SceneKernels {
        actor: s.name.clone(),
        mesh_path,
        mesh,
        specs,
    })
}

/// The actors with a mesh under `a` (itself first), with their validated set-up.
fn collect<'a>(a: &'a ActorDef, s: &'a ActorSetup, out: &mut Vec<(&'a ActorDef, &'a ActorSetup)>) {
    if a.mesh.is_some() {
        out.push((a, s));
    }
    for (c, cs) in a.children.iter().zip(&s.children) {
        collect(c, cs, out);
    }
}
