//! The transfer function's predictions against measured runs (issue 5): k_max on the device
//! vs the CPU, the (λ, μ) grid's classes, Gaussian volume loss, Taubin's volume drift over
//! 1,000 iterations, float32 vs float64 over 10⁵ iterations, and the documented failure
//! mode of inverse-edge-length weights.

mod common;

use pbrcl::compute::{spectral, ClContext, Precision};
use pbrcl::mesh::{self, generate, reference, Mesh, Topology};
use pbrcl::params::SmoothingParams;
use pbrcl::params::{Method, Weights};
use pbrcl::smoothing::{self, SmoothJob};
use pbrcl::stability::{self, Class, StabilityError};

const DEFAULT: Method = Method::Taubin {
    lambda: 0.5,
    mu: -0.53,
};

fn topo(m: &Mesh) -> Topology {
    Topology::build(m.positions.len(), &m.triangles)
}

fn all_finite(p: &[[f64; 3]]) -> bool {
    p.iter().flatten().all(|x| x.is_finite())
}

#[test]
fn device_power_iteration_agrees_with_the_cpu_reference() {
    let dev = common::pocl();
    let ctx = ClContext::new(&dev).unwrap();
    let meshes = [
        generate::icosphere(4, 1.0),
        generate::height_field(40, 0.01, 2),
        common::load_asset("dragon_5k.obj"),
        common::load_asset("dragon_23k.obj"),
    ];
    for m in &meshes {
        let t = topo(m);
        let cpu = stability::power_iteration(&t, 1000);
        let f64_dev = spectral::k_max(&ctx, &t, Precision::F64, 1000).unwrap();
        let f32_dev = spectral::k_max(&ctx, &t, Precision::F32, 1000).unwrap();
        let longer = stability::k_max(&t, 4000);
        println!(
            "{}: k_max CPU {:.8}, device f64 {:.8}, device f32 {:.8}; CPU after 4000 steps {:.8}",
            m.source, cpu.k_max, f64_dev.k_max, f32_dev.k_max, longer
        );
        assert!(cpu.k_max > 0.5 && cpu.k_max <= 2.0 + 1e-12, "{}", cpu.k_max);
        assert!(
            (f64_dev.k_max - cpu.k_max).abs() <= 1e-9,
            "f64 device {} vs CPU {}",
            f64_dev.k_max,
            cpu.k_max
        );
        assert!(
            (f32_dev.k_max - cpu.k_max).abs() <= 1e-4,
            "f32 device {} vs CPU {}",
            f32_dev.k_max,
            cpu.k_max
        );
        // Every step's estimate, not only the last, follows the reference.
        let worst = cpu
            .history
            .iter()
            .zip(&f64_dev.history)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-9, "history differs by {worst:e}");
        // A Rayleigh quotient is a lower bound that rises: 1000 steps are within 1e-3 of 4000.
        assert!(longer >= cpu.k_max - 1e-12 && longer - cpu.k_max < 1e-3);
    }
    // A lone edge (a degenerate triangle) has k = 2 exactly, on the device too.
    let t = Topology::build(3, &[[0, 0, 1]]);
    let k = spectral::k_max(&ctx, &t, Precision::F32, 20).unwrap().k_max;
    assert!((k - 2.0).abs() < 1e-6, "{k}");
}

#[test]
fn grid_predicted_class_equals_measured_class_on_a_sphere_and_a_dragon() {
    let dev = common::pocl();
    for mesh in [
        stability::grid_sphere(),
        common::load_asset("dragon_23k.obj"),
    ] {
        let g = pbrcl::bench::stability_grid::run_grid(
            &mesh,
            &dev,
            &stability::GRID_LAMBDAS,
            &stability::GRID_MUS,
            stability::GRID_ITERATIONS,
            stability::GRID_TAU,
        )
        .unwrap();
        println!("{}", g.table());
        for c in &g.cells {
            assert_eq!(
                c.predicted, c.measured,
                "λ = {}, μ = {}: predicted {} (ρ {:.6}, f(k_max) {:.4}), measured {} (ρ {:.6}, top ×{:.3e}, last ratio {:.4})",
                c.lambda, c.mu, c.predicted, c.predicted_radius_ratio, c.f_at_k_max, c.measured,
                c.measured_radius_ratio, c.measured_top_growth, c.measured_top_last_ratio
            );
            // Not only the class: the quadrature predicts the radius itself.
            let rel = (c.predicted_radius_ratio / c.measured_radius_ratio - 1.0).abs();
            assert!(
                rel < 1e-4,
                "λ {} μ {}: ρ rel. error {rel:e}",
                c.lambda,
                c.mu
            );
            if c.predicted == Class::Diverges {
                // The measured last-step ratio is f(k_max) itself.
                assert!((c.measured_top_last_ratio - c.f_at_k_max).abs() < 0.01);
            }
        }
        // Every class occurs, so a classifier stuck on one answer would fail.
        for class in [
            Class::Shrinks,
            Class::Stable,
            Class::Inflates,
            Class::Diverges,
        ] {
            assert!(
                g.cells.iter().any(|c| c.predicted == class),
                "no {class} cell"
            );
        }
    }
}

