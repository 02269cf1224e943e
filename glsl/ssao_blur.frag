#version 450 core
// Screen-space AO, pass 3 of 3 (src/render/passes/ssao.rs), run along x then y: a bilateral
// 5-tap filter with weights 1 2 2 2 1. They sum alike over each residue mod 4, so on a surface
// it averages the estimator's 4 × 4 pattern of slice turns (ssao.frag) exactly; a tap counts
// only as far as it lies on the centre's tangent plane (weight 1 − (d/s)², d its distance to
// the plane, s a share of the AO radius), so AO does not bleed across silhouettes.

layout(binding = 0) uniform sampler2D u_ao;
layout(binding = 1) uniform sampler2D u_depth;
layout(binding = 2) uniform sampler2D u_normal;
uniform bool u_vertical;       // along y (the second, last pass: clamped to [0, 1]), else x
uniform float u_plane_scale;   // 1 / (the distance off the tangent plane that weighs nothing)
uniform vec2 u_ndc_to_view;    // as ssao.frag
uniform bool u_orthographic;

layout(location = 0) out float o_ao;

vec3 view_position(ivec2 p, float z, vec2 size) {
    vec2 ndc = (vec2(p) + 0.5) / size * 2.0 - 1.0;
    vec2 xy = ndc * u_ndc_to_view * (u_orthographic ? 1.0 : z);
    return vec3(xy, -z);
}

void main() {
    ivec2 ip = ivec2(gl_FragCoord.xy);
    ivec2 isize = textureSize(u_depth, 0);
    vec2 size = vec2(isize);
    float z = texelFetch(u_depth, ip, 0).r;
    if (z <= 0.0) {
        o_ao = 1.0;
        return;
    }
    vec3 p = view_position(ip, z, size);
    vec3 n = texelFetch(u_normal, ip, 0).xyz;
    ivec2 axis = u_vertical ? ivec2(0, 1) : ivec2(1, 0);
    float sum = 0.0;
    float wsum = 0.0;
    const float TAPS[5] = float[](1.0, 2.0, 2.0, 2.0, 1.0);
    for (int k = -2; k <= 2; ++k) {
        ivec2 q = ip + k * axis;
        if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, isize))) {
            continue;
        }
        float zq = texelFetch(u_depth, q, 0).r;
        if (zq <= 0.0) {
            continue;
        }
        float off = dot(view_position(q, zq, size) - p, n) * u_plane_scale;
        float w = TAPS[k + 2] * max(1.0 - off * off, 0.0);
        sum += texelFetch(u_ao, q, 0).r * w;
        wsum += w;
    }
    float ao = sum / wsum;  // the centre tap always counts: wsum ≥ 2
    o_ao = u_vertical ? clamp(ao, 0.0, 1.0) : ao;
}
