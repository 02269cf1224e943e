//! `smooth_weight` (ABI 2, `smooth --mask`) on PoCL: weight ≡ 1 is plain Taubin bit for bit
//! in each layout, weight-0 vertices do not move by a bit, bad weights are refused, and
//! weights rewritten every frame (adversarially, at random) keep the run bounded.

mod common;

use pbrcl::compute::chain::MeshInput;
use pbrcl::compute::{Chain, ChainConfig, ClContext, ComputeError};
use pbrcl::mesh::generate::{self, Rng};
use pbrcl::mesh::{Mesh, Topology};
use pbrcl::params::{Layout, Method, SmoothingParams, Weights};

const TAUBIN: Method = Method::Taubin {
    lambda: 0.5,
    mu: -0.53,
};

fn chain(ctx: &ClContext, mesh: &Mesh, topo: &Topology, layout: Layout, weights: Weights) -> Chain {
    let params = SmoothingParams {
        layout,
        weights,
        ..SmoothingParams::DEFAULT
    };
    Chain::new(
        ctx,
        MeshInput {
            positions: &mesh.positions,
            centre: mesh.centre(),
            triangles: &mesh.triangles,
            topology: topo,
            pinned: None,
        },
        ChainConfig::of(&params),
    )
    .expect("chain on PoCL")
}

