// Exposure, ACES tone mapping and sRGB output: what §6.2 says the thesis lacked.
// Mirrored in src/render/tonemap.rs.

// Narkowicz's 2015 fit of the ACES reference rendering transform (RRT + ODT), input
// pre-scaled by 0.6 as in his note so that 1.0 in stays mid-range; output clamped to [0, 1].
vec3 tonemap_ACES(vec3 x) {
    x *= 0.6;
    const float a = 2.51;
    const float b = 0.03;
    const float c = 2.43;
    const float d = 0.59;
    const float e = 0.14;
    return clamp((x * (a * x + b)) / (x * (c * x + d) + e), 0.0, 1.0);
}

// IEC 61966-2-1 sRGB encoding of a linear value in [0, 1].
vec3 linear_to_srgb(vec3 c) {
    vec3 lo = c * 12.92;
    vec3 hi = 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055;
    return mix(hi, lo, vec3(lessThanEqual(c, vec3(0.0031308))));
}

// Radiance → display value: exposure (a linear scale), ACES, sRGB.
vec3 display_from_radiance(vec3 radiance, float exposure) {
    return linear_to_srgb(tonemap_ACES(radiance * exposure));
}
