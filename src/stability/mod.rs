//! Where smoothing fails, predicted: Taubin's transfer function (Taubin 1995, §4).
//!
//! One iteration scales the Laplacian eigen-component of frequency k (an eigenvalue of
//! K = I − W, k ∈ [0, k_max], k_max ≤ 2 for uniform weights) by f(k) = (1 − λk)(1 − μk);
//! N iterations by f(k)^N. Gaussian smoothing is the special case μ = 0.
//!
//! With uniform weights W = D⁻¹A (A the symmetric 1-ring adjacency, D its degrees), so K is
//! self-adjoint in the D-weighted inner product ⟨x, y⟩_D = Σ dᵢ xᵢ yᵢ: its eigenvalues are real,
//! its eigenvectors D-orthogonal, and every uniform Laplacian step is linear. That is what
//! makes the predictions below exact rather than heuristic:
//!
//! * the component of the positions along the top eigenvector is multiplied by f(k_max) each
//!   iteration, so f(k_max) < −1 **diverges** (the highest frequency flips sign and grows);
//! * below the pass band k_PB = 1/λ + 1/μ, f(k) ≥ 1: the low frequencies **inflate**, at most
//!   by the peak gain f(k*) per iteration, k* = (λ + μ)/(2λμ);
//! * Gaussian smoothing **shrinks** a component of frequency k by (1 − λk)^N;
//! * the D-weighted centroid is invariant (f(0) = 1), and the D-weighted RMS radius about it
//!   scales by √(Σ c_k² f(k)^{2N} / Σ c_k²), c_k the shape's spectral components — computed here
//!   by Lanczos (Gauss) quadrature of f^{2N} against the mesh's own spectral measure.
//!
//! The predictions hold for `--weights uniform`; inverse edge length weights are nonlinear
//! (and ill-conditioned, see the tests) and are not predicted.
//!
//! What may import it: compute (its device k_max shares [`spectrum`]), the engine, the
//! viewer, the benchmarks and the command line. It imports only meshes and parameters.

use std::fmt;

use serde::Serialize;

use crate::mesh::Topology;
use crate::params::Method;

pub mod spectrum;
pub mod transfer;

pub use spectrum::*;
pub use transfer::*;

// ---- The check every command that smooths runs: bounds first, Lanczos only when needed ----

/// Where an interval for k_max came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BoundSource {
    /// No spectral work: Gershgorin (W row-(sub)stochastic ⇒ spectrum of K in [0, 2]), and
    /// k_max ≥ 1 when any row is non-empty (the trace of K over those rows is their count).
    Gershgorin,
    /// Lanczos on D^½ K D^-½: lower = the top Ritz value θ, upper = θ / (1 − ε) (`lanczos_k_max`).
    Lanczos,
}

/// An interval [lower, upper] that holds k_max of the Laplacian that runs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct KMaxBounds {
    pub lower: f64,
    pub upper: f64,
    pub source: BoundSource,
    /// Applications of K (sparse matrix-vector products) spent on it.
    pub spectral_steps: usize,
}

impl KMaxBounds {
    /// What holds for every uniform Laplacian without looking at it: [0, 2].
    pub const GERSHGORIN: KMaxBounds = KMaxBounds {
        lower: 0.0,
        upper: 2.0,
        source: BoundSource::Gershgorin,
        spectral_steps: 0,
    };

    /// [1, 2] if some row of `topology` is non-empty, else [0, 0] (nothing moves). No
    /// spectral work: one pass over the row offsets.
    pub fn gershgorin(topology: &Topology) -> KMaxBounds {
        let active = topology.neighbour_offsets.windows(2).any(|w| w[1] > w[0]);
        KMaxBounds {
            lower: if active { 1.0 } else { 0.0 },
            upper: if active { 2.0 } else { 0.0 },
            ..Self::GERSHGORIN
        }
    }
}

impl fmt::Display for KMaxBounds {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.source {
            BoundSource::Gershgorin => write!(
                f,
                "k_max ∈ [{}, {}] (Gershgorin bound, no spectral work)",
                self.lower, self.upper
            ),
            BoundSource::Lanczos => write!(
                f,
                "k_max ∈ [{:.6}, {:.6}] (Lanczos, {} steps)",
                self.lower, self.upper, self.spectral_steps
            ),
        }
    }
}

