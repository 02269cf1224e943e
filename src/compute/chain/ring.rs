//! The ring layout's host side: each vertex's 1-ring in fan order, so the Laplacian's rows
//! double as the face list of the fused normals pass (`kernels/ring.cl`), with each row's
//! kind (closed, open, irregular) in the top two bits of its start.

use rayon::prelude::*;

use crate::mesh::Topology;

/// The ring layout of a mesh: the 1-ring of each vertex in fan order where the vertex is
/// manifold, with its kind in the top two bits of its row start.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RingLayout {
    /// `n + 1` row starts; bits 30–31 of entry `i` are vertex `i`'s kind (0 closed, 1 open,
    /// 2 irregular); entry `n` has kind 0.
    pub offsets: Vec<u32>,
    pub ring: Vec<u32>,
    /// Irregular vertices, their fan rows and fan entries (b, c) for faces (i, b, c).
    pub list: Vec<u32>,
    pub list_offsets: Vec<u32>,
    pub list_fan: Vec<[u32; 2]>,
}

pub use crate::compute::program::{
    KIND_CLOSED, KIND_IRREGULAR, KIND_OPEN, RING_KIND_SHIFT, RING_OFFSET_MASK,
};

/// The two other corners of face `t` in its winding, seen from corner `i`: face (i, b, c)
/// gives (b, c). A face that names `i` twice uses its first corner `i`.
pub fn other_corners(t: [u32; 3], i: u32) -> [u32; 2] {
    let k = t.iter().position(|&x| x == i).unwrap_or(0);
    [t[(k + 1) % 3], t[(k + 2) % 3]]
}

impl RingLayout {
    /// Orders each vertex's 1-ring into its fan where it is one consistently wound fan
    /// (closed, or open at a boundary); other vertices keep the plain ring and go to the list.
    ///
    /// Chunks of vertices run on all cores, each into its own pieces, joined in vertex order:
    /// the layout does not depend on the schedule.
    pub fn build(topology: &Topology, triangles: &[[u32; 3]]) -> RingLayout {
        let n = topology.vertex_count();
        assert!(
            topology.neighbours.len() < RING_OFFSET_MASK as usize,
            "too many 1-ring entries for the ring layout"
        );
        /// One chunk's share: ring offsets relative to the chunk, its ring, its list.
        #[derive(Default)]
        struct Piece {
            offsets: Vec<u32>,
            ring: Vec<u32>,
            list: Vec<u32>,
            list_lengths: Vec<u32>,
            list_fan: Vec<[u32; 2]>,
        }
        const CHUNK: usize = 1 << 12;
        let pieces: Vec<Piece> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut p = Piece::default();
                let mut scratch = FanScratch::default();
                let mut pairs: Vec<[u32; 2]> = Vec::new();
                for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    pairs.clear();
                    pairs.extend(
                        topology
                            .faces_of(i)
                            .iter()
                            .map(|&f| other_corners(triangles[f as usize], i as u32)),
                    );
                    let start = p.ring.len() as u32;
                    let ring = topology.neighbours_of(i);
                    let kind = match fan_chain(i as u32, &pairs, ring.len(), &mut scratch) {
                        Some(kind) => {
                            p.ring.extend_from_slice(&scratch.chain);
                            kind
                        }
                        None => {
                            p.ring.extend_from_slice(ring);
                            p.list.push(i as u32);
                            p.list_fan.extend_from_slice(&pairs);
                            p.list_lengths.push(pairs.len() as u32);
                            KIND_IRREGULAR
                        }
                    };
                    p.offsets.push(start | kind << RING_KIND_SHIFT);
                }
                p
            })
            .collect();
        let mut out = RingLayout {
            offsets: Vec::with_capacity(n + 1),
            ring: Vec::with_capacity(topology.neighbours.len()),
            list_offsets: vec![0],
            ..Default::default()
        };
        for p in pieces {
            let base = out.ring.len() as u32;
            out.offsets.extend(p.offsets.iter().map(|&o| {
                let (kind, off) = (o >> RING_KIND_SHIFT, o & RING_OFFSET_MASK);
                (base + off) | kind << RING_KIND_SHIFT
            }));
            out.ring.extend_from_slice(&p.ring);
            out.list.extend_from_slice(&p.list);
            for len in p.list_lengths {
                let last = *out.list_offsets.last().expect("starts with 0");
                out.list_offsets.push(last + len);
            }
            out.list_fan.extend_from_slice(&p.list_fan);
        }
        out.offsets.push(out.ring.len() as u32);
        out
    }

    pub fn irregular(&self) -> usize {
        self.list.len()
    }
}

