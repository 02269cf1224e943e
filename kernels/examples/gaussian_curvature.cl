// Discrete Gaussian curvature as the angle defect (pbrcl ABI 1, docs/USER_KERNELS.md):
//   K_i = 2π − Σ_f θ_f(i)   at an interior vertex,   π − Σ_f θ_f(i)   on an open boundary,
// θ_f(i) the corner angle of face f at vertex i. The integrated curvature (no area divide),
// so Gauss–Bonnet holds exactly on the mesh: Σ_i K_i = 2πχ (4π on a closed sphere, 0 on a
// torus). A boundary vertex is one with more ring neighbours than faces (manifold meshes).
// The corner angle is atan2(|u × v|, u · v): accurate for small and obtuse angles alike.
// The float64 CPU version is `angle_defect_reference` in tests/user_examples.rs.
#include "pbrcl_user.h"

__kernel void gaussian_curvature(__global const float4* positions,
                                 __global float* field,
                                 __global const uint* faces,
                                 __global const uint* vf_offsets,
                                 __global const uint* vf_faces,
                                 __global const uint* ring_offsets,
                                 const uint vertex_count)
{
    const uint i = get_global_id(0);
    if (i >= vertex_count) return;
    const float4 p = positions[i];
    float angles = 0.0f;
    const uint b = PBRCL_VF_BEGIN(i);
    const uint e = PBRCL_VF_END(i);
    for (uint k = b; k < e; ++k) {
        const uint f = vf_faces[k];
        const uint a0 = faces[3 * f], a1 = faces[3 * f + 1], a2 = faces[3 * f + 2];
        // The two other corners, in the face's order.
        const uint o1 = a0 == i ? a1 : (a1 == i ? a2 : a0);
        const uint o2 = a0 == i ? a2 : (a1 == i ? a0 : a1);
        const float3 u = positions[o1].xyz - p.xyz;
        const float3 v = positions[o2].xyz - p.xyz;
        angles += atan2(length(cross(u, v)), dot(u, v));
    }
    const uint ring = PBRCL_RING_END(i) - PBRCL_RING_BEGIN(i);
    const float full = ring > e - b ? M_PI_F : 2.0f * M_PI_F;
    field[i] = e > b ? full - angles : 0.0f;
}
