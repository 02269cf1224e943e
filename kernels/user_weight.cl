// The host's checks of smooth_weight (user-kernel ABI 2, src/compute/user/weight_check.rs),
// built only when a kernel writes it: the weights' snapshot and restore, and a scan for the
// first vertex whose weight is NaN or outside [0, 1], merged into the frame's pbrcl_scan
// result (same work groups), so one rollback path serves NaN positions and bad weights.
// PBRCL_SCAN_GROUP comes from the host (-D): the chain's work-group size.

__kernel void pbrcl_copy_weight(__global const float* restrict src,
                                __global float* restrict dst,
                                const uint n)
{
    const uint i = get_global_id(0);
    if (i < n) dst[i] = src[i];
}

__kernel __attribute__((reqd_work_group_size(PBRCL_SCAN_GROUP, 1, 1)))
void pbrcl_scan_weight(__global const float* restrict weight,
                       const uint n,
                       __global uint* restrict first_bad)
{
    __local uint bad[PBRCL_SCAN_GROUP];
    const uint i = get_global_id(0);
    const uint l = get_local_id(0);
    uint b = 0xffffffffu;
    if (i < n) {
        const float w = weight[i];
        if (!(w >= 0.0f && w <= 1.0f)) b = i;   // NaN fails both comparisons
    }
    bad[l] = b;
    barrier(CLK_LOCAL_MEM_FENCE);
    for (uint s = PBRCL_SCAN_GROUP / 2; s > 0; s >>= 1) {
        if (l < s) bad[l] = min(bad[l], bad[l + s]);
        barrier(CLK_LOCAL_MEM_FENCE);
    }
    if (l == 0) first_bad[get_group_id(0)] = min(first_bad[get_group_id(0)], bad[0]);
}
