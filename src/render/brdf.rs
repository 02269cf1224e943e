//! The Rust mirror of `glsl/brdf.glsl`: the same formulas in float64, for the energy tests
//! and as the reference the GLSL is compared against. Keep the two files in step.

use std::f64::consts::PI;

/// Smallest n·v (and n·l) any term sees.
pub const MIN_NOV: f64 = 1e-4;
/// Smallest perceptual roughness: α = 0.045² ≈ 0.002, where float32 D still has digits.
pub const MIN_PERCEPTUAL_ROUGHNESS: f64 = 0.045;
/// α at the roughness clamp.
pub const ALPHA_MIN: f64 = MIN_PERCEPTUAL_ROUGHNESS * MIN_PERCEPTUAL_ROUGHNESS;

/// α = roughness² (eq. 4.6), after the clamp.
pub fn alpha_from_roughness(perceptual_roughness: f64) -> f64 {
    let r = perceptual_roughness.clamp(MIN_PERCEPTUAL_ROUGHNESS, 1.0);
    r * r
}

/// Perceptual roughness of an α (inverse of [`alpha_from_roughness`] above the clamp).
pub fn roughness_from_alpha(alpha: f64) -> f64 {
    alpha.sqrt()
}

/// Eq. 4.6, GGX: α² / (π ((n·h)²(α² − 1) + 1)²), denominator as in the GLSL.
pub fn d_ggx(noh: f64, alpha: f64) -> f64 {
    let a2 = alpha * alpha;
    let d = noh * noh * a2 + (1.0 - noh) * (1.0 + noh);
    a2 / (PI * d * d)
}

/// Eq. 4.8, Schlick-GGX for one direction.
pub fn g_schlick_ggx(nox: f64, k: f64) -> f64 {
    nox / (nox * (1.0 - k) + k)
}

/// k = α/2: Schlick-GGX fitted to Smith-GGX (Karis 2013), see `glsl/brdf.glsl` for why not
/// k = (r + 1)²/8.
pub fn k_direct(perceptual_roughness: f64) -> f64 {
    0.5 * alpha_from_roughness(perceptual_roughness)
}

/// k = (r + 1)²/8, Burley's/UE4's remapping for analytic lights (the thesis' choice): kept for
/// the furnace comparison only.
pub fn k_direct_disney(perceptual_roughness: f64) -> f64 {
    let r = perceptual_roughness.clamp(MIN_PERCEPTUAL_ROUGHNESS, 1.0) + 1.0;
    r * r / 8.0
}

/// Eq. 4.7, Smith: G1(v) G1(l).
pub fn g_smith(nov: f64, nol: f64, k: f64) -> f64 {
    g_schlick_ggx(nov, k) * g_schlick_ggx(nol, k)
}

/// The exact separable Smith G1 for GGX (Walter et al. 2007), for the reference furnace values
/// only: the shader uses Schlick-GGX.
pub fn g1_smith_ggx_exact(nox: f64, alpha: f64) -> f64 {
    let a2 = alpha * alpha;
    2.0 * nox / (nox + (a2 + (1.0 - a2) * nox * nox).sqrt())
}

/// Eq. 4.9, Fresnel-Schlick, for one channel.
pub fn f_schlick(voh: f64, f0: f64) -> f64 {
    let x = (1.0 - voh).clamp(0.0, 1.0);
    let x2 = x * x;
    f0 + (1.0 - f0) * (x2 * x2 * x)
}

/// Eq. 4.4, Lambert.
pub fn diffuse_lambert(albedo: f64) -> f64 {
    albedo / PI
}

/// Eq. 4.5, D G F / (4 (n·l)(n·v)) with both cosines guarded alike.
pub fn specular_cook_torrance(
    nov: f64,
    nol: f64,
    noh: f64,
    voh: f64,
    roughness: f64,
    f0: f64,
) -> f64 {
    let alpha = alpha_from_roughness(roughness);
    let nv = nov.max(MIN_NOV);
    let nl = nol.max(MIN_NOV);
    let d = d_ggx(noh, alpha);
    let g = g_smith(nv, nl, k_direct(roughness));
    let f = f_schlick(voh, f0);
    d * g * f / (4.0 * nl * nv)
}

