//! Writing meshes: OBJ text or binary PLY (optionally gzip'd), in the format the output's
//! extension names ([`MeshFormat`]; the atomic file claim is `crate::output::MeshOutput`).
//!
//! Both writers format on all cores: the vertices and faces are cut into blocks that rayon
//! formats into byte buffers, written out in order. Floats are printed in their shortest
//! round-trip form (`zmij`), so reading an OBJ back gives the exact f64 positions.
//!
//! PLY positions: `float` when every coordinate is exactly a float32 (a float PLY read back,
//! half the bytes, nothing lost), else `double` (OBJ text, smoothed output): a conversion
//! never rounds a position. Normals are `float` (they are recomputed on every load anyway).

use std::io::{self, Write};

use rayon::prelude::*;

pub use super::format::MeshFormat;
pub use super::ply::write_ply;
use super::Mesh;

/// Elements formatted per parallel task.
const BLOCK: usize = 1 << 15;
/// Blocks formatted per round before they are written (bounds the memory in flight).
const ROUND: usize = 64;

/// What every writer writes: `mesh`'s faces (and UVs, and what else the format keeps) with
/// `positions` and `normals` for its vertices; `header` becomes comment lines where the
/// format has them.
#[derive(Clone, Copy)]
pub struct MeshToWrite<'a> {
    pub mesh: &'a Mesh,
    pub positions: &'a [[f64; 3]],
    pub normals: &'a [[f64; 3]],
    pub header: &'a str,
}

/// Writes in `format` ([`MeshFormat::save`]); `header` becomes comment lines.
pub fn write_mesh(
    w: &mut dyn Write,
    format: MeshFormat,
    mesh: &Mesh,
    positions: &[[f64; 3]],
    normals: &[[f64; 3]],
    header: &str,
) -> io::Result<()> {
    let data = MeshToWrite {
        mesh,
        positions,
        normals,
        header,
    };
    format.save(w, &data)
}

/// Formats `items` block by block on all cores and writes the blocks in order.
pub(super) fn par_write<T: Sync>(
    w: &mut dyn Write,
    items: &[T],
    bytes_each: usize,
    format: impl Fn(&mut Vec<u8>, usize, &T) + Sync,
) -> io::Result<()> {
    for (r, round) in items.chunks(BLOCK * ROUND).enumerate() {
        let bufs: Vec<Vec<u8>> = round
            .par_chunks(BLOCK)
            .enumerate()
            .map(|(b, block)| {
                let mut out = Vec::with_capacity(block.len() * bytes_each);
                let first = r * BLOCK * ROUND + b * BLOCK;
                for (k, item) in block.iter().enumerate() {
                    format(&mut out, first + k, item);
                }
                out
            })
            .collect();
        for b in bufs {
            w.write_all(&b)?;
        }
    }
    Ok(())
}

/// Writes `mesh` as OBJ with `positions` (file frame) and one `vn` per position, in the
/// input's vertex order; UVs are kept when the mesh has them.
pub fn write_obj(w: &mut dyn Write, data: &MeshToWrite) -> io::Result<()> {
    let (mesh, positions, normals) = (data.mesh, data.positions, data.normals);
    if !mesh.vertex_properties.is_empty() {
        log::warn!(
            "{}: OBJ has no per-vertex properties; {} dropped (write .ply to keep them)",
            mesh.source,
            mesh.vertex_properties.len()
        );
    }
    for line in data.header.lines() {
        writeln!(w, "# {line}")?;
    }
    fn f64s(out: &mut Vec<u8>, tag: &[u8], xs: &[f64]) {
        let mut b = zmij::Buffer::new();
        out.extend_from_slice(tag);
        for &x in xs {
            out.push(b' ');
            out.extend_from_slice(b.format(x).as_bytes());
        }
        out.push(b'\n');
    }
    par_write(w, positions, 64, |o, _, p| f64s(o, b"v", p))?;
    // UVs as the f64 of their f32: reading back (f64, then f32) is exact.
    par_write(w, &mesh.texcoords, 32, |o, _, t| {
        f64s(o, b"vt", &[t[0] as f64, t[1] as f64])
    })?;
    par_write(w, normals, 40, |o, _, n| {
        let mut b = zmij::Buffer::new();
        o.extend_from_slice(b"vn");
        for &x in n {
            o.push(b' ');
            o.extend_from_slice(b.format(x as f32).as_bytes());
        }
        o.push(b'\n');
    })?;
    let uv = mesh.triangle_texcoords.as_deref();
    par_write(w, &mesh.triangles, 48, |o, i, t| {
        let (mut bv, mut bu) = (itoa::Buffer::new(), itoa::Buffer::new());
        o.push(b'f');
        for k in 0..3 {
            let v = bv.format(t[k] as u64 + 1).as_bytes();
            o.push(b' ');
            o.extend_from_slice(v);
            match uv.map(|u| u[i][k]) {
                Some(u) if u != u32::MAX => {
                    o.push(b'/');
                    o.extend_from_slice(bu.format(u as u64 + 1).as_bytes());
                    o.push(b'/');
                }
                _ => o.extend_from_slice(b"//"),
            }
            o.extend_from_slice(v);
        }
        o.push(b'\n');
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obj_floats_round_trip_exactly() {
        let xs = [
            0.1,
            -1e-300,
            1e18,
            123456.789012345,
            f64::MIN_POSITIVE,
            1.0 / 3.0,
        ];
        let m = Mesh {
            positions: vec![[xs[0], xs[1], xs[2]], [xs[3], xs[4], xs[5]]],
            ..Default::default()
        };
        let mut out = Vec::new();
        write_mesh(
            &mut out,
            MeshFormat::Obj,
            &m,
            &m.positions,
            &[[0.0; 3]; 2],
            "",
        )
        .unwrap();
        let text = String::from_utf8(out).unwrap();
        let back: Vec<f64> = text
            .lines()
            .filter(|l| l.starts_with("v "))
            .flat_map(|l| l[2..].split(' ').map(|w| w.parse::<f64>().unwrap()))
            .collect();
        assert_eq!(back, xs);
    }
}
