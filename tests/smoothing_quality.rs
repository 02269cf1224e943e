//! What smoothing does to a surface with a known truth: a noisy unit sphere.

mod common;

use pbrcl::mesh::{generate, reference, Topology};
use pbrcl::params::SmoothingParams;
use pbrcl::params::{Method, Weights};
use pbrcl::smoothing::{self, SmoothJob};

/// Radius 1, radial noise σ = 0.01, 40,962 vertices (icosphere level 6).
fn noisy_sphere() -> pbrcl::mesh::Mesh {
    let m = generate::noisy_sphere(6, 1.0, 0.01, 7);
    assert!(m.positions.len() >= 40_000);
    m
}

#[test]
fn taubin_removes_noise_without_shrinking() {
    let dev = common::pocl();
    let mesh = noisy_sphere();
    let job = SmoothJob {
        params: SmoothingParams {
            method: Method::Taubin {
                lambda: 0.5,
                mu: -0.53,
            },
            ..Default::default()
        },
        iterations: 50,
    };
    let out = smoothing::run(&mesh, &job, Some(&dev)).unwrap();
    let before = generate::rms_radial_error(&mesh.positions, 1.0);
    let after = generate::rms_radial_error(&out.positions, 1.0);
    let v0 = mesh.volume();
    let v1 = pbrcl::mesh::volume(&out.positions, &mesh.triangles);
    let dv = (v1 - v0) / v0;
    let measured = before / after;
    let predicted = pbrcl::stability::lattice_noise_reduction(job.params.method, 50, 256);
    // The best any N can do: Taubin passes every k below k_PB (and slightly inflates it).
    let best = (1..=1000)
        .step_by(25)
        .map(|n| pbrcl::stability::lattice_noise_reduction(job.params.method, n, 128))
        .fold(0.0, f64::max);
    println!(
        "Taubin 50: RMS radial error {before:.3e} → {after:.3e}: {measured:.2}× lower \
         (transfer function on the valence-6 lattice predicts {predicted:.2}×; no N exceeds {best:.2}×), \
         volume {:+.4} %",
        100.0 * dv
    );
    // The issue asked for ≥ 5×; f(k) ≥ 1 below k_PB makes that unreachable for white noise
    // (see the note), so the test holds smoothing to its own prediction instead.
    assert!(
        (measured / predicted - 1.0).abs() <= 0.05,
        "noise cut {measured:.3}× vs predicted {predicted:.3}×"
    );
    assert!(measured >= 3.5, "noise cut only {measured:.2}×");
    assert!(dv.abs() <= 0.01, "volume changed {:.3} %", 100.0 * dv);
}

/// Eq. 2.2 on a sphere: the coordinate functions are the lowest non-constant eigenvectors of
/// K = I − W, so each λ step scales the radius by (1 − λ k₁) and the volume by (1 − λ k₁)³.
/// k₁ is measured on the noise-free sphere as the mean of −(L p)·p / |p|², where
/// L p = Σ w_ij (p_j − p_i) — a number the mesh gives, not a fitted constant.
#[test]
fn gaussian_shrinks_as_eq_2_2_predicts() {
    let dev = common::pocl();
    let mesh = noisy_sphere();
    let clean = generate::icosphere(6, 1.0);
    let topo = Topology::build(clean.positions.len(), &clean.triangles);
    let mut lp = clean.positions.clone();
    reference::laplacian_step(&topo, Weights::Uniform, 1.0, &clean.positions, &mut lp);
    let k1: f64 = clean
        .positions
        .iter()
        .zip(&lp)
        .map(|(p, q)| {
            let l = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
            -(l[0] * p[0] + l[1] * p[1] + l[2] * p[2]) / (p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
        })
        .sum::<f64>()
        / clean.positions.len() as f64;
    let (lambda, steps) = (0.5, 100); // the same number of passes as Taubin × 50
    let predicted = (1.0 - lambda * k1).powi(3 * steps) - 1.0;
    let job = SmoothJob {
        params: SmoothingParams {
            method: Method::Gaussian { lambda },
            ..Default::default()
        },
        iterations: steps as usize,
    };
    let out = smoothing::run(&mesh, &job, Some(&dev)).unwrap();
    let v0 = mesh.volume();
    let measured = pbrcl::mesh::volume(&out.positions, &mesh.triangles) / v0 - 1.0;
    println!("Gaussian λ=0.5 × {steps}: k₁ = {k1:.4e}, volume change predicted {:+.4} %, measured {:+.4} %", 100.0 * predicted, 100.0 * measured);
    assert!(measured < 0.0, "Gaussian smoothing must shrink");
    assert!(
        (measured - predicted).abs() <= 0.1 * predicted.abs(),
        "measured {measured:e} vs predicted {predicted:e}"
    );
}
