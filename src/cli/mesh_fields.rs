//! A mesh with the kernels' per-vertex results as PLY vertex properties (`compute`,
//! `render --save-mesh`): the field as `quality` (what MeshLab and CloudCompare read) and
//! `field`, and `smooth_weight` when a kernel wrote it.

use pbrcl::mesh::{Mesh, VertexProperty};
use pbrcl::output::MeshOutput;

/// The properties of a field and of the weights, in the mesh's vertex order.
pub fn properties(field: Option<&[f32]>, weights: Option<&[f32]>) -> Vec<VertexProperty> {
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
pub fn commit(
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
