// glTF 2.0's material inputs (issue 21), included by pbr.frag after its declarations: every
// map multiplies its factor, the base colour also COLOR_0; metalness and roughness come packed
// (B, G) in one linear map; occlusion is lerped by its strength; each map reads its own UV set
// through its KHR_texture_transform. The thesis' and MTL materials never come here.

// KHR_lights_punctual's `range` (0: none), its recommended smooth window:
// clamp(1 − (d/range)⁴, 0, 1)², so the light ends at d = range.
float range_window(float dist2, float range) {
    if (range <= 0.0) {
        return 1.0;
    }
    float r2 = dist2 / (range * range);
    float w = clamp(1.0 - r2 * r2, 0.0, 1.0);
    return w * w;
}

vec2 gltf_uv(int slot) {
    vec2 uv = u_material.uv_set[slot] == 1 ? v_uv1 : v_uv;
    return (u_material.uv_transform[slot] * vec3(uv, 1.0)).xy;
}

struct GltfInputs {
    vec3 albedo;
    float metallic;
    float roughness;
    float ao;
    float alpha;
    vec3 emitted;
};

GltfInputs gltf_inputs() {
    GltfInputs s;
    vec4 base = vec4(u_material.albedo, u_material.base_alpha) * v_color;
    if (u_material.has_albedo_map) {
        base *= texture(u_albedo_map, gltf_uv(UV_BASE));
    }
    s.albedo = base.rgb;
    s.alpha = base.a;
    s.metallic = u_material.metallic;
    s.roughness = u_material.roughness;
    if (u_material.has_metallic_map) {
        vec4 mr = texture(u_metallic_map, gltf_uv(UV_METAL_ROUGH));
        s.metallic *= mr.b;
        s.roughness *= mr.g;
    }
    s.ao = 1.0;
    if (u_material.has_ao_map) {
        s.ao = 1.0 + u_material.occlusion_strength * (texture(u_ao_map, gltf_uv(UV_OCCLUSION)).r - 1.0);
    }
    s.emitted = u_material.emissive;
    if (u_material.has_emissive_map) {
        s.emitted *= texture(u_emissive_map, gltf_uv(UV_EMISSIVE)).rgb;
    }
    return s;
}
