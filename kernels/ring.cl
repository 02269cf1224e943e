// The ring layout (the default): fewer bytes than the two-pass normals of normals.cl.
// Built after common.cl (real, real4), laplacian.cl and normals.cl (NORMAL_CANCELLATION).
// RING_KIND_*, RING_KIND_SHIFT, RING_OFFSET_MASK and PBRCL_WEIGHT_* come from the host as
// -D defines (compute::program::DEFINES), the one table Rust and OpenCL share.
//
// A manifold vertex's faces are implied by its 1-ring stored in fan order, (i, r_k, r_k+1):
// the Laplacian's CSR doubles as the face list and the normals pass reads nothing but
// positions and that CSR. The top two bits of a vertex's row start give its kind:
// RING_KIND_CLOSED (faces wrap around), RING_KIND_OPEN (a boundary vertex),
// RING_KIND_IRREGULAR (non-manifold, degenerate faces: the ring is plain and the "list"
// kernel handles its faces from a fan CSR of its own).

__kernel void laplacian_uniform_ring(__global const real4* restrict in,
                                     __global real4* restrict out,
                                     __global const uint* restrict offsets,
                                     __global const uint* restrict neighbours,
                                     const real s,
                                     const uint n)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const uint b = offsets[i] & RING_OFFSET_MASK;
    const uint e = offsets[i + 1] & RING_OFFSET_MASK;
    const real4 p = in[i];
    if (b == e) { out[i] = p; return; }
    real4 sum = (real4)(0);
    for (uint k = b; k < e; ++k) sum += in[neighbours[k]] - p;
    out[i] = p + (s / (real)(e - b)) * sum;
}

__kernel void laplacian_distance_ring(__global const real4* restrict in,
                                      __global real4* restrict out,
                                      __global const uint* restrict offsets,
                                      __global const uint* restrict neighbours,
                                      const real s,
                                      const uint n)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const uint b = offsets[i] & RING_OFFSET_MASK;
    const uint e = offsets[i + 1] & RING_OFFSET_MASK;
    const real4 p = in[i];
    real4 sum = (real4)(0);
    real total = 0;
    for (uint k = b; k < e; ++k) {
        const real4 d = in[neighbours[k]] - p;
        const real len = sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
        if (len > (real)0) {
            const real w = (real)1 / len;
            sum += w * d;
            total += w;
        }
    }
    out[i] = total > (real)0 ? p + (s / total) * sum : p;
}

#ifdef PBRCL_SMOOTH_WEIGHT
// The ring layout's smooth_weight forms: laplacian.cl's helpers on the masked row starts
// (vertex i in RCM order; the host permutes the weights).
__kernel void laplacian_uniform_ring_weighted(__global const real4* restrict in,
                                              __global real4* restrict out,
                                              __global const uint* restrict offsets,
                                              __global const uint* restrict neighbours,
                                              const real s,
                                              const uint n,
                                              __global const float* restrict weight)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    out[i] = weighted_uniform_at(in, neighbours, i, offsets[i] & RING_OFFSET_MASK,
                                 offsets[i + 1] & RING_OFFSET_MASK, (real)weight[i] * s);
}

__kernel void laplacian_distance_ring_weighted(__global const real4* restrict in,
                                               __global real4* restrict out,
                                               __global const uint* restrict offsets,
                                               __global const uint* restrict neighbours,
                                               const real s,
                                               const uint n,
                                               __global const float* restrict weight)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    out[i] = weighted_distance_at(in, neighbours, i, offsets[i] & RING_OFFSET_MASK,
                                  offsets[i + 1] & RING_OFFSET_MASK, (real)weight[i] * s);
}
#endif

// Adds face (p, b, c)'s contribution with u = b - p, v = c - p: the same weights as
// vertex_normals in normals.cl (PBRCL_WEIGHT_*), the same degeneracy rule.
static inline void add_face(const real4 u, const real4 v, const uint weighting,
                            const real min_cross, real4* sum, real* magnitude)
{
    const real4 fn = (real4)(u.y * v.z - u.z * v.y, u.z * v.x - u.x * v.z, u.x * v.y - u.y * v.x, 0);
    const real len = sqrt(fn.x * fn.x + fn.y * fn.y + fn.z * fn.z);
    if (len <= min_cross) return;
    if (weighting == PBRCL_WEIGHT_AREA) {
        *sum += fn;
        *magnitude += len;
    } else {
        real w = (real)1 / len;
        if (weighting == PBRCL_WEIGHT_ANGLE) {
            const real l1 = sqrt(u.x * u.x + u.y * u.y + u.z * u.z);
            const real l2 = sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
            real a = 0;
            if (l1 != (real)0 && l2 != (real)0)
                a = acos(clamp((u.x * v.x + u.y * v.y + u.z * v.z) / (l1 * l2), (real)-1, (real)1));
            w *= a;
        }
        *sum += w * fn;
        *magnitude += w * len;
    }
}

static inline void store_normal(__global real4* normals, const uint i, const real4 sum,
                                const real magnitude)
{
    const real len = sqrt(sum.x * sum.x + sum.y * sum.y + sum.z * sum.z);
    if (len > (real)NORMAL_CANCELLATION * magnitude && isfinite(len)) normals[i] = sum / len;
}

// One pass over the Laplacian's CSR in fan order; irregular vertices are left to the list kernel.
__kernel void vertex_normals_ring(__global const real4* restrict pos,
                                  __global const uint* restrict offsets,
                                  __global const uint* restrict ring,
                                  __global real4* restrict normals,
                                  const uint n,
                                  const uint weighting,
                                  const real min_cross)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const uint o = offsets[i];
    const uint kind = o >> RING_KIND_SHIFT;
    const uint b = o & RING_OFFSET_MASK;
    const uint e = offsets[i + 1] & RING_OFFSET_MASK;
    if (kind == RING_KIND_IRREGULAR || e - b < 2) return;
    const real4 p = pos[i];
    const real4 first = pos[ring[b]] - p;
    real4 prev = first;
    real4 sum = (real4)(0);
    real magnitude = 0;
    for (uint k = b + 1; k < e; ++k) {
        const real4 cur = pos[ring[k]] - p;
        add_face(prev, cur, weighting, min_cross, &sum, &magnitude);
        prev = cur;
    }
    if (kind == RING_KIND_CLOSED) add_face(prev, first, weighting, min_cross, &sum, &magnitude);
    store_normal(normals, i, sum, magnitude);
}

// The irregular vertices of the ring layout: list[t] is the vertex, its faces are
// fan[list_offsets[t] .. list_offsets[t + 1]].
__kernel void vertex_normals_list(__global const real4* restrict pos,
                                  __global const uint* restrict list,
                                  __global const uint* restrict list_offsets,
                                  __global const uint2* restrict fan,
                                  __global real4* restrict normals,
                                  const uint count,
                                  const uint weighting,
                                  const real min_cross)
{
    const uint t = get_global_id(0);
    if (t >= count) return;
    const uint i = list[t];
    const real4 p = pos[i];
    real4 sum = (real4)(0);
    real magnitude = 0;
    const uint e = list_offsets[t + 1];
    for (uint k = list_offsets[t]; k < e; ++k) {
        const uint2 bc = fan[k];
        add_face(pos[bc.x] - p, pos[bc.y] - p, weighting, min_cross, &sum, &magnitude);
    }
    store_normal(normals, i, sum, magnitude);
}
