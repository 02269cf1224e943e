//! The mesh a scene shows, written out as a file with its kernels' results (`render
//! --save-mesh`, the viewer's M key) in the same form `pbrcl compute` writes: the live GL
//! buffers hold welded, centred float32 vertices, possibly renumbered (RCM) and with the
//! field in `normals.w`; this module undoes the renumbering and the centre offset, and takes
//! the faces and other vertex properties from the mesh's file ([`MeshSource`]).

use std::path::Path;

use anyhow::{bail, Context};

use super::components::{MeshRenderer, MeshSource, UserCompute};
use super::Actor;
use crate::mesh::{Mesh, MeshFormat, VertexProperty};
use crate::output::MeshOutput;

/// The field as `quality` (what MeshLab and CloudCompare read) and `field`, and
/// `smooth_weight` when a kernel wrote it: float vertex properties in the mesh's order.
pub fn field_properties(field: Option<&[f32]>, weights: Option<&[f32]>) -> Vec<VertexProperty> {
    let prop = |name: &str, v: &[f32]| VertexProperty {
        name: name.into(),
        values: v.to_vec(),
        file_type: "float".into(),
    };
    let mut out = Vec::new();
    if let Some(f) = field {
        out.push(prop("quality", f));
        out.push(prop("field", f));
    }
    if let Some(w) = weights {
        out.push(prop("smooth_weight", w));
    }
    out
}

/// Writes `mesh`'s faces with `positions`, `normals` and `props` (replacing the input's own
/// vertex properties of the same names) atomically into the claimed output.
pub fn commit_with_fields(
    output: MeshOutput,
    mesh: &Mesh,
    positions: &[[f64; 3]],
    normals: &[[f64; 3]],
    props: Vec<VertexProperty>,
    header: &str,
) -> anyhow::Result<()> {
    let mut m = mesh.clone();
    m.vertex_properties
        .retain(|p| !props.iter().any(|q| q.name == p.name));
    m.vertex_properties.extend(props);
    output.commit(&m, positions, normals, header)?;
    Ok(())
}

/// Refuses an output that cannot hold the fields (OBJ), with the fix.
pub fn check_path(path: &Path) -> anyhow::Result<()> {
    if MeshFormat::from_path(path)? == MeshFormat::Obj {
        bail!(
            "{}: the kernels' fields are written as PLY vertex properties, which OBJ cannot hold\n  fix: name the output .ply or .ply.gz (e.g. {})",
            path.display(),
            path.with_extension("ply").display()
        );
    }
    Ok(())
}

/// Checks and claims a mesh output before any work ([`check_path`], [`MeshOutput::create`]).
pub fn claim(path: &Path) -> anyhow::Result<MeshOutput> {
    check_path(path)?;
    Ok(MeshOutput::create(path)?)
}

/// One line: what was saved where, and each result's statistics.
pub fn describe(shown: &ShownMesh, path: &str) -> String {
    use crate::compute::user::plain::FieldStats;
    let mut s = format!(
        "saved \"{}\" ({} vertices) to {path}",
        shown.actor,
        shown.positions.len()
    );
    for (name, v) in [
        ("field", &shown.field),
        ("smooth_weight", &shown.smooth_weight),
    ] {
        if let Some(v) = v {
            s.push_str(&format!("; {name} {}", FieldStats::of(v)));
        }
    }
    s
}

/// What one actor's GL buffers show, in its file's vertex order and frame.
#[derive(Clone, Debug)]
pub struct ShownMesh {
    pub actor: String,
    pub positions: Vec<[f64; 3]>,
    pub normals: Vec<[f64; 3]>,
    /// `normals.w` where the actor's kernels write a field.
    pub field: Option<Vec<f32>>,
    /// The kernels' smoothing weights, when one wrote them.
    pub smooth_weight: Option<Vec<f32>>,
}

