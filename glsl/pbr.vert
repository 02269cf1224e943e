#version 450 core
// The PBR pass, vertex stage: shading happens in view space, where the camera is the origin.
// Positions arrive relative to the mesh centre (float32 keeps its digits); the model-view
// matrix, composed in float64 on the CPU, carries the centre back.

layout(location = 0) in vec4 a_position;  // xyz used, w unused (the compute side's float4)
layout(location = 1) in vec4 a_normal;    // xyz used; w: a user kernel's field (PBRCL_FIELD_MAP) or vertex AO's occlusion
layout(location = 2) in vec2 a_uv;
layout(location = 3) in vec4 a_tangent;   // xyz tangent, w handedness of the bitangent
layout(location = 4) in vec4 a_color;     // glTF COLOR_0 (white when the mesh has none)
layout(location = 5) in vec2 a_uv1;       // glTF TEXCOORD_1

uniform mat4 u_model_view;
uniform mat3 u_normal_matrix;  // inverse transpose of the model-view's upper 3×3
uniform mat4 u_projection;

out vec3 v_position;  // view space
out vec3 v_normal;
out vec2 v_uv;
out vec4 v_tangent;
out vec4 v_color;
out vec2 v_uv1;
#ifdef PBRCL_FIELD_MAP
out float v_field;  // a user kernel's field, for the colour map (pbr.frag)
#else
out float v_occlusion;  // vertex AO's 1 − AO (src/compute/ao); the normals kernels leave 0
#endif

void main() {
    vec4 p = u_model_view * vec4(a_position.xyz, 1.0);
    v_position = p.xyz;
    v_normal = u_normal_matrix * a_normal.xyz;
    v_tangent = vec4(mat3(u_model_view) * a_tangent.xyz, a_tangent.w);
    v_uv = a_uv;
    v_color = a_color;
    v_uv1 = a_uv1;
#ifdef PBRCL_FIELD_MAP
    v_field = a_normal.w;
#else
    v_occlusion = a_normal.w;
#endif
    gl_Position = u_projection * p;
}
