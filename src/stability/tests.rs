//! Unit tests of the stability checks: k_max bounds, Lanczos, decisions, the grid.

use super::*;
use crate::mesh::{generate, reference};
use crate::params::Weights;

const DEFAULT: Method = Method::Taubin {
    lambda: 0.5,
    mu: -0.53,
};

#[test]
fn pass_band_and_inflation() {
    let kpb = pass_band(0.5, -0.53);
    assert!((kpb - (2.0 - 1.0 / 0.53)).abs() < 1e-12);
    assert!((transfer(DEFAULT, kpb) - 1.0).abs() < 1e-12);
    assert!(max_inflation(0.5, -0.53) > 1.0);
    // (λ+μ)²/(4λ|μ|) = 0.0009/1.06.
    assert!((max_inflation(0.5, -0.53) - 1.0 - 0.0009 / 1.06).abs() < 1e-12);
}

#[test]
fn k_max_of_an_icosphere_is_below_two() {
    let m = generate::icosphere(3, 1.0);
    let k = k_max(&generate::topology(&m), 300);
    // Valence-6 lattice: k_max = 1.5 exactly; the 12 valence-5 vertices move it a little.
    assert!(k > 1.4 && k < 1.6, "{k}");
}

#[test]
fn k_max_of_k4_minus_an_edge_is_five_thirds() {
    let t = Topology::build(4, &[[0, 1, 2], [0, 3, 1]]);
    assert!(
        (k_max(&t, 200) - 5.0 / 3.0).abs() < 1e-9,
        "{}",
        k_max(&t, 200)
    );
}

#[test]
fn k_max_of_a_lone_edge_is_two() {
    // A degenerate triangle is an edge: the bipartite two-vertex graph has k = 2.
    let t = Topology::build(3, &[[0, 0, 1]]);
    assert!((k_max(&t, 50) - 2.0).abs() < 1e-12);
    assert_eq!(k_max(&Topology::build(1, &[]), 10), 0.0);
}

#[test]
fn prediction_classifies_divergence_and_check_refuses_it() {
    let p = predict(DEFAULT, 1.5, 100);
    assert!(!p.diverges && p.low_frequency_gain > 1.0 && p.max_growth > 1.0);
    assert!(check(DEFAULT, 2.0).is_ok());
    // The whole spectrum in the pass band: f(k_max) > 1, the noise grows.
    let noisy = Method::Taubin {
        lambda: 0.1,
        mu: -0.34,
    };
    assert!(matches!(
        check(noisy, 1.5),
        Err(StabilityError::Inflates(_))
    ));
    let bad = Method::Taubin {
        lambda: 1.0,
        mu: -1.1,
    };
    let e = check(bad, 1.5).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("diverges") && msg.contains(Knobs::PLAIN.force),
        "{msg}"
    );
    assert!(check(Method::Gaussian { lambda: 1.5 }, 1.5).is_err());
    assert!(check(Method::Gaussian { lambda: 1.3 }, 1.5).is_ok());
    // 10⁵ default iterations inflate the peak band by e^85: refused for a run.
    let e = check_run(DEFAULT, 1.5, 100_000).unwrap_err();
    assert!(matches!(e, StabilityError::Inflates(_)), "{e}");
    assert!(check_run(DEFAULT, 1.5, 1000).is_ok());
    // The suggested milder μ really keeps 10⁵ iterations under MAX_GROWTH.
    let mu = milder_mu(&predict(DEFAULT, 1.5, 100_000));
    assert!(check_run(Method::Taubin { lambda: 0.5, mu }, 1.5, 100_000).is_ok());
}

#[test]
fn quadrature_predicts_the_radius_exactly_for_linear_smoothing() {
    let m = generate::noisy_sphere(3, 1.0, 0.02, 3);
    let t = generate::topology(&m);
    let measure = SpectralMeasure::of_shape(&t, &m.positions, 40);
    for method in [DEFAULT, Method::Gaussian { lambda: 0.5 }] {
        let mut p = m.positions.clone();
        reference::smooth(&t, Weights::Uniform, method, 30, &mut p);
        let measured = d_radius(&t, &p) / d_radius(&t, &m.positions);
        let predicted = measure.radius_ratio(method, 30);
        assert!(
            (measured - predicted).abs() < 1e-6,
            "{method}: {measured} vs {predicted}"
        );
    }
}
