// Discrete mean curvature shown as the field (pbrcl ABI 1, docs/USER_KERNELS.md).
//   cotangent = 0: |Δp| of the uniform (umbrella) Laplacian, |Σ_j (p_j − p_i)| / |N(i)|
//                  (a length: the smoothing step Taubin takes, not a curvature)
//   cotangent = 1: H = |Σ_j (cot α_ij + cot β_ij)(p_j − p_i)| / (4 A_i), A_i the barycentric
//                  area (a third of the incident triangles'): 1/r on a sphere of radius r
// Sums run in the CSR's ascending order, so two runs are bit-identical. The float64 CPU
// version is `mean_curvature_reference` in tests/user_kernels.rs.
#include "pbrcl_user.h"

__kernel void mean_curvature(__global const float4* positions,
                             __global float* field,
                             __global const uint* ring_offsets,
                             __global const uint* ring_neighbours,
                             __global const uint* vf_offsets,
                             __global const uint* vf_faces,
                             __global const uint* faces,
                             const uint vertex_count,
                             const int cotangent)
{
    const uint i = get_global_id(0);
    if (i >= vertex_count) return;
    const float3 p = positions[i].xyz;
    float3 lap = (float3)(0.0f);
    if (!cotangent) {
        const uint b = PBRCL_RING_BEGIN(i);
        const uint e = PBRCL_RING_END(i);
        for (uint k = b; k < e; ++k) lap += positions[ring_neighbours[k]].xyz - p;
        field[i] = e > b ? length(lap) / (float)(e - b) : 0.0f;
        return;
    }
    float area = 0.0f;
    for (uint k = PBRCL_VF_BEGIN(i); k < PBRCL_VF_END(i); ++k) {
        const uint f = vf_faces[k];
        uint a = faces[3 * f], b = faces[3 * f + 1], c = faces[3 * f + 2];
        // Rotate the triangle so that it starts at i: (i, j, l).
        const uint j = a == i ? b : (b == i ? c : a);
        const uint l = a == i ? c : (b == i ? a : b);
        const float3 pj = positions[j].xyz;
        const float3 pl = positions[l].xyz;
        const float twice = length(cross(pj - p, pl - p));
        if (!(twice > 0.0f)) continue;  // degenerate: no angle, no area
        // cot of the angle at l (opposite edge i–j) and at j (opposite edge i–l).
        const float cot_l = dot(p - pl, pj - pl) / twice;
        const float cot_j = dot(p - pj, pl - pj) / twice;
        lap += cot_l * (pj - p) + cot_j * (pl - p);
        area += twice / 6.0f;
    }
    field[i] = area > 0.0f ? length(lap) / (4.0f * area) : 0.0f;
}
