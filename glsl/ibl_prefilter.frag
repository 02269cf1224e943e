#version 450 core
// One face of one level of the prefiltered specular cube map: the equirectangular source
// convolved with the GGX lobe of this level's roughness, n = v = r (Karis 2013), by importance
// sampling with the source's mip level chosen from each sample's pdf (Colbert & Křivánek 2007,
// "GPU-based importance sampling") so a few hundred samples give no visible noise.

#include "brdf.glsl"
#include "ibl_common.glsl"

layout(binding = 0) uniform sampler2D u_source;  // equirectangular, mipmapped, linear radiance
uniform int u_face;                              // 0..5 = +X, −X, +Y, −Y, +Z, −Z
uniform float u_size;                            // this level's face size in texels
uniform float u_roughness;                       // perceptual
uniform int u_samples;
uniform float u_source_texel_solid_angle;        // 4π / (width · height) of level 0

layout(location = 0) out vec4 o_color;

// The GL cube-map face table (OpenGL 4.5 §8.13, table 8.19) inverted: (s, t) ∈ [−1, 1]² of a
// face → direction.
vec3 face_direction(int face, vec2 st) {
    float s = st.x, t = st.y;
    if (face == 0) return vec3(1.0, -t, -s);
    if (face == 1) return vec3(-1.0, -t, s);
    if (face == 2) return vec3(s, 1.0, t);
    if (face == 3) return vec3(s, -1.0, -t);
    if (face == 4) return vec3(s, -t, 1.0);
    return vec3(-s, -t, -1.0);
}

void main() {
    vec3 n = normalize(face_direction(u_face, gl_FragCoord.xy / u_size * 2.0 - 1.0));
    if (u_roughness <= 0.0) {
        o_color = vec4(textureLod(u_source, equirect_uv(n), 0.0).rgb, 1.0);
        return;
    }
    float alpha = alpha_from_roughness(u_roughness);
    mat3 tbn = frame_about(n);
    vec3 sum = vec3(0.0);
    float weight = 0.0;
    for (uint i = 0u; i < uint(u_samples); ++i) {
        vec3 h = tbn * importance_sample_GGX(hammersley(i, uint(u_samples)), alpha);
        float NoH = max(dot(n, h), 0.0);
        vec3 l = 2.0 * NoH * h - n;
        float NoL = dot(n, l);
        if (NoL > 0.0) {
            // pdf(l) = D (n·h) / (4 v·h) = D / 4 with v = n.
            float pdf = D_GGX(NoH, alpha) * 0.25;
            float sample_solid_angle = 1.0 / (float(u_samples) * pdf + 1e-6);
            float lod = max(0.5 * log2(sample_solid_angle / u_source_texel_solid_angle) + 1.0, 0.0);
            sum += textureLod(u_source, equirect_uv(l), lod).rgb * NoL;
            weight += NoL;
        }
    }
    o_color = vec4(sum / max(weight, 1e-6), 1.0);
}
