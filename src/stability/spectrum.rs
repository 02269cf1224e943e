//! The CPU spectrum of K = I − W (uniform weights) in the D-weighted inner product: power
//! iteration, the D-weighted centroid, radius and projection, and the shape's spectral
//! measure. Below `compute`: the device's power iteration (`compute::spectral`) starts from
//! [`power_start`] and is held to [`power_iteration`] by the tests.

use crate::mesh::Topology;
use crate::params::Method;
/// Degrees dᵢ = |N(i)| as float64.
pub fn degrees(topology: &Topology) -> Vec<f64> {
    topology
        .neighbour_offsets
        .windows(2)
        .map(|w| (w[1] - w[0]) as f64)
        .collect()
}

/// y = K x for uniform weights; rows without neighbours give 0 (those vertices never move).
pub fn apply_k(topology: &Topology, x: &[f64], y: &mut [f64]) {
    for (i, yi) in y.iter_mut().enumerate() {
        let ring = topology.neighbours_of(i);
        *yi = if ring.is_empty() {
            0.0
        } else {
            x[i] - ring.iter().map(|&j| x[j as usize]).sum::<f64>() / ring.len() as f64
        };
    }
}

/// The power iteration's deterministic start: alternating signs (a head start on the high
/// frequencies) times a hashed magnitude in [0.5, 1.5), so that no eigenvector is exactly
/// orthogonal to it. (A periodic pattern such as 1, −1.1, 1.2, −1.3 is: on K₄ minus an edge,
/// the top eigenvector (−2, −2, 3, 3) is D-orthogonal to it, and float64 never found k = 5/3.)
/// The device kernel starts from the same vector.
pub fn power_start(i: usize) -> f64 {
    let mut z = (i as u64)
        .wrapping_add(1)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    let u = (z >> 11) as f64 / (1u64 << 53) as f64;
    let sign = if i.is_multiple_of(2) { 1.0 } else { -1.0 };
    sign * (0.5 + u)
}

/// The result of a power iteration.
#[derive(Clone, Debug)]
pub struct PowerResult {
    /// The last Rayleigh quotient ⟨Kx, x⟩_D / ⟨x, x⟩_D: a lower bound of k_max that converges.
    pub k_max: f64,
    /// Every iteration's estimate.
    pub history: Vec<f64>,
    /// The last iterate, D-normalised: approximately the top eigenvector.
    pub vector: Vec<f64>,
}

/// The largest eigenvalue of K = I − W (uniform weights) by power iteration in the
/// D-inner product, in float64 on the CPU: the reference for the device kernel.
pub fn power_iteration(topology: &Topology, iterations: usize) -> PowerResult {
    let n = topology.vertex_count();
    let d = degrees(topology);
    let dnorm = |x: &[f64]| x.iter().zip(&d).map(|(a, w)| w * a * a).sum::<f64>().sqrt();
    let mut x: Vec<f64> = (0..n).map(power_start).collect();
    let mut y = vec![0.0; n];
    let mut history = Vec::with_capacity(iterations);
    let s = dnorm(&x);
    if s == 0.0 {
        return PowerResult {
            k_max: 0.0,
            history: vec![0.0; iterations],
            vector: vec![0.0; n],
        };
    }
    x.iter_mut().for_each(|v| *v /= s);
    for _ in 0..iterations {
        apply_k(topology, &x, &mut y);
        let rq: f64 = y.iter().zip(&x).zip(&d).map(|((a, b), w)| w * a * b).sum();
        history.push(rq);
        let s = dnorm(&y);
        if s == 0.0 {
            // K x = 0: every mode seen has k = 0.
            x.iter_mut().for_each(|v| *v = 0.0);
            break;
        }
        for (xi, yi) in x.iter_mut().zip(&y) {
            *xi = yi / s;
        }
    }
    PowerResult {
        k_max: history.last().copied().unwrap_or(0.0),
        history,
        vector: x,
    }
}

