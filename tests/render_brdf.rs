//! The BRDF's Rust mirror (src/render/brdf.rs, same formulas as glsl/brdf.glsl): normalisation
//! of D, the white furnace two ways, reciprocity, and no NaN/Inf at the guards.
//! Run with `--nocapture` to see the furnace table.

use std::f64::consts::PI;

use pbrcl::render::brdf::*;

/// Hammersley point i of n in [0,1)².
fn hammersley(i: u32, n: u32) -> (f64, f64) {
    (
        (i as f64 + 0.5) / n as f64,
        (i.reverse_bits() as f64) / 4_294_967_296.0,
    )
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

const N: [f64; 3] = [0.0, 0.0, 1.0];

fn view(nov: f64) -> [f64; 3] {
    [(1.0 - nov * nov).max(0.0).sqrt(), 0.0, nov]
}

/// Which G the furnace uses: the shader's Schlick-GGX with its k, or the exact Smith (for the
/// published reference values).
#[derive(Clone, Copy)]
enum Shadowing {
    Shader,
    /// Schlick-GGX with k = (r + 1)²/8 (the thesis'/UE4's direct-light remapping), for comparison.
    Disney,
    ExactSmith,
}

/// f·(n·l) of an F0 = 1 metal without diffuse (F = 1), at the cosines of (v, l).
fn furnace_integrand(v: [f64; 3], l: [f64; 3], alpha: f64, g: Shadowing) -> f64 {
    let c = Cosines::from_vectors(N, v, l);
    if c.nol <= 0.0 {
        return 0.0;
    }
    let r = roughness_from_alpha(alpha);
    match g {
        Shadowing::Shader => specular_cook_torrance(c.nov, c.nol, c.noh, c.voh, r, 1.0) * c.nol,
        Shadowing::Disney => {
            let k = k_direct_disney(r);
            let (nv, nl) = (c.nov.max(MIN_NOV), c.nol.max(MIN_NOV));
            d_ggx(c.noh, alpha) * g_smith(nv, nl, k) / (4.0 * nv)
        }
        Shadowing::ExactSmith => {
            let d = d_ggx(c.noh, alpha);
            let g = g1_smith_ggx_exact(c.nov, alpha) * g1_smith_ggx_exact(c.nol, alpha);
            d * g / (4.0 * c.nov)
        }
    }
}

/// E(n·v, α) by importance sampling GGX's D: h ~ D(h)(n·h), l = reflect(−v, h),
/// pdf(l) = D (n·h) / (4 v·h).
fn albedo_importance(nov: f64, alpha: f64, g: Shadowing, samples: u32) -> f64 {
    let v = view(nov);
    let mut sum = 0.0;
    for i in 0..samples {
        let (u1, u2) = hammersley(i, samples);
        let cos2 = (1.0 - u1) / (1.0 + (alpha * alpha - 1.0) * u1);
        let (ct, st) = (cos2.sqrt(), (1.0 - cos2).max(0.0).sqrt());
        let phi = 2.0 * PI * u2;
        let h = [st * phi.cos(), st * phi.sin(), ct];
        let voh = dot(v, h);
        if voh <= 0.0 {
            continue;
        }
        let l = [
            2.0 * voh * h[0] - v[0],
            2.0 * voh * h[1] - v[1],
            2.0 * voh * h[2] - v[2],
        ];
        let pdf = d_ggx(ct, alpha) * ct / (4.0 * voh);
        if pdf > 0.0 {
            sum += furnace_integrand(v, l, alpha, g) / pdf;
        }
    }
    sum / samples as f64
}

/// E(n·v, α) by brute-force midpoint quadrature over the hemisphere of l (θ, φ), using the
/// symmetry about the plane of n and v.
fn albedo_quadrature(nov: f64, alpha: f64, g: Shadowing, n_theta: usize, n_phi: usize) -> f64 {
    let v = view(nov);
    let (dt, dp) = (0.5 * PI / n_theta as f64, PI / n_phi as f64);
    let mut sum = 0.0;
    for i in 0..n_theta {
        let t = (i as f64 + 0.5) * dt;
        let (st, ct) = t.sin_cos();
        let mut row = 0.0;
        for j in 0..n_phi {
            let p = (j as f64 + 0.5) * dp;
            let l = [st * p.cos(), st * p.sin(), ct];
            row += furnace_integrand(v, l, alpha, g);
        }
        sum += row * st;
    }
    2.0 * sum * dt * dp
}

/// Hemisphere averages of E over view directions: (uniform in solid angle, ∫₀¹ E(μ) dμ;
/// cosine-weighted, 2∫₀¹ E(μ) μ dμ), midpoint rule in μ.
fn average_albedo(alpha: f64, g: Shadowing) -> (f64, f64) {
    let n = 64;
    (0..n).fold((0.0, 0.0), |(u, c), i| {
        let mu = (i as f64 + 0.5) / n as f64;
        let e = albedo_importance(mu, alpha, g, 4096) / n as f64;
        (u + e, c + 2.0 * e * mu)
    })
}

#[test]
fn ggx_d_is_normalised_down_to_the_roughness_clamp() {
    // ∫ D(h)(n·h) dω = 2π ∫₀¹ D(μ) μ dμ. D peaks at μ = 1 with a width ~α²; integrate in
    // x = 1 − μ on a log grid (trapezoid in ln x) from 1e-14 to 1.
    let mut alphas: Vec<f64> = (0..=12)
        .map(|i| ALPHA_MIN * (1.0 / ALPHA_MIN).powf(i as f64 / 12.0))
        .collect();
    alphas.push(alpha_from_roughness(0.0));
    for alpha in alphas {
        let steps = 40_000;
        let (lo, hi) = ((1e-14f64).ln(), 0.0f64);
        let f = |lnx: f64| {
            let x = lnx.exp();
            let mu = 1.0 - x;
            2.0 * PI * d_ggx(mu, alpha) * mu * x
        };
        let h = (hi - lo) / steps as f64;
        let mut s = 0.5 * (f(lo) + f(hi));
        for i in 1..steps {
            s += f(lo + i as f64 * h);
        }
        let integral = s * h;
        println!("α = {alpha:.6}: ∫D(n·h)dω = {integral:.6}");
        assert!(
            (integral - 1.0).abs() < 1e-3,
            "α = {alpha}: ∫D(n·h)dω = {integral}"
        );
    }
}

#[test]
fn white_furnace_two_ways_agree_and_conserve_energy() {
    println!("white furnace, F0 = 1, no diffuse, G = Schlick-GGX with k = α/2");
    println!("  α       n·v    E importance  E quadrature");
    for &alpha in &[0.0625, 0.25, 0.5, 1.0] {
        for &nov in &[0.05, 0.2, 0.5, 0.8, 1.0] {
            let e_is = albedo_importance(nov, alpha, Shadowing::Shader, 16_384);
            let e_q = albedo_quadrature(nov, alpha, Shadowing::Shader, 1024, 768);
            println!("  {alpha:<7} {nov:<6} {e_is:.4}        {e_q:.4}");
            assert!(
                (e_is - e_q).abs() < 0.01,
                "α {alpha} n·v {nov}: {e_is} vs {e_q}"
            );
            assert!(
                e_is <= 1.0 + 1e-3 && e_q <= 1.0 + 1e-3,
                "energy gain at α {alpha} n·v {nov}"
            );
            assert!(e_is > 0.0);
        }
    }
}

#[test]
fn furnace_beside_the_exact_smith_reference() {
    // The reference values (0.409 at α = 1, 0.987 at α = 0.0625) are the directional albedo at
    // n·v = 0.5 of single-scatter GGX with the exact separable Smith G; reproducing them
    // validates the integrator. Hemisphere averages are printed beside them.
    let reference = [(1.0, 0.409), (0.0625, 0.987)];
    for (alpha, expected) in reference {
        let e = |g| albedo_importance(0.5, alpha, g, 65_536);
        let (exact, shader, disney) = (
            e(Shadowing::ExactSmith),
            e(Shadowing::Shader),
            e(Shadowing::Disney),
        );
        let (exact_u, exact_c) = average_albedo(alpha, Shadowing::ExactSmith);
        let (shader_u, shader_c) = average_albedo(alpha, Shadowing::Shader);
        println!(
            "α = {alpha}: E(n·v=0.5) = {shader:.3} shader (k = α/2) | {disney:.3} k = (r+1)²/8 | \
             {exact:.3} exact Smith | reference ≈ {expected}; hemisphere averages (uniform / cosine): \
             shader {shader_u:.3} / {shader_c:.3}, exact {exact_u:.3} / {exact_c:.3}"
        );
        assert!(
            (exact - expected).abs() < 0.005,
            "exact Smith at α {alpha}: {exact}, reference {expected}"
        );
        assert!(
            shader <= exact + 0.005,
            "Schlick-GGX must not add energy over exact Smith"
        );
        assert!(
            (shader - exact).abs() < 0.06,
            "k = α/2 should track exact Smith: {shader} vs {exact}"
        );
        assert!(
            shader >= disney - 1e-6,
            "k = α/2 keeps at least the energy of k = (r+1)²/8"
        );
        assert!(shader_u <= 1.0 && shader_c <= 1.0);
    }
}

#[test]
fn reciprocity_f_l_v_equals_f_v_l() {
    let dirs: Vec<[f64; 3]> = (0..24)
        .map(|i| {
            let (u, w) = hammersley(i, 24);
            let ct = u.max(1e-3);
            let st = (1.0 - ct * ct).sqrt();
            [st * (2.0 * PI * w).cos(), st * (2.0 * PI * w).sin(), ct]
        })
        .collect();
    for r in [0.0, 0.3, 0.7, 1.0] {
        for m in [0.0, 1.0] {
            for &v in &dirs {
                for &l in &dirs {
                    let a = Cosines::from_vectors(N, v, l);
                    let b = Cosines::from_vectors(N, l, v);
                    let f1 = brdf_cos(a.nov, a.nol, a.noh, a.voh, 0.7, m, r) / a.nol;
                    let f2 = brdf_cos(b.nov, b.nol, b.noh, b.voh, 0.7, m, r) / b.nol;
                    assert!(
                        (f1 - f2).abs() <= 1e-12 * f1.abs().max(1.0),
                        "f(l,v) {f1} ≠ f(v,l) {f2}"
                    );
                }
            }
        }
    }
}

#[test]
fn no_nan_or_inf_at_the_guards() {
    let cosines = [0.0, 1e-4, 1.0];
    for &nov in &cosines {
        for &nol in &cosines {
            for roughness in [0.0, MIN_PERCEPTUAL_ROUGHNESS, 1.0] {
                // Both sides of the normal, including l = −v at grazing (h undefined).
                for side in [1.0, -1.0] {
                    let v = view(nov);
                    let s = (1.0 - nol * nol).max(0.0).sqrt();
                    let l = [side * s, 0.0, nol];
                    let c = Cosines::from_vectors(N, v, l);
                    for m in [0.0, 1.0] {
                        let f = brdf_cos(c.nov, c.nol, c.noh, c.voh, 0.8, m, roughness);
                        let s = specular_cook_torrance(c.nov, c.nol, c.noh, c.voh, roughness, 1.0);
                        let e = env_brdf_approx(1.0, roughness, nov.max(MIN_NOV));
                        for x in [f, s, e, c.noh, c.voh] {
                            assert!(
                                x.is_finite(),
                                "n·v {nov} n·l {nol} r {roughness} side {side}: {x}"
                            );
                        }
                    }
                }
            }
        }
    }
    // The precedence bug the thesis' listing had would give α²/π·d² — check D's peak value.
    let a = ALPHA_MIN;
    assert!((d_ggx(1.0, a) - 1.0 / (PI * a * a)).abs() / d_ggx(1.0, a) < 1e-9);
}
