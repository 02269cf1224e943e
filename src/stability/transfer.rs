//! Taubin's transfer function and what it predicts (pure math: no mesh, no device).

use serde::Serialize;

use crate::params::{num, Method, DEFAULT_LAMBDA, DEFAULT_MU};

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

/// Gaussian shrinkage of the frequency-k component after N λ-steps: (1 − λk)^N.
pub fn gaussian_shrink(lambda: f64, k: f64, iterations: usize) -> f64 {
    powi(1.0 - lambda * k, iterations)
}

pub(crate) fn powi(x: f64, n: usize) -> f64 {
    // powi takes i32; beyond that, exp(n ln|x|) with the sign of x^n.
    if n <= i32::MAX as usize {
        x.powi(n as i32)
    } else {
        let m = (n as f64 * x.abs().ln()).exp();
        if x < 0.0 && n % 2 == 1 {
            -m
        } else {
            m
        }
    }
}

/// Predicted behaviour of a method on a mesh whose highest frequency is `k_max`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Prediction {
    /// The method's text, e.g. "taubin (λ=0.5, μ=-0.53)".
    #[serde(skip)]
    pub method: Method,
    pub k_max: f64,
    /// 1/λ + 1/μ (Taubin with a pass band; `None` for Gaussian or |μ| ≤ λ).
    pub k_pass_band: Option<f64>,
    /// f(k_max), per iteration.
    pub f_at_k_max: f64,
    /// f(k_max)^N: |·| > 1 means the highest frequencies grow.
    pub gain_at_k_max: f64,
    /// The frequency of the peak gain on [0, min(k_PB, k_max)] (0 when there is none).
    pub k_peak: f64,
    /// max f on [0, k_PB], per iteration (1 for Gaussian).
    pub low_frequency_gain: f64,
    /// low_frequency_gain^N: how much the most amplified low frequency grows in N iterations.
    pub low_frequency_growth: f64,
    /// max |f(k)|^N over [0, k_max]: no component of the positions grows by more.
    pub max_growth: f64,
    /// f(k_max) < −1: the highest frequencies flip sign and grow every iteration.
    pub diverges: bool,
    pub iterations: usize,
}

impl Prediction {
    /// f(k)^N: what N iterations do to the frequency-k component.
    pub fn growth_at(&self, k: f64) -> f64 {
        powi(transfer(self.method, k), self.iterations)
    }

    /// Iterations until the most amplified component has grown by `factor` (∞ if never).
    pub fn iterations_to_grow(&self, factor: f64) -> f64 {
        let per = self.low_frequency_gain.max(self.f_at_k_max.abs());
        if per <= 1.0 {
            f64::INFINITY
        } else {
            factor.ln() / per.ln()
        }
    }
}

/// The prediction for `iterations` iterations of `method` on a mesh with top frequency `k_max`.
pub fn predict(method: Method, k_max: f64, iterations: usize) -> Prediction {
    let fk = transfer(method, k_max);
    let (k_pb, k_peak, low) = match method {
        Method::Taubin { lambda, mu } => {
            let kpb = pass_band(lambda, mu);
            if kpb > 0.0 {
                let kp = ((lambda + mu) / (2.0 * lambda * mu)).clamp(0.0, k_max.max(0.0));
                (Some(kpb), kp, transfer(method, kp).max(1.0))
            } else {
                (None, 0.0, 1.0)
            }
        }
        Method::Gaussian { .. } => (None, 0.0, 1.0),
    };
    let per = low.max(fk.abs());
    Prediction {
        method,
        k_max,
        k_pass_band: k_pb,
        f_at_k_max: fk,
        gain_at_k_max: powi(fk, iterations),
        k_peak,
        low_frequency_gain: low,
        low_frequency_growth: powi(low, iterations),
        max_growth: powi(per, iterations),
        diverges: fk < -1.0,
        iterations,
    }
}

/// Why a λ/μ is refused. `Display` words the fix in the parameters' own names (λ, μ); a
/// front end words it in its own controls with [`StabilityError::explain`] (the command
/// line passes its flags), so the library names no flag.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StabilityError {
    #[error("{}", self.explain(&Knobs::PLAIN))]
    Diverges(Prediction),
    #[error("{}", self.explain(&Knobs::PLAIN))]
    Inflates(Prediction),
    #[error("{}", self.explain(&Knobs::PLAIN))]
    Unproven { prediction: Prediction, lower: f64 },
}