/// F0 = mix(0.04, albedo, metallic).
pub fn f0_from(albedo: f64, metallic: f64) -> f64 {
    0.04 + (albedo - 0.04) * metallic
}

/// The BRDF times n·l, one channel: k_d = (1 − F)(1 − metallic).
pub fn brdf_cos(
    nov: f64,
    nol: f64,
    noh: f64,
    voh: f64,
    albedo: f64,
    metallic: f64,
    roughness: f64,
) -> f64 {
    if nol <= 0.0 {
        return 0.0;
    }
    let f0 = f0_from(albedo, metallic);
    let f = f_schlick(voh, f0);
    let k_d = (1.0 - f) * (1.0 - metallic);
    (k_d * diffuse_lambert(albedo) + specular_cook_torrance(nov, nol, noh, voh, roughness, f0))
        * nol
}

/// Burley's diffuse (Disney 2012), one channel, as `diffuse_Burley` in glsl/brdf.glsl:
/// albedo/π (1 + (FD90 − 1)(1 − n·l)⁵)(1 + (FD90 − 1)(1 − n·v)⁵), FD90 = 0.5 + 2 r (l·h)².
pub fn diffuse_burley(albedo: f64, nov: f64, nol: f64, loh: f64, roughness: f64) -> f64 {
    let fd90 = 0.5 + 2.0 * roughness * loh * loh;
    let fl = 1.0 + (fd90 - 1.0) * (1.0 - nol).clamp(0.0, 1.0).powi(5);
    let fv = 1.0 + (fd90 - 1.0) * (1.0 - nov).clamp(0.0, 1.0).powi(5);
    albedo / std::f64::consts::PI * fl * fv
}

/// Filament's multiple-scattering compensation of the specular lobe, `1 + F0 (1/e1 − 1)`,
/// where `e1` is the lobe's single-scatter albedo at F0 = 1 (the DFG table's y).
pub fn energy_compensation(f0: f64, e1: f64) -> f64 {
    1.0 + f0 * (1.0 / e1.max(1e-4) - 1.0)
}

/// `brdf_cos_options` of glsl/brdf.glsl, one channel: the BRDF times n·l with the
/// `[settings]` options (glTF's metallic blend, Burley's diffuse, a specular scale).
#[allow(clippy::too_many_arguments)]
pub fn brdf_cos_options(
    c: Cosines,
    albedo: f64,
    metallic: f64,
    roughness: f64,
    gltf_blend: bool,
    burley: bool,
    spec_scale: f64,
) -> f64 {
    if c.nol <= 0.0 {
        return 0.0;
    }
    let f0 = f0_from(albedo, metallic);
    let diffuse = if burley {
        (1.0 - metallic) * diffuse_burley(albedo, c.nov.max(MIN_NOV), c.nol, c.voh, roughness)
    } else {
        let f = f_schlick(c.voh, if gltf_blend { 0.04 } else { f0 });
        (1.0 - f) * (1.0 - metallic) * diffuse_lambert(albedo)
    };
    (diffuse + spec_scale * specular_cook_torrance(c.nov, c.nol, c.noh, c.voh, roughness, f0))
        * c.nol
}

/// Karis' analytic DFG fit for ambient specular, one channel.
pub fn env_brdf_approx(f0: f64, roughness: f64, nov: f64) -> f64 {
    let c0 = [-1.0, -0.0275, -0.572, 0.022];
    let c1 = [1.0, 0.0425, 1.04, -0.04];
    let r: Vec<f64> = (0..4).map(|i| roughness * c0[i] + c1[i]).collect();
    let a004 = (r[0] * r[0]).min((-9.28 * nov).exp2()) * r[0] + r[1];
    let (a, b) = (-1.04 * a004 + r[2], 1.04 * a004 + r[3]);
    f0 * a + b
}