/// The largest eigenvalue of K = I − W (uniform weights) by power iteration (CPU, float64).
pub fn k_max(topology: &Topology, iterations: usize) -> f64 {
    power_iteration(topology, iterations).k_max
}

/// The shape's frequency: the D-weighted Rayleigh quotient of the centred coordinates,
/// Σ_axes ⟨Kp, p⟩_D / Σ_axes ⟨p, p⟩_D. For a sphere it is k₁, the frequency of the coordinate
/// eigenfunctions; for Gaussian smoothing, (1 − λ k_s)^N is its first-order shrinkage.
pub fn shape_frequency(topology: &Topology, positions: &[[f64; 3]]) -> f64 {
    let d = degrees(topology);
    let c = d_centroid(&d, positions);
    let n = positions.len();
    let (mut num, mut den) = (0.0, 0.0);
    let mut x = vec![0.0; n];
    let mut y = vec![0.0; n];
    for axis in 0..3 {
        for (xi, p) in x.iter_mut().zip(positions) {
            *xi = p[axis] - c[axis];
        }
        apply_k(topology, &x, &mut y);
        for i in 0..n {
            num += d[i] * y[i] * x[i];
            den += d[i] * x[i] * x[i];
        }
    }
    if den > 0.0 {
        num / den
    } else {
        0.0
    }
}

/// The D-weighted centroid Σ dᵢ pᵢ / Σ dᵢ, invariant under uniform Laplacian steps.
pub fn d_centroid(d: &[f64], positions: &[[f64; 3]]) -> [f64; 3] {
    let mut c = [0.0; 3];
    let mut total = 0.0;
    for (w, p) in d.iter().zip(positions) {
        for k in 0..3 {
            c[k] += w * p[k];
        }
        total += w;
    }
    if total > 0.0 {
        c.map(|v| v / total)
    } else {
        c
    }
}

/// The D-weighted RMS distance from the D-weighted centroid: the mesh's size as the uniform
/// Laplacian sees it (isolated vertices weigh nothing; they never move).
pub fn d_radius(topology: &Topology, positions: &[[f64; 3]]) -> f64 {
    let d = degrees(topology);
    let c = d_centroid(&d, positions);
    let (mut num, mut den) = (0.0, 0.0);
    for (w, p) in d.iter().zip(positions) {
        let r2 = (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2);
        num += w * r2;
        den += w;
    }
    if den > 0.0 {
        (num / den).sqrt()
    } else {
        0.0
    }
}

