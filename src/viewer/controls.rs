//! The smoothing parameters the keys change, kept valid: a step that would break
//! 0 < λ < −μ, or that the transfer function predicts to diverge on this mesh
//! (`stability::check`), is refused with the reason instead of reaching the kernels.

use crate::params::{Method, ParamError};
use crate::stability::{self, StabilityError};

/// Why a key's change was refused; the viewer shows it in the title bar.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// The change breaks 0 < λ < −μ (or another rule of the method).
    #[error(transparent)]
    Invalid(#[from] ParamError),
    /// The transfer function predicts the change to diverge on this mesh.
    #[error(transparent)]
    Unstable(#[from] StabilityError),
    #[error("μ only applies to Taubin (press T)")]
    MuIsTaubinOnly,
}

/// Which method the keys selected; λ and μ are kept for both so T/G round-trips.
pub use crate::params::MethodKind;

/// λ and μ change by this much per key press.
pub const STEP: f64 = 0.01;
/// Iterations per frame stay within 1 ..= this.
pub const MAX_ITERATIONS_PER_FRAME: usize = 1024;

/// What the viewer runs each frame while smoothing is on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmoothingControls {
    pub running: bool,
    pub kind: MethodKind,
    pub lambda: f64,
    pub mu: f64,
    pub iterations_per_frame: usize,
    /// The mesh's top Laplacian frequency once known (uniform weights): λ/μ predicted to
    /// diverge on it are refused.
    pub k_max: Option<f64>,
    /// Warn instead of refusing a predicted divergence.
    pub force: bool,
    /// How refusals name the knobs (the command line passes its flags).
    pub knobs: stability::Knobs,
}

impl SmoothingControls {
    /// Starts from the command line's values (λ and μ both kept, whichever method is on).
    pub fn new(
        kind: MethodKind,
        lambda: f64,
        mu: f64,
        iterations_per_frame: usize,
        running: bool,
    ) -> SmoothingControls {
        SmoothingControls {
            running,
            kind,
            lambda,
            mu,
            iterations_per_frame: iterations_per_frame.clamp(1, MAX_ITERATIONS_PER_FRAME),
            k_max: None,
            force: false,
            knobs: stability::Knobs::PLAIN,
        }
    }

    /// The current method against the mesh's k_max: `Err` with the prediction when it
    /// diverges (or amplifies every frequency), `Ok(None)` when k_max is unknown.
    pub fn stability(&self) -> Result<Option<stability::Prediction>, StabilityError> {
        match self.k_max {
            Some(k) => stability::check(self.method(), k).map(Some),
            None => Ok(None),
        }
    }

    pub fn method(&self) -> Method {
        self.kind.with(self.lambda, self.mu)
    }

    /// Switches method; Taubin refuses if the current λ, μ don't satisfy 0 < λ < −μ.
    pub fn set_kind(&mut self, kind: MethodKind) -> Result<(), ControlError> {
        self.try_change(|c| c.kind = kind)
    }

    /// Moves λ by `steps` × [`STEP`].
    pub fn step_lambda(&mut self, steps: i32) -> Result<(), ControlError> {
        self.try_change(|c| c.lambda = round(c.lambda + steps as f64 * STEP))
    }

    /// Moves μ by `steps` × [`STEP`] (negative steps make it more negative); Taubin only.
    pub fn step_mu(&mut self, steps: i32) -> Result<(), ControlError> {
        if self.kind == MethodKind::Gaussian {
            return Err(ControlError::MuIsTaubinOnly);
        }
        self.try_change(|c| c.mu = round(c.mu + steps as f64 * STEP))
    }

    /// Doubles (`more`) or halves the iterations per frame, within 1 ..= 1024.
    pub fn step_iterations(&mut self, more: bool) {
        self.iterations_per_frame = if more {
            self.iterations_per_frame.saturating_mul(2)
        } else {
            self.iterations_per_frame / 2
        }
        .clamp(1, MAX_ITERATIONS_PER_FRAME);
    }

    /// Applies `f` to a copy and keeps it only if the method it gives is valid.
    fn try_change(&mut self, f: impl FnOnce(&mut SmoothingControls)) -> Result<(), ControlError> {
        let mut next = *self;
        f(&mut next);
        next.method().validate()?;
        if let Err(e) = next.stability() {
            if !next.force {
                return Err(e.into());
            }
            log::warn!("{}: {}", next.knobs.forced, e.explain(&next.knobs));
        }
        *self = next;
        Ok(())
    }