/// What a check concluded from an interval for k_max.
#[derive(Clone, Debug, PartialEq)]
pub enum Decision {
    /// Proven for every k_max in the interval; the prediction at its upper end.
    Runs(Prediction),
    /// Proven to fail for every k_max in the interval.
    Refused(StabilityError),
    /// Some k_max in the interval would pass and some would fail.
    Undecided,
}

/// Decides `method` for every k_max in `bounds`. `iterations: Some(N)` is `check_run` (a
/// run of N iterations: divergence and growth beyond `MAX_GROWTH`), `None` is `check` (the
/// viewer, open-ended: divergence and f(k_max) > 1).
///
/// Why two endpoints are enough: f(0) = 1 and f is linear (Gaussian) or a downward parabola
/// (Taubin, λμ < 0), so "f(k_max) < −1" and "max over [0, k_max] of f^N > MAX_GROWTH" can
/// only start to hold as k_max grows, and "f(k_max) > 1" can only stop to hold. A condition
/// that fails at `upper` (resp. holds at `lower`) fails (holds) on the whole interval.
pub fn decide(method: Method, bounds: &KMaxBounds, iterations: Option<usize>) -> Decision {
    if bounds.upper <= 0.0 {
        // No edges: nothing moves.
        return Decision::Runs(predict(method, 0.0, iterations.unwrap_or(1)));
    }
    // Divergence and (for a run) low-band growth: can only start to hold as k_max grows.
    let grows = |k: f64| match iterations {
        Some(n) => check_run(method, k, n).err(),
        None => {
            let p = predict(method, k, 1);
            p.diverges.then_some(StabilityError::Diverges(p))
        }
    };
    // The viewer's "whole spectrum in the pass band", f(k_max) > 1 ⟺ 0 < k_max < k_PB: can
    // only stop holding as k_max grows.
    let k_pb = match method {
        Method::Taubin { lambda, mu } if iterations.is_none() => pass_band(lambda, mu),
        _ => 0.0,
    };
    if let Some(e) = grows(bounds.lower) {
        return Decision::Refused(e);
    }
    if bounds.upper < k_pb {
        return Decision::Refused(StabilityError::Inflates(predict(method, bounds.upper, 1)));
    }
    if grows(bounds.upper).is_none() && bounds.lower >= k_pb {
        return Decision::Runs(predict(method, bounds.upper, iterations.unwrap_or(1)));
    }
    Decision::Undecided
}

/// Lanczos steps at most when the bound cannot decide (each one sparse K product). At 200
/// steps the upper end is within 0.5 % of θ on a 437k-vertex mesh (`kw_epsilon`).
pub const LANCZOS_MAX_STEPS: usize = 200;
/// The chance that the Lanczos upper end is below k_max (over the random start).
pub const LANCZOS_FAILURE_PROBABILITY: f64 = 1e-9;

/// The relative ε with 1.648·√n·e^{−√ε(2m−1)} = `LANCZOS_FAILURE_PROBABILITY`.
pub fn kw_epsilon(n: usize, m: usize) -> f64 {
    let root = (1.648 * (n.max(1) as f64).sqrt() / LANCZOS_FAILURE_PROBABILITY).ln()
        / (2.0 * m as f64 - 1.0);
    root * root
}

