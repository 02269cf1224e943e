// Laplacian smoothing step, eq. 2.1–2.2 of the thesis:
//   p'_i = p_i + s * sum_j w_ij (p_j - p_i),   sum_j w_ij = 1,   s = lambda or mu.
// Jacobi: reads `in`, writes `out` (the host ping-pongs them). One work-item per vertex,
// gathering over the 1-ring CSR; no atomics, so results are deterministic.
// Differences p_j - p_i are summed (not the p_j themselves): neighbours are close, so the
// subtraction is nearly exact and float32 keeps its digits.

__kernel void laplacian_uniform(__global const real4* restrict in,
                                __global real4* restrict out,
                                __global const uint* restrict offsets,
                                __global const uint* restrict neighbours,
                                const real s,
                                const uint n)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const uint b = offsets[i];
    const uint e = offsets[i + 1];
    const real4 p = in[i];
    if (b == e) { out[i] = p; return; }   // isolated or pinned: stays put
    real4 sum = (real4)(0);
    for (uint k = b; k < e; ++k) sum += in[neighbours[k]] - p;
    out[i] = p + (s / (real)(e - b)) * sum;
}

// Inverse edge length weights (Fujiwara; Open3D's choice), w_ij = (1/|d_ij|) / sum_k 1/|d_ik|,
// recomputed from the current positions. A coincident neighbour adds nothing.
__kernel void laplacian_distance(__global const real4* restrict in,
                                 __global real4* restrict out,
                                 __global const uint* restrict offsets,
                                 __global const uint* restrict neighbours,
                                 const real s,
                                 const uint n)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const uint b = offsets[i];
    const uint e = offsets[i + 1];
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
// smooth_weight (user-kernel ABI 2, `smooth --mask`): vertex i moves by w_i · s · Δp_i, with
// w = weight[i] in [0, 1] (checked by the host). Built only with -D PBRCL_SMOOTH_WEIGHT, so a
// chain without weights runs the program above unchanged. w = 1: w·s == s exactly, the same
// arithmetic as the kernels above bit for bit; w = 0: p_i is copied, not recomputed. The
// helpers take the row [b, e) so that ring.cl's forms (masked row starts) share them.

static inline real4 weighted_uniform_at(__global const real4* restrict in,
                                        __global const uint* restrict neighbours,
                                        const uint i, const uint b, const uint e,
                                        const real ws)
{
    const real4 p = in[i];
    if (b == e || ws == (real)0) return p;
    real4 sum = (real4)(0);
    for (uint k = b; k < e; ++k) sum += in[neighbours[k]] - p;
    return p + (ws / (real)(e - b)) * sum;
}

static inline real4 weighted_distance_at(__global const real4* restrict in,
                                         __global const uint* restrict neighbours,
                                         const uint i, const uint b, const uint e,
                                         const real ws)
{
    const real4 p = in[i];
    if (ws == (real)0) return p;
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
    return total > (real)0 ? p + (ws / total) * sum : p;
}

__kernel void laplacian_uniform_weighted(__global const real4* restrict in,
                                         __global real4* restrict out,
                                         __global const uint* restrict offsets,
                                         __global const uint* restrict neighbours,
                                         const real s,
                                         const uint n,
                                         __global const float* restrict weight)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    out[i] = weighted_uniform_at(in, neighbours, i, offsets[i], offsets[i + 1],
                                 (real)weight[i] * s);
}

__kernel void laplacian_distance_weighted(__global const real4* restrict in,
                                          __global real4* restrict out,
                                          __global const uint* restrict offsets,
                                          __global const uint* restrict neighbours,
                                          const real s,
                                          const uint n,
                                          __global const float* restrict weight)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    out[i] = weighted_distance_at(in, neighbours, i, offsets[i], offsets[i + 1],
                                  (real)weight[i] * s);
}
#endif
