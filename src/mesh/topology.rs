//! Welded mesh topology in compressed sparse rows, built once by counting passes.
//!
//! * 1-ring: `neighbour_offsets[i]..neighbour_offsets[i+1]` indexes `neighbours`, the unique
//!   vertices sharing an edge with `i`, ascending (a fixed order makes every sum deterministic).
//! * vertex→face: `face_offsets`/`faces`, the triangles touching each vertex, ascending.

use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

use rayon::prelude::*;

/// Triangles per parallel task of the counting passes.
const PAR_TRIANGLES: usize = 1 << 14;
/// Rows per parallel task of the per-row passes.
const PAR_ROWS: usize = 1 << 12;

/// CSR adjacency of a triangle mesh.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Topology {
    pub neighbour_offsets: Vec<u32>,
    pub neighbours: Vec<u32>,
    pub face_offsets: Vec<u32>,
    pub faces: Vec<u32>,
}

impl Topology {
    /// Builds both CSRs. Self-edges of degenerate triangles are dropped; a vertex used by no
    /// triangle gets empty rows (it has no neighbours and stays where it is).
    ///
    /// On all cores: the counting and fill passes claim slots with relaxed atomics (so rows
    /// fill in any order), then every row is sorted, which makes the result independent of
    /// the schedule and identical to a serial build.
    pub fn build(n_vertices: usize, triangles: &[[u32; 3]]) -> Topology {
        let n = n_vertices;
        // Pass 1: count corner incidences (an upper bound of the 1-ring with duplicates).
        let count: Vec<AtomicU32> = (0..n + 1).map(|_| AtomicU32::new(0)).collect();
        triangles.par_chunks(PAR_TRIANGLES).for_each(|ts| {
            for t in ts {
                for &v in t {
                    count[v as usize + 1].fetch_add(1, Relaxed);
                }
            }
        });
        let mut face_offsets: Vec<u32> = count.into_iter().map(AtomicU32::into_inner).collect();
        for i in 0..n {
            face_offsets[i + 1] += face_offsets[i];
        }
        // Pass 2: fill vertex→face and the raw 1-ring (2 per corner), each slot claimed once.
        let total = face_offsets[n] as usize;
        let cursor: Vec<AtomicU32> = face_offsets[..n]
            .iter()
            .map(|&o| AtomicU32::new(o))
            .collect();
        let faces: Vec<AtomicU32> = (0..total).map(|_| AtomicU32::new(0)).collect();
        let raw: Vec<AtomicU32> = (0..2 * total).map(|_| AtomicU32::new(0)).collect();
        triangles
            .par_chunks(PAR_TRIANGLES)
            .enumerate()
            .for_each(|(chunk, ts)| {
                for (k_face, t) in ts.iter().enumerate() {
                    let f = (chunk * PAR_TRIANGLES + k_face) as u32;
                    for k in 0..3 {
                        let c = cursor[t[k] as usize].fetch_add(1, Relaxed) as usize;
                        faces[c].store(f, Relaxed);
                        raw[2 * c].store(t[(k + 1) % 3], Relaxed);
                        raw[2 * c + 1].store(t[(k + 2) % 3], Relaxed);
                    }
                }
            });
        drop(cursor);
        let mut faces: Vec<u32> = faces.into_iter().map(AtomicU32::into_inner).collect();
        let mut raw: Vec<u32> = raw.into_iter().map(AtomicU32::into_inner).collect();
        // Pass 3: per row, sort the faces; sort the 1-ring, drop duplicates and self-edges,
        // compact it to the front of its own segment and note its length.
        let mut lengths = vec![0u32; n];
        for_row_chunks(
            &face_offsets,
            &mut faces,
            &mut raw,
            &mut lengths,
            |rows, base, faces, raw, lengths| {
                for (r, i) in rows.clone().enumerate() {
                    let (b, e) = (
                        (face_offsets[i] - base) as usize,
                        (face_offsets[i + 1] - base) as usize,
                    );
                    faces[b..e].sort_unstable();
                    let row = &mut raw[2 * b..2 * e];
                    row.sort_unstable();
                    let mut write = 0usize;
                    let mut last = u32::MAX;
                    for k in 0..row.len() {
                        let j = row[k];
                        if j != last && j as usize != i {
                            row[write] = j;
                            write += 1;
                        }
                        last = j;
                    }
                    lengths[r] = write as u32;
                }
            },
        );
        // Pass 4: close the gaps (a forward move, rows in order).
        let mut neighbour_offsets = vec![0u32; n + 1];
        let mut write = 0usize;
        for i in 0..n {
            let b = 2 * face_offsets[i] as usize;
            let len = lengths[i] as usize;
            raw.copy_within(b..b + len, write);
            write += len;
            neighbour_offsets[i + 1] = write as u32;
        }
        raw.truncate(write);
        raw.shrink_to_fit();
        Topology {
            neighbour_offsets,
            neighbours: raw,
            face_offsets,
            faces,
        }
    }

