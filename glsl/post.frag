#version 450 core
// Post-processing (src/render/passes/post.rs), only when a scene's [post] table turns something on:
// bloom from the HDR frame's mip pyramid, white balance (a von Kries matrix in linear sRGB), then
// the same ACES + sRGB as the PBR pass (exposure was applied there).

#include "tonemap.glsl"

in vec2 v_uv;
layout(binding = 0) uniform sampler2D u_hdr;  // radiance × exposure, mipmapped
uniform bool u_bloom;
uniform float u_bloom_strength;  // share of the blurred image, energy-preserving mix
uniform int u_bloom_levels;      // mip levels 1..N, equally weighted
uniform mat3 u_white_balance;

layout(location = 0) out vec4 o_color;

// A level of the pyramid, upsampled with a 4-tap tent (bilinear taps half a texel off centre)
// so the 2×2 box filter of the mip chain does not show as blocks.
vec3 blurred(int level) {
    vec2 t = 0.5 / vec2(textureSize(u_hdr, level));
    float l = float(level);
    return 0.25 * (textureLod(u_hdr, v_uv + vec2(-t.x, -t.y), l).rgb
                 + textureLod(u_hdr, v_uv + vec2(t.x, -t.y), l).rgb
                 + textureLod(u_hdr, v_uv + vec2(-t.x, t.y), l).rgb
                 + textureLod(u_hdr, v_uv + vec2(t.x, t.y), l).rgb);
}

void main() {
    vec3 c = textureLod(u_hdr, v_uv, 0.0).rgb;
    if (u_bloom && u_bloom_levels > 0) {
        vec3 b = vec3(0.0);
        for (int i = 1; i <= u_bloom_levels; ++i) {
            b += blurred(i);
        }
        c = mix(c, b / float(u_bloom_levels), u_bloom_strength);
    }
    c = max(u_white_balance * c, vec3(0.0));
    o_color = vec4(display_from_radiance(c, 1.0), 1.0);
}
