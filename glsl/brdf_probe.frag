#version 450 core
// Test pass: evaluates brdf.glsl and tonemap.glsl at the inputs of one texel each, so the
// GPU's results can be compared with the Rust mirror (src/render/brdf.rs) in tests/render_gl.rs
// (glsl_brdf_agrees_with_the_rust_mirror).

#include "brdf.glsl"
#include "tonemap.glsl"

layout(binding = 0) uniform sampler2D u_angles;    // NoV, NoL, NoH, VoH
layout(binding = 1) uniform sampler2D u_material;  // perceptual roughness, metallic, albedo (grey), tone-map input

layout(location = 0) out vec4 o_terms;     // D, G, F (F0 = 0.04 grey), specular (F0 from the material)
layout(location = 1) out vec4 o_combined;  // brdf_cos, env_brdf_approx, ACES, sRGB

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec4 a = texelFetch(u_angles, p, 0);
    vec4 m = texelFetch(u_material, p, 0);
    float NoV = a.x, NoL = a.y, NoH = a.z, VoH = a.w;
    float rough = m.x, metallic = m.y;
    vec3 albedo = vec3(m.z);
    float alpha = alpha_from_roughness(rough);
    vec3 F0 = F0_from(albedo, metallic);
    o_terms = vec4(
        D_GGX(NoH, alpha),
        G_Smith(max(NoV, MIN_NOV), max(NoL, MIN_NOV), k_direct(rough)),
        F_Schlick(VoH, vec3(0.04)).x,
        specular_CookTorrance(NoV, NoL, NoH, VoH, rough, F0).x);
    o_combined = vec4(
        brdf_cos(NoV, NoL, NoH, VoH, albedo, metallic, rough).x,
        env_brdf_approx(F0, rough, max(NoV, MIN_NOV)).x,
        tonemap_ACES(vec3(m.w)).x,
        linear_to_srgb(vec3(clamp(m.w, 0.0, 1.0))).x);
}