/// Reads `actor`'s own mesh back from the GL buffers (after the frame's CL work finished).
pub fn read_shown(gl: &glow::Context, actor: &Actor) -> anyhow::Result<ShownMesh> {
    let name = &actor.name;
    let Some(mr) = actor.component::<MeshRenderer>() else {
        bail!("actor \"{name}\" has no mesh");
    };
    let g = &mr.mesh;
    let state = g
        .read_welded_state(gl)
        .with_context(|| format!("reading the GL buffers of actor \"{name}\""))?;
    let kernels = actor.component::<UserCompute>();
    let has_field = kernels.is_some_and(|c| c.stages().has_field());
    // Slot k of the buffers is vertex `of(k)` of the file; the buffers are centred.
    let of = |k: usize| {
        g.welded_order
            .as_ref()
            .map_or(k, |p| p.new_to_old[k] as usize)
    };
    let n = g.welded_count;
    let c = g.centre;
    let (mut positions, mut normals) = (vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
    let mut field = has_field.then(|| vec![0.0f32; n]);
    for k in 0..n {
        let (p, q) = (state.positions[k], state.normals[k]);
        let v = of(k);
        positions[v] = [p[0] as f64 + c.x, p[1] as f64 + c.y, p[2] as f64 + c.z];
        normals[v] = [q[0] as f64, q[1] as f64, q[2] as f64];
        if let Some(f) = &mut field {
            f[v] = q[3];
        }
    }
    let smooth_weight = match kernels {
        Some(c) => c
            .chain()
            .peek_smooth_weights()
            .with_context(|| format!("reading the smoothing weights of actor \"{name}\""))?
            .map(|w| {
                (0..n).fold(vec![0.0f32; n], |mut out, k| {
                    out[of(k)] = w[k];
                    out
                })
            }),
        None => None,
    };
    Ok(ShownMesh {
        actor: name.clone(),
        positions,
        normals,
        field,
        smooth_weight,
    })
}

/// The actor whose mesh `--save-mesh` writes: the one running kernels, else the one mesh.
/// A scene with several is refused with their names (the file holds one mesh).
pub fn chosen_actor(root: &Actor) -> anyhow::Result<&Actor> {
    fn collect<'a>(a: &'a Actor, out: &mut Vec<&'a Actor>) {
        if a.component::<MeshRenderer>().is_some() {
            out.push(a);
        }
        a.children.iter().for_each(|c| collect(c, out));
    }
    let mut meshes = Vec::new();
    collect(root, &mut meshes);
    let with_kernels: Vec<&Actor> = meshes
        .iter()
        .copied()
        .filter(|a| a.component::<UserCompute>().is_some())
        .collect();
    let pick = if with_kernels.is_empty() {
        meshes
    } else {
        with_kernels
    };
    match pick.as_slice() {
        [a] => Ok(*a),
        [] => bail!("the scene has no mesh to save"),
        many => bail!(
            "the scene shows {} meshes ({}); a mesh file holds one\n  fix: render or view the mesh file alone, or give the kernels to one actor",
            many.len(),
            many.iter()
                .map(|a| format!("\"{}\"", a.name))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// Writes the chosen actor's shown mesh into `output` (atomically) with the faces and
/// vertex properties of its file; returns what was written.
pub fn save(
    gl: &glow::Context,
    root: &Actor,
    output: MeshOutput,
    header: &str,
) -> anyhow::Result<ShownMesh> {
    let actor = chosen_actor(root)?;
    let shown = read_shown(gl, actor)?;
    let Some(source) = actor.component::<MeshSource>() else {
        bail!(
            "actor \"{}\": its mesh has no file to take faces from",
            actor.name
        );
    };
    let mesh = source
        .read()
        .with_context(|| format!("re-reading {} for its faces", source.path))?;
    if mesh.positions.len() != shown.positions.len() {
        bail!(
            "{}: {} vertices in the file, {} on the GPU (changed since it was loaded?)\n  fix: run again on an unchanged file",
            source.path,
            mesh.positions.len(),
            shown.positions.len()
        );
    }
    let props = field_properties(shown.field.as_deref(), shown.smooth_weight.as_deref());
    let path = output.path().display().to_string();
    crate::progress::stage(&format!("writing {path}"), || {
        commit_with_fields(
            output,
            &mesh,
            &shown.positions,
            &shown.normals,
            props,
            header,
        )
    })?;
    Ok(shown)
}
