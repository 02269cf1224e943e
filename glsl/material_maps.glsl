// The material's maps on their units (src/render/material/mod.rs binds them), shared by pbr.frag
// and shadow_depth.frag; after material_inputs.glsl.
layout(binding = UNIT_ALBEDO) uniform sampler2D u_albedo_map;        // sRGB texture: sampled as linear
layout(binding = UNIT_METALLIC) uniform sampler2D u_metallic_map;    // linear, red channel
layout(binding = UNIT_ROUGHNESS) uniform sampler2D u_roughness_map;  // linear, red channel
layout(binding = UNIT_AO) uniform sampler2D u_ao_map;                // linear, red channel
layout(binding = UNIT_NORMAL) uniform sampler2D u_normal_map;        // linear, tangent space, OpenGL (+y) convention
layout(binding = UNIT_EMISSIVE) uniform sampler2D u_emissive_map;    // sRGB (glTF emissiveTexture)

