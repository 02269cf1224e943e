// Shadow maps (src/render/passes/shadow/mod.rs), included by pbr.frag in its PBRCL_SHADOWS variant
// only: a scene without shadows draws with the plain program, which has none of this code.
// One depth layer per shadow-casting light; PCF over a rotated 16-tap Poisson disk with the
// hardware's 2×2 comparison per tap; the receiver is pushed along its normal by a texel-sized
// offset (and the casters by glPolygonOffset), so neither acne nor peter-panning grows with
// the map's resolution.

struct ShadowMap {
    mat4 clip_from_view;  // the light's clip space from the camera's view space
    float offset;         // normal offset: texels × world size of a texel (× distance for a spot)
    bool perspective;     // a spot's frustum: the texel grows with the distance to the light
    vec3 origin;          // a spot's position (view space)
    float radius;         // the PCF kernel's radius in texture coordinates
};
uniform ShadowMap u_shadows[MAX_SHADOWS];
uniform int u_light_shadow[MAX_LIGHTS];  // the layer of light i, or −1 (no shadow)
uniform bool u_ground_catcher;           // this draw is ground = "shadow"
layout(binding = UNIT_SHADOW) uniform sampler2DArrayShadow u_shadow_maps;

const vec2 POISSON16[16] = vec2[](
    vec2(-0.94201624, -0.39906216), vec2(0.94558609, -0.76890725),
    vec2(-0.09418410, -0.92938870), vec2(0.34495938, 0.29387760),
    vec2(-0.91588581, 0.45771432), vec2(-0.81544232, -0.87912464),
    vec2(-0.38277543, 0.27676845), vec2(0.97484398, 0.75648379),
    vec2(0.44323325, -0.97511554), vec2(0.53742981, -0.47373420),
    vec2(-0.26496911, -0.41893023), vec2(0.79197514, 0.19090188),
    vec2(-0.24188840, 0.99706507), vec2(-0.81409955, 0.91437590),
    vec2(0.19984126, 0.78641367), vec2(0.14383161, -0.14100790));

// Light i's visibility at this fragment, 0 (in shadow) to 1; `l` points towards the light.
float shadow_visibility(int i, vec3 l) {
    int layer = u_light_shadow[i];
    if (layer < 0) {
        return 1.0;
    }
    ShadowMap s = u_shadows[layer];
    vec3 ng = normalize(v_normal);
    if (dot(ng, l) < 0.0) {
        ng = -ng;
    }
    float scale = s.perspective ? length(v_position - s.origin) : 1.0;
    // More offset at grazing light, where a texel spans more depth.
    float grazing = 1.0 - clamp(dot(ng, l), 0.0, 1.0);
    vec3 p = v_position + ng * (s.offset * scale * (0.5 + grazing));
    vec4 c = s.clip_from_view * vec4(p, 1.0);
    vec3 q = c.xyz / c.w * 0.5 + 0.5;
    if (c.w <= 0.0 || any(lessThan(q.xy, vec2(0.0))) || any(greaterThan(q.xy, vec2(1.0)))) {
        return 1.0;  // outside the frustum fitted to the casters: nothing casts there
    }
    float ref = min(q.z, 1.0);
    // Interleaved gradient noise (Jimenez 2014) turns the disk per pixel: banding becomes
    // fine noise, the same every frame.
    float a = 6.2831853 * fract(52.9829189 * fract(dot(gl_FragCoord.xy, vec2(0.06711056, 0.00583715))));
    mat2 rot = mat2(cos(a), sin(a), -sin(a), cos(a));
    float sum = 0.0;
    for (int k = 0; k < 16; ++k) {
        vec2 uv = q.xy + rot * POISSON16[k] * s.radius;
        sum += texture(u_shadow_maps, vec4(uv, float(layer), ref));
    }
    return sum / 16.0;
}
