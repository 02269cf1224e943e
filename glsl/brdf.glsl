// Cook-Torrance BRDF terms, one small function per equation of the thesis (chapter 4).
// Every term has a Rust mirror in src/render/brdf.rs with the same formulas; the test
// tests/render_gl.rs (glsl_brdf_agrees_with_the_rust_mirror, through brdf_probe.frag)
// evaluates these functions on the GPU and compares.

const float PI = 3.14159265358979323846;
// Guards: no term may divide by zero or give NaN at grazing angles or roughness 0.
const float MIN_NOV = 1e-4;
const float MIN_PERCEPTUAL_ROUGHNESS = 0.045;

// α = roughness² (eq. 4.6, Burley's perceptual remapping), after clamping the roughness.
float alpha_from_roughness(float perceptual_roughness) {
    float r = clamp(perceptual_roughness, MIN_PERCEPTUAL_ROUGHNESS, 1.0);
    return r * r;
}

// Eq. 4.6, GGX / Trowbridge-Reitz normal distribution:
//   D(h) = α² / (π ((n·h)² (α² − 1) + 1)²)
// The thesis' listing computes `alpha2 / PI * Dpart * Dpart`, which by operator precedence is
// (α²/π)·d², not α²/(π·d²): fixed here (the normalisation test ∫D(n·h)dω = 1 catches it).
// The denominator is written (n·h)²α² + (1 − n·h)(1 + n·h), algebraically the same as
// (n·h)²(α² − 1) + 1 but without the cancellation near n·h = 1 that costs float32 its digits
// when α is small (Filament does the same with |n×h|²).
float D_GGX(float NoH, float alpha) {
    float a2 = alpha * alpha;
    float d = NoH * NoH * a2 + (1.0 - NoH) * (1.0 + NoH);
    return a2 / (PI * d * d);
}

// Eq. 4.8, Schlick-GGX, one direction: G1(n, x, k) = (n·x) / ((n·x)(1 − k) + k).
float G_SchlickGGX(float NoX, float k) {
    return NoX / (NoX * (1.0 - k) + k);
}

// k for direct (punctual) light: k = α/2, Schlick's approximation fitted to Smith-GGX (Karis,
// "Real Shading in Unreal Engine 4", 2013). Why not UE4's/the thesis' k = (r + 1)²/8 (Burley's
// "hotness" remap): the white furnace (tests/render_brdf.rs) shows it throws away 30 % of a
// glossy lobe's energy (E = 0.691 instead of the exact Smith's 0.988 at α = 0.0625, n·v = 0.5),
// where k = α/2 gives 0.933. At α = 1 both give k = 1/2 and match exact Smith (0.409).
float k_direct(float perceptual_roughness) {
    return 0.5 * alpha_from_roughness(perceptual_roughness);
}

// Eq. 4.7, Smith's shadowing-masking as the product of both directions.
float G_Smith(float NoV, float NoL, float k) {
    return G_SchlickGGX(NoV, k) * G_SchlickGGX(NoL, k);
}

// x⁵ as products (x² x² x): exact and the same on every driver, where pow() is not; Schlick's
// Fresnel and the DFG integral (ibl_common.glsl) weigh by it. Burley's diffuse below multiplies
// (FD90 − 1) in first, in the order its Rust mirror and the goldens have.
float pow5(float x) {
    float x2 = x * x;
    return x2 * x2 * x;
}

// Eq. 4.9, Fresnel-Schlick: F = F0 + (1 − F0)(1 − v·h)⁵.
vec3 F_Schlick(float VoH, vec3 F0) {
    return F0 + (1.0 - F0) * pow5(clamp(1.0 - VoH, 0.0, 1.0));
}

// Eq. 4.4, Lambert: f_d = albedo / π.
vec3 diffuse_Lambert(vec3 albedo) {
    return albedo / PI;
}

// Eq. 4.5, the specular lobe: D G F / (4 (n·l)(n·v)). Both cosines get the same guard, so
// f(l,v) = f(v,l) holds exactly and grazing angles give finite values, never 0/0.
vec3 specular_CookTorrance(float NoV, float NoL, float NoH, float VoH, float perceptual_roughness, vec3 F0) {
    float alpha = alpha_from_roughness(perceptual_roughness);
    float nv = max(NoV, MIN_NOV);
    float nl = max(NoL, MIN_NOV);
    float D = D_GGX(NoH, alpha);
    float G = G_Smith(nv, nl, k_direct(perceptual_roughness));
    vec3 F = F_Schlick(VoH, F0);
    return D * G * F / (4.0 * nl * nv);
}

// F0 = mix(0.04, albedo, metallic): dielectrics reflect ~4 % at normal incidence.
vec3 F0_from(vec3 albedo, float metallic) {
    return mix(vec3(0.04), albedo, metallic);
}

