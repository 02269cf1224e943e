// The material's uniforms (src/render/material/mod.rs and surface.rs set them), shared by
// pbr.frag and shadow_depth.frag (an alpha-masked material casts a masked shadow).

// Material (§4.6): each input a map or a constant (src/render/material/mod.rs sets it).
struct Material {
    vec3 albedo;
    float metallic;
    float roughness;
    float ao;
    bool has_albedo_map;
    bool has_metallic_map;
    bool has_roughness_map;
    bool has_ao_map;
    bool has_normal_map;
    // glTF's model (src/render/material/surface.rs); `gltf` is off for the thesis' and MTL materials,
    // which then take none of its branches (the thesis' model alone).
    bool gltf;                // maps × factors × COLOR_0, packed metal/rough, UV sets
    float base_alpha;
    float normal_scale;
    float occlusion_strength;
    vec3 emissive;            // factor × KHR_materials_emissive_strength
    bool has_emissive_map;
    int alpha_mode;           // ALPHA_OPAQUE, ALPHA_MASK or ALPHA_BLEND
    float alpha_cutoff;
    int uv_set[UV_SLOTS];             // TEXCOORD_0 or _1, per map (base, mr, normal, occlusion, emissive)
    mat3 uv_transform[UV_SLOTS];      // KHR_texture_transform, in glTF's UV space
};
uniform Material u_material;
