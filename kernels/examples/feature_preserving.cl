// Feature-preserving smoothing (pbrcl ABI 2, docs/USER_KERNELS.md): weights from the
// mean-curvature magnitude, written to smooth_weight, so Taubin flattens the faces and
// leaves the creases. Per vertex, the scale-free magnitude of the umbrella operator
//   κ_i = |Σ_j (p_j − p_i)| / |N(i)|  /  (Σ_j |p_j − p_i| / |N(i)|)
// (the discrete mean curvature times the ring's mean edge length: ~σ/h of the noise on a
// flat face, ~1/3 on a 90° crease), and
//   w_i = 1 / (1 + (κ_i / threshold)^4)          (1 on faces, → 0 on creases)
// The next frame's Taubin steps move vertex i by w_i·λ·Δp_i; the field shows κ. Sums run
// in the CSR's ascending order. The float64 CPU version is `feature_weights_reference` in
// tests/user_examples.rs.
#include "pbrcl_user.h"

__kernel void feature_preserving(__global const float4* positions,
                                 __global float* smooth_weight,
                                 __global float* field,
                                 __global const uint* ring_offsets,
                                 __global const uint* ring_neighbours,
                                 const uint vertex_count,
                                 const float threshold)
{
    const uint i = get_global_id(0);
    if (i >= vertex_count) return;
    const float3 p = positions[i].xyz;
    const uint b = PBRCL_RING_BEGIN(i);
    const uint e = PBRCL_RING_END(i);
    float3 lap = (float3)(0.0f);
    float len = 0.0f;
    for (uint k = b; k < e; ++k) {
        const float3 d = positions[ring_neighbours[k]].xyz - p;
        lap += d;
        len += length(d);
    }
    // An isolated vertex or a collapsed ring: no crease to keep, plain smoothing.
    const float kappa = len > 0.0f ? length(lap) / len : 0.0f;
    const float r = threshold > 0.0f ? kappa / threshold : 0.0f;
    const float r2 = r * r;
    // The fourth power: a steeper cut-off pins the creases harder but leaves the noise
    // next to them (flatness vs crease angle on the noisy cube, tests/user_examples.rs).
    field[i] = kappa;
    smooth_weight[i] = 1.0f / (1.0f + r2 * r2);
}
