//! The bounding-volume hierarchy `kernels/ao.cl` casts its rays through: built once on the
//! host (median split on the longest axis of the centroids' box, breadth-first so every level
//! is one contiguous range the device refits in one launch), refit on the device when the
//! positions move (`bvh_refit`): same topology, new boxes, no rebuild.

use std::collections::VecDeque;

/// Triangles a leaf holds at most.
pub const LEAF_SIZE: usize = 4;

/// A BVH in the device's layout (see `kernels/ao.cl`).
#[derive(Clone, Debug, PartialEq)]
pub struct Bvh {
    /// Box corners, `xyz` used (float4 for the device's alignment).
    pub lo: Vec<[f32; 4]>,
    pub hi: Vec<[f32; 4]>,
    /// Inner node: (first child, 0), the second child next to it; leaf: (first triangle, count).
    pub link: Vec<[u32; 2]>,
    /// The triangles in leaf order, `w` unused.
    pub tris: Vec<[u32; 4]>,
    /// (first node, nodes) of each level, the root's first.
    pub levels: Vec<(u32, u32)>,
}

impl Bvh {
    /// Builds the hierarchy of `triangles` over `positions` (every index must be in range:
    /// the caller checks). A mesh without triangles gets one leaf holding a degenerate
    /// triangle, which no ray meets (its determinant is 0), so the device needs no special case.
    pub fn build(positions: &[[f32; 4]], triangles: &[[u32; 3]]) -> Bvh {
        let tri_box = |t: [u32; 3]| {
            let mut lo = [f32::INFINITY; 3];
            let mut hi = [f32::NEG_INFINITY; 3];
            for v in t {
                let p = positions[v as usize];
                for a in 0..3 {
                    lo[a] = lo[a].min(p[a]);
                    hi[a] = hi[a].max(p[a]);
                }
            }
            (lo, hi)
        };
        let mut order: Vec<u32> = (0..triangles.len() as u32).collect();
        let centroid: Vec<[f32; 3]> = triangles
            .iter()
            .map(|&t| {
                let (lo, hi) = tri_box(t);
                [0, 1, 2].map(|a| 0.5 * (lo[a] + hi[a]))
            })
            .collect();
        let mut bvh = Bvh {
            lo: Vec::new(),
            hi: Vec::new(),
            link: Vec::new(),
            tris: Vec::new(),
            levels: Vec::new(),
        };
        if triangles.is_empty() {
            bvh.lo
                .push([f32::INFINITY, f32::INFINITY, f32::INFINITY, 0.0]);
            bvh.hi
                .push([f32::NEG_INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY, 0.0]);
            bvh.link.push([0, 1]);
            bvh.tris.push([0; 4]);
            bvh.levels.push((0, 1));
            return bvh;
        }
        // Breadth first: a node's id is its place in the queue, so ids run level by level
        // and the two children pushed together are adjacent.
        let mut queue = VecDeque::from([(0usize, triangles.len(), 0usize)]);
        bvh.lo.push([0.0; 4]);
        bvh.hi.push([0.0; 4]);
        bvh.link.push([0; 2]);
        let mut node = 0usize;
        while let Some((start, end, depth)) = queue.pop_front() {
            let mut lo = [f32::INFINITY; 3];
            let mut hi = [f32::NEG_INFINITY; 3];
            let mut clo = [f32::INFINITY; 3];
            let mut chi = [f32::NEG_INFINITY; 3];
            for &t in &order[start..end] {
                let (a, b) = tri_box(triangles[t as usize]);
                let c = centroid[t as usize];
                for k in 0..3 {
                    lo[k] = lo[k].min(a[k]);
                    hi[k] = hi[k].max(b[k]);
                    clo[k] = clo[k].min(c[k]);
                    chi[k] = chi[k].max(c[k]);
                }
            }
            bvh.lo[node] = [lo[0], lo[1], lo[2], 0.0];
            bvh.hi[node] = [hi[0], hi[1], hi[2], 0.0];
            // Depths arrive in order, so a new depth starts the next level.
            if bvh.levels.len() == depth {
                bvh.levels.push((node as u32, 0));
            }
            bvh.levels[depth].1 += 1;
            if end - start <= LEAF_SIZE {
                bvh.link[node] = [bvh.tris.len() as u32, (end - start) as u32];
                for &t in &order[start..end] {
                    let [a, b, c] = triangles[t as usize];
                    bvh.tris.push([a, b, c, 0]);
                }
            } else {
                let axis = (0..3)
                    .max_by(|&a, &b| (chi[a] - clo[a]).total_cmp(&(chi[b] - clo[b])))
                    .unwrap_or(0);
                let mid = start + (end - start) / 2;
                order[start..end].select_nth_unstable_by(mid - start, |&a, &b| {
                    centroid[a as usize][axis].total_cmp(&centroid[b as usize][axis])
                });
                let child = bvh.link.len();
                bvh.link[node] = [child as u32, 0];
                for _ in 0..2 {
                    bvh.lo.push([0.0; 4]);
                    bvh.hi.push([0.0; 4]);
                    bvh.link.push([0; 2]);
                }
                queue.push_back((start, mid, depth + 1));
                queue.push_back((mid, end, depth + 1));
            }
            node += 1;
        }
        bvh
    }

    pub fn node_count(&self) -> usize {
        self.link.len()
    }

    /// Levels below the root (the traversal stack in `kernels/ao.cl` holds 64).
    pub fn depth(&self) -> usize {
        self.levels.len()
    }
}
