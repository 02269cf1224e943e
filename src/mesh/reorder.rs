//! Vertex reordering for memory locality: a permutation applied to the mesh before upload
//! and undone on output. The Laplacian and normals kernels gather their neighbours'
//! positions; when neighbours have nearby indices those gathers hit the same cache lines,
//! so the bytes a kernel really moves approach the floor (each position read once).
//!
//! * [`Order::Rcm`]: reverse Cuthill–McKee, a breadth-first order from a low-degree vertex of
//!   each connected component, neighbours visited by ascending degree, reversed at the end.
//!   It minimises the bandwidth of the adjacency matrix (|i − j| over edges).
//! * [`Order::Morton`]: vertices sorted by the Z-order (Morton) code of their position on a
//!   2²¹ grid per axis — space-filling-curve locality without using the topology.
//!
//! Faces are renumbered too (sorted by their smallest new vertex index), so per-face and
//! per-vertex-fan reads walk memory forwards.

use std::borrow::Cow;

use rayon::prelude::*;

use super::Topology;

/// A vertex ordering.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Order {
    /// The file's order.
    #[default]
    None,
    /// Reverse Cuthill–McKee (breadth first by degree, reversed).
    Rcm,
    /// Z-order curve of the positions.
    Morton,
}

/// A permutation of vertices: `new_to_old[k]` is the old index of new vertex `k`,
/// `old_to_new[i]` the new index of old vertex `i`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Permutation {
    pub new_to_old: Vec<u32>,
    pub old_to_new: Vec<u32>,
}

impl Permutation {
    pub fn identity(n: usize) -> Permutation {
        let v: Vec<u32> = (0..n as u32).collect();
        Permutation {
            new_to_old: v.clone(),
            old_to_new: v,
        }
    }

    /// From `new_to_old`; panics unless it is a permutation of 0..n.
    pub fn from_new_to_old(new_to_old: Vec<u32>) -> Permutation {
        let mut old_to_new = vec![u32::MAX; new_to_old.len()];
        for (k, &o) in new_to_old.iter().enumerate() {
            assert!(
                old_to_new[o as usize] == u32::MAX,
                "vertex {o} appears twice in the permutation"
            );
            old_to_new[o as usize] = k as u32;
        }
        Permutation {
            new_to_old,
            old_to_new,
        }
    }

    pub fn len(&self) -> usize {
        self.new_to_old.len()
    }

    pub fn is_empty(&self) -> bool {
        self.new_to_old.is_empty()
    }

    /// Data in the new order (`out[k] = data[new_to_old[k]]`); a gather, on all cores.
    pub fn apply<T: Copy + Send + Sync>(&self, data: &[T]) -> Vec<T> {
        self.new_to_old
            .par_iter()
            .map(|&o| data[o as usize])
            .collect()
    }

    /// Data back in the old order (`out[i] = data[old_to_new[i]]`).
    pub fn undo<T: Copy + Send + Sync>(&self, data: &[T]) -> Vec<T> {
        self.old_to_new
            .par_iter()
            .map(|&k| data[k as usize])
            .collect()
    }

    /// [`Permutation::undo`] with `f` applied on the way (one pass, one allocation: the
    /// chain's read-back converts and re-centres as it un-permutes).
    pub fn undo_map<T: Copy + Send + Sync, U: Send>(
        &self,
        data: &[T],
        f: impl Fn(T) -> U + Send + Sync,
    ) -> Vec<U> {
        self.old_to_new
            .par_iter()
            .map(|&k| f(data[k as usize]))
            .collect()
    }

    /// Triangles with renumbered vertices, sorted by their smallest new vertex (stable, so
    /// equal keys keep the file's order); corner order, hence orientation, is kept.
    pub fn triangles(&self, triangles: &[[u32; 3]]) -> Vec<[u32; 3]> {
        self.triangle_order(triangles)
            .into_par_iter()
            .map(|f| triangles[f as usize].map(|v| self.old_to_new[v as usize]))
            .collect()
    }

    /// The face order of [`Permutation::triangles`]: `out[k]` is the old index of new face
    /// `k`. A counting sort on the smallest new corner (O(faces + vertices), stable).
    pub fn triangle_order(&self, triangles: &[[u32; 3]]) -> Vec<u32> {
        let key = |t: &[u32; 3]| {
            t.iter()
                .map(|&v| self.old_to_new[v as usize])
                .min()
                .expect("three corners") as usize
        };
        let mut start = vec![0u32; self.len() + 1];
        for t in triangles {
            start[key(t) + 1] += 1;
        }
        for k in 0..self.len() {
            start[k + 1] += start[k];
        }
        let mut out = vec![0u32; triangles.len()];
        for (f, t) in triangles.iter().enumerate() {
            let c = &mut start[key(t)];
            out[*c as usize] = f as u32;
            *c += 1;
        }
        out
    }
}

