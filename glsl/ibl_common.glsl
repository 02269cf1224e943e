// Image-based lighting helpers shared by the IBL precomputation passes (ibl_dfg.frag,
// ibl_prefilter.frag), the skybox and the PBR pass. Include after brdf.glsl.
// Mirrored in src/render/ibl.rs (equirect mapping, SH basis) and src/render/brdf.rs (DFG).

// World direction → equirectangular texture coordinate. World is y up; the mapping is the one
// Blender's Environment Texture uses once its z-up axes are mapped to ours
// (blender (x, y, z) = ours (x, −z, y)), so tools/cycles can hand Cycles the same file:
//   u = 0.5 + atan2(z, x) / 2π,   v = 0.5 + asin(y) / π   (v = 1 is the image's top row).
vec2 equirect_uv(vec3 d) {
    return vec2(0.5 + atan(d.z, d.x) / (2.0 * PI), 0.5 + asin(clamp(d.y, -1.0, 1.0)) / PI);
}

// Hammersley point i of n in [0, 1)² (radical inverse in base 2 for the second coordinate).
vec2 hammersley(uint i, uint n) {
    return vec2((float(i) + 0.5) / float(n), float(bitfieldReverse(i)) * 2.3283064365386963e-10);
}

// GGX importance sampling of the half vector about +z: pdf(h) = D(h) (n·h)
// (Walter et al. 2007 eq. 35–36, in Karis' 2013 form).
vec3 importance_sample_GGX(vec2 xi, float alpha) {
    float a2 = alpha * alpha;
    float cos2 = (1.0 - xi.x) / (1.0 + (a2 - 1.0) * xi.x);
    float ct = sqrt(cos2);
    float st = sqrt(max(1.0 - cos2, 0.0));
    float phi = 2.0 * PI * xi.y;
    return vec3(st * cos(phi), st * sin(phi), ct);
}

// An orthonormal frame with n as its z axis.
mat3 frame_about(vec3 n) {
    vec3 up = abs(n.y) < 0.999 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0);
    vec3 t = normalize(cross(up, n));
    vec3 b = cross(n, t);
    return mat3(t, b, n);
}

// Irradiance from 9 spherical-harmonic coefficients (Ramamoorthi & Hanrahan 2001). The
// coefficients arrive already convolved with the clamped cosine (Â_l) and divided by π, so this
// is the Lambertian outgoing radiance of a white surface: E(n)/π.
vec3 sh_irradiance_over_pi(vec3 sh[9], vec3 n) {
    return sh[0] * 0.282095
         + sh[1] * (0.488603 * n.y) + sh[2] * (0.488603 * n.z) + sh[3] * (0.488603 * n.x)
         + sh[4] * (1.092548 * n.x * n.y) + sh[5] * (1.092548 * n.y * n.z)
         + sh[6] * (0.315392 * (3.0 * n.z * n.z - 1.0))
         + sh[7] * (1.092548 * n.x * n.z) + sh[8] * (0.546274 * (n.x * n.x - n.y * n.y));
}

// The split-sum DFG pair of one (n·v, roughness), in Filament's convention:
//   x = ∫ Fc G_vis,  y = ∫ G_vis,   Fc = (1 − v·h)⁵, G_vis = G (v·h) / ((n·h)(n·v)),
// so the directional albedo of the specular lobe is E = x (1 − F0) + y F0 and y is E at F0 = 1.
// G is the shader's own Schlick-GGX Smith with k = α/2 (brdf.glsl), so IBL and direct light
// share one lobe.
vec2 dfg_integrate(float NoV, float perceptual_roughness, uint samples) {
    NoV = max(NoV, MIN_NOV);
    vec3 v = vec3(sqrt(max(1.0 - NoV * NoV, 0.0)), 0.0, NoV);
    float alpha = alpha_from_roughness(perceptual_roughness);
    float k = k_direct(perceptual_roughness);
    vec2 acc = vec2(0.0);
    for (uint i = 0u; i < samples; ++i) {
        vec3 h = importance_sample_GGX(hammersley(i, samples), alpha);
        float VoH = dot(v, h);
        vec3 l = 2.0 * VoH * h - v;
        float NoL = l.z;
        if (NoL > 0.0 && VoH > 0.0) {
            float G = G_Smith(NoV, max(NoL, MIN_NOV), k);
            float Gv = G * VoH / (h.z * NoV);
            float x = 1.0 - VoH;
            float x2 = x * x;
            float Fc = x2 * x2 * x;
            acc += vec2(Fc * Gv, Gv);
        }
    }
    return acc / float(samples);
}