/// The cosines a light and view direction make, as the shader computes them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cosines {
    pub nov: f64,
    pub nol: f64,
    pub noh: f64,
    pub voh: f64,
}

impl Cosines {
    /// From unit vectors n, v, l; h = (l + v)/|l + v| with the shader's guard for l = −v.
    pub fn from_vectors(n: [f64; 3], v: [f64; 3], l: [f64; 3]) -> Cosines {
        let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let s = [l[0] + v[0], l[1] + v[1], l[2] + v[2]];
        let len = dot(s, s).sqrt().max(1e-6);
        let h = [s[0] / len, s[1] / len, s[2] / len];
        Cosines {
            nov: dot(n, v),
            nol: dot(n, l),
            noh: dot(n, h).clamp(0.0, 1.0),
            voh: dot(v, h).clamp(0.0, 1.0),
        }
    }
}

/// The split-sum DFG pair at (n·v, perceptual roughness), Filament's convention (see
/// `dfg_integrate` in `glsl/ibl_common.glsl`): `x = ∫ Fc G_vis`, `y = ∫ G_vis`, so the specular
/// lobe's directional albedo is `x (1 − F0) + y F0`.
///
/// The float64 reference for the GPU table: a midpoint rule over the two variables that GGX's
/// inverse CDF maps to the half vector (`n_u` steps in w, the cosine variable being u = 1 − (1 − w)³;
/// `n_phi` in the
/// azimuth, over the arc of [0, π] where v·h > 0 and n·l > 0, found in closed form, using the
/// symmetry about the plane of n and v). Clipping the arc keeps the integrand continuous, so the
/// rule converges (halving both step counts moves no value by 1e-4 at 1024 × 256), where
/// dropping below-horizon samples of the full circle converged as 1/N at grazing n·v.
pub fn dfg_quadrature(nov: f64, roughness: f64, n_u: usize, n_phi: usize) -> (f64, f64) {
    use std::f64::consts::PI;
    let nov = nov.max(MIN_NOV);
    let sv = (1.0 - nov * nov).max(0.0).sqrt();
    let alpha = alpha_from_roughness(roughness);
    let k = k_direct(roughness);
    let a2 = alpha * alpha;
    let (mut x, mut y) = (0.0, 0.0);
    for i in 0..n_u {
        // u = 1 − (1 − w)³: G_vis grows as 1/cos θ_h ~ 1/√(1 − u) towards u = 1, so the steps
        // crowd there (the shader's substitution, at 16× its steps and in float64).
        let w = (i as f64 + 0.5) / n_u as f64;
        let u = 1.0 - (1.0 - w).powi(3);
        let du = 3.0 * (1.0 - w).powi(2);
        let cos2 = (1.0 - u) / (1.0 + (a2 - 1.0) * u);
        let (ct, st) = (cos2.sqrt(), (1.0 - cos2).max(0.0).sqrt());
        let s = sv * st;
        let phi_max = if s < 1e-12 {
            if 2.0 * cos2 > 1.0 {
                PI
            } else {
                0.0
            }
        } else {
            let c = (nov * (1.0 - 2.0 * cos2) / (2.0 * s * ct)).max(-nov * ct / s);
            if c >= 1.0 {
                0.0
            } else {
                c.max(-1.0).acos()
            }
        };
        let (mut rx, mut ry) = (0.0, 0.0);
        for j in 0..n_phi {
            let phi = phi_max * (j as f64 + 0.5) / n_phi as f64;
            let voh = s * phi.cos() + nov * ct;
            let nol = 2.0 * voh * ct - nov;
            if nol <= 0.0 || voh <= 0.0 {
                continue;
            }
            let g = g_smith(nov, nol.max(MIN_NOV), k);
            let gv = g * voh / (ct * nov);
            rx += (1.0 - voh).powi(5) * gv;
            ry += gv;
        }
        let weight = du * phi_max / (PI * n_phi as f64);
        x += rx * weight;
        y += ry * weight;
    }
    (x / n_u as f64, y / n_u as f64)
}
