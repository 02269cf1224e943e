//! Where smoothing fails, predicted: Taubin's transfer function (Taubin 1995, §4).
//!
//! One iteration scales the Laplacian eigen-component of frequency k (an eigenvalue of
//! K = I − W, k ∈ [0, k_max], k_max ≤ 2 for uniform weights) by f(k) = (1 − λk)(1 − μk);
//! N iterations by f(k)^N. Gaussian smoothing is the special case μ = 0.

use crate::mesh::Topology;
use crate::params::Method;

/// f(k) for one iteration of `method`.
pub fn transfer(method: Method, k: f64) -> f64 {
    match method {
        Method::Taubin { lambda, mu } => (1.0 - lambda * k) * (1.0 - mu * k),
        Method::Gaussian { lambda } => 1.0 - lambda * k,
    }
}

/// The pass-band frequency k_PB = 1/λ + 1/μ, below which Taubin's f(k) ≥ 1.
pub fn pass_band(lambda: f64, mu: f64) -> f64 {
    1.0 / lambda + 1.0 / mu
}

/// The largest gain on [0, k_PB]: f at k* = (λ + μ)/(2λμ), the low frequencies' inflation.
pub fn max_inflation(lambda: f64, mu: f64) -> f64 {
    let k = (lambda + mu) / (2.0 * lambda * mu);
    transfer(Method::Taubin { lambda, mu }, k.max(0.0))
}

/// Predicted behaviour of a method on a mesh whose highest frequency is `k_max`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Prediction {
    pub k_max: f64,
    pub k_pass_band: Option<f64>,
    /// f(k_max)^N: |·| > 1 means the highest frequencies grow.
    pub gain_at_k_max: f64,
    /// max f on [0, k_PB], per iteration (1 for Gaussian).
    pub low_frequency_gain: f64,
    /// f(k_max) < −1: the highest frequencies flip sign and grow every iteration.
    pub diverges: bool,
}

pub fn predict(method: Method, k_max: f64, iterations: usize) -> Prediction {
    let fk = transfer(method, k_max);
    let (k_pb, low) = match method {
        Method::Taubin { lambda, mu } => (Some(pass_band(lambda, mu)), max_inflation(lambda, mu)),
        Method::Gaussian { .. } => (None, 1.0),
    };
    Prediction {
        k_max,
        k_pass_band: k_pb,
        gain_at_k_max: fk.powi(iterations.min(i32::MAX as usize) as i32),
        low_frequency_gain: low,
        diverges: fk < -1.0,
    }
}

/// The largest eigenvalue of K = I − W (uniform weights) by power iteration from a fixed
/// start vector: `iterations` products, each a sparse gather over the 1-ring CSR.
pub fn k_max(topology: &Topology, iterations: usize) -> f64 {
    let n = topology.vertex_count();
    if n == 0 {
        return 0.0;
    }
    // A deterministic start with components on every mode (alternating, irregular).
    let mut x: Vec<f64> = (0..n)
        .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 } * (1.0 + (i % 7) as f64 * 0.1))
        .collect();
    let mut y = vec![0.0; n];
    let mut estimate = 0.0;
    for _ in 0..iterations {
        for (i, yi) in y.iter_mut().enumerate() {
            let ring = topology.neighbours_of(i);
            *yi = if ring.is_empty() {
                0.0
            } else {
                let mean: f64 =
                    ring.iter().map(|&j| x[j as usize]).sum::<f64>() / ring.len() as f64;
                x[i] - mean
            };
        }
        let (num, den): (f64, f64) = y
            .iter()
            .zip(&x)
            .fold((0.0, 0.0), |(a, b), (yi, xi)| (a + yi * xi, b + xi * xi));
        // Rayleigh quotient: K is similar to a symmetric matrix, so this converges to k_max.
        estimate = if den > 0.0 { num / den } else { 0.0 };
        let norm = y.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm == 0.0 {
            return 0.0;
        }
        for (xi, yi) in x.iter_mut().zip(&y) {
            *xi = yi / norm;
        }
    }
    estimate
}

/// The predicted reduction of white per-vertex noise, RMS before / after, for a regular
/// triangulated surface: the variance that survives is the mean of f(k)^(2N) over the
/// spectrum of the valence-6 triangular lattice, k(q) = 1 − (cos q₁ + cos q₂ + cos(q₁+q₂))/3.
/// Icospheres are valence 6 but for twelve vertices, so this predicts their smoothing.
pub fn lattice_noise_reduction(method: Method, iterations: usize, grid: usize) -> f64 {
    let mut surviving = 0.0;
    for a in 0..grid {
        for b in 0..grid {
            let q1 = std::f64::consts::TAU * a as f64 / grid as f64;
            let q2 = std::f64::consts::TAU * b as f64 / grid as f64;
            let k = 1.0 - (q1.cos() + q2.cos() + (q1 + q2).cos()) / 3.0;
            surviving += transfer(method, k).powi(2 * iterations as i32);
        }
    }
    (surviving / (grid * grid) as f64).sqrt().recip()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::generate;

    #[test]
    fn pass_band_and_inflation() {
        let kpb = pass_band(0.5, -0.53);
        assert!((kpb - (2.0 - 1.0 / 0.53)).abs() < 1e-12);
        let m = Method::Taubin {
            lambda: 0.5,
            mu: -0.53,
        };
        assert!((transfer(m, kpb) - 1.0).abs() < 1e-12);
        assert!(max_inflation(0.5, -0.53) > 1.0);
    }

    #[test]
    fn k_max_of_an_icosphere_is_below_two() {
        let m = generate::icosphere(3, 1.0);
        let k = k_max(&generate::topology(&m), 300);
        // Valence-6 lattice: k_max = 1.5 exactly; the 12 valence-5 vertices move it a little.
        assert!(k > 1.4 && k < 1.6, "{k}");
    }
}
