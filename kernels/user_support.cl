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

// Per work-group of 64 vertices: the field's finite min/max and the first vertex whose
// position, normal or field is NaN/Inf (0xffffffff: none). A fixed tree order: the result
// does not depend on scheduling.
__kernel __attribute__((reqd_work_group_size(PBRCL_SCAN_GROUP, 1, 1)))
void pbrcl_scan(__global const float4* restrict pos,
                __global const float4* restrict nrm,
                __global const float* restrict field,
                const uint n,
                const uint has_field,
                __global float2* restrict range,
                __global uint* restrict first_bad)
{
    __local float lo[PBRCL_SCAN_GROUP];
    __local float hi[PBRCL_SCAN_GROUP];
    __local uint bad[PBRCL_SCAN_GROUP];
    const uint i = get_global_id(0);
    const uint l = get_local_id(0);
    float mn = INFINITY;
    float mx = -INFINITY;
    uint b = 0xffffffffu;
    if (i < n) {
        const float4 p = pos[i];
        const float4 q = nrm[i];
        const float f = has_field ? field[i] : 0.0f;
        const int ok = isfinite(p.x) && isfinite(p.y) && isfinite(p.z) && isfinite(q.x)
                       && isfinite(q.y) && isfinite(q.z) && isfinite(f);
        if (ok) {
            mn = f;
            mx = f;
        } else {
            b = i;
        }
    }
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