/// The amplitude of the positions along `v` (a D-normalised vector, e.g. the top
/// eigenvector): √(Σ_axes ⟨p, v⟩_D²). Under uniform smoothing it scales by |f(k)|^N.
pub fn d_projection(topology: &Topology, positions: &[[f64; 3]], v: &[f64]) -> f64 {
    let d = degrees(topology);
    let mut s = [0.0; 3];
    for ((w, p), vi) in d.iter().zip(positions).zip(v) {
        for k in 0..3 {
            s[k] += w * p[k] * vi;
        }
    }
    (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt()
}

/// The shape's spectral measure as Lanczos (Gauss) quadrature: `steps` Lanczos steps on
/// S = D^½ K D^-½ from each centred coordinate give tridiagonal matrices T whose
/// e₁ᵀ g(T) e₁ ≈ Σ c_k² g(k) / Σ c_k² (exact for polynomials g of degree < 2·steps).
#[derive(Clone, Debug)]
pub struct SpectralMeasure {
    /// Per axis: (‖z‖², diagonal α, off-diagonal β) of T.
    axes: Vec<(f64, Vec<f64>, Vec<f64>)>,
}

impl SpectralMeasure {
    pub fn of_shape(topology: &Topology, positions: &[[f64; 3]], steps: usize) -> Self {
        let d = degrees(topology);
        let c = d_centroid(&d, positions);
        let sq: Vec<f64> = d.iter().map(|w| w.sqrt()).collect();
        let n = positions.len();
        let mut axes = Vec::with_capacity(3);
        // S z = D^½ K D^-½ z.
        let apply_s = |z: &[f64], out: &mut [f64], tmp: &mut [f64], tmp2: &mut [f64]| {
            for i in 0..n {
                tmp[i] = if sq[i] > 0.0 { z[i] / sq[i] } else { 0.0 };
            }
            apply_k(topology, tmp, tmp2);
            for i in 0..n {
                out[i] = sq[i] * tmp2[i];
            }
        };
        let (mut tmp, mut tmp2) = (vec![0.0; n], vec![0.0; n]);
        for axis in 0..3 {
            let mut q: Vec<f64> = (0..n)
                .map(|i| sq[i] * (positions[i][axis] - c[axis]))
                .collect();
            let norm2: f64 = q.iter().map(|v| v * v).sum();
            let (mut alpha, mut beta) = (Vec::new(), Vec::new());
            if norm2 > 0.0 {
                let s = norm2.sqrt();
                q.iter_mut().for_each(|v| *v /= s);
                let mut q_prev = vec![0.0; n];
                let mut w = vec![0.0; n];
                let mut b_prev = 0.0;
                for _ in 0..steps {
                    apply_s(&q, &mut w, &mut tmp, &mut tmp2);
                    let a: f64 = w.iter().zip(&q).map(|(x, y)| x * y).sum();
                    for i in 0..n {
                        w[i] -= a * q[i] + b_prev * q_prev[i];
                    }
                    alpha.push(a);
                    let b = w.iter().map(|v| v * v).sum::<f64>().sqrt();
                    if b <= 1e-14 * (a.abs() + b_prev).max(1e-300) {
                        break; // an invariant subspace: the quadrature is exact
                    }
                    beta.push(b);
                    std::mem::swap(&mut q_prev, &mut q);
                    for i in 0..n {
                        q[i] = w[i] / b;
                    }
                    b_prev = b;
                }
                beta.truncate(alpha.len().saturating_sub(1));
            }
            axes.push((norm2, alpha, beta));
        }
        SpectralMeasure { axes }
    }

    /// Predicted D-radius ratio after N iterations: √(Σ c_k² f(k)^{2N} / Σ c_k²).
    pub fn radius_ratio(&self, method: Method, iterations: usize) -> f64 {
        let (mut num, mut den) = (0.0, 0.0);
        for (norm2, alpha, beta) in &self.axes {
            if alpha.is_empty() {
                continue;
            }
            // u = f(T)^N e₁ by repeated products, rescaled to stay finite; ‖u‖² = e₁ᵀ f(T)^{2N} e₁.
            let m = alpha.len();
            let mut u = vec![0.0; m];
            u[0] = 1.0;
            let mut log_scale = 0.0;
            let mut tmp = vec![0.0; m];
            let tri = |x: &[f64], out: &mut [f64]| {
                for i in 0..m {
                    let mut v = alpha[i] * x[i];
                    if i > 0 {
                        v += beta[i - 1] * x[i - 1];
                    }
                    if i + 1 < m {
                        v += beta[i] * x[i + 1];
                    }
                    out[i] = v;
                }
            };
            for _ in 0..iterations {
                for s in method.sub_steps() {
                    tri(&u, &mut tmp);
                    for i in 0..m {
                        u[i] -= s * tmp[i];
                    }
                }
                let nu = u.iter().map(|v| v * v).sum::<f64>().sqrt();
                if nu == 0.0 {
                    break;
                }
                if !(1e-100..=1e100).contains(&nu) {
                    u.iter_mut().for_each(|v| *v /= nu);
                    log_scale += nu.ln();
                }
            }
            let q = u.iter().map(|v| v * v).sum::<f64>();
            num += norm2 * q * (2.0 * log_scale).exp();
            den += norm2;
        }
        if den > 0.0 {
            (num / den).sqrt()
        } else {
            1.0
        }
    }
}