fn bits(raw: &[f32]) -> Vec<u32> {
    raw.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn weight_one_is_plain_taubin_bit_for_bit_in_each_layout() {
    let ctx = ClContext::new(&common::pocl()).expect("PoCL");
    let mesh = generate::noisy_sphere(3, 1.0, 0.05, 7);
    let topo = Topology::build(mesh.positions.len(), &mesh.triangles);
    for layout in [Layout::Csr, Layout::Ring] {
        for weights in [Weights::Uniform, Weights::Distance] {
            let mut plain = chain(&ctx, &mesh, &topo, layout, weights);
            let mut ones = chain(&ctx, &mesh, &topo, layout, weights);
            ones.set_smooth_weights(&vec![1.0; mesh.positions.len()])
                .expect("weights of 1");
            for c in [&mut plain, &mut ones] {
                c.iterate(TAUBIN, 25).expect("iterate");
                c.recompute_normals().expect("normals");
            }
            let (p, n) = plain.read_raw_f32().expect("read");
            let (q, m) = ones.read_raw_f32().expect("read");
            assert!(
                bits(&p) == bits(&q) && bits(&n) == bits(&m),
                "{layout:?} {weights:?}: weight 1 differs from plain Taubin"
            );
            assert!(
                ones.buffers().iter().any(|b| b.0 == "smooth_weight")
                    && !plain.buffers().iter().any(|b| b.0 == "smooth_weight"),
                "the weight buffer exists only when asked for"
            );
        }
    }
}

#[test]
fn weight_zero_vertices_do_not_move_by_a_bit() {
    let ctx = ClContext::new(&common::pocl()).expect("PoCL");
    let mesh = generate::noisy_sphere(3, 1.0, 0.05, 11);
    let n = mesh.positions.len();
    let topo = Topology::build(n, &mesh.triangles);
    let mut rng = Rng::new(3);
    let w: Vec<f32> = (0..n)
        .map(|i| {
            if i % 3 == 0 {
                0.0
            } else {
                rng.uniform() as f32
            }
        })
        .collect();
    for layout in [Layout::Csr, Layout::Ring] {
        for weights in [Weights::Uniform, Weights::Distance] {
            let mut c = chain(&ctx, &mesh, &topo, layout, weights);
            let (before, _) = c.read_raw_f32().expect("read");
            c.set_smooth_weights(&w).expect("weights");
            c.iterate(TAUBIN, 30).expect("iterate");
            let (after, _) = c.read_raw_f32().expect("read");
            let mut moved = 0;
            for i in 0..n {
                let (a, b) = (&before[4 * i..4 * i + 3], &after[4 * i..4 * i + 3]);
                if w[i] == 0.0 {
                    assert_eq!(
                        bits(a),
                        bits(b),
                        "{layout:?} {weights:?}: pinned vertex {i} moved"
                    );
                } else if a != b {
                    moved += 1;
                }
            }
            assert!(
                moved > n / 2,
                "{layout:?}: the others smooth ({moved} moved)"
            );
            assert_eq!(c.read_smooth_weights().expect("read"), Some(w.clone()));
        }
    }
}

#[test]
fn weights_outside_the_unit_interval_or_nan_are_refused() {
    let ctx = ClContext::new(&common::pocl()).expect("PoCL");
    let mesh = generate::icosphere(1, 1.0);
    let n = mesh.positions.len();
    let topo = Topology::build(n, &mesh.triangles);
    let mut c = chain(&ctx, &mesh, &topo, Layout::Ring, Weights::Uniform);
    for (k, bad) in [(4usize, 1.25f32), (7, -0.5), (2, f32::NAN)] {
        let mut w = vec![0.5; n];
        w[k] = bad;
        match c.set_smooth_weights(&w) {
            Err(ComputeError::SmoothWeight { vertex, .. }) => assert_eq!(vertex, k),
            other => panic!("{bad} at vertex {k}: {other:?}"),
        }
    }
    let e = c
        .set_smooth_weights(&[1.0])
        .expect_err("one weight a vertex");
    assert!(e.to_string().contains("one weight a welded vertex"), "{e}");
}

/// The proof covers a fixed W; weights rewritten every frame are checked here: 10⁴ frames,
/// each with fresh random weights (a third of them 0, the rest uniform in [0, 1]), stay
/// finite and within the growth the transfer function bounds for plain Taubin over as many
/// iterations (`Prediction::max_growth`, what the check prints): for the defaults, and
/// sharply for λ = −μ, where f(k) = 1 − λ²k² ≤ 1 and nothing may grow at all.
#[test]
fn random_weights_every_frame_stay_bounded() {
    let ctx = ClContext::new(&common::pocl()).expect("PoCL");
    let mesh = generate::noisy_sphere(2, 1.0, 0.1, 5);
    let n = mesh.positions.len();
    let topo = Topology::build(n, &mesh.triangles);
    let frames = 10_000;
    let k = pbrcl::stability::lanczos_k_max(&topo, pbrcl::stability::LANCZOS_MAX_STEPS, |_| false);
    // The RMS distance from the input's centre (the constant mode has f = 1).
    let radius = |p: &[[f64; 3]]| {
        let c = mesh.centre();
        let s: f64 = p
            .iter()
            .map(|q| pbrcl::mesh::norm(pbrcl::mesh::sub(*q, c)).powi(2))
            .sum();
        (s / p.len() as f64).sqrt()
    };
    let r0 = radius(&mesh.positions);
    let balanced = Method::Taubin {
        lambda: 0.5,
        mu: -0.5,
    };
    for method in [TAUBIN, balanced] {
        let bound = pbrcl::stability::predict(method, k.upper, frames).max_growth;
        let mut c = chain(&ctx, &mesh, &topo, Layout::Csr, Weights::Uniform);
        let mut rng = Rng::new(42);
        let mut worst = 0.0f64;
        for f in 0..frames {
            let w: Vec<f32> = (0..n)
                .map(|_| {
                    if rng.uniform() < 1.0 / 3.0 {
                        0.0
                    } else {
                        rng.uniform() as f32
                    }
                })
                .collect();
            c.set_smooth_weights(&w).expect("weights");
            c.iterate(method, 1).expect("iterate");
            if f % 500 == 499 {
                let p = c.read_positions().expect("read");
                assert!(p.iter().flatten().all(|x| x.is_finite()), "frame {f}");
                worst = worst.max(radius(&p) / r0);
            }
        }
        eprintln!(
            "{method}: random weights, {frames} frames: RMS radius at most ×{worst:.4} of the input's, bound ×{bound:.4}"
        );
        assert!(
            worst <= bound * (1.0 + 1e-5),
            "{method}: grew ×{worst} > the plain prediction ×{bound}"
        );
    }
}

/// `smooth --mask` with a mask that is 0 on the open boundary and 1 inside is
/// `--pin-boundary`, bit for bit, in the csr layout (which pinning runs); and the float64
/// reference of the weighted step agrees with the device.
#[test]
fn a_mask_pinning_the_boundary_equals_pin_boundary() {
    use pbrcl::smoothing::{self, SmoothJob};
    let mesh = generate::height_field(24, 0.05, 9);
    let n = mesh.positions.len();
    let topo = Topology::build(n, &mesh.triangles);
    let boundary = topo.boundary_vertices(&mesh.triangles);
    let mask: Vec<f32> = boundary
        .iter()
        .map(|&b| if b { 0.0 } else { 1.0 })
        .collect();
    assert!(mask.contains(&0.0) && mask.contains(&1.0));
    let params = SmoothingParams {
        layout: Layout::Csr,
        ..SmoothingParams::DEFAULT
    };
    let pinned = SmoothJob::new(
        SmoothingParams {
            pin_boundary: true,
            ..params
        },
        40,
    );
    let masked = SmoothJob::new(params, 40);
    let dev = common::pocl();
    let a = smoothing::run(&mesh, &pinned, Some(&dev)).expect("pinned");
    let b = smoothing::run_masked(&mesh, &masked, Some(&dev), None, Some(&mask)).expect("masked");
    assert_eq!(a.positions, b.positions, "mask = pin-boundary, bit for bit");
    assert_eq!(a.normals, b.normals);
    let r = smoothing::run_masked(&mesh, &masked, None, None, Some(&mask)).expect("reference");
    let d = common::max_deviation(&r.positions, &b.positions) / mesh.diagonal();
    assert!(d < 1e-6, "float64 reference of the weighted step: {d:e}");
    let mut bad = mask.clone();
    bad[3] = f32::NAN;
    let e = smoothing::run_masked(&mesh, &masked, Some(&dev), None, Some(&bad)).expect_err("NaN");
    assert!(e.to_string().contains("vertex 3"), "{e}");
}
