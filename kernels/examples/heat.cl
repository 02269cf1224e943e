// Heat diffusion from a seed vertex (pbrcl ABI 1, docs/USER_KERNELS.md): the seed is held
// at 1, every other vertex takes one explicit step of the uniform graph Laplacian a frame,
//   u'_i = u_i + rate · Σ_j (u_j − u_i) / |N(i)|      (stable for 0 < rate ≤ 1)
// reading the field as it was at the start of the frame (field_prev), so it is Jacobi:
// no vertex sees a neighbour's new value and the result does not depend on scheduling.
// The float64 CPU version is `heat_reference` in tests/user_kernels.rs.
#include "pbrcl_user.h"

__kernel void heat(__global const float* field_prev,
                   __global float* field,
                   __global const uint* ring_offsets,
                   __global const uint* ring_neighbours,
                   const uint vertex_count,
                   const uint seed,
                   const float rate)
{
    const uint i = get_global_id(0);
    if (i >= vertex_count) return;
    if (i == seed) {
        field[i] = 1.0f;
        return;
    }
    const float u = field_prev[i];
    const uint b = PBRCL_RING_BEGIN(i);
    const uint e = PBRCL_RING_END(i);
    float s = 0.0f;
    for (uint k = b; k < e; ++k) s += field_prev[ring_neighbours[k]] - u;
    field[i] = e > b ? u + rate * s / (float)(e - b) : u;
}
