//! The PLY writer: binary little-endian, positions as `float` when that loses nothing.

use std::io::{self, Write};

use rayon::prelude::*;

use super::super::write::{par_write, MeshToWrite};
use super::super::Mesh;
use super::header::STANDARD_VERTEX;

/// The per-vertex UVs PLY can carry: only when every corner's UV index is its vertex index.
fn per_vertex_uv(mesh: &Mesh, n: usize) -> Option<&[[f32; 2]]> {
    match &mesh.triangle_texcoords {
        Some(uv) if mesh.texcoords.len() == n && uv == &mesh.triangles => Some(&mesh.texcoords),
        Some(_) => {
            log::warn!(
                "{}: UV seams (several UVs at one vertex) cannot be stored in a PLY; UVs dropped (write .obj to keep them)",
                mesh.source
            );
            None
        }
        None => None,
    }
}

/// Writes `mesh` as binary little-endian PLY: `vertex` (x y z as float or double, see the
/// module docs; nx ny nz float; s t float when UVs are per vertex) and `face` (uchar count,
/// uint indices), in the input's order; then `mesh.vertex_properties`, each as `property
/// float NAME` after the standard ones.
pub fn write_ply(w: &mut dyn Write, data: &MeshToWrite) -> io::Result<()> {
    let (mesh, positions, normals) = (data.mesh, data.positions, data.normals);
    if normals.len() != positions.len() {
        return Err(io::Error::other(format!(
            "{} normals for {} positions",
            normals.len(),
            positions.len()
        )));
    }
    let kept = &mesh.vertex_properties;
    check_properties(mesh, positions.len())?;
    let exact_f32 = positions
        .par_iter()
        .all(|p| p.iter().all(|&x| (x as f32) as f64 == x));
    let uv = per_vertex_uv(mesh, positions.len());
    let mut h = String::from("ply\nformat binary_little_endian 1.0\n");
    for line in data.header.lines() {
        // PLY headers are ASCII; keep comments readable rather than exact.
        let ascii: String = line
            .chars()
            .map(|c| match c {
                '×' => 'x',
                c if c.is_ascii() && !c.is_ascii_control() => c,
                _ => '?',
            })
            .collect();
        h += &format!("comment {ascii}\n");
    }
    let ty = if exact_f32 { "float" } else { "double" };
    h += &format!(
        "element vertex {}\nproperty {ty} x\nproperty {ty} y\nproperty {ty} z\nproperty float nx\nproperty float ny\nproperty float nz\n",
        positions.len()
    );
    if uv.is_some() {
        h += "property float s\nproperty float t\n";
    }
    for prop in kept {
        h += &format!("property float {}\n", prop.name);
    }
    h += &format!(
        "element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        mesh.triangles.len()
    );
    w.write_all(h.as_bytes())?;
    par_write(w, positions, 44 + 4 * kept.len(), |o, i, p| {
        for &x in p {
            if exact_f32 {
                o.extend_from_slice(&(x as f32).to_le_bytes());
            } else {
                o.extend_from_slice(&x.to_le_bytes());
            }
        }
        for &x in &normals[i] {
            o.extend_from_slice(&(x as f32).to_le_bytes());
        }
        if let Some(uv) = uv {
            o.extend_from_slice(&uv[i][0].to_le_bytes());
            o.extend_from_slice(&uv[i][1].to_le_bytes());
        }
        for prop in kept {
            o.extend_from_slice(&prop.values[i].to_le_bytes());
        }
    })?;
    par_write(w, &mesh.triangles, 13, |o, _, t| {
        o.push(3);
        for &v in t {
            o.extend_from_slice(&v.to_le_bytes());
        }
    })
}

/// Refuses per-vertex properties a PLY header cannot carry: a value count other than the
/// vertex count, a name that is empty, not one printable ASCII word, a standard vertex
/// property's, or given twice.
fn check_properties(mesh: &Mesh, n: usize) -> io::Result<()> {
    for (k, prop) in mesh.vertex_properties.iter().enumerate() {
        let name = &prop.name;
        if prop.values.len() != n {
            return Err(io::Error::other(format!(
                "vertex property `{name}` has {} values for {n} vertices",
                prop.values.len()
            )));
        }
        if name.is_empty() || !name.bytes().all(|b| b.is_ascii_graphic()) {
            return Err(io::Error::other(format!(
                "vertex property name `{name}` is not one printable ASCII word"
            )));
        }
        if STANDARD_VERTEX.contains(&name.as_str())
            || mesh.vertex_properties[..k].iter().any(|p| p.name == *name)
        {
            return Err(io::Error::other(format!(
                "vertex property `{name}` would be written twice"
            )));
        }
    }
    Ok(())
}