/// Reused buffers of [`fan_chain`] (one set per worker, not one per vertex).
#[derive(Default)]
struct FanScratch {
    /// The pairs sorted by their first corner: `next(b)` is a binary search.
    by_b: Vec<[u32; 2]>,
    cs: Vec<u32>,
    seen: Vec<u32>,
    /// The result.
    chain: Vec<u32>,
}

/// The fan of vertex `i` as a chain of neighbours (in `scratch.chain`), if its faces form
/// exactly one fan that visits each of its `ring_len` neighbours once: `Some(KIND_CLOSED)`
/// with `d` vertices for `d` faces around, `Some(KIND_OPEN)` with `d + 1` for a boundary fan.
/// O(d log d) for `d` faces around (sorts and binary searches), so one vertex of valence
/// 10⁶ costs milliseconds, not the O(d²) of a linear search per step.
fn fan_chain(i: u32, pairs: &[[u32; 2]], ring_len: usize, scratch: &mut FanScratch) -> Option<u32> {
    let FanScratch {
        by_b,
        cs,
        seen,
        chain,
    } = scratch;
    chain.clear();
    let d = pairs.len();
    if d == 0 {
        return (ring_len == 0).then_some(KIND_CLOSED);
    }
    if pairs.iter().any(|&[b, c]| b == i || c == i || b == c) {
        return None;
    }
    // Each b and each c at most once (one consistently wound fan).
    by_b.clear();
    by_b.extend_from_slice(pairs);
    by_b.sort_unstable_by_key(|p| p[0]);
    cs.clear();
    cs.extend(pairs.iter().map(|p| p[1]));
    cs.sort_unstable();
    if by_b.windows(2).any(|w| w[0][0] == w[1][0]) || cs.windows(2).any(|w| w[0] == w[1]) {
        return None;
    }
    let mut starts = by_b
        .iter()
        .map(|p| p[0])
        .filter(|b| cs.binary_search(b).is_err());
    let (kind, first) = match (starts.next(), starts.next()) {
        (None, _) => (KIND_CLOSED, pairs[0][0]),
        (Some(s), None) => (KIND_OPEN, s),
        _ => return None,
    };
    let next = |b: u32| {
        by_b.binary_search_by_key(&b, |p| p[0])
            .ok()
            .map(|k| by_b[k][1])
    };
    chain.push(first);
    let mut v = first;
    for _ in 0..d {
        v = next(v)?;
        chain.push(v);
    }
    if kind == KIND_CLOSED {
        // Back at the start after d faces; the chain lists each vertex once.
        if chain.pop() != Some(first) {
            return None;
        }
    }
    seen.clear();
    seen.extend_from_slice(chain);
    seen.sort_unstable();
    if seen.windows(2).any(|w| w[0] == w[1]) || seen.len() != ring_len {
        return None;
    }
    Some(kind)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::generate;

    #[test]
    fn ring_layout_orders_a_closed_mesh_into_fans() {
        let m = generate::icosphere(3, 1.0);
        let topo = Topology::build(m.positions.len(), &m.triangles);
        let r = RingLayout::build(&topo, &m.triangles);
        assert_eq!(r.irregular(), 0);
        assert_eq!(r.ring.len(), topo.neighbours.len());
        for i in 0..m.positions.len() {
            let b = (r.offsets[i] & RING_OFFSET_MASK) as usize;
            let e = (r.offsets[i + 1] & RING_OFFSET_MASK) as usize;
            assert_eq!(r.offsets[i] >> RING_KIND_SHIFT, KIND_CLOSED);
            let ring = &r.ring[b..e];
            let mut sorted = ring.to_vec();
            sorted.sort_unstable();
            assert_eq!(sorted, topo.neighbours_of(i));
            // Consecutive entries (wrapping) are faces of the mesh with i, wound as in the file.
            for k in 0..ring.len() {
                let (x, y) = (ring[k], ring[(k + 1) % ring.len()]);
                assert!(
                    m.triangles.iter().any(|t| {
                        (0..3)
                            .any(|c| t[c] == i as u32 && t[(c + 1) % 3] == x && t[(c + 2) % 3] == y)
                    }),
                    "vertex {i}: ({x}, {y}) is no face"
                );
            }
        }
    }

    #[test]
    fn ring_layout_marks_boundaries_open_and_non_manifold_irregular() {
        // A fan of 3 faces around vertex 0 (open), plus a second fan sharing vertex 0 only.
        let tris = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 5, 6]];
        let topo = Topology::build(7, &tris);
        let r = RingLayout::build(&topo, &tris);
        assert_eq!(r.offsets[0] >> RING_KIND_SHIFT, KIND_IRREGULAR);
        assert_eq!(r.list, vec![0]);
        assert_eq!(r.list_fan.len(), 4);
        // Vertex 2 sits on the boundary with faces (2,0,1) and (2,3,0): open fan 3,0,1.
        assert_eq!(r.offsets[2] >> RING_KIND_SHIFT, KIND_OPEN);
        let b = (r.offsets[2] & RING_OFFSET_MASK) as usize;
        let e = (r.offsets[3] & RING_OFFSET_MASK) as usize;
        assert_eq!(&r.ring[b..e], &[3, 0, 1]);
        // A degenerate face makes its vertices irregular rather than wrong.
        let tris = [[0, 0, 1], [0, 1, 2]];
        let topo = Topology::build(3, &tris);
        let r = RingLayout::build(&topo, &tris);
        assert!(r.list.contains(&0));
    }

    /// The ring of vertex `i` and its kind.
    fn ring_of(r: &RingLayout, i: usize) -> (u32, &[u32]) {
        let b = (r.offsets[i] & RING_OFFSET_MASK) as usize;
        let e = (r.offsets[i + 1] & RING_OFFSET_MASK) as usize;
        (r.offsets[i] >> RING_KIND_SHIFT, &r.ring[b..e])
    }

    #[test]
    fn a_200k_triangle_fan_vertex_is_ordered_in_fan_order() {
        // Issue 14 item 3: vertex 0 with 200,000 triangles around it (closed fan, a cone
        // without its base), listed in a shuffled face order so the chain must be found. The
        // old linear search per step took 14.7 s here; the time is the benchmark's, this
        // checks the order.
        let d = 200_000u32;
        let mut tris: Vec<[u32; 3]> = (0..d).map(|k| [0, 1 + k, 1 + (k + 1) % d]).collect();
        let mut rng = generate::Rng::new(3);
        for k in (1..tris.len()).rev() {
            tris.swap(k, (rng.next_u64() % (k as u64 + 1)) as usize);
        }
        let topo = Topology::build(d as usize + 1, &tris);
        let r = RingLayout::build(&topo, &tris);
        let (kind, ring) = ring_of(&r, 0);
        assert_eq!(kind, KIND_CLOSED);
        assert_eq!(ring.len(), d as usize);
        // Consecutive in the file's winding: each entry is followed by the next rim vertex.
        for w in 0..ring.len() {
            let (x, y) = (ring[w], ring[(w + 1) % ring.len()]);
            assert_eq!(y, 1 + x % d, "after {x} comes {y}");
        }
        // Rim vertices see 0 and two rim neighbours: an open fan each (the rim is a boundary).
        let (kind, ring) = ring_of(&r, 1);
        assert_eq!(kind, KIND_OPEN);
        assert_eq!(ring, &[2, 0, d]);
        assert_eq!(r.irregular(), 0);
    }

    #[test]
    fn a_100k_gon_fan_triangulated_gives_its_first_corner_one_open_fan() {
        // One 100,000-gon face, fan-triangulated from corner 0 as the OBJ reader does.
        let n = 100_000u32;
        let tris: Vec<[u32; 3]> = (1..n - 1).map(|k| [0, k, k + 1]).collect();
        let topo = Topology::build(n as usize, &tris);
        let r = RingLayout::build(&topo, &tris);
        let (kind, ring) = ring_of(&r, 0);
        assert_eq!(kind, KIND_OPEN);
        assert_eq!(ring, (1..n).collect::<Vec<_>>().as_slice());
        assert_eq!(r.irregular(), 0);
        // All of it is boundary but the fan's centre sees every corner.
        let b = topo.boundary_vertices(&tris);
        assert!(b.iter().all(|&x| x));
    }
}
