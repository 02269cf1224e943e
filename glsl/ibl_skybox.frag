#version 450 core
// The environment as the background: the view ray of each pixel looks the equirectangular map
// up at level 0 (an explicit level: the atan seam would otherwise pick the smallest mip).

#include "brdf.glsl"
#include "ibl_common.glsl"
#include "tonemap.glsl"

in vec2 v_ndc;
layout(binding = 0) uniform sampler2D u_source;
uniform mat4 u_view_from_clip;    // inverse projection
uniform mat3 u_world_from_view;   // camera rotation
uniform float u_intensity;
uniform float u_exposure;
uniform bool u_output_linear;     // radiance × exposure for the post pass, not display values

layout(location = 0) out vec4 o_color;

void main() {
    vec4 a = u_view_from_clip * vec4(v_ndc, -1.0, 1.0);
    vec4 b = u_view_from_clip * vec4(v_ndc, 1.0, 1.0);
    vec3 ray = normalize(u_world_from_view * (b.xyz / b.w - a.xyz / a.w));
    vec3 radiance = textureLod(u_source, equirect_uv(ray), 0.0).rgb * u_intensity;
    o_color = u_output_linear ? vec4(radiance * u_exposure, 1.0)
                              : vec4(display_from_radiance(radiance, u_exposure), 1.0);
}
