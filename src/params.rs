//! What a smoothing run is asked to do, validated once at the edge (CLI, scene, viewer).

use std::fmt;

/// Laplacian weights w_ij of eq. 2.1.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Default,
    clap::ValueEnum,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Weights {
    /// w_ij = 1/|N(i)|, the thesis' choice (Taubin 1995).
    #[default]
    Uniform,
    /// w_ij ∝ 1/|p_j − p_i| (Fujiwara), Open3D's choice; recomputed at every sub-step.
    Distance,
}

/// How face normals are combined into a vertex normal.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Default,
    clap::ValueEnum,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum NormalWeighting {
    /// Σ (b−a)×(c−a): each face weighted by twice its area (the default; cheapest).
    #[default]
    Area,
    /// Σ of unit face normals.
    Uniform,
    /// Σ of unit face normals times the corner angle (Thürmer & Wüthrich).
    Angle,
}

/// The smoothing method: Taubin's λ|μ (eq. 2.3–2.4) or plain Gaussian/Laplacian steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// One iteration = a λ step then a μ step, 0 < λ < −μ.
    Taubin { lambda: f64, mu: f64 },
    /// One iteration = one λ step (shrinks: eq. 2.2).
    Gaussian { lambda: f64 },
}

impl Method {
    /// The scale factors of one iteration's sub-steps.
    pub fn sub_steps(&self) -> Vec<f64> {
        match *self {
            Method::Taubin { lambda, mu } => vec![lambda, mu],
            Method::Gaussian { lambda } => vec![lambda],
        }
    }

    /// Checks the thesis' constraints; the message says which value is wrong and what to use.
    pub fn validate(&self) -> Result<(), ParamError> {
        let finite = |name: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(ParamError(format!("{name} = {v} is not a finite number")))
            }
        };
        match *self {
            Method::Taubin { lambda, mu } => {
                finite("λ (--lambda)", lambda)?;
                finite("μ (--mu)", mu)?;
                if lambda <= 0.0 {
                    return Err(ParamError(format!(
                        "λ = {lambda} must be > 0 (Taubin needs 0 < λ < −μ; try --lambda 0.5)"
                    )));
                }
                if mu >= 0.0 {
                    return Err(ParamError(format!(
                        "μ = {mu} must be < 0 (Taubin needs 0 < λ < −μ; try --mu -0.53)"
                    )));
                }
                if -mu <= lambda {
                    return Err(ParamError(format!(
                        "|μ| = {} must exceed λ = {lambda} (Taubin needs 0 < λ < −μ, else it shrinks like Gaussian; try --mu {:.3})",
                        -mu,
                        -(lambda * 1.06)
                    )));
                }
            }
            Method::Gaussian { lambda } => {
                finite("λ (--lambda)", lambda)?;
                if lambda <= 0.0 {
                    return Err(ParamError(format!(
                        "λ = {lambda} must be > 0 (try --lambda 0.5)"
                    )));
                }
            }
        }
        Ok(())
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Method::Taubin { lambda, mu } => write!(f, "taubin (λ={lambda}, μ={mu})"),
            Method::Gaussian { lambda } => write!(f, "gaussian (λ={lambda})"),
        }
    }
}

/// A parameter the user gave that cannot be used.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ParamError(pub String);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn taubin_constraints() {
        assert!(Method::Taubin {
            lambda: 0.5,
            mu: -0.53
        }
        .validate()
        .is_ok());
        assert!(Method::Taubin {
            lambda: 0.0,
            mu: -0.53
        }
        .validate()
        .is_err());
        assert!(Method::Taubin {
            lambda: 0.5,
            mu: 0.1
        }
        .validate()
        .is_err());
        assert!(Method::Taubin {
            lambda: 0.5,
            mu: -0.5
        }
        .validate()
        .is_err());
        assert!(Method::Taubin {
            lambda: f64::NAN,
            mu: -0.53
        }
        .validate()
        .is_err());
        assert!(Method::Gaussian { lambda: -1.0 }.validate().is_err());
    }
}