/// Eq. 2.2 on the sphere: Gaussian smoothing shrinks the coordinate eigenfunctions (frequency
/// k₁ = the shape's D-Rayleigh quotient) by (1 − λk₁)^N, so the volume by (1 − λk₁)^{3N}.
#[test]
fn gaussian_volume_loss_matches_the_prediction() {
    let dev = common::pocl();
    let clean = generate::icosphere(6, 1.0);
    let mesh = stability::grid_sphere();
    let k1 = stability::shape_frequency(&topo(&clean), &clean.positions);
    let (lambda, n) = (0.5, 100);
    let job = SmoothJob {
        params: SmoothingParams {
            method: Method::Gaussian { lambda },
            ..Default::default()
        },
        iterations: n,
    };
    let out = smoothing::run(&mesh, &job, Some(&dev)).unwrap();
    let measured = mesh::volume(&out.positions, &mesh.triangles) / mesh.volume();
    let predicted = stability::gaussian_shrink(lambda, k1, n).powi(3);
    let quadrature = stability::SpectralMeasure::of_shape(&topo(&mesh), &mesh.positions, 60)
        .radius_ratio(job.params.method, n)
        .powi(3);
    println!(
        "Gaussian λ={lambda} × {n}: k₁ = {k1:.5e}; volume ×{measured:.6} measured, ×{predicted:.6} = (1 − λk₁)^3N, ×{quadrature:.6} by quadrature"
    );
    assert!(measured < 0.99, "Gaussian must shrink: ×{measured}");
    assert!(((measured - 1.0) / (predicted - 1.0) - 1.0).abs() < 0.02);
    assert!(((measured - 1.0) / (quadrature - 1.0) - 1.0).abs() < 0.02);
}

/// Taubin's λ|μ over 1,000 iterations: the volume drifts up (f > 1 below k_PB), as much as the
/// transfer function over the mesh's spectrum says, and never beyond its rigorous bound
/// (no component grows by more than max|f|^N).
#[test]
fn taubin_volume_drift_over_1000_iterations_is_within_the_predicted_bound() {
    let dev = common::pocl();
    let mesh = stability::grid_sphere();
    let t = topo(&mesh);
    let n = 1000;
    let job = SmoothJob {
        params: SmoothingParams {
            method: DEFAULT,
            ..Default::default()
        },
        iterations: n,
    };
    let out = smoothing::run(&mesh, &job, Some(&dev)).unwrap();
    let v = mesh::volume(&out.positions, &mesh.triangles) / mesh.volume();
    let rho = stability::d_radius(&t, &out.positions) / stability::d_radius(&t, &mesh.positions);
    let k_max = stability::k_max(&t, 1000);
    let p = stability::predict(DEFAULT, k_max, n);
    let rho_pred =
        stability::SpectralMeasure::of_shape(&t, &mesh.positions, 60).radius_ratio(DEFAULT, n);
    println!(
        "Taubin × {n}: volume ×{v:.6} (drift {:+.3} %), predicted ≈ ρ³ = ×{:.6}; D-radius ×{rho:.6} vs predicted ×{rho_pred:.6}; bound max|f|^N = ×{:.4}",
        100.0 * (v - 1.0),
        rho_pred.powi(3),
        p.max_growth
    );
    assert!(v > 1.0, "Taubin's pass band inflates: ×{v}");
    assert!(rho <= p.max_growth && v <= p.max_growth.powi(3));
    assert!((rho / rho_pred - 1.0).abs() < 1e-5, "{rho} vs {rho_pred}");
    assert!(((v - 1.0) / (rho_pred.powi(3) - 1.0) - 1.0).abs() < 0.05);
}

