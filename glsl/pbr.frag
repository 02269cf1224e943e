#version 450 core
// The PBR pass, fragment stage: Cook-Torrance direct light (brdf.glsl), an ambient term
// darkened by AO (a sky/ground hemisphere, or image-based lighting when the scene has an
// environment map), then exposure, ACES and sRGB (tonemap.glsl).

#include "brdf.glsl"
#include "ibl_common.glsl"
#include "tonemap.glsl"
#ifdef PBRCL_FIELD_MAP
#include "colormap.glsl"
#endif

// MAX_LIGHTS, LIGHT_DIRECTIONAL, LIGHT_POINT, UNIT_*: #defines from the Rust table
// (src/render/defines.rs), put after #version when the shader is loaded.

in vec3 v_position;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_tangent;
in vec4 v_color;  // glTF COLOR_0
in vec2 v_uv1;    // glTF TEXCOORD_1
#ifdef PBRCL_FIELD_MAP
in float v_field;
#else
in float v_occlusion;  // vertex AO (pbr.vert)
#endif

#include "material_inputs.glsl"
#ifdef PBRCL_FIELD_MAP
// A user kernel's scalar field (normals.w) as colour: viridis over [lo, hi] replaces the
// albedo (as a dielectric), so the PBR shading still shows the shape. Only in the variant
// src/render/passes/pbr.rs links for meshes with a field; the plain program has none of it.
struct FieldMap {
    float lo;
    float hi;
};
uniform FieldMap u_field;
#endif
#include "material_maps.glsl"

#include "gltf_material.glsl"
#ifdef PBRCL_SHADOWS
#include "shadow.glsl"
#endif
#ifdef PBRCL_SSAO
// Screen-space AO of this frame (src/render/passes/ssao.rs), at this fragment's place.
layout(binding = UNIT_SSAO) uniform sampler2D u_ssao;  // half the frame's size, linear filter
uniform vec2 u_ssao_texel;                              // 1 / the frame's size in pixels
#endif

// Lights, in view space.
struct Light {
    int kind;        // LIGHT_DIRECTIONAL, LIGHT_POINT or LIGHT_SPOT
    vec3 vector;     // directional: unit vector towards the light; point, spot: position
    vec3 radiance;   // colour × intensity
    vec3 direction;  // spot: unit vector it shines along
    float cos_outer; // spot: cosines of the cone's outer and inner half-angles
    float cos_inner;
    float range;     // point, spot: KHR_lights_punctual's range (0: none)
};
uniform int u_light_count;
uniform Light u_lights[MAX_LIGHTS];

// Frame-wide: the ambient hemisphere (sky above, ground below, view-space up), exposure and
// the projection's kind.
struct Frame {
    vec3 ambient_sky;
    vec3 ambient_ground;
    vec3 up;
    float exposure;
    bool orthographic;   // parallel view rays: v is +z everywhere
    bool output_linear;  // write radiance × exposure (post pass, float readback tests)
    // [settings] options, both off by default (the thesis' model):
    bool energy_compensation;  // energy_compensation (brdf.glsl) on the direct lights' specular too
    bool gltf_blend;           // glTF's metal/dielectric mix: diffuse weighted by F(0.04)
    bool burley_diffuse;       // Burley's diffuse for the direct lights (the ambient stays Lambert)
};
uniform Frame u_frame;

// Image-based lighting (src/render/passes/ibl.rs), when the scene names an environment map: it then
// replaces the hemisphere above. Directions are looked up in world space.
struct Environment {
    bool present;
    float intensity;
    vec3 sh[9];                 // irradiance / π, SH order 2
    float max_lod;              // last level of the prefiltered cube
    bool energy_compensation;   // energy_compensation (brdf.glsl) on the IBL's specular
    mat3 world_from_view;
};
uniform Environment u_env;
layout(binding = UNIT_PREFILTERED) uniform samplerCube u_env_prefiltered;  // GGX-prefiltered, roughness by level
layout(binding = UNIT_DFG) uniform sampler2D u_env_dfg;                    // RG16F split-sum table (n·v, roughness);
                                                                           // bound with an environment or energy compensation

layout(location = 0) out vec4 o_color;

// Two-sided shading. A back face is lit from its other side only when its interpolated
// normal also points away from the viewer: scans carry faces of flipped winding inside
// consistently oriented regions (the decimated Stanford dragons), whose vertex normals,
// summed over the neighbours, still face the viewer — flipping by gl_FrontFacing alone
// turned each of them into a dark speck.
vec3 shading_normal(vec3 v) {
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing && dot(n, v) < 0.0) {
        n = -n;
    }
    if (u_material.has_normal_map) {
        vec3 t = v_tangent.xyz - n * dot(n, v_tangent.xyz);
        float tl = length(t);
        if (tl > 1e-6) {
            t /= tl;
            vec3 b = cross(n, t) * (v_tangent.w < 0.0 ? -1.0 : 1.0);
            vec3 m = texture(u_normal_map, u_material.gltf ? gltf_uv(UV_NORMAL) : v_uv).xyz * 2.0 - 1.0;
            if (u_material.gltf) {
                m.xy *= u_material.normal_scale;
            }
            n = normalize(mat3(t, b, n) * m);
        }
    }
    return n;
}

