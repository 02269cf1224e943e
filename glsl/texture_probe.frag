#version 450 core
// Test pass: writes what the shader reads from a texture, unchanged, into a float target.
in vec2 v_uv;
layout(binding = 0) uniform sampler2D u_texture;
layout(location = 0) out vec4 o_value;
void main() {
    o_value = texture(u_texture, v_uv);
}