    /// One line for the title bar.
    pub fn describe(&self) -> String {
        let state = if self.running { "on" } else { "off" };
        match self.kind {
            MethodKind::Taubin => format!(
                "Taubin λ={:.2} μ={:.2} ×{}/frame {state}",
                self.lambda, self.mu, self.iterations_per_frame
            ),
            MethodKind::Gaussian => format!(
                "Gaussian λ={:.2} ×{}/frame {state}",
                self.lambda, self.iterations_per_frame
            ),
        }
    }
}

/// Keeps key-stepped values on the 0.01 grid (no 0.49999999 after fifty presses).
fn round(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

#[cfg(test)]
mod tests {
    use super::*;

    fn controls() -> SmoothingControls {
        SmoothingControls::new(
            MethodKind::Taubin,
            crate::params::DEFAULT_LAMBDA,
            crate::params::DEFAULT_MU,
            1,
            false,
        )
    }

    #[test]
    fn steps_that_break_taubin_are_refused() {
        let mut c = controls();
        assert!(c.step_lambda(2).is_ok());
        assert_eq!(c.lambda, 0.52);
        let err = c.step_lambda(1).unwrap_err();
        assert!(matches!(err, ControlError::Invalid(_)), "{err:?}");
        assert!(err.to_string().contains("must exceed"), "{err}");
        assert_eq!(c.lambda, 0.52);
        assert!(c.step_mu(-3).is_ok());
        assert_eq!(c.mu, -0.56);
        for _ in 0..200 {
            let _ = c.step_lambda(-1);
        }
        assert!(c.lambda > 0.0);
    }

    #[test]
    fn gaussian_ignores_mu_and_taubin_checks_it_on_switching_back() {
        let mut c = controls();
        c.set_kind(MethodKind::Gaussian).unwrap();
        assert!(matches!(c.method(), Method::Gaussian { lambda } if lambda == 0.5));
        assert!(matches!(c.step_mu(-1), Err(ControlError::MuIsTaubinOnly)));
        c.step_lambda(20).unwrap();
        assert!(c.set_kind(MethodKind::Taubin).is_err());
        assert_eq!(c.kind, MethodKind::Gaussian);
        c.step_lambda(-20).unwrap();
        c.set_kind(MethodKind::Taubin).unwrap();
    }

    #[test]
    fn steps_predicted_to_diverge_on_the_mesh_are_refused_unless_forced() {
        // k_max = 2 (a bipartite-like top frequency): λ = 0.99, μ = −1.0 gives
        // f(2) = (1 − 1.98)(1 + 2) = −2.94 < −1, so it diverges; λ = 0.5, μ = −0.53 does not.
        let mut c = controls();
        c.k_max = Some(2.0);
        assert!(c.stability().unwrap().is_some());
        c.step_mu(-47).unwrap(); // μ = −1.0: f(2) = 0 · 3 = 0, still stable
        let err = c.step_lambda(49).unwrap_err(); // λ = 0.99 would diverge
        assert!(
            matches!(err, ControlError::Unstable(StabilityError::Diverges(_))),
            "{err:?}"
        );
        assert!(err.to_string().contains("diverges"), "{err}");
        assert_eq!(c.lambda, 0.5);
        c.force = true;
        c.step_lambda(49).unwrap();
        assert_eq!(c.lambda, 0.99);
        assert!(c.stability().is_err());
        // Unknown k_max (distance weights): only 0 < λ < −μ is checked.
        let mut d = controls();
        d.k_max = None;
        assert_eq!(d.stability(), Ok(None));
    }

    #[test]
    fn iterations_double_and_halve_within_bounds() {
        let mut c = controls();
        c.step_iterations(false);
        assert_eq!(c.iterations_per_frame, 1);
        for _ in 0..20 {
            c.step_iterations(true);
        }
        assert_eq!(c.iterations_per_frame, MAX_ITERATIONS_PER_FRAME);
        c.step_iterations(false);
        assert_eq!(c.iterations_per_frame, 512);
    }
}