/// A mesh's positions, faces and topology in a vertex order: borrowed where the order is
/// the file's, else renumbered by [`Permutation`] (faces in [`Permutation::triangle_order`],
/// the topology permuted rather than built again). What a chain, the variant bench and the
/// ring's GL buffers all lay a mesh out with.
pub struct Reordered<'a> {
    pub perm: Permutation,
    pub positions: Cow<'a, [[f64; 3]]>,
    pub triangles: Cow<'a, [[u32; 3]]>,
    pub topology: Cow<'a, Topology>,
}

impl<'a> Reordered<'a> {
    /// The mesh in `order` ([`permutation`]); [`Order::None`] borrows it as it is.
    pub fn new(
        order: Order,
        positions: &'a [[f64; 3]],
        triangles: &'a [[u32; 3]],
        topology: &'a Topology,
    ) -> Reordered<'a> {
        if order == Order::None {
            return Reordered {
                perm: Permutation::identity(positions.len()),
                positions: Cow::Borrowed(positions),
                triangles: Cow::Borrowed(triangles),
                topology: Cow::Borrowed(topology),
            };
        }
        let perm = permutation(order, positions, topology);
        let (tris, topo) = permute_mesh(&perm, triangles, topology);
        Reordered {
            positions: Cow::Owned(perm.apply(positions)),
            triangles: Cow::Owned(tris),
            topology: Cow::Owned(topo),
            perm,
        }
    }
}

/// `triangles` and `topology` renumbered by `perm` (faces in the permutation's order), with
/// the topology permuted rather than built again.
pub fn permute_mesh(
    perm: &Permutation,
    triangles: &[[u32; 3]],
    topology: &Topology,
) -> (Vec<[u32; 3]>, Topology) {
    let face_new_to_old = perm.triangle_order(triangles);
    let mut face_old_to_new = vec![0u32; face_new_to_old.len()];
    for (k, &f) in face_new_to_old.iter().enumerate() {
        face_old_to_new[f as usize] = k as u32;
    }
    let tris: Vec<[u32; 3]> = face_new_to_old
        .par_iter()
        .map(|&f| triangles[f as usize].map(|v| perm.old_to_new[v as usize]))
        .collect();
    let topo = topology.permuted(&perm.new_to_old, &perm.old_to_new, &face_old_to_new);
    (tris, topo)
}

/// The permutation `order` gives for a mesh.
pub fn permutation(order: Order, positions: &[[f64; 3]], topology: &Topology) -> Permutation {
    match order {
        Order::None => Permutation::identity(positions.len()),
        Order::Rcm => rcm(topology),
        Order::Morton => morton(positions),
    }
}

/// Reverse Cuthill–McKee over the 1-ring.
pub fn rcm(topology: &Topology) -> Permutation {
    let n = topology.vertex_count();
    let degree = |i: usize| topology.neighbour_offsets[i + 1] - topology.neighbour_offsets[i];
    let mut seen = vec![false; n];
    let mut order: Vec<u32> = Vec::with_capacity(n);
    // Start each component at its lowest-degree unvisited vertex: scan vertices by degree.
    let mut by_degree: Vec<u32> = (0..n as u32).collect();
    // (degree, index) keys are unique: an unstable parallel sort gives the one order.
    by_degree.par_sort_unstable_by_key(|&i| (degree(i as usize), i));
    let mut ring: Vec<u32> = Vec::new();
    for &start in &by_degree {
        if seen[start as usize] {
            continue;
        }
        seen[start as usize] = true;
        let mut head = order.len();
        order.push(start);
        while head < order.len() {
            let v = order[head] as usize;
            head += 1;
            ring.clear();
            ring.extend(
                topology
                    .neighbours_of(v)
                    .iter()
                    .copied()
                    .filter(|&j| !seen[j as usize]),
            );
            ring.sort_by_key(|&j| (degree(j as usize), j));
            for &j in &ring {
                seen[j as usize] = true;
                order.push(j);
            }
        }
    }
    order.reverse();
    Permutation::from_new_to_old(order)
}

/// Z-order of the positions on a 2²¹-cell grid per axis over the bounding box.
pub fn morton(positions: &[[f64; 3]]) -> Permutation {
    let (lo, hi) = super::bounds(positions);
    let scale: Vec<f64> = (0..3)
        .map(|k| {
            let e = hi[k] - lo[k];
            if e > 0.0 {
                ((1u64 << 21) - 1) as f64 / e
            } else {
                0.0
            }
        })
        .collect();
    let spread = |mut x: u64| {
        x &= 0x1f_ffff;
        x = (x | x << 32) & 0x1f00000000ffff;
        x = (x | x << 16) & 0x1f0000ff0000ff;
        x = (x | x << 8) & 0x100f00f00f00f00f;
        x = (x | x << 4) & 0x10c30c30c30c30c3;
        x = (x | x << 2) & 0x1249249249249249;
        x
    };
    let mut keyed: Vec<(u64, u32)> = positions
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let c = |k: usize| ((p[k] - lo[k]) * scale[k]) as u64;
            (
                spread(c(0)) | spread(c(1)) << 1 | spread(c(2)) << 2,
                i as u32,
            )
        })
        .collect();
    keyed.sort_unstable();
    Permutation::from_new_to_old(keyed.into_iter().map(|(_, i)| i).collect())
}

