#version 450 core
// The split-sum DFG table (Karis 2013), one texel per (n·v, roughness) at texel centres:
// x = (i + ½)/N is n·v, y = (j + ½)/N the perceptual roughness. Written into an RG16F
// texture once a process (src/render/passes/ibl.rs); 8 bits are too coarse for it.

#include "brdf.glsl"
#include "ibl_common.glsl"

uniform vec2 u_size;
uniform int u_samples;

layout(location = 0) out vec4 o_dfg;

void main() {
    vec2 t = gl_FragCoord.xy / u_size;
    o_dfg = vec4(dfg_integrate(t.x, t.y, uint(u_samples)), 0.0, 1.0);
}