/// The Lanczos start: Gaussian entries from a hash of the index (deterministic, and with
/// probability one not orthogonal to any eigenvector, unlike a periodic pattern).
pub fn lanczos_start(i: usize) -> f64 {
    let u = |salt: u64| {
        let mut z = (i as u64)
            .wrapping_mul(2)
            .wrapping_add(salt)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    (-2.0 * u(1).ln()).sqrt() * (std::f64::consts::TAU * u(2)).cos()
}

/// Number of eigenvalues of the tridiagonal T (diagonal `a`, off-diagonal `b`) above `x`
/// (Sturm sequence).
fn count_above(a: &[f64], b: &[f64], x: f64) -> usize {
    let mut below = 0;
    let mut q = 1.0;
    for i in 0..a.len() {
        let b2 = if i > 0 { b[i - 1] * b[i - 1] } else { 0.0 };
        q = a[i] - x - if i > 0 { b2 / q } else { 0.0 };
        if q == 0.0 {
            q = -f64::EPSILON * (a[i].abs() + x.abs()).max(f64::MIN_POSITIVE);
        }
        if q < 0.0 {
            below += 1;
        }
    }
    a.len() - below
}

/// The largest eigenvalue of the tridiagonal T, by bisection on the Sturm count.
fn top_ritz(a: &[f64], b: &[f64]) -> f64 {
    let m = a.len();
    let radius = (0..m)
        .map(|i| {
            a[i].abs()
                + if i > 0 { b[i - 1].abs() } else { 0.0 }
                + if i + 1 < m { b[i].abs() } else { 0.0 }
        })
        .fold(0.0, f64::max);
    let (mut lo, mut hi) = (-radius, radius);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if count_above(a, b, mid) >= 1 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// k_max of `topology`'s uniform Laplacian by Lanczos on the symmetric S = D^½ K D^-½ =
/// I − D^-½ A D^-½ restricted to the n non-empty rows (empty rows — pinned or isolated
/// vertices — are zero rows of K: K is block triangular, its spectrum that of S plus 0).
///
/// After m steps the top Ritz value θ of the tridiagonal is a Rayleigh quotient of S, so
/// θ ≤ k_max: the lower end, rigorous. The upper end is θ / (1 − ε) with ε from Kuczyński and
/// Woźniakowski (1992, Thm 4.2): for a random start, P(θ < (1 − ε) k_max) ≤
/// 1.648·√n·e^{−√ε(2m−1)}, set to `LANCZOS_FAILURE_PROBABILITY` (S is positive semidefinite,
/// as the theorem needs). The start is Gaussian (a hash of the index). A Ritz value plus its
/// residual is *not* an upper bound: it only says some eigenvalue is that close, and after
/// one step θ + r is well below k_max. Both ends are clipped to Gershgorin's [1, 2].
/// Without reorthogonalisation: three vectors of memory; in floating point the loss of
/// orthogonality only duplicates Ritz values, it does not move them outside the spectrum.
///
/// Stops as soon as `done` accepts the interval, when the Krylov space is exhausted, or after
/// `max_steps`.
pub fn lanczos_k_max(
    topology: &Topology,
    max_steps: usize,
    mut done: impl FnMut(&KMaxBounds) -> bool,
) -> KMaxBounds {
    let g = KMaxBounds::gershgorin(topology);
    if g.upper == 0.0 {
        return g;
    }
    let n = topology.vertex_count();
    let inv_sqrt: Vec<f64> = topology
        .neighbour_offsets
        .windows(2)
        .map(|w| {
            let d = (w[1] - w[0]) as f64;
            if d > 0.0 {
                1.0 / d.sqrt()
            } else {
                0.0
            }
        })
        .collect();
    // S z, with z zero on the empty rows.
    let (offsets, neighbours) = (&topology.neighbour_offsets, &topology.neighbours);
    let apply = |z: &[f64], u: &mut [f64], out: &mut [f64]| {
        for ((ui, zi), si) in u.iter_mut().zip(z).zip(&inv_sqrt) {
            *ui = zi * si;
        }
        for ((o, w), (zi, si)) in out
            .iter_mut()
            .zip(offsets.windows(2))
            .zip(z.iter().zip(&inv_sqrt))
        {
            let mut sum = 0.0;
            for &j in &neighbours[w[0] as usize..w[1] as usize] {
                sum += u[j as usize];
            }
            *o = if w[1] > w[0] { zi - si * sum } else { 0.0 };
        }
    };
    let active = inv_sqrt.iter().filter(|&&v| v > 0.0).count();
    let mut q: Vec<f64> = (0..n)
        .map(|i| {
            if inv_sqrt[i] > 0.0 {
                lanczos_start(i)
            } else {
                0.0
            }
        })
        .collect();
    let s = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.iter_mut().for_each(|v| *v /= s);
    let (mut q_prev, mut w, mut u) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut alpha, mut beta) = (Vec::new(), Vec::new());
    let mut b_prev = 0.0;
    let mut bounds = g;
    for step in 1..=max_steps.max(1) {
        apply(&q, &mut u, &mut w);
        let a: f64 = w.iter().zip(&q).map(|(x, y)| x * y).sum();
        for i in 0..n {
            w[i] -= a * q[i] + b_prev * q_prev[i];
        }
        alpha.push(a);
        let b = w.iter().map(|v| v * v).sum::<f64>().sqrt();
        let theta = top_ritz(&alpha, &beta);
        // Rounding: the products are accurate to a few ulps of ‖S‖ ≤ 2 per step.
        let slack = 64.0 * f64::EPSILON * step as f64;
        let eps = kw_epsilon(active, step);
        bounds = KMaxBounds {
            lower: (theta - slack).clamp(g.lower, g.upper),
            upper: if eps < 1.0 {
                (theta / (1.0 - eps) + slack).clamp(g.lower, g.upper)
            } else {
                g.upper
            },
            source: BoundSource::Lanczos,
            spectral_steps: step,
        };
        if b <= 1e-14 * theta.max(1.0) || done(&bounds) {
            break;
        }
        beta.push(b);
        std::mem::swap(&mut q_prev, &mut q);
        for i in 0..n {
            q[i] = w[i] / b;
        }
        b_prev = b;
    }
    SPECTRAL_STEPS.fetch_add(bounds.spectral_steps, std::sync::atomic::Ordering::Relaxed);
    bounds
}

/// Every K product `lanczos_k_max` has made in this process: the tests' proof that the
/// defaults do no spectral work.
static SPECTRAL_STEPS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// Total Lanczos steps (sparse K products) so far in this process.
pub fn spectral_steps_so_far() -> usize {
    SPECTRAL_STEPS.load(std::sync::atomic::Ordering::Relaxed)
}

/// The verdict of the check and what it cost.
#[derive(Clone, Debug)]
pub struct Assessment {
    pub bounds: KMaxBounds,
    /// `Ok` with the prediction at `bounds.upper` (an upper bound of every growth it
    /// reports), or why the method is refused.
    pub result: Result<Prediction, StabilityError>,
}

/// The one check every command that smooths runs (`pbrcl smooth`, `render --smooth`, `view`,
/// `soak`, the MeshSmoothing component): decide with `known` bounds (Gershgorin's [0, 2] when
/// `None`) without looking at the mesh; only if they cannot decide, ask `laplacian` for the
/// Laplacian that runs and tighten by Lanczos until decided. Undecided after
/// `LANCZOS_MAX_STEPS` (λ/μ within the residual of the line) is refused as `Unproven`.
pub fn assess<T: std::borrow::Borrow<Topology>>(
    method: Method,
    iterations: Option<usize>,
    known: Option<KMaxBounds>,
    laplacian: impl FnOnce() -> T,
) -> Assessment {
    let known = known.unwrap_or(KMaxBounds::GERSHGORIN);
    if let Decision::Runs(p) = decide(method, &known, iterations) {
        return Assessment {
            bounds: known,
            result: Ok(p),
        };
    }
    let t = laplacian();
    let t = t.borrow();
    let bounds = if known.source == BoundSource::Lanczos {
        known
    } else {
        let g = KMaxBounds::gershgorin(t);
        match decide(method, &g, iterations) {
            Decision::Runs(p) => {
                return Assessment {
                    bounds: g,
                    result: Ok(p),
                }
            }
            // Refused by the bound alone: proven, but the message should name this mesh's
            // k_max, not a bound of every mesh's, so measure it (only refusals pay this).
            // (60 steps put θ within ~1e-4 of it on the meshes tried.)
            Decision::Refused(_) => lanczos_k_max(t, 60, |_| false),
            // Stop as soon as it runs; a refusal may take 60 steps to name k_max well.
            Decision::Undecided => lanczos_k_max(t, LANCZOS_MAX_STEPS, |b| {
                match decide(method, b, iterations) {
                    Decision::Runs(_) => true,
                    Decision::Refused(_) => b.spectral_steps >= 60,
                    Decision::Undecided => false,
                }
            }),
        }
    };
    match decide(method, &bounds, iterations) {
        Decision::Runs(p) => Assessment {
            bounds,
            result: Ok(p),
        },
        Decision::Refused(e) => Assessment {
            bounds,
            result: Err(e),
        },
        Decision::Undecided => unproven(method, iterations, bounds),
    }
}

fn unproven(method: Method, iterations: Option<usize>, bounds: KMaxBounds) -> Assessment {
    let p = predict(method, bounds.upper, iterations.unwrap_or(1));
    Assessment {
        bounds,
        result: Err(StabilityError::Unproven {
            prediction: p,
            lower: bounds.lower,
        }),
    }
}

/// k_max of one Laplacian as the check learns it: Gershgorin's bounds until a method needs
/// more, then Lanczos once (`LANCZOS_MAX_STEPS`), cached. The MeshSmoothing component
/// keeps one, so render --smooth and every key press of the viewer share the work.
#[derive(Clone, Debug)]
pub struct KMax {
    topology: Topology,
    bounds: KMaxBounds,
}

impl KMax {
    /// No spectral work: one pass over the row offsets.
    pub fn new(topology: Topology) -> KMax {
        let bounds = KMaxBounds::gershgorin(&topology);
        KMax { topology, bounds }
    }

    /// What is known so far.
    pub fn bounds(&self) -> KMaxBounds {
        self.bounds
    }

    /// Lanczos for `LANCZOS_MAX_STEPS` (the tightest upper end it gives), once.
    pub fn refine(&mut self) -> KMaxBounds {
        if self.bounds.source != BoundSource::Lanczos {
            self.bounds = lanczos_k_max(&self.topology, LANCZOS_MAX_STEPS, |_| false);
        }
        self.bounds
    }

    /// `assess` against what is known, refining only if that cannot decide.
    pub fn assess(&mut self, method: Method, iterations: Option<usize>) -> Assessment {
        let known = self.bounds;
        let settle = |bounds: KMaxBounds| match decide(method, &bounds, iterations) {
            Decision::Runs(p) => Some(Assessment {
                bounds,
                result: Ok(p),
            }),
            Decision::Refused(e) => Some(Assessment {
                bounds,
                result: Err(e),
            }),
            Decision::Undecided => None,
        };
        if let Some(a) =
            settle(known).filter(|a| a.result.is_ok() || known.source == BoundSource::Lanczos)
        {
            return a;
        }
        // Undecided, or refused by the bound alone (the message should name this mesh's k_max).
        let bounds = self.refine();
        settle(bounds).unwrap_or_else(|| unproven(method, iterations, bounds))
    }
}

/// What is checked for `--weights distance` (w_ij = (1/|e_ij|) / Σ_k 1/|e_ik|, recomputed from
/// the positions every sub-step): the transfer function does not apply (the step is
/// nonlinear), but every row of W is still a convex combination, so a step with 0 < s ≤ 1
/// moves each vertex to a convex combination of its 1-ring and itself: no coordinate leaves
/// the previous step's range. Gaussian smoothing with 0 < λ ≤ 1 therefore provably stays in
/// the input's bounding box; Taubin's μ < 0 step extrapolates (|1 − μ| + |μ| = 1 + 2|μ| per
/// step in the max norm) and nothing is guaranteed. Returns the warning to print, if any.
pub fn distance_weights_note(method: Method) -> Option<String> {
    match method {
        Method::Gaussian { lambda } if lambda > 0.0 && lambda <= 1.0 => None,
        Method::Gaussian { lambda } => Some(format!(
            "Distance weights with λ = {lambda} > 1: a step is no longer a convex combination of the 1-ring, and distance weights are nonlinear: stability is not checked"
        )),
        Method::Taubin { mu, .. } => Some(format!(
            "Distance weights are nonlinear: the transfer function does not apply and stability is not checked. Each λ step (0 < λ ≤ 1) is a convex combination of the 1-ring, but the μ = {mu} step extrapolates (up to ×{:.2} per step in the max norm); the output is still checked for non-finite values",
            1.0 + 2.0 * mu.abs()
        )),
    }
}

/// What N iterations of a method do to a mesh, as one word.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Class {
    /// The shape's D-radius falls by more than τ.
    Shrinks,
    /// Neither grows nor shrinks by more than τ, and the highest frequency decays.
    Stable,
    /// The shape's D-radius grows by more than τ (the pass band's inflation).
    Inflates,
    /// f(k_max) < −1: the top-frequency component grows (measured: its amplitude grew).
    Diverges,
}

