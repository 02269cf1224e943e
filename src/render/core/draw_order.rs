//! Triangle orders for the GPU: the post-transform vertex cache (meshoptimizer) and spatial
//! blocks for the parallel pass; split from gpu_mesh.rs, which uploads what these order.

use rayon::prelude::*;

use super::gpu_mesh::VEC4_BYTES;

/// Reorders the triangles of `indices` (corners, hence winding, kept) for the post-transform
/// vertex cache with meshoptimizer's `optimizeVertexCache`. Why: a file's face order (or a
/// shuffled one) makes the GPU shade each vertex several times; the index order is free, the
/// vertex order is the smoothing state. Its restarts scan vertices in index order, so after an
/// RCM renumbering the draw also walks the buffers front to back.
pub fn cache_order(indices: &mut [u32], vertex_count: usize) {
    if indices.len() < 6 || !indices.len().is_multiple_of(3) {
        return;
    }
    let t0 = std::time::Instant::now();
    let triangles = indices.len() / 3;
    if triangles <= PARALLEL_CACHE_ORDER_ABOVE {
        meshopt::optimize_vertex_cache_in_place(indices, vertex_count);
    } else {
        // Blocks of spatially local triangles ordered independently on all cores: the cache
        // holds 16–32 vertices, so a block of 65k triangles loses only its seams, and the
        // serial pass (seconds on a 14M-triangle mesh) would dwarf the frame it serves.
        indices
            .par_chunks_mut(3 * CACHE_BLOCK_TRIANGLES)
            .for_each(|block| {
                let mut ids = block.to_vec();
                ids.sort_unstable();
                ids.dedup();
                let mut local: Vec<u32> = block
                    .iter()
                    .map(|v| ids.binary_search(v).unwrap_or_else(|i| i) as u32)
                    .collect();
                meshopt::optimize_vertex_cache_in_place(&mut local, ids.len());
                for (d, l) in block.iter_mut().zip(&local) {
                    *d = ids[*l as usize];
                }
            });
    }
    log::debug!(
        "vertex-cache order of {triangles} triangles: {:.1} ms",
        t0.elapsed().as_secs_f64() * 1e3
    );
}

/// Above this many triangles [`cache_order`] works in blocks on all cores.
pub const PARALLEL_CACHE_ORDER_ABOVE: usize = 4 * CACHE_BLOCK_TRIANGLES;
/// Triangles per independently ordered block of [`cache_order`].
pub const CACHE_BLOCK_TRIANGLES: usize = 1 << 16;

/// Sorts whole triangles (corners and winding kept) by the Morton code of their centroid, so
/// that contiguous blocks are spatially local whatever order the file had (what the blocked
/// [`cache_order`] needs). Only worth it above [`PARALLEL_CACHE_ORDER_ABOVE`].
pub fn spatial_order(indices: &mut [u32], positions: &[[f32; 4]]) {
    if indices.len() / 3 <= PARALLEL_CACHE_ORDER_ABOVE {
        return;
    }
    let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
    for p in positions {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let scale: [f32; 3] = std::array::from_fn(|a| {
        let e = hi[a] - lo[a];
        if e > 0.0 && e.is_finite() {
            1023.0 / e
        } else {
            0.0
        }
    });
    let spread = |mut x: u64| {
        // 10 bits → every third bit (the classic Morton spread).
        x &= 0x3ff;
        x = (x | (x << 16)) & 0x030000ff;
        x = (x | (x << 8)) & 0x0300f00f;
        x = (x | (x << 4)) & 0x030c30c3;
        (x | (x << 2)) & 0x09249249
    };
    let mut keyed: Vec<(u32, [u32; 3])> = indices
        .par_chunks_exact(3)
        .map(|t| {
            let mut code = 0u64;
            for a in 0..3 {
                let c = t
                    .iter()
                    .map(|&v| positions.get(v as usize).map_or(0.0, |p| p[a]))
                    .sum::<f32>()
                    / 3.0;
                let q = ((c - lo[a]) * scale[a]).clamp(0.0, 1023.0) as u64;
                code |= spread(q) << a;
            }
            (code as u32, [t[0], t[1], t[2]])
        })
        .collect();
    keyed.par_sort_by_key(|k| k.0);
    for (d, (_, t)) in indices.chunks_exact_mut(3).zip(&keyed) {
        d.copy_from_slice(t);
    }
}

/// Machine-independent figures of a draw order (meshoptimizer's analyzers).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct OrderStats {
    /// Average cache miss ratio: vertices shaded per triangle (FIFO of 16; ≥ 0.5, 3 = no reuse).
    pub acmr: f64,
    /// Average transformed vertex ratio: vertices shaded per vertex (1 = each once).
    pub atvr: f64,
    /// Bytes fetched from a `vec4` buffer over its size (direct-mapped cache model; 1 = each
    /// line once).
    pub overfetch: f64,
}

impl OrderStats {
    pub fn of(indices: &[u32], vertex_count: usize) -> OrderStats {
        let c = meshopt::analyze_vertex_cache(indices, vertex_count, 16, 0, 0);
        let f = meshopt::analyze_vertex_fetch(indices, vertex_count, VEC4_BYTES);
        OrderStats {
            acmr: c.acmr as f64,
            atvr: c.atvr as f64,
            overfetch: f.overfetch as f64,
        }
    }
}