    /// The topology of the same mesh with vertices renumbered (`new_to_old`/`old_to_new`) and
    /// faces renumbered (`face_old_to_new`): what [`Topology::build`] gives for the renumbered
    /// triangles, without the counting passes (each new row is an old row, mapped and sorted).
    pub fn permuted(
        &self,
        new_to_old: &[u32],
        old_to_new: &[u32],
        face_old_to_new: &[u32],
    ) -> Topology {
        let n = self.vertex_count();
        assert_eq!(
            new_to_old.len(),
            n,
            "vertex permutation of the wrong length"
        );
        let row_offsets = |offsets: &[u32]| {
            let mut out = vec![0u32; n + 1];
            for (k, &o) in new_to_old.iter().enumerate() {
                let o = o as usize;
                out[k + 1] = out[k] + offsets[o + 1] - offsets[o];
            }
            out
        };
        let neighbour_offsets = row_offsets(&self.neighbour_offsets);
        let face_offsets = row_offsets(&self.face_offsets);
        let mut neighbours = vec![0u32; self.neighbours.len()];
        let mut faces = vec![0u32; self.faces.len()];
        par_rows(&neighbour_offsets, &mut neighbours, |k, row| {
            let src = self.neighbours_of(new_to_old[k] as usize);
            for (d, &j) in row.iter_mut().zip(src) {
                *d = old_to_new[j as usize];
            }
            row.sort_unstable();
        });
        par_rows(&face_offsets, &mut faces, |k, row| {
            let src = self.faces_of(new_to_old[k] as usize);
            for (d, &f) in row.iter_mut().zip(src) {
                *d = face_old_to_new[f as usize];
            }
            row.sort_unstable();
        });
        Topology {
            neighbour_offsets,
            neighbours,
            face_offsets,
            faces,
        }
    }

    pub fn vertex_count(&self) -> usize {
        self.neighbour_offsets.len().saturating_sub(1)
    }

    /// The 1-ring of vertex `i`.
    pub fn neighbours_of(&self, i: usize) -> &[u32] {
        &self.neighbours[self.neighbour_offsets[i] as usize..self.neighbour_offsets[i + 1] as usize]
    }

    /// The triangles touching vertex `i`.
    pub fn faces_of(&self, i: usize) -> &[u32] {
        &self.faces[self.face_offsets[i] as usize..self.face_offsets[i + 1] as usize]
    }

    /// A copy whose listed vertices have empty 1-rings, so every Laplacian step leaves them
    /// in place (boundary pinning) while normals still see all faces.
    pub fn with_pinned(&self, pinned: &[bool]) -> Topology {
        let n = self.vertex_count();
        let mut offsets = vec![0u32; n + 1];
        let mut neighbours = Vec::with_capacity(self.neighbours.len());
        for i in 0..n {
            if !pinned.get(i).copied().unwrap_or(false) {
                neighbours.extend_from_slice(self.neighbours_of(i));
            }
            offsets[i + 1] = neighbours.len() as u32;
        }
        Topology {
            neighbour_offsets: offsets,
            neighbours,
            face_offsets: self.face_offsets.clone(),
            faces: self.faces.clone(),
        }
    }