/// Mean |i − j| over the 1-ring entries: the locality a gather sees (smaller is better).
pub fn mean_index_distance(topology: &Topology) -> f64 {
    let n = topology.vertex_count();
    let mut total = 0u64;
    for i in 0..n {
        for &j in topology.neighbours_of(i) {
            total += (i as i64 - j as i64).unsigned_abs();
        }
    }
    total as f64 / topology.neighbours.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::generate;

    fn shuffled_sphere() -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let m = generate::icosphere(4, 1.0);
        // A deterministic shuffle so the file order has no locality left.
        let mut rng = generate::Rng::new(7);
        let mut order: Vec<u32> = (0..m.positions.len() as u32).collect();
        for i in (1..order.len()).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            order.swap(i, j);
        }
        let p = Permutation::from_new_to_old(order);
        (p.apply(&m.positions), p.triangles(&m.triangles))
    }

    #[test]
    fn every_order_is_a_permutation_that_round_trips_and_keeps_the_mesh() {
        let (pos, tris) = shuffled_sphere();
        let topo = Topology::build(pos.len(), &tris);
        for order in [Order::None, Order::Rcm, Order::Morton] {
            let p = permutation(order, &pos, &topo);
            assert_eq!(p.len(), pos.len());
            let mut seen = p.new_to_old.clone();
            seen.sort_unstable();
            assert_eq!(seen, (0..pos.len() as u32).collect::<Vec<_>>());
            let moved = p.apply(&pos);
            assert_eq!(p.undo(&moved), pos, "{order:?} does not undo");
            // Every triangle survives with the same corners (as points) and orientation.
            let t2 = p.triangles(&tris);
            let key = |t: [[f64; 3]; 3]| {
                // Rotate so the smallest point comes first: orientation-preserving.
                let k = (0..3)
                    .min_by(|&a, &b| t[a].partial_cmp(&t[b]).unwrap())
                    .unwrap();
                [t[k], t[(k + 1) % 3], t[(k + 2) % 3]].map(|q| q.map(f64::to_bits))
            };
            let mut a: Vec<_> = tris
                .iter()
                .map(|t| key(t.map(|v| pos[v as usize])))
                .collect();
            let mut b: Vec<_> = t2
                .iter()
                .map(|t| key(t.map(|v| moved[v as usize])))
                .collect();
            a.sort();
            b.sort();
            assert_eq!(a, b, "{order:?} changed the surface");
        }
    }

    #[test]
    fn rcm_and_morton_improve_locality_of_a_shuffled_mesh() {
        let (pos, tris) = shuffled_sphere();
        let topo = Topology::build(pos.len(), &tris);
        let before = mean_index_distance(&topo);
        for order in [Order::Rcm, Order::Morton] {
            let p = permutation(order, &pos, &topo);
            let t2 = p.triangles(&tris);
            let after = mean_index_distance(&Topology::build(pos.len(), &t2));
            assert!(
                after < before / 10.0,
                "{order:?}: mean |i−j| {after:.0} vs shuffled {before:.0}"
            );
        }
    }

    #[test]
    fn triangle_order_is_the_stable_sort_by_smallest_new_corner() {
        let (pos, tris) = shuffled_sphere();
        let p = rcm(&Topology::build(pos.len(), &tris));
        let mut want: Vec<u32> = (0..tris.len() as u32).collect();
        want.sort_by_key(|&f| {
            tris[f as usize]
                .iter()
                .map(|&v| p.old_to_new[v as usize])
                .min()
        });
        assert_eq!(p.triangle_order(&tris), want);
    }

    #[test]
    fn rcm_covers_several_components() {
        let mut m = generate::icosphere(1, 1.0);
        let n = m.positions.len() as u32;
        let extra: Vec<[u32; 3]> = m.triangles.iter().map(|t| t.map(|v| v + n)).collect();
        let copy = m.positions.clone();
        m.positions.extend(copy);
        m.triangles.extend(extra);
        m.positions.push([9.0, 9.0, 9.0]); // isolated
        let topo = Topology::build(m.positions.len(), &m.triangles);
        let p = rcm(&topo);
        assert_eq!(p.len(), m.positions.len());
    }
}