impl fmt::Display for Class {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Class::Shrinks => "shrinks",
            Class::Stable => "stable",
            Class::Inflates => "inflates",
            Class::Diverges => "diverges",
        })
    }
}

/// The class from whether the top-frequency component diverged and the D-radius ratio, with
/// tolerance τ on the radius.
pub fn classify(diverging: bool, radius_ratio: f64, tau: f64) -> Class {
    if diverging || !radius_ratio.is_finite() {
        Class::Diverges
    } else if radius_ratio < 1.0 - tau {
        Class::Shrinks
    } else if radius_ratio > 1.0 + tau {
        Class::Inflates
    } else {
        Class::Stable
    }
}

/// The predicted class: diverges iff f(k_max) < −1, else by the quadrature's radius ratio.
pub fn predicted_class(
    method: Method,
    k_max: f64,
    measure: &SpectralMeasure,
    iterations: usize,
    tau: f64,
) -> (Class, f64) {
    let p = predict(method, k_max, iterations);
    let rho = measure.radius_ratio(method, iterations);
    (classify(p.diverges, rho, tau), rho)
}

/// One (λ, μ) cell of a stability grid: prediction and measurement side by side.
#[derive(Clone, Debug, Serialize)]
pub struct GridCell {
    pub lambda: f64,
    /// 0 means Gaussian (λ steps only).
    pub mu: f64,
    pub predicted: Class,
    pub measured: Class,
    /// f(k_max), per iteration.
    pub f_at_k_max: f64,
    /// The top component's amplitude after N iterations over before (|f(k_max)|^N predicted).
    pub measured_top_growth: f64,
    /// Its last iteration's signed ratio (≈ f(k_max) while it dominates the roundoff floor).
    pub measured_top_last_ratio: f64,
    pub predicted_radius_ratio: f64,
    pub measured_radius_ratio: f64,
}

