// A wave on the surface (pbrcl ABI 1, docs/USER_KERNELS.md): every vertex moves along its
// rest normal by amplitude · sin(k·d − ω·t), d its straight-line distance from the seed's
// rest position; the field is that displacement. Recompute normals after it
// (`normals = true`) to see it shade. Reads only the rest state, so any frame can be
// computed alone: the float64 CPU version is `wave_reference` in tests/user_kernels.rs.
#include "pbrcl_user.h"

__kernel void wave(__global float4* positions,
                   __global float* field,
                   __global const float4* rest_positions,
                   __global const float4* rest_normals,
                   const uint vertex_count,
                   const float time,
                   const uint seed,
                   const float amplitude,
                   const float wavenumber,
                   const float omega)
{
    const uint i = get_global_id(0);
    if (i >= vertex_count) return;
    const float3 r = rest_positions[i].xyz;
    const float d = length(r - rest_positions[seed].xyz);
    const float h = amplitude * sin(wavenumber * d - omega * time);
    positions[i] = (float4)(r + h * rest_normals[i].xyz, 1.0f);
    field[i] = h;
}
