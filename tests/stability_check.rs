//! The stability check every command that smooths runs (issue 11 item 2, issue 14 item 10):
//! the defaults are decided by the Gershgorin bound without spectral work; near the line it
//! measures k_max by Lanczos and never accepts a λ/μ that the exact k_max (dense
//! eigen-decomposition in float64, here) says diverges; pinned rows; Gaussian; and
//! `render --smooth` refuses what `smooth` refuses.

mod common;

use pbrcl::mesh::{generate, Topology};
use pbrcl::params::Method;
use pbrcl::stability::{self, BoundSource, KMax, KMaxBounds, Knobs, StabilityError};

const DEFAULT: Method = Method::Taubin {
    lambda: 0.5,
    mu: -0.53,
};

/// An irregular patch: the triangles of the 5k dragon among its first `n` vertices (open
/// boundaries, uneven valences, possibly several pieces).
fn patch(n: u32) -> Topology {
    let m = common::load_asset("dragon_5k.obj");
    let tris: Vec<[u32; 3]> = m
        .triangles
        .iter()
        .copied()
        .filter(|t| t.iter().all(|&v| v < n))
        .collect();
    assert!(tris.len() > n as usize / 2, "patch too sparse");
    Topology::build(n as usize, &tris)
}

/// Eigenvalues of the symmetric `a` (n×n, row-major) by cyclic Jacobi, ascending.
fn jacobi_eigenvalues(mut a: Vec<f64>, n: usize) -> Vec<f64> {
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * n + j] * a[i * n + j])
            .sum();
        if off < 1e-26 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq.abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p * n + k], a[q * n + k]);
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
            }
        }
    }
    let mut e: Vec<f64> = (0..n).map(|i| a[i * n + i]).collect();
    e.sort_by(f64::total_cmp);
    e
}

/// The exact spectrum of K = I − D⁻¹A restricted to the non-empty rows, through the
/// symmetric S = D^½ K D^-½ (dense, float64). Empty rows (pinned or isolated) only add 0.
fn exact_spectrum(t: &Topology) -> Vec<f64> {
    let active: Vec<usize> = (0..t.vertex_count())
        .filter(|&i| !t.neighbours_of(i).is_empty())
        .collect();
    let mut index = vec![usize::MAX; t.vertex_count()];
    for (k, &i) in active.iter().enumerate() {
        index[i] = k;
    }
    let n = active.len();
    let d = |i: usize| t.neighbours_of(i).len() as f64;
    let mut s = vec![0.0; n * n];
    for (k, &i) in active.iter().enumerate() {
        s[k * n + k] = 1.0;
        for &j in t.neighbours_of(i) {
            let l = index[j as usize];
            if l != usize::MAX {
                s[k * n + l] -= 1.0 / (d(i) * d(j as usize)).sqrt();
            }
        }
    }
    // S is symmetric: the 1-ring is.
    for k in 0..n {
        for l in 0..n {
            assert!((s[k * n + l] - s[l * n + k]).abs() < 1e-15);
        }
    }
    jacobi_eigenvalues(s, n)
}