/// How a front end names the knobs a stability fix turns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Knobs {
    /// Written before a value of λ (`"λ ="`; the command line's `"--lambda"`).
    pub lambda: &'static str,
    /// Written before a value of μ.
    pub mu: &'static str,
    /// The way to run it anyway (`"force it to run anyway"`).
    pub force: &'static str,
    /// What a forced run's warning starts with.
    pub forced: &'static str,
}

impl Knobs {
    /// The parameters' own names, for a library caller.
    pub const PLAIN: Knobs = Knobs {
        lambda: "λ =",
        mu: "μ =",
        force: "force it to run anyway",
        forced: "warning (forced)",
    };
}

impl StabilityError {
    /// What the transfer function predicts, without the fix.
    pub fn message(&self) -> String {
        match self {
            StabilityError::Diverges(p) => format!(
                "{} diverges on this mesh: f(k_max) = {:.4} < −1 at k_max = {:.4}, so the highest frequency flips sign and grows {:.3}× per iteration ({}).",
                p.method, p.f_at_k_max, p.k_max, p.f_at_k_max.abs(), growth_text(p)
            ),
            StabilityError::Inflates(p) => format!(
                "{} inflates the low frequencies by {}× per iteration (peak of f at k = {}, pass band k_PB = {}), {}: the mesh would blow up.",
                p.method,
                crate::params::fixed(p.low_frequency_gain, 6),
                crate::params::fixed(p.k_peak, 4),
                p.k_pass_band.map(|k| crate::params::fixed(k, 4)).unwrap_or_default(),
                growth_text(p)
            ),
            StabilityError::Unproven { prediction: p, lower } => format!(
                "{} cannot be proven stable on this mesh: k_max ∈ [{lower:.6}, {:.6}] (Lanczos), and the line where it stops being stable lies inside that interval (f(k) = −1 at k = {:.6}).",
                p.method, p.k_max, divergence_frequency(p.method)
            ),
        }
    }

    /// The fix, in `knobs`' words.
    pub fn fix(&self, knobs: &Knobs) -> String {
        match self {
            StabilityError::Diverges(p) | StabilityError::Unproven { prediction: p, .. } => {
                or_force(stable_hint(p, knobs), knobs)
            }
            StabilityError::Inflates(p) => or_force(
                format!(
                    "fewer iterations (×{MAX_GROWTH:.0} after {:.0}), or λ and μ with a smaller |λ + μ| (e.g. {} {:.4})",
                    p.iterations_to_grow(MAX_GROWTH),
                    knobs.mu,
                    milder_mu(p),
                ),
                knobs,
            ),
        }
    }

    /// The message and its `fix:` line, as every front end prints them.
    pub fn explain(&self, knobs: &Knobs) -> String {
        format!("{}\n  fix: {}", self.message(), self.fix(knobs))
    }
}

/// `fix`, then `; or` the knob that overrides the check, when there is one (a run already
/// under --force has none left to offer).
fn or_force(fix: String, knobs: &Knobs) -> String {
    if knobs.force.is_empty() {
        fix
    } else {
        format!("{fix}; or {}", knobs.force)
    }
}

/// A run whose most amplified component would grow by more than this is refused
/// (`pbrcl smooth` without `--force`).
pub const MAX_GROWTH: f64 = 1e3;

fn growth_text(p: &Prediction) -> String {
    if p.max_growth.is_finite() {
        format!("×{:.3e} after {} iterations", p.max_growth, p.iterations)
    } else {
        format!("beyond ×1e308 after {} iterations", p.iterations)
    }
}

