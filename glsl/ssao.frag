#version 450 core
// Screen-space AO, pass 2 of 3 (src/render/passes/ssao.rs): ground-truth AO (GTAO; Jimenez,
// Wu, Pesce, Jarabo, "Practical Real-Time Strategies for Accurate Indirect Occlusion", 2016,
// as Intel's XeGTAO writes it). Around each pixel, SLICES planes through the view ray, each
// along a screen direction; on both sides of the pixel STEPS depth samples within the world
// radius give the highest horizon, and the cosine-weighted visibility between the two horizons
// is integrated in closed form around the normal projected into the slice, over the same
// integral with the tangent plane for horizons (1 on average over the slice angles), so an open
// plane is exactly 1; a floor point beside a resting ball gets the ball's form factor. The
// slice angles and step offsets turn over a 4 × 4 pixel pattern, which the blur
// (ssao_blur.frag) averages out.
//
// View space throughout: positions come back from the prepass' −z and the pixel's centre
// through the projection's 1/P00, 1/P11, and a screen direction (dx, dy) is the view-space
// direction (dx, dy, 0) of the slice (the plane through the eye and that screen line holds it).

layout(binding = 0) uniform sampler2D u_depth;   // −z, 0 where nothing was drawn
layout(binding = 1) uniform sampler2D u_normal;  // view space, facing the viewer

uniform float u_radius;           // world (= view) units
uniform float u_pixels_per_unit;  // P11 · height / 2: pixels a unit spans at depth 1 (or everywhere, orthographic)
uniform vec2 u_ndc_to_view;       // (1/P00, 1/P11)
uniform bool u_orthographic;

layout(location = 0) out float o_ao;

const float PI = 3.14159265358979;
const float HALF_PI = 1.57079632679490;
const int SLICES = 1;
const int STEPS = 4;
// Samples count fully up to this share of the radius, then fade to nothing at the radius.
const float FALLOFF_FROM = 0.6;
// 4 × 4 Bayer order: every value of the pattern once in each 4 × 4 block.
const int BAYER[16] = int[](0, 8, 2, 10, 12, 4, 14, 6, 3, 11, 1, 9, 15, 7, 13, 5);

vec3 view_position(ivec2 p, float z, vec2 size) {
    vec2 ndc = (vec2(p) + 0.5) / size * 2.0 - 1.0;
    vec2 xy = ndc * u_ndc_to_view * (u_orthographic ? 1.0 : z);
    return vec3(xy, -z);
}

void main() {
    ivec2 ip = ivec2(gl_FragCoord.xy);
    ivec2 isize = textureSize(u_depth, 0);
    vec2 size = vec2(isize);
    float z = texelFetch(u_depth, ip, 0).r;
    if (z <= 0.0) {
        o_ao = 1.0;
        return;
    }
    vec3 p = view_position(ip, z, size);
    vec3 nrm = texelFetch(u_normal, ip, 0).xyz;
    float nl = length(nrm);
    vec3 v = u_orthographic ? vec3(0.0, 0.0, 1.0) : normalize(-p);
    float radius_px = u_radius * u_pixels_per_unit / (u_orthographic ? 1.0 : z);
    if (nl < 1e-6 || radius_px < 1.0) {
        o_ao = 1.0;  // no normal, or the radius is under a pixel: nothing to sample
        return;
    }
    nrm /= nl;
    float falloff_mul = -1.0 / ((1.0 - FALLOFF_FROM) * u_radius);
    float falloff_add = 1.0 / (1.0 - FALLOFF_FROM);
    float turn = (float(BAYER[(ip.y & 3) * 4 + (ip.x & 3)]) + 0.5) / 16.0;
    float jitter = (float(BAYER[(ip.x & 3) * 4 + ((ip.y + 2) & 3)]) + 0.5) / 16.0;

    float visibility = 0.0;
    float open = 0.0;  // the same slices' integral with nothing above the tangent plane
    for (int s = 0; s < SLICES; ++s) {
        float phi = (float(s) + turn) * PI / float(SLICES);
        vec2 d = vec2(cos(phi), sin(phi));
        vec3 dir = vec3(d, 0.0);
        vec3 ortho_dir = dir - dot(dir, v) * v;
        vec3 axis = normalize(cross(ortho_dir, v));
        vec3 pn = nrm - axis * dot(nrm, axis);
        float pn_len = length(pn);
        if (pn_len < 1e-6) {
            continue;  // the normal is the slice's axis: no visible half-disk in this slice
        }
        float cos_n = clamp(dot(pn, v) / pn_len, -1.0, 1.0);
        float n = sign(dot(ortho_dir, pn)) * acos(cos_n);
        // The tangent plane's horizons, where an empty slice leaves them.
        float low_pos = cos(n + HALF_PI);
        float low_neg = cos(n - HALF_PI);
        float hc_pos = low_pos;
        float hc_neg = low_neg;
        for (int k = 0; k < STEPS; ++k) {
            float t = (float(k) + jitter) / float(STEPS);
            // Denser near the pixel, and at least a pixel away from it.
            float offset = t * t * radius_px + 1.0;
            ivec2 o = ivec2(round(d * offset));
            for (int side = 0; side < 2; ++side) {
                ivec2 q = side == 0 ? ip + o : ip - o;
                if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, isize))) {
                    continue;
                }
                float zq = texelFetch(u_depth, q, 0).r;
                if (zq <= 0.0) {
                    continue;  // background: occludes nothing
                }
                vec3 w = view_position(q, zq, size) - p;
                float l = length(w);
                // On or under the tangent plane: no occluder. (Its angle from v would say a
                // little above the slice's horizon at times: a sample rounded to a pixel lies
                // off the slice's line, up to half a pixel, which tilts a near one's direction.)
                if (l < 1e-6 * z || dot(w, nrm) <= 1e-3 * l) {
                    continue;
                }
                float c = dot(w, v) / l;
                float weight = clamp(l * falloff_mul + falloff_add, 0.0, 1.0);
                if (side == 0) {
                    hc_pos = max(hc_pos, mix(low_pos, c, weight));
                } else {
                    hc_neg = max(hc_neg, mix(low_neg, c, weight));
                }
            }
        }
        float h_pos = n + clamp(acos(clamp(hc_pos, -1.0, 1.0)) - n, -HALF_PI, HALF_PI);
        float h_neg = n + clamp(-acos(clamp(hc_neg, -1.0, 1.0)) - n, -HALF_PI, HALF_PI);
        float sin_n = sin(n);
        float a_pos = (cos_n + 2.0 * h_pos * sin_n - cos(2.0 * h_pos - n)) * 0.25;
        float a_neg = (cos_n + 2.0 * h_neg * sin_n - cos(2.0 * h_neg - n)) * 0.25;
        visibility += pn_len * (a_pos + a_neg);
        open += pn_len * (cos_n + n * sin_n);
    }
    // A slice's unoccluded integral, pn_len (cos n + n sin n), is 1 only on average over all
    // slice angles; the ratio to it (GTAO's estimate over the same slices' estimate of 1) makes
    // an open surface exactly 1 at every pixel whatever the angles, so the pattern leaves no
    // trace where the blur cannot average it (silhouettes, the frame's edge).
    o_ao = open > 1e-4 ? clamp(visibility / open, 0.0, 1.0) : 1.0;
}
