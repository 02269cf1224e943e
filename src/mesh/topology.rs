//! Welded mesh topology in compressed sparse rows, built once by counting passes.
//!
//! * 1-ring: `neighbour_offsets[i]..neighbour_offsets[i+1]` indexes `neighbours`, the unique
//!   vertices sharing an edge with `i`, ascending (a fixed order makes every sum deterministic).
//! * vertex→face: `face_offsets`/`faces`, the triangles touching each vertex, ascending.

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
    pub fn build(n_vertices: usize, triangles: &[[u32; 3]]) -> Topology {
        let n = n_vertices;
        // Pass 1: count corner incidences (an upper bound of the 1-ring with duplicates).
        let mut count = vec![0u32; n + 1];
        for t in triangles {
            for &v in t {
                count[v as usize + 1] += 1;
            }
        }
        let mut face_offsets = count.clone();
        for i in 0..n {
            face_offsets[i + 1] += face_offsets[i];
        }
        // Pass 2: fill vertex→face (ascending by construction) and the raw 1-ring (2 per corner).
        let mut faces = vec![0u32; face_offsets[n] as usize];
        let mut raw = vec![0u32; 2 * face_offsets[n] as usize];
        let mut cursor: Vec<u32> = face_offsets[..n].to_vec();
        for (f, t) in triangles.iter().enumerate() {
            for k in 0..3 {
                let v = t[k] as usize;
                let c = cursor[v] as usize;
                faces[c] = f as u32;
                raw[2 * c] = t[(k + 1) % 3];
                raw[2 * c + 1] = t[(k + 2) % 3];
                cursor[v] += 1;
            }
        }
        // Pass 3: per row, sort, drop duplicates and self-edges, compact in place.
        let mut neighbour_offsets = vec![0u32; n + 1];
        let mut write = 0usize;
        for i in 0..n {
            let (b, e) = (
                2 * face_offsets[i] as usize,
                2 * face_offsets[i + 1] as usize,
            );
            raw[b..e].sort_unstable();
            let mut last = u32::MAX;
            for r in b..e {
                let j = raw[r];
                if j != last && j as usize != i {
                    raw[write] = j;
                    write += 1;
                }
                last = j;
            }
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
    pub fn boundary_vertices(&self, triangles: &[[u32; 3]]) -> Vec<bool> {
        let n = self.vertex_count();
        let mut on_boundary = vec![false; n];
        for i in 0..n {
            for &j in self.neighbours_of(i) {
                if (j as usize) < i {
                    continue;
                }
                // Count triangles containing edge (i, j) among i's faces.
                let shared = self
                    .faces_of(i)
                    .iter()
                    .filter(|&&f| triangles[f as usize].contains(&j))
                    .count();
                if shared == 1 {
                    on_boundary[i] = true;
                    on_boundary[j as usize] = true;
                }
            }
        }
        on_boundary
    }

    /// Bytes of the CSR arrays (for memory reports).
    pub fn bytes(&self) -> usize {
        4 * (self.neighbour_offsets.len()
            + self.neighbours.len()
            + self.face_offsets.len()
            + self.faces.len())
    }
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
}
