//! Stanford PLY loading (ASCII and binary, optionally gzipped) through `ply-rs-bw`.

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{DefaultElement, Property};

use super::{Mesh, MeshError};

/// Loads `vertex` x/y/z (and s/t or u/v if present) and `face` vertex_indices (polygons
/// fan-triangulated) from a `.ply` or `.ply.gz`.
pub fn load(path: &Path) -> Result<Mesh, MeshError> {
    let file = File::open(path).map_err(|e| {
        MeshError::new(
            path,
            None,
            format!("cannot open: {e}"),
            "check the path and that the file is readable",
        )
    })?;
    let gz = path.to_string_lossy().to_lowercase().ends_with(".gz");
    let inner: Box<dyn Read> = if gz {
        Box::new(flate2::read::GzDecoder::new(BufReader::new(file)))
    } else {
        Box::new(file)
    };
    let mut reader = BufReader::with_capacity(1 << 20, inner);
    parse(&mut reader, path)
}

/// Parses PLY from any reader; `path` only names the file in messages.
pub fn parse<R: BufRead>(reader: &mut R, path: &Path) -> Result<Mesh, MeshError> {
    let ply = Parser::<DefaultElement>::new()
        .read_ply(reader)
        .map_err(|e| {
            MeshError::new(
                path,
                None,
                format!("not a readable PLY: {e}"),
                "give an ASCII or binary PLY with `vertex` and `face` elements (gzip allowed)",
            )
        })?;
    let mut mesh = Mesh {
        source: path.display().to_string(),
        ..Default::default()
    };
    let vertices = ply.payload.get("vertex").ok_or_else(|| {
        MeshError::new(
            path,
            None,
            "the PLY has no `vertex` element",
            "export the mesh with its vertices",
        )
    })?;
    let scalar = |p: Option<&Property>| -> Option<f64> {
        Some(match p? {
            Property::Float(v) => *v as f64,
            Property::Double(v) => *v,
            other => other.to_f32_lossy()? as f64,
        })
    };
    let has_uv = vertices
        .first()
        .map(|v| (v.contains_key("s") && v.contains_key("t")) || v.contains_key("u"))
        .unwrap_or(false);
    for (i, v) in vertices.iter().enumerate() {
        let mut p = [0.0; 3];
        for (k, name) in ["x", "y", "z"].iter().enumerate() {
            let x = scalar(v.get(*name)).ok_or_else(|| {
                MeshError::new(
                    path,
                    None,
                    format!("vertex {i} has no numeric `{name}` property"),
                    "a PLY vertex needs x, y and z",
                )
            })?;
            if !x.is_finite() || x.abs() > super::obj::MAX_COORDINATE {
                return Err(MeshError::new(
                    path,
                    None,
                    format!("vertex {i} has {name} = {x}"),
                    "every coordinate must be a finite number within ±1e18; repair, rescale or re-export the scan",
                ));
            }
            p[k] = x;
        }
        mesh.positions.push(p);
        if has_uv {
            let u = scalar(v.get("s").or(v.get("u"))).unwrap_or(0.0);
            let t = scalar(v.get("t").or(v.get("v"))).unwrap_or(0.0);
            mesh.texcoords.push([u as f32, t as f32]);
        }
    }
    let n = mesh.positions.len() as u32;
    if let Some(faces) = ply.payload.get("face") {
        for (f, face) in faces.iter().enumerate() {
            let idx = face
                .get("vertex_indices")
                .or_else(|| face.get("vertex_index"))
                .and_then(Property::to_u32_list)
                .ok_or_else(|| {
                    MeshError::new(
                        path,
                        None,
                        format!("face {f} has no integer `vertex_indices` list"),
                        "a PLY face needs a `vertex_indices` list of non-negative integers",
                    )
                })?;
            if idx.len() < 3 {
                return Err(MeshError::new(
                    path,
                    None,
                    format!("face {f} has {} corner(s)", idx.len()),
                    "every face needs at least three vertex indices",
                ));
            }
            if let Some(bad) = idx.iter().find(|&&i| i >= n) {
                return Err(MeshError::new(
                    path,
                    None,
                    format!("face {f} uses vertex {bad}, but the file has {n} vertices"),
                    "fix the face indices (PLY indices start at 0)",
                ));
            }
            for k in 1..idx.len() - 1 {
                mesh.triangles.push([idx[0], idx[k], idx[k + 1]]);
            }
        }
    }
    if has_uv {
        // Per-vertex UVs: each corner's UV index is its vertex index.
        mesh.triangle_texcoords = Some(mesh.triangles.clone());
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ascii_ply_with_quad() {
        let src = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";
        let m = parse(&mut src.as_bytes(), Path::new("q.ply")).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn out_of_range_face_is_an_error() {
        let src = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n3 0 1 5\n";
        let e = parse(&mut src.as_bytes(), Path::new("q.ply")).unwrap_err();
        assert!(e.message.contains("uses vertex 5"), "{e}");
    }
}
