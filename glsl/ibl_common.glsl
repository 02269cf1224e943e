// Image-based lighting helpers shared by the IBL precomputation passes (ibl_dfg.frag,
// ibl_prefilter.frag), the skybox and the PBR pass. Include after brdf.glsl.
// Mirrored in src/render/passes/ibl.rs (equirect mapping, SH basis) and src/render/brdf.rs (DFG).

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
//
// The half vector is importance sampled through GGX's inverse CDF (u → θ_h), and for each θ_h
// the azimuth is integrated only over the arc where v·h > 0 and n·l > 0, which is closed form:
// cos φ > max(n·v (1 − 2 cos²θ_h) / (2 sin θ_v sin θ_h cos θ_h), −n·v cos θ_h / (sin θ_v sin θ_h)).
// Sampling the whole circle and dropping what falls below the horizon leaves a discontinuous
// integrand, whose error at grazing n·v was 2e-2 with 1024 Hammersley points; the clipped
// product midpoint rule (samples/16 rings, spaced as u = 1 − (1 − w)³, × 16 azimuths) is within
// 1e-3 of a converged float64 quadrature everywhere (tests/render_ibl.rs; the CPU mirror is
// `dfg_quadrature` in src/render/brdf.rs).
const uint DFG_AZIMUTHS = 16u;

vec2 dfg_integrate(float NoV, float perceptual_roughness, uint samples) {
    NoV = max(NoV, MIN_NOV);
    float sv = sqrt(max(1.0 - NoV * NoV, 0.0));
    float alpha = alpha_from_roughness(perceptual_roughness);
    float a2 = alpha * alpha;
    float k = k_direct(perceptual_roughness);
    uint rings = max(samples / DFG_AZIMUTHS, 1u);
    vec2 acc = vec2(0.0);
    for (uint i = 0u; i < rings; ++i) {
        // u = 1 − (1 − w)³: G_vis grows as 1/cos θ_h ~ 1/√(1 − u) towards u = 1 (cut off only
        // where the arc closes, at cos θ_h ≈ n·v), which a uniform step in u integrates
        // with an error of order √step; in w the integrand is bounded and goes to 0.
        float w = (float(i) + 0.5) / float(rings);
        float t = 1.0 - w;
        float u = 1.0 - t * t * t;
        float du = 3.0 * t * t;
        float cos2 = (1.0 - u) / (1.0 + (a2 - 1.0) * u);
        float ct = sqrt(cos2);
        float st = sqrt(max(1.0 - cos2, 0.0));
        float s = sv * st;
        float phi_max;
        if (s < 1e-7) {
            phi_max = (2.0 * cos2 > 1.0) ? PI : 0.0;
        } else {
            float c = max(NoV * (1.0 - 2.0 * cos2) / (2.0 * s * ct), -NoV * ct / s);
            phi_max = c >= 1.0 ? 0.0 : acos(max(c, -1.0));
        }
        if (phi_max <= 0.0) {
            continue;
        }
        vec2 ring = vec2(0.0);
        for (uint j = 0u; j < DFG_AZIMUTHS; ++j) {
            float phi = phi_max * (float(j) + 0.5) / float(DFG_AZIMUTHS);
            float VoH = s * cos(phi) + NoV * ct;
            float NoL = 2.0 * VoH * ct - NoV;
            if (NoL > 0.0 && VoH > 0.0) {
                float G = G_Smith(NoV, max(NoL, MIN_NOV), k);
                float Gv = G * VoH / (ct * NoV);
                ring += vec2(pow5(1.0 - VoH) * Gv, Gv);
            }
        }
        acc += ring * (du * phi_max / (PI * float(DFG_AZIMUTHS)));
    }
    return acc / float(rings);
}
