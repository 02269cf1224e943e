// Host helpers of the user-kernel stages (src/compute/user), launched as stages of the
// chain: the frame's snapshot (and its restore), a scan after each user kernel for
// non-finite values and the field's range, and the field packed into normals.w, where the
// renderer reads it (the normal VBO is vec4 with w unused: no extra GL buffer).
// PBRCL_SCAN_GROUP comes from the host (-D): the chain's work-group size.

// dst[i] = src[i] for the n welded vertices (snapshot and restore).
__kernel void pbrcl_copy4(__global const float4* restrict src,
                          __global float4* restrict dst,
                          const uint n)
{
    const uint i = get_global_id(0);
    if (i < n) dst[i] = src[i];
}

__kernel void pbrcl_copy1(__global const float* restrict src,
                          __global float* restrict dst,
                          const uint n)
{
    const uint i = get_global_id(0);
    if (i < n) dst[i] = src[i];
}

// Per group of PBRCL_SCAN_GROUP vertices: the field's finite min/max and the first vertex
// whose position, normal or field is NaN/Inf (0xffffffff: none). Positions and normals are
// read only when the stage could change them (has_geometry: it writes them, or its normals
// are recomputed); otherwise they are the last checked frame's. min, max and the first
// index do not depend on the order they are taken in: the result does not depend on
// scheduling, and both forms below give the same bits.

// One vertex, folded into (mn, mx, b).
inline void pbrcl_scan_one(__global const float4* restrict pos,
                           __global const float4* restrict nrm,
                           __global const float* restrict field,
                           const uint i, const uint has_field, const uint has_geometry,
                           float* mn, float* mx, uint* b)
{
    const float4 p = has_geometry ? pos[i] : (float4)(0.0f);
    const float4 q = has_geometry ? nrm[i] : (float4)(0.0f);
    const float f = has_field ? field[i] : 0.0f;
    const int ok = isfinite(p.x) && isfinite(p.y) && isfinite(p.z) && isfinite(q.x)
                   && isfinite(q.y) && isfinite(q.z) && isfinite(f);
    if (ok) {
        *mn = fmin(*mn, f);
        *mx = fmax(*mx, f);
    } else {
        *b = min(*b, i);
    }
}

// CPU devices (-D PBRCL_SCAN_SERIAL) run one work-item a group, its vertices in a loop: a
// work-group tree with barriers costs a CPU OpenCL more than the reads (PoCL: 10.6 ms
// against 0.4 ms for a copy of the same field, 437k vertices); the host launches one item
// a group there. GPUs run one work-item a vertex and a fixed tree in local memory.
#ifdef PBRCL_SCAN_SERIAL
#define PBRCL_SCAN_SHAPE
#else
#define PBRCL_SCAN_SHAPE __attribute__((reqd_work_group_size(PBRCL_SCAN_GROUP, 1, 1)))
#endif
__kernel PBRCL_SCAN_SHAPE
void pbrcl_scan(__global const float4* restrict pos,
                __global const float4* restrict nrm,
                __global const float* restrict field,
                const uint n,
                const uint has_field,
                const uint has_geometry,
                __global float2* restrict range,
                __global uint* restrict first_bad)
{
    float mn = INFINITY;
    float mx = -INFINITY;
    uint b = 0xffffffffu;
#ifdef PBRCL_SCAN_SERIAL
    const uint g = get_global_id(0);
    const uint begin = g * PBRCL_SCAN_GROUP;
    if (begin >= n) return;
    const uint end = min(n, begin + PBRCL_SCAN_GROUP);
    for (uint i = begin; i < end; ++i)
        pbrcl_scan_one(pos, nrm, field, i, has_field, has_geometry, &mn, &mx, &b);
    range[g] = (float2)(mn, mx);
    first_bad[g] = b;
#else
    __local float lo[PBRCL_SCAN_GROUP];
    __local float hi[PBRCL_SCAN_GROUP];
    __local uint bad[PBRCL_SCAN_GROUP];
    const uint i = get_global_id(0);
    const uint l = get_local_id(0);
    if (i < n) pbrcl_scan_one(pos, nrm, field, i, has_field, has_geometry, &mn, &mx, &b);
    lo[l] = mn;
    hi[l] = mx;
    bad[l] = b;
    barrier(CLK_LOCAL_MEM_FENCE);
    for (uint s = PBRCL_SCAN_GROUP / 2; s > 0; s >>= 1) {
        if (l < s) {
            lo[l] = fmin(lo[l], lo[l + s]);
            hi[l] = fmax(hi[l], hi[l + s]);
            bad[l] = min(bad[l], bad[l + s]);
        }
        barrier(CLK_LOCAL_MEM_FENCE);
    }
    if (l == 0) {
        range[get_group_id(0)] = (float2)(lo[0], hi[0]);
        first_bad[get_group_id(0)] = bad[0];
    }
#endif
}

// normals[i].w = field[i] for the welded vertices; the seam gather then copies it on.
__kernel void pbrcl_pack_field(__global float4* restrict normals,
                               __global const float* restrict field,
                               const uint n)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    normals[i].w = field[i];
}