    /// Vertices on an open boundary: an edge used by exactly one triangle.
    /// Non-manifold edges (three or more triangles) are not boundary.
    ///
    /// Each vertex counts its own edges (the other corners of its faces, sorted: O(d log d)
    /// for valence d, whatever the valence), so rows are independent and run on all cores.
    pub fn boundary_vertices(&self, triangles: &[[u32; 3]]) -> Vec<bool> {
        let n = self.vertex_count();
        (0..n)
            .into_par_iter()
            .with_min_len(4096)
            .map_init(Vec::new, |corners: &mut Vec<u32>, i| {
                corners.clear();
                // A face listed twice (it names i twice) counts twice, as it touches i twice.
                for &f in self.faces_of(i) {
                    let t = triangles[f as usize];
                    for (k, &j) in t.iter().enumerate() {
                        if j as usize != i && !t[..k].contains(&j) {
                            corners.push(j);
                        }
                    }
                }
                corners.sort_unstable();
                corners.chunk_by(|a, b| a == b).any(|run| run.len() == 1)
            })
            .collect()
    }

    /// Bytes of the CSR arrays (for memory reports).
    pub fn bytes(&self) -> usize {
        4 * (self.neighbour_offsets.len()
            + self.neighbours.len()
            + self.face_offsets.len()
            + self.faces.len())
    }
}

/// Runs `f` on chunks of [`PAR_ROWS`] rows in parallel, handing each the rows' range, the
/// offset of its first row, and its slices of `faces` (rows by `offsets`), `raw` (two
/// entries per face entry) and `lengths` (one per row).
fn for_row_chunks<F>(offsets: &[u32], faces: &mut [u32], raw: &mut [u32], lengths: &mut [u32], f: F)
where
    F: Fn(std::ops::Range<usize>, u32, &mut [u32], &mut [u32], &mut [u32]) + Sync,
{
    let n = lengths.len();
    let mut tasks = Vec::with_capacity(n / PAR_ROWS + 1);
    let (mut faces, mut raw, mut lengths) = (faces, raw, lengths);
    let mut a = 0usize;
    while a < n {
        let b = (a + PAR_ROWS).min(n);
        let m = (offsets[b] - offsets[a]) as usize;
        let (fh, ft) = std::mem::take(&mut faces).split_at_mut(m);
        let (rh, rt) = std::mem::take(&mut raw).split_at_mut(2 * m);
        let (lh, lt) = std::mem::take(&mut lengths).split_at_mut(b - a);
        tasks.push((a..b, offsets[a], fh, rh, lh));
        (faces, raw, lengths) = (ft, rt, lt);
        a = b;
    }
    tasks
        .into_par_iter()
        .for_each(|(rows, base, fh, rh, lh)| f(rows, base, fh, rh, lh));
}

