#version 450 core
// The shadow pass, fragment stage: depth only; a glTF material with alphaMode MASK casts
// where the main pass draws (alpha ≥ cutoff), a BLEND one where its alpha is at least ½.

in vec2 v_uv;
in vec4 v_color;
in vec2 v_uv1;

#include "material_inputs.glsl"
#include "material_maps.glsl"
#include "gltf_material.glsl"

void main() {
    if (u_material.gltf && u_material.alpha_mode != ALPHA_OPAQUE) {
        float cutoff = u_material.alpha_mode == ALPHA_MASK ? u_material.alpha_cutoff : 0.5;
        if (gltf_inputs().alpha < cutoff) {
            discard;
        }
    }
}