fn stable_hint(p: &Prediction, k: &Knobs) -> String {
    match p.method {
        Method::Taubin { lambda, mu } => {
            // Largest λ (keeping μ/λ) with f(k_max) ≥ −1, with a 5 % margin; a ratio
            // `smooth` refuses (|μ| ≤ λ: λ = 1e308, μ = −1e308) gets the defaults only.
            let r = mu / lambda;
            if r.is_nan() || r >= -1.0 {
                return format!(
                    "use the defaults {} {} {} {} (Taubin needs 0 < λ < −μ)",
                    k.lambda,
                    num(DEFAULT_LAMBDA),
                    k.mu,
                    num(DEFAULT_MU)
                );
            }
            let lam = bisect_stable(|l| {
                transfer(
                    Method::Taubin {
                        lambda: l,
                        mu: r * l,
                    },
                    p.k_max,
                )
            });
            format!(
                "use λ ≤ {:.3} with the same μ/λ (e.g. {} {:.3} {} {:.3}), or the defaults {} {} {} {}",
                lam,
                k.lambda,
                0.95 * lam,
                k.mu,
                0.95 * lam * r,
                k.lambda,
                num(DEFAULT_LAMBDA),
                k.mu,
                num(DEFAULT_MU)
            )
        }
        Method::Gaussian { .. } => {
            format!("use {} below {:.3} (2 / k_max)", k.lambda, 2.0 / p.k_max)
        }
    }
}

pub(crate) fn milder_mu(p: &Prediction) -> f64 {
    match p.method {
        // |λ + μ| small enough that the peak gain stays below ×MAX_GROWTH over N iterations:
        // f(k*) − 1 = (λ+μ)²/(4λ|μ|) ≈ (λ+μ)²/(4λ²) < ln(MAX_GROWTH)/N.
        Method::Taubin { lambda, .. } => {
            let d = 2.0 * lambda * (MAX_GROWTH.ln() / p.iterations.max(1) as f64).sqrt();
            -(lambda + 0.9 * d)
        }
        Method::Gaussian { lambda } => -lambda,
    }
}

fn bisect_stable(f: impl Fn(f64) -> f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 10.0);
    for _ in 0..100 {
        let m = 0.5 * (lo + hi);
        if f(m) >= -1.0 {
            lo = m;
        } else {
            hi = m;
        }
    }
    lo
}

/// Refuses a method that diverges on a mesh with top frequency `k_max` (f(k_max) < −1), or
/// whose pass band covers the whole spectrum (f(k_max) > 1: the noise itself grows every
/// iteration, e.g. λ = 0.1, μ = −0.34). The viewer calls this: it runs open-ended, so the
/// slow inflation of the low band is not refused here (`check_run` bounds it for N).
pub fn check(method: Method, k_max: f64) -> Result<Prediction, StabilityError> {
    let p = predict(method, k_max, 1);
    if p.diverges {
        Err(StabilityError::Diverges(p))
    } else if p.f_at_k_max > 1.0 {
        Err(StabilityError::Inflates(p))
    } else {
        Ok(p)
    }
}

/// As `check`, for a run of `iterations`: also refuses runaway low-frequency inflation
/// (growth beyond `MAX_GROWTH`).
pub fn check_run(
    method: Method,
    k_max: f64,
    iterations: usize,
) -> Result<Prediction, StabilityError> {
    let p = predict(method, k_max, iterations);
    if p.diverges {
        Err(StabilityError::Diverges(p))
    } else if p.low_frequency_growth.is_nan() || p.low_frequency_growth > MAX_GROWTH {
        Err(StabilityError::Inflates(p))
    } else {
        Ok(p)
    }
}

/// The frequency above which f(k) < −1: 2/λ (Gaussian), the positive root of
/// λμk² − (λ+μ)k + 2 = 0 (Taubin, λμ < 0); ∞ if none.
pub fn divergence_frequency(method: Method) -> f64 {
    match method {
        Method::Gaussian { lambda } if lambda > 0.0 => 2.0 / lambda,
        Method::Taubin { lambda, mu } if lambda * mu < 0.0 => {
            let root = |l: f64, m: f64| {
                let (p, s) = (l * m, l + m);
                (s - (s * s - 8.0 * p).sqrt()) / (2.0 * p)
            };
            let k = root(lambda, mu);
            if k.is_finite() {
                return k;
            }
            // λμ overflowed (λ = 1e308, μ = −1e308): the root of the pair scaled to
            // max(|λ|, |μ|) = 1, scaled back.
            let m = lambda.abs().max(mu.abs());
            root(lambda / m, mu / m) / m
        }
        _ => f64::INFINITY,
    }
}