// The whole BRDF times n·l for one light: k_d = (1 − F)(1 − metallic) so that what the
// specular lobe reflects is not also diffused, and metals have no diffuse at all.
vec3 brdf_cos(float NoV, float NoL, float NoH, float VoH, vec3 albedo, float metallic, float perceptual_roughness) {
    if (NoL <= 0.0) {
        return vec3(0.0);
    }
    vec3 F0 = F0_from(albedo, metallic);
    vec3 F = F_Schlick(VoH, F0);
    vec3 k_d = (1.0 - F) * (1.0 - metallic);
    vec3 f = k_d * diffuse_Lambert(albedo) + specular_CookTorrance(NoV, NoL, NoH, VoH, perceptual_roughness, F0);
    return f * NoL;
}

// Burley's diffuse ("Physically-Based Shading at Disney", 2012, eq. for f_d), as Filament's
// Fd_Burley and Blender's Principled BSDF use it: Lambert with a Fresnel-like factor for light
// and view, FD90 = 0.5 + 2 r (l·h)², darker at grazing angles when smooth, brighter
// (retro-reflection) when rough. Its own factors replace the (1 − F) weight.
vec3 diffuse_Burley(vec3 albedo, float NoV, float NoL, float LoH, float perceptual_roughness) {
    float fd90 = 0.5 + 2.0 * perceptual_roughness * LoH * LoH;
    float xl = clamp(1.0 - NoL, 0.0, 1.0);
    float xv = clamp(1.0 - NoV, 0.0, 1.0);
    float fl = 1.0 + (fd90 - 1.0) * (xl * xl) * (xl * xl) * xl;
    float fv = 1.0 + (fd90 - 1.0) * (xv * xv) * (xv * xv) * xv;
    return albedo / PI * fl * fv;
}

// brdf_cos with the non-default options of [settings] (glsl/pbr.frag):
// - gltf_blend: the metallic workflow as the glTF 2.0 specification defines it (Appendix B,
//   "mix(dielectric_brdf, metal_brdf, metallic)"): the diffuse belongs to the dielectric lobe,
//   so it is weighted by that lobe's own Fresnel, k_d = (1 − F(0.04))(1 − metallic), where the
//   thesis weights it by the blended F(mix(0.04, albedo, metallic)) and so tints a half-metal's
//   diffuse with 1 − albedo. The specular term is the same in both (Schlick is linear in F0).
// - spec_scale: Filament's multiple-scattering energy compensation, 1 + F0 (1/dfg.y − 1)
//   ("Fr *= pixel.energyCompensation"), or 1.
// - burley: Burley's diffuse (below) weighted by 1 − metallic alone, as in Burley 2012.
vec3 brdf_cos_options(float NoV, float NoL, float NoH, float VoH, vec3 albedo, float metallic, float perceptual_roughness, bool gltf_blend, bool burley, vec3 spec_scale) {
    if (NoL <= 0.0) {
        return vec3(0.0);
    }
    vec3 F0 = F0_from(albedo, metallic);
    vec3 diffuse;
    if (burley) {
        diffuse = (1.0 - metallic) * diffuse_Burley(albedo, max(NoV, MIN_NOV), NoL, VoH, perceptual_roughness);
    } else {
        vec3 F = F_Schlick(VoH, gltf_blend ? vec3(0.04) : F0);
        diffuse = (1.0 - F) * (1.0 - metallic) * diffuse_Lambert(albedo);
    }
    vec3 f = diffuse + spec_scale * specular_CookTorrance(NoV, NoL, NoH, VoH, perceptual_roughness, F0);
    return f * NoL;
}

// Filament's multiple-scattering energy compensation of a specular lobe ("Fr *=
// pixel.energyCompensation"), 1 + F0 (1/E1 − 1): E1 = dfg.y is the lobe's single-scatter
// albedo at F0 = 1 (the DFG table), so a rough metal gets back the energy single-scatter GGX
// loses. For the direct lights' lobe, the IBL's E and (with glTF's blend) the dielectric's.
vec3 energy_compensation(vec3 F0, float E1) {
    return 1.0 + F0 * (1.0 / max(E1, 1e-4) - 1.0);
}
float energy_compensation(float F0, float E1) {
    return 1.0 + F0 * (1.0 / max(E1, 1e-4) - 1.0);
}

// Ambient specular without an environment map: Karis' analytic fit of the split-sum DFG term
// ("Physically Based Shading on Mobile", 2014), so rough metals lose ambient energy as the
// integral says.
vec3 env_brdf_approx(vec3 F0, float perceptual_roughness, float NoV) {
    const vec4 c0 = vec4(-1.0, -0.0275, -0.572, 0.022);
    const vec4 c1 = vec4(1.0, 0.0425, 1.04, -0.04);
    vec4 r = perceptual_roughness * c0 + c1;
    float a004 = min(r.x * r.x, exp2(-9.28 * NoV)) * r.x + r.y;
    vec2 AB = vec2(-1.04, 1.04) * a004 + r.zw;
    return F0 * AB.x + AB.y;
}