/// 10⁵ iterations on the 23k dragon, float32 vs float64 on the device. The defaults cannot
/// be run that long: the peak of the pass band (f = 1.00085 at k = 0.057) grows e^85 in 10⁵
/// iterations — the prediction refuses them, and the run uses λ = 0.5, μ = −0.5025, whose
/// growth the prediction bounds by ×1.9.
#[test]
fn float32_and_float64_stay_together_over_1e5_iterations() {
    let dev = common::pocl();
    let mesh = common::load_asset("dragon_23k.obj");
    let t = topo(&mesh);
    let n = 100_000;
    let k_max = stability::k_max(&t, 1000);
    let refused = stability::check_run(DEFAULT, k_max, n).unwrap_err();
    assert!(matches!(refused, StabilityError::Inflates(_)), "{refused}");
    let method = Method::Taubin {
        lambda: 0.5,
        mu: -0.5025,
    };
    let p = stability::check_run(method, k_max, n).unwrap();
    assert!(p.max_growth < 2.0, "{}", p.max_growth);
    let run = |precision| {
        let job = SmoothJob {
            params: SmoothingParams {
                method,
                precision,
                ..Default::default()
            },
            iterations: n,
        };
        smoothing::run(&mesh, &job, Some(&dev)).unwrap()
    };
    let (a, b) = (run(Precision::F32), run(Precision::F64));
    for o in [&a, &b] {
        assert!(
            all_finite(&o.positions) && all_finite(&o.normals),
            "NaN/Inf after 10⁵"
        );
    }
    let diag = mesh.diagonal();
    let drift = common::max_deviation(&a.positions, &b.positions) / diag;
    let rho = stability::d_radius(&t, &b.positions) / stability::d_radius(&t, &mesh.positions);
    // What the analysis predicts: each of the 2N sub-steps rounds every coordinate once on
    // store (and a few times inside the Laplacian), an error of at most u·|p| with u = 2⁻²⁴ and
    // |p| ≤ diagonal/2 from the centre — about u·diagonal/2 per sub-step. Those roundings are
    // independent, so they add as a random walk, √(2N)·u·diagonal/2 per coordinate (√3 for
    // the vector), amplified by at most max|f|^N = ×1.9; the largest of the mesh's 69k
    // coordinates sits ≈ 4.5 standard deviations out. Estimate:
    //   4.5 · √3 · √(2·10⁵) · 2⁻²⁴/2 · 1.9 ≈ 2.0e-4 × diagonal   (measured on PoCL: 3.4e-4).
    // The measurement is 1.7× the estimate because the sub-steps' errors are not independent in
    // the pass band (f ≈ 1: an error there is carried, not damped); the tolerance is 10× the
    // estimate, 2.0e-3. The old one, 2N·u·max|f|^N = 2.2e-2, is the every-rounding-aligned worst
    // case that the measurement is 65× below: drift accumulating coherently (linearly in N)
    // would now fail.
    let u = f32::EPSILON as f64 / 2.0;
    let estimate = 4.5 * 3f64.sqrt() * (2.0 * n as f64).sqrt() * u / 2.0 * p.max_growth;
    let bound = 10.0 * estimate;
    println!(
        "10⁵ × {method}: float32 vs float64 max deviation {drift:.3e} × diagonal (bound {bound:.3e}); D-radius ×{rho:.5} (predicted ≤ ×{:.4}); {:.3} ms/iteration f32",
        p.max_growth,
        a.wall_ms / n as f64
    );
    assert!(drift < bound, "{drift:e} ≥ {bound:e}");
    assert!(rho <= p.max_growth);
}

/// Inverse-edge-length weights are ill-conditioned on the decimated dragon: where one short
/// edge dominates a 1-ring, a λ = 0.5 step moves both ends onto each other and the next step
/// divides by their distance. A perturbation of 10⁻¹² × diagonal changes the result by far
/// more than the uniform Laplacian would allow, and float64 itself blows up.
#[test]
fn distance_weights_are_ill_conditioned_on_dragon_5k() {
    let mesh = common::load_asset("dragon_5k.obj");
    let t = topo(&mesh);
    let diag = mesh.diagonal();
    let c = mesh.centre();
    let base: Vec<[f64; 3]> = mesh.positions.iter().map(|&p| mesh::sub(p, c)).collect();
    let mut rng = generate::Rng::new(11);
    let perturbed: Vec<[f64; 3]> = base
        .iter()
        .map(|p| p.map(|x| x + 1e-12 * diag * (2.0 * rng.uniform() - 1.0)))
        .collect();
    let run = |weights, start: &[[f64; 3]]| {
        let mut p = start.to_vec();
        reference::smooth(&t, weights, DEFAULT, 100, &mut p);
        p
    };
    let (d0, d1) = (
        run(Weights::Distance, &base),
        run(Weights::Distance, &perturbed),
    );
    let (u0, u1) = (
        run(Weights::Uniform, &base),
        run(Weights::Uniform, &perturbed),
    );
    let dist_change = common::max_deviation(&d0, &d1) / diag;
    let unif_change = common::max_deviation(&u0, &u1) / diag;
    let grown = mesh::norm(mesh::sub(mesh::bounds(&d0).1, mesh::bounds(&d0).0)) / diag;
    println!(
        "dragon_5k, 100 × Taubin, 1e-12 × diagonal perturbation: distance weights change by {dist_change:.3e} × diagonal, uniform by {unif_change:.3e}; distance-weight bbox diagonal ×{grown:.2}"
    );
    // Uniform: linear, amplification ≤ max|f|^N (≈ 1.09 here).
    assert!(unif_change < 1e-11, "{unif_change:e}");
    // Distance: amplified by more than a million.
    assert!(dist_change > 1e-6, "{dist_change:e}");
    assert!(grown > 2.0, "float64 reference did not blow up: ×{grown}");
    assert!(
        all_finite(&d0),
        "the reference must stay finite even when it blows up"
    );
}
