#version 450 core
// Screen-space AO, pass 1 of 3 (src/render/passes/ssao.rs): each pixel's view-space depth and
// its normal turned towards the viewer, from the meshes' own GL buffers through pbr.vert,
// so the AO follows the smoothed mesh every frame. A glTF MASK material is cut where the
// main pass cuts it (BLEND items are not drawn here: they neither occlude nor receive).

in vec3 v_position;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_tangent;
in vec4 v_color;
in vec2 v_uv1;
in float v_occlusion;

#include "material_inputs.glsl"
#include "material_maps.glsl"
#include "gltf_material.glsl"

layout(location = 0) out float o_depth;   // −z, view units; 0 where nothing is drawn
layout(location = 1) out vec4 o_normal;   // view space, unit, facing the viewer

uniform bool u_orthographic;

void main() {
    if (u_material.gltf && u_material.alpha_mode == ALPHA_MASK
        && gltf_inputs().alpha < u_material.alpha_cutoff) {
        discard;
    }
    vec3 n = normalize(v_normal);
    vec3 v = u_orthographic ? vec3(0.0, 0.0, 1.0) : normalize(-v_position);
    // As pbr.frag's shading_normal: a normal facing away is the other side's.
    if (dot(n, v) < 0.0) {
        n = -n;
    }
    o_depth = -v_position.z;
    o_normal = vec4(n, 0.0);
}
