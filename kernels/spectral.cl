// Power iteration for k_max, the largest eigenvalue of K = I - W (uniform weights W = D^-1 A),
// in the D-weighted inner product <x, y>_D = sum_i d_i x_i y_i, in which K is self-adjoint.
// Mirrors `stability::power_iteration` (the float64 CPU reference).
//
// One iteration is two launches, no host round trip:
//   power_step:   y = K (s x), s = scale[0] = 1 / |x|_D, plus per-group partial sums of
//                 <y, s x>_D (the Rayleigh quotient) and <y, y>_D;
//   power_reduce: one work-group sums the partials in a fixed order, writes the estimate
//                 to history[iter] and 1 / |y|_D to scale[0] for the next step.
// Deterministic: no atomics, fixed reduction trees.

__kernel void power_step(__global const real* restrict x,
                         __global real* restrict y,
                         __global const uint* restrict offsets,
                         __global const uint* restrict neighbours,
                         __global const real* restrict scale,
                         __global real* restrict partials,
                         __local real* scratch,
                         const uint n)
{
    const uint i = get_global_id(0);
    const uint l = get_local_id(0);
    const uint ls = get_local_size(0);
    const real s = scale[0];
    real a = 0, b = 0;
    if (i < n) {
        const uint beg = offsets[i];
        const uint end = offsets[i + 1];
        real yi = 0;
        if (end > beg) {
            real sum = 0;
            for (uint k = beg; k < end; ++k) sum += x[neighbours[k]];
            const real d = (real)(end - beg);
            const real xi = s * x[i];
            yi = xi - s * sum / d;
            a = d * yi * xi;
            b = d * yi * yi;
        }
        y[i] = yi;   // a vertex without neighbours never moves: its row of K is zero
    }
    scratch[l] = a;
    scratch[ls + l] = b;
    barrier(CLK_LOCAL_MEM_FENCE);
    for (uint o = ls / 2; o > 0; o >>= 1) {
        if (l < o) {
            scratch[l] += scratch[l + o];
            scratch[ls + l] += scratch[ls + l + o];
        }
        barrier(CLK_LOCAL_MEM_FENCE);
    }
    if (l == 0) {
        partials[2 * get_group_id(0)] = scratch[0];
        partials[2 * get_group_id(0) + 1] = scratch[ls];
    }
}

// Launched as one work-group of a power-of-two size.
__kernel void power_reduce(__global const real* restrict partials,
                           const uint groups,
                           __global real* restrict scale,
                           __global real* restrict history,
                           const uint iter,
                           __local real* scratch)
{
    const uint l = get_local_id(0);
    const uint ls = get_local_size(0);
    real a = 0, b = 0;
    for (uint g = l; g < groups; g += ls) {
        a += partials[2 * g];
        b += partials[2 * g + 1];
    }
    scratch[l] = a;
    scratch[ls + l] = b;
    barrier(CLK_LOCAL_MEM_FENCE);
    for (uint o = ls / 2; o > 0; o >>= 1) {
        if (l < o) {
            scratch[l] += scratch[l + o];
            scratch[ls + l] += scratch[ls + l + o];
        }
        barrier(CLK_LOCAL_MEM_FENCE);
    }
    if (l == 0) {
        history[iter] = scratch[0];
        scale[0] = scratch[ls] > (real)0 ? (real)1 / sqrt(scratch[ls]) : (real)0;
    }
}
