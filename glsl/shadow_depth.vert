#version 450 core
// The shadow pass, vertex stage: the mesh's own GL buffers (the ones the smoothing kernels
// write) seen from the light; UVs and COLOR_0 only for an alpha-masked material's cutout.

layout(location = 0) in vec4 a_position;
layout(location = 2) in vec2 a_uv;
layout(location = 4) in vec4 a_color;
layout(location = 5) in vec2 a_uv1;

uniform mat4 u_clip_from_model;

out vec2 v_uv;
out vec4 v_color;
out vec2 v_uv1;

void main() {
    v_uv = a_uv;
    v_color = a_color;
    v_uv1 = a_uv1;
    gl_Position = u_clip_from_model * vec4(a_position.xyz, 1.0);
}