vec3 hemisphere(vec3 dir) {
    return mix(u_frame.ambient_ground, u_frame.ambient_sky, 0.5 + 0.5 * dot(dir, u_frame.up));
}

void main() {
    vec3 albedo;
    float metallic;
    float roughness;
    float ao;
    float alpha = 1.0;
    vec3 emitted = vec3(0.0);
    if (u_material.gltf) {
        GltfInputs g = gltf_inputs();
        albedo = g.albedo;
        metallic = g.metallic;
        roughness = g.roughness;
        ao = g.ao;
        alpha = g.alpha;
        emitted = g.emitted;
        if (u_material.alpha_mode == ALPHA_MASK && alpha < u_material.alpha_cutoff) {
            discard;
        }
    } else {
        albedo = u_material.has_albedo_map ? texture(u_albedo_map, v_uv).rgb : u_material.albedo;
        metallic = u_material.has_metallic_map ? texture(u_metallic_map, v_uv).r : u_material.metallic;
        roughness = u_material.has_roughness_map ? texture(u_roughness_map, v_uv).r : u_material.roughness;
        ao = u_material.has_ao_map ? texture(u_ao_map, v_uv).r : u_material.ao;
    }
#ifndef PBRCL_FIELD_MAP
    // Vertex AO: like the AO map, the ambient/IBL term only. Clamped: an MSAA sample outside
    // its triangle extrapolates the varying, which could go below 0 (brighter) there.
    ao *= 1.0 - clamp(v_occlusion, 0.0, 1.0);
#endif
    // Screen-space AO: the ambient/IBL term only, as the AO map. The shadow catcher keeps the
    // unoccluded ambient apart, so the AO shows on it as a shadow of the sky.
    float ssao = 1.0;
#ifdef PBRCL_SSAO
    ssao = texture(u_ssao, gl_FragCoord.xy * u_ssao_texel).r;
#endif
    roughness = clamp(roughness, MIN_PERCEPTUAL_ROUGHNESS, 1.0);
#ifdef PBRCL_FIELD_MAP
    float t = (v_field - u_field.lo) / max(u_field.hi - u_field.lo, 1e-30);
    albedo = srgb_to_linear(viridis_srgb(t));
    metallic = 0.0;
#endif

    // The direction to the eye: towards the camera's position in perspective, the view axis
    // itself in orthographic projection (the rays are parallel there; using the position
    // tilted v by up to atan(half height / distance) at the frame's edges).
    vec3 v = u_frame.orthographic ? vec3(0.0, 0.0, 1.0) : normalize(-v_position);
    vec3 n = shading_normal(v);
    float NoV = max(dot(n, v), MIN_NOV);

    // Energy compensation of the direct lights' specular lobe (Filament, "Fr *=
    // pixel.energyCompensation"): dfg.y is the lobe's single-scatter albedo at F0 = 1, from the
    // same DFG table as the IBL (src/render/passes/pbr.rs binds it when the option is on).
    bool options = u_frame.energy_compensation || u_frame.gltf_blend || u_frame.burley_diffuse;
    vec3 spec_scale = vec3(1.0);
    if (u_frame.energy_compensation) {
        float e1 = textureLod(u_env_dfg, vec2(NoV, roughness), 0.0).g;
        spec_scale = energy_compensation(F0_from(albedo, metallic), e1);
    }

    vec3 radiance = vec3(0.0);
#ifdef PBRCL_SHADOWS
    float direct_all = 0.0;      // the lights' irradiance (luminance) without shadows
    float direct_visible = 0.0;  // and with them: the shadow catcher's ratio
#endif
    for (int i = 0; i < u_light_count && i < MAX_LIGHTS; ++i) {
        vec3 l;
        vec3 li = u_lights[i].radiance;
        if (u_lights[i].kind != LIGHT_DIRECTIONAL) {
            vec3 d = u_lights[i].vector - v_position;
            float dist2 = max(dot(d, d), 1e-8);
            l = d * inversesqrt(dist2);
            li /= dist2;  // inverse square law
            li *= range_window(dist2, u_lights[i].range);
            if (u_lights[i].kind == LIGHT_SPOT) {
                // KHR_lights_punctual's smooth cone: (cd − cos outer)/(cos inner − cos outer), squared.
                float cd = dot(-l, u_lights[i].direction);
                float t = clamp((cd - u_lights[i].cos_outer) / max(u_lights[i].cos_inner - u_lights[i].cos_outer, 1e-4), 0.0, 1.0);
                li *= t * t;
            }
        } else {
            l = normalize(u_lights[i].vector);
        }
#ifdef PBRCL_SHADOWS
        float vis = shadow_visibility(i, l);
        float e_light = dot(li, vec3(0.2126, 0.7152, 0.0722)) * max(dot(normalize(v_normal), l), 0.0);
        direct_all += e_light;
        direct_visible += e_light * vis;
        li *= vis;
#endif
        vec3 hs = l + v;
        vec3 h = hs / max(length(hs), 1e-6);
        float NoL = dot(n, l);
        float NoH = clamp(dot(n, h), 0.0, 1.0);
        float VoH = clamp(dot(v, h), 0.0, 1.0);
        if (options) {
            radiance += brdf_cos_options(NoV, NoL, NoH, VoH, albedo, metallic, roughness, u_frame.gltf_blend, u_frame.burley_diffuse, spec_scale) * li;
        } else {
            radiance += brdf_cos(NoV, NoL, NoH, VoH, albedo, metallic, roughness) * li;
        }
    }

#ifdef PBRCL_SHADOWS
    if (u_ground_catcher) {
        // [settings] ground = "shadow": only the shadow shows, as black over the background
        // with alpha 1 − (A + lit) / (A + all), A the ambient irradiance (Cycles' catcher ratio).
        float a = dot(u_env.present ? max(sh_irradiance_over_pi(u_env.sh, u_env.world_from_view * n), 0.0) * u_env.intensity : hemisphere(n), vec3(0.2126, 0.7152, 0.0722)) * ao;
        // Where no light reaches (outside a spot's cone, no ambient) nothing is shadowed.
        float ratio = a + direct_all > 1e-6 ? (a * ssao + direct_visible) / (a + direct_all) : 1.0;
        o_color = vec4(0.0, 0.0, 0.0, clamp(1.0 - ratio, 0.0, 1.0));
        return;
    }
#endif
    // Ambient: AO darkens this term only (§4.6), never the direct light.
    ao *= ssao;
    vec3 F0 = F0_from(albedo, metallic);
    vec3 r = reflect(-v, n);
    if (u_env.present) {
        // Split-sum IBL (Karis 2013): prefiltered radiance × E, E = mix(dfg.x, dfg.y, F0) in
        // Filament's convention; diffuse from the SH irradiance scaled by 1 − E, so a white
        // dielectric in a white furnace sums to one. Texel (i, j) of the table holds
        // (n·v, roughness) = ((i + ½)/N, (j + ½)/N), so the coordinates are the values themselves.
        vec2 dfg = textureLod(u_env_dfg, vec2(NoV, roughness), 0.0).rg;
        vec3 E = mix(vec3(dfg.x), vec3(dfg.y), F0);
        if (u_env.energy_compensation) {
            E *= energy_compensation(F0, dfg.y);
        }
        vec3 k_d = (1.0 - E) * (1.0 - metallic);
        if (u_frame.gltf_blend) {
            // The dielectric lobe's own split-sum albedo (compensated alike) weights the diffuse.
            float E_d = mix(dfg.x, dfg.y, 0.04);
            if (u_env.energy_compensation) {
                E_d *= energy_compensation(0.04, dfg.y);
            }
            k_d = vec3((1.0 - E_d) * (1.0 - metallic));
        }
        vec3 rw = u_env.world_from_view * r;
        vec3 nw = u_env.world_from_view * n;
        vec3 prefiltered = textureLod(u_env_prefiltered, rw, roughness * u_env.max_lod).rgb;
        vec3 irradiance = sh_irradiance_over_pi(u_env.sh, nw);
        radiance += (k_d * albedo * max(irradiance, 0.0) + E * prefiltered) * (u_env.intensity * ao);
    } else {
        vec3 spec_a = env_brdf_approx(F0, roughness, NoV);
        if (u_frame.energy_compensation) {
            spec_a *= spec_scale;
        }
        vec3 k_d = (1.0 - spec_a) * (1.0 - metallic);
        if (u_frame.gltf_blend) {
            vec3 spec_d = env_brdf_approx(vec3(0.04), roughness, NoV);
            if (u_frame.energy_compensation) {
                spec_d *= energy_compensation(0.04, textureLod(u_env_dfg, vec2(NoV, roughness), 0.0).g);
            }
            k_d = (1.0 - spec_d) * (1.0 - metallic);
        }
        radiance += (k_d * albedo * hemisphere(n) + spec_a * hemisphere(r)) * ao;
    }

    float out_alpha = 1.0;
    if (u_material.gltf) {
        radiance += emitted;
        if (u_material.alpha_mode == ALPHA_BLEND) {
            out_alpha = alpha;  // src/render/passes/pbr.rs draws these after the opaque pass, blended
        }
    }
    o_color = u_frame.output_linear ? vec4(radiance * u_frame.exposure, out_alpha)
                              : vec4(display_from_radiance(radiance, u_frame.exposure), out_alpha);
}