/// Runs `f(row, slice)` for every CSR row of `out` (rows by `offsets`), in parallel chunks.
fn par_rows<F>(offsets: &[u32], out: &mut [u32], f: F)
where
    F: Fn(usize, &mut [u32]) + Sync,
{
    let n = offsets.len() - 1;
    let mut tasks = Vec::with_capacity(n / PAR_ROWS + 1);
    let mut rest = out;
    let mut a = 0usize;
    while a < n {
        let b = (a + PAR_ROWS).min(n);
        let (head, tail) =
            std::mem::take(&mut rest).split_at_mut((offsets[b] - offsets[a]) as usize);
        tasks.push((a..b, head));
        rest = tail;
        a = b;
    }
    tasks.into_par_iter().for_each(|(rows, mut chunk)| {
        for k in rows {
            let (head, tail) =
                std::mem::take(&mut chunk).split_at_mut((offsets[k + 1] - offsets[k]) as usize);
            f(k, head);
            chunk = tail;
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tetrahedron() {
        let tris = [[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]];
        let t = Topology::build(5, &tris);
        assert_eq!(t.neighbours_of(0), &[1, 2, 3]);
        assert_eq!(t.neighbours_of(3), &[0, 1, 2]);
        assert!(t.neighbours_of(4).is_empty());
        assert_eq!(t.faces_of(1), &[0, 1, 2]);
        assert!(t.boundary_vertices(&tris).iter().all(|b| !b));
    }

    #[test]
    fn degenerate_triangle_has_no_self_edge() {
        let t = Topology::build(3, &[[0, 0, 1], [1, 2, 0]]);
        assert_eq!(t.neighbours_of(0), &[1, 2]);
    }

    #[test]
    fn open_square_is_all_boundary_and_pinning_empties_rows() {
        let tris = [[0, 1, 2], [0, 2, 3]];
        let t = Topology::build(4, &tris);
        assert!(t.boundary_vertices(&tris).iter().all(|&b| b));
        let p = t.with_pinned(&[true, false, false, false]);
        assert!(p.neighbours_of(0).is_empty());
        assert_eq!(p.neighbours_of(1), t.neighbours_of(1));
    }

    /// A serial build as the code had it before the parallel passes: the reference the
    /// parallel build must equal entry for entry.
    fn serial(n: usize, triangles: &[[u32; 3]]) -> Topology {
        let mut faces: Vec<Vec<u32>> = vec![Vec::new(); n];
        let mut ring: Vec<Vec<u32>> = vec![Vec::new(); n];
        for (f, t) in triangles.iter().enumerate() {
            for k in 0..3 {
                faces[t[k] as usize].push(f as u32);
                for j in [t[(k + 1) % 3], t[(k + 2) % 3]] {
                    if j != t[k] {
                        ring[t[k] as usize].push(j);
                    }
                }
            }
        }
        let mut t = Topology {
            neighbour_offsets: vec![0],
            face_offsets: vec![0],
            ..Default::default()
        };
        for i in 0..n {
            ring[i].sort_unstable();
            ring[i].dedup();
            t.neighbours.extend(&ring[i]);
            t.faces.extend(&faces[i]);
            t.neighbour_offsets.push(t.neighbours.len() as u32);
            t.face_offsets.push(t.faces.len() as u32);
        }
        t
    }

    #[test]
    fn parallel_build_equals_the_serial_one_on_a_mesh_of_many_chunks() {
        let m = crate::mesh::generate::icosphere(6, 1.0);
        let mut tris = m.triangles.clone();
        tris.push([3, 3, 7]); // degenerate: vertex 3 lists this face twice
        let n = m.positions.len() + 1; // and one isolated vertex
        assert!(tris.len() > 2 * PAR_TRIANGLES && n > 2 * PAR_ROWS);
        let t = Topology::build(n, &tris);
        assert_eq!(t, serial(n, &tris));
        assert!(t.neighbours_of(n - 1).is_empty());
    }

    #[test]
    fn permuted_equals_a_build_of_the_renumbered_triangles() {
        use crate::mesh::reorder::rcm;
        let m = crate::mesh::generate::icosphere(4, 1.0);
        let t = Topology::build(m.positions.len(), &m.triangles);
        let p = rcm(&t);
        let face_new_to_old = p.triangle_order(&m.triangles);
        let mut face_old_to_new = vec![0u32; face_new_to_old.len()];
        for (k, &f) in face_new_to_old.iter().enumerate() {
            face_old_to_new[f as usize] = k as u32;
        }
        let got = t.permuted(&p.new_to_old, &p.old_to_new, &face_old_to_new);
        let want = Topology::build(m.positions.len(), &p.triangles(&m.triangles));
        assert_eq!(got, want);
        assert_ne!(got, t, "RCM of an icosphere moves vertices");
    }

    #[test]
    fn boundary_of_a_high_valence_fan_is_its_rim_and_not_its_centre() {
        // A closed fan of 200k triangles around vertex 0 (a cone without base): the centre
        // is interior, every rim vertex is on the boundary (its rim edges have one face).
        let d = 200_000u32;
        let tris: Vec<[u32; 3]> = (0..d).map(|k| [0, 1 + k, 1 + (k + 1) % d]).collect();
        let t = Topology::build(d as usize + 1, &tris);
        assert_eq!(t.neighbours_of(0).len(), d as usize);
        let b = t.boundary_vertices(&tris);
        assert!(!b[0]);
        assert!(b[1..].iter().all(|&x| x));
    }
}