impl GridCell {
    pub fn method(&self) -> Method {
        grid_method(self.lambda, self.mu)
    }
}

/// μ = 0 is Gaussian; otherwise Taubin's λ|μ (with |μ| ≤ λ allowed: it shrinks).
pub fn grid_method(lambda: f64, mu: f64) -> Method {
    if mu == 0.0 {
        Method::Gaussian { lambda }
    } else {
        Method::Taubin { lambda, mu }
    }
}

/// A stability grid over one mesh.
#[derive(Clone, Debug, Serialize)]
pub struct Grid {
    pub mesh: String,
    pub vertices: usize,
    pub k_max: f64,
    pub shape_frequency: f64,
    pub iterations: usize,
    pub tau: f64,
    pub device: String,
    pub lambdas: Vec<f64>,
    pub mus: Vec<f64>,
    /// Row-major: `cells[i * mus.len() + j]` is (lambdas[i], mus[j]).
    pub cells: Vec<GridCell>,
}

impl Grid {
    pub fn agreeing(&self) -> usize {
        self.cells
            .iter()
            .filter(|c| c.predicted == c.measured)
            .count()
    }

    /// A plain-text table: predicted/measured class per cell.
    pub fn table(&self) -> String {
        let mut t = format!(
            "{} ({} v, k_max {:.4}, k_shape {:.3e}, N = {}, τ = {}):\n{:>8}",
            self.mesh,
            self.vertices,
            self.k_max,
            self.shape_frequency,
            self.iterations,
            self.tau,
            "λ \\ μ"
        );
        for &mu in &self.mus {
            t.push_str(&format!(
                " {:>19}",
                if mu == 0.0 {
                    "0 (gauss)".to_string()
                } else {
                    format!("{mu}")
                }
            ));
        }
        t.push('\n');
        for (i, &l) in self.lambdas.iter().enumerate() {
            t.push_str(&format!("{l:>8}"));
            for j in 0..self.mus.len() {
                let c = &self.cells[i * self.mus.len() + j];
                let mark = if c.predicted == c.measured { ' ' } else { '!' };
                t.push_str(&format!(
                    " {:>9}/{:<8}{mark}",
                    c.predicted.to_string(),
                    c.measured.to_string()
                ));
            }
            t.push('\n');
        }
        t
    }
}

/// The grid's rows (λ) and columns (μ; 0 = Gaussian): `pbrcl stability --grid` and
/// tests/stability.rs run the same cells.
pub const GRID_LAMBDAS: [f64; 6] = [0.1, 0.33, 0.5, 0.7, 1.0, 1.4];
pub const GRID_MUS: [f64; 6] = [0.0, -0.1, -0.34, -0.53, -0.8, -1.1];
/// Iterations per cell.
pub const GRID_ITERATIONS: usize = 100;
/// The D-radius tolerance that separates stable from shrinks / inflates.
pub const GRID_TAU: f64 = 1e-3;

/// The grid's sphere: the lead's noisy unit sphere (σ = 0.01, 40,962 vertices, seed 7).
pub fn grid_sphere() -> crate::mesh::Mesh {
    crate::mesh::generate::noisy_sphere(6, 1.0, 0.01, 7)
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
            surviving += powi(transfer(method, k), 2 * iterations);
        }
    }
    (surviving / (grid * grid) as f64).sqrt().recip()
}

#[cfg(test)]
mod tests;