/// Taubin with μ = −λ − 0.03 whose divergence frequency is `k` (bisection on λ).
fn taubin_diverging_above(k: f64) -> Method {
    let m = |l: f64| Method::Taubin {
        lambda: l,
        mu: -l - 0.03,
    };
    let (mut lo, mut hi) = (0.05, 3.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        // The divergence frequency falls as λ grows.
        if stability::divergence_frequency(m(mid)) > k {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let method = m(0.5 * (lo + hi));
    assert!((stability::divergence_frequency(method) / k - 1.0).abs() < 1e-9);
    method
}

#[test]
fn the_defaults_are_decided_by_the_bound_without_spectral_work() {
    for iterations in [1, 10, 100, 1000] {
        for method in [DEFAULT, Method::Gaussian { lambda: 0.5 }] {
            let a = stability::assess(method, Some(iterations), None, || -> Topology {
                panic!("{method} × {iterations}: the bound must decide without the mesh")
            });
            assert!(a.result.is_ok(), "{method}: {:?}", a.result);
            assert_eq!(a.bounds.source, BoundSource::Gershgorin);
            assert_eq!(a.bounds.spectral_steps, 0);
        }
    }
    // f(2) = 0 for the defaults: the bound k_max ≤ 2 proves them on every mesh.
    assert_eq!(stability::transfer(DEFAULT, 2.0), 0.0);
    // The component's cached KMax: the same, and nothing measured.
    let mut k = KMax::new(patch(300));
    assert!(k.assess(DEFAULT, Some(100)).result.is_ok());
    assert!(k.assess(DEFAULT, None).result.is_ok());
    assert_eq!(k.bounds().source, BoundSource::Gershgorin);
    assert_eq!(k.bounds().spectral_steps, 0);
}

#[test]
fn lanczos_brackets_the_exact_k_max_at_every_step() {
    for t in [patch(250), patch(400)] {
        let exact = *exact_spectrum(&t).last().unwrap();
        assert!(exact > 1.0 && exact <= 2.0, "{exact}");
        let mut last_lower = 0.0;
        for steps in [1, 2, 5, 10, 30, 100, 200] {
            let b = stability::lanczos_k_max(&t, steps, |_| false);
            assert!(
                b.lower <= exact + 1e-12 && exact <= b.upper,
                "{steps} steps: [{}, {}] misses {exact}",
                b.lower,
                b.upper
            );
            // θ rises with the steps.
            assert!(
                b.lower >= last_lower - 1e-10,
                "{steps} steps ({} run): θ {} < {last_lower}",
                b.spectral_steps,
                b.lower
            );
            last_lower = b.lower;
        }
        let b = stability::lanczos_k_max(&t, 200, |_| false);
        println!(
            "patch of {} vertices: exact k_max {exact:.9}, Lanczos [{:.9}, {:.9}] in {} steps",
            t.vertex_count(),
            b.lower,
            b.upper,
            b.spectral_steps
        );
        assert!(exact - b.lower < 1e-6, "θ did not converge: {}", b.lower);
        assert!(
            b.upper / exact - 1.0 < 0.01,
            "upper end too loose: {}",
            b.upper
        );
    }
}

#[test]
fn just_past_the_line_is_refused_and_just_inside_is_accepted() {
    let t = patch(300);
    let exact = *exact_spectrum(&t).last().unwrap();
    // The bound alone cannot decide either: both lines are below 2.
    for (k_line, accepted) in [(exact * (1.0 - 1e-3), false), (exact * (1.0 + 1e-2), true)] {
        for method in [
            taubin_diverging_above(k_line),
            Method::Gaussian {
                lambda: 2.0 / k_line,
            },
        ] {
            assert!(stability::transfer(method, 2.0) < -1.0, "{method}");
            let truly_diverges = stability::transfer(method, exact) < -1.0;
            assert_eq!(truly_diverges, !accepted);
            for iterations in [Some(100), None] {
                let a = stability::assess(method, iterations, None, || &t);
                println!(
                    "{method}: line at k = {k_line:.6}, exact k_max {exact:.6}: {} ({})",
                    if a.result.is_ok() { "runs" } else { "refused" },
                    a.bounds
                );
                assert_eq!(a.bounds.source, BoundSource::Lanczos);
                assert_eq!(a.result.is_ok(), accepted, "{method}: {:?}", a.result);
                if let Err(e) = &a.result {
                    // The refusal says how to run it anyway, in whatever words the caller uses.
                    assert!(e.to_string().contains(Knobs::PLAIN.force), "{e}");
                    let cli = Knobs {
                        lambda: "--lambda",
                        mu: "--mu",
                        force: "pass --force",
                        forced: "",
                    };
                    assert!(e.explain(&cli).contains("pass --force"), "{e}");
                    assert!(
                        !e.to_string().contains("--"),
                        "no flag in the library's own words: {e}"
                    );
                }
            }
            let mut cached = KMax::new(t.clone());
            assert_eq!(cached.assess(method, None).result.is_ok(), accepted);
        }
    }
}

/// On the 23k dragon λ = 0.95, μ = −0.97 diverges (f(k_max) = −1.09 at k_max = 1.5173; the
/// line is at 1.4841). One Lanczos step gives θ = 1.0015 with residual 0.40: a Ritz value
/// plus its residual (1.40) would have accepted it. The check refuses it.
#[test]
fn a_diverging_lambda_mu_on_the_23k_dragon_is_refused() {
    let m = common::load_asset("dragon_23k.obj");
    let t = generate::topology(&m);
    let reference = stability::k_max(&t, 2000); // a lower bound of k_max
    let method = Method::Taubin {
        lambda: 0.95,
        mu: -0.97,
    };
    assert!(stability::transfer(method, reference) < -1.0);
    let a = stability::assess(method, Some(100), None, || &t);
    let e = a.result.unwrap_err();
    assert!(matches!(e, StabilityError::Diverges(_)), "{e}");
    assert!(
        a.bounds.lower > stability::divergence_frequency(method) && reference <= a.bounds.upper
    );
    // And one just inside, λ = 0.9, μ = −0.95 (line at 1.5590), runs.
    let ok = Method::Taubin {
        lambda: 0.9,
        mu: -0.95,
    };
    let a = stability::assess(ok, Some(100), None, || &t);
    assert!(a.result.is_ok(), "{:?}", a.result);
    assert!(a.bounds.upper >= reference && a.bounds.spectral_steps <= stability::LANCZOS_MAX_STEPS);
}

/// Pinning empties the pinned rows but leaves them in the free rows' 1-rings (with the full
/// degree): K = [[K_ff, K_fp], [0, 0]] is block triangular, its spectrum that of K_ff plus 0,
/// and K_ff = I − D⁻¹A_ff is D-similar to a symmetric matrix whose spectrum lies in [0, 2]
/// (W_ff is substochastic) with mean 1 (zero trace of A_ff), so k_max ∈ [1, 2] still.
#[test]
fn pinned_rows_keep_the_spectrum_in_zero_two_and_the_check_sees_it() {
    let m = generate::height_field(14, 0.01, 3);
    let full = generate::topology(&m);
    let pinned = full.with_pinned(&full.boundary_vertices(&m.triangles));
    let empty = (0..pinned.vertex_count())
        .filter(|&i| pinned.neighbours_of(i).is_empty())
        .count();
    assert!(empty > 20, "the boundary was not pinned: {empty}");
    let (sf, sp) = (exact_spectrum(&full), exact_spectrum(&pinned));
    for (name, s) in [("full", &sf), ("pinned", &sp)] {
        assert!(
            s[0] >= -1e-12 && *s.last().unwrap() <= 2.0 + 1e-12,
            "{name}: [{}, {}]",
            s[0],
            s.last().unwrap()
        );
        let mean = s.iter().sum::<f64>() / s.len() as f64;
        assert!((mean - 1.0).abs() < 1e-9, "{name}: mean {mean}");
    }
    // Pinning removes the constant (k = 0) mode: the smallest frequency becomes positive.
    assert!(sf[0].abs() < 1e-9 && sp[0] > 1e-3, "{} {}", sf[0], sp[0]);
    // The power iteration on the actual (non-symmetric) K agrees with the free block's top.
    let top = *sp.last().unwrap();
    let power = stability::k_max(&pinned, 3000);
    assert!(
        power <= top + 1e-9 && top - power < 1e-4,
        "{power} vs {top}"
    );
    let b = stability::lanczos_k_max(&pinned, 200, |_| false);
    assert!(b.lower <= top + 1e-12 && top <= b.upper, "{b:?} vs {top}");
    assert_eq!(KMaxBounds::gershgorin(&pinned).lower, 1.0);
    // A line just past the pinned k_max is refused, as on the free mesh.
    let past = taubin_diverging_above(top * (1.0 - 1e-3));
    assert!(stability::assess(past, Some(10), None, || &pinned)
        .result
        .is_err());
    // All pinned: nothing moves, every method runs.
    let all = full.with_pinned(&vec![true; full.vertex_count()]);
    let bad = Method::Taubin {
        lambda: 2.0,
        mu: -2.1,
    };
    assert!(stability::assess(bad, Some(10), None, || &all)
        .result
        .is_ok());
}

#[test]
fn distance_weights_say_what_is_and_is_not_checked() {
    assert!(stability::distance_weights_note(Method::Gaussian { lambda: 0.5 }).is_none());
    let g = stability::distance_weights_note(Method::Gaussian { lambda: 1.5 }).unwrap();
    assert!(g.contains("convex") && g.contains("not checked"), "{g}");
    let t = stability::distance_weights_note(DEFAULT).unwrap();
    assert!(t.contains("not checked") && t.contains("μ = -0.53"), "{t}");
}

fn pbrcl(args: &[&str]) -> std::process::Output {
    common::cli::command(args)
        .env("RUST_LOG", "info")
        .output()
        .expect("run pbrcl")
}

#[test]
fn smooth_logs_the_bound_verdict_and_render_refuses_what_smooth_refuses() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.obj");
    let o = pbrcl(&["smooth", "-n", "3", "-o", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("stability: runs (k_max ∈ [0, 2] (Gershgorin bound, no spectral work)) in "),
        "{err}"
    );
    // Issue 14 item 10: a blank image without a word, before.
    let png = dir.path().join("r.png");
    let bad = ["--smooth", "20", "--lambda", "2", "--mu", "-2.1"];
    let mut args = vec![
        "render",
        "--width",
        "64",
        "--height",
        "48",
        "--samples",
        "1",
    ];
    args.extend(["--device", "pocl", "-o", png.to_str().unwrap()]);
    args.extend(bad);
    let o = pbrcl(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "render ran a diverging λ/μ");
    assert!(
        err.contains("diverges on this mesh") && err.contains("--force"),
        "{err}"
    );
    assert!(!png.exists(), "an image was written");
    let s = pbrcl(&["smooth", "-n", "20", "--lambda", "2", "--mu", "-2.1"]);
    let serr = String::from_utf8_lossy(&s.stderr);
    assert!(!s.status.success() && serr.contains("diverges on this mesh"));
    // --force: the same warning as smooth's, and it renders.
    args.push("--force");
    let o = pbrcl(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("warning (--force)"), "{err}");
    assert!(png.exists());
}

/// λμ past f64's range (λ = 1e308, μ = −1e308, issue 24): the root of the pair scaled to 1,
/// scaled back; never NaN.
#[test]
fn the_divergence_frequency_of_a_pair_past_f64_is_a_number() {
    let taubin = |lambda, mu| stability::divergence_frequency(Method::Taubin { lambda, mu });
    let unit = taubin(1.0, -1.0);
    assert!((unit - 2f64.sqrt()).abs() < 1e-12, "{unit}");
    let k = taubin(1e308, -1e308);
    assert!(k.is_finite() && k > 0.0, "{k}");
    assert!((k * 1e308 / unit - 1.0).abs() < 1e-6, "{k}");
}
