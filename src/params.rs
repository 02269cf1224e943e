//! What a smoothing run is asked to do, validated once at the edge (CLI, scene, viewer).

use std::fmt;

/// Laplacian weights w_ij of eq. 2.1.
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Weights {
    /// w_ij = 1/|N(i)|, the thesis' choice (Taubin 1995).
    #[default]
    Uniform,
    /// w_ij ∝ 1/|p_j − p_i| (Fujiwara), Open3D's choice; recomputed at every sub-step.
    Distance,
}

/// How face normals are combined into a vertex normal.
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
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

impl NormalWeighting {
    /// The kernels' code for it (`PBRCL_WEIGHT_*`, passed to every build as a `-D` define
    /// from `compute::program::DEFINES`).
    pub const fn code(self) -> u32 {
        match self {
            NormalWeighting::Area => 0,
            NormalWeighting::Uniform => 1,
            NormalWeighting::Angle => 2,
        }
    }
}

/// Floating-point width of the device state.
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    #[default]
    F32,
    F64,
}

impl Precision {
    /// Bytes of one `real4`.
    pub fn real4_bytes(self) -> usize {
        match self {
            Precision::F32 => 16,
            Precision::F64 => 32,
        }
    }
}

/// The device layout a smoothing run uses (docs/RESULTS.md §2–3 chose the default).
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Layout {
    /// The thesis' layout: the 1-ring CSR in the file's vertex order, two-pass normals (face,
    /// then vertex). The only layout that can pin boundaries.
    Csr,
    /// The default everywhere: the 1-ring in fan order, vertices in reverse Cuthill–McKee
    /// order, one fused normals pass; 2.5–3× faster a frame on meshes beyond the caches, 44
    /// instead of 128 device bytes a vertex, the same error against the float64 reference
    /// (docs/RESULTS.md §3). Output keeps the input's order (live, the GL buffers are
    /// renumbered in RCM order instead). Cannot pin boundaries: pinned jobs run csr.
    #[default]
    Ring,
}

/// An explicit ring layout with pinned boundaries: one fan-ordered ring serves the
/// Laplacian and the normals, so its rows cannot be emptied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the ring layout cannot pin boundaries (one fan-ordered ring serves the Laplacian and the normals)")]
pub struct RingCannotPin;

impl Layout {
    /// The layout that runs when `requested` is asked for (`None`: the default) with
    /// `pin_boundary`: pinning needs [`Layout::Csr`], so an explicit ring is refused and the
    /// default falls back to it.
    pub fn resolve(requested: Option<Layout>, pin_boundary: bool) -> Result<Layout, RingCannotPin> {
        match (requested, pin_boundary) {
            (Some(Layout::Ring), true) => Err(RingCannotPin),
            (Some(layout), _) => Ok(layout),
            (None, true) => Ok(Layout::Csr),
            (None, false) => Ok(Layout::default()),
        }
    }
}

/// What smoothing computes, wherever it runs (`pbrcl smooth`, the live component, the
/// viewer, the benchmarks): declared once, defaults here. A run adds its iterations
/// (`smoothing::SmoothJob`); the live component adds iterations per frame and `enabled`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SmoothingParams {
    /// Taubin λ|μ or Gaussian λ (not serialised: the caller reports it as text).
    #[serde(skip)]
    pub method: Method,
    pub weights: Weights,
    pub normal_weighting: NormalWeighting,
    pub precision: Precision,
    /// The layout asked for; pinning runs [`Layout::Csr`] (see [`SmoothingParams::device_layout`]).
    pub layout: Layout,
    /// Keep open-boundary vertices in place.
    pub pin_boundary: bool,
}

impl SmoothingParams {
    /// The defaults: Taubin λ 0.5, μ −0.53, uniform weights, area-weighted normals, float32,
    /// the ring layout, nothing pinned.
    pub const DEFAULT: SmoothingParams = SmoothingParams {
        method: Method::DEFAULT,
        weights: Weights::Uniform,
        normal_weighting: NormalWeighting::Area,
        precision: Precision::F32,
        layout: Layout::Ring,
        pin_boundary: false,
    };

    /// The layout a device run uses: `layout`, or csr when pinning (the ring cannot pin).
    pub fn device_layout(&self) -> Layout {
        if self.pin_boundary {
            Layout::Csr
        } else {
            self.layout
        }
    }
}

impl Default for SmoothingParams {
    fn default() -> Self {
        SmoothingParams::DEFAULT
    }
}

/// The names commands, records and logs use (the serde names): `uniform`, `area`, `f32`,
/// `ring`, …
macro_rules! display_as {
    ($ty:ty { $($variant:ident => $name:literal),+ $(,)? }) => {
        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(match self {
                    $(<$ty>::$variant => $name),+
                })
            }
        }
    };
}

display_as!(Weights { Uniform => "uniform", Distance => "distance" });
display_as!(NormalWeighting { Area => "area", Uniform => "uniform", Angle => "angle" });
display_as!(Precision { F32 => "f32", F64 => "f64" });
display_as!(Layout { Csr => "csr", Ring => "ring" });

/// Taubin's λ, the default everywhere (the thesis' value).
pub const DEFAULT_LAMBDA: f64 = 0.5;
/// Taubin's μ, the default everywhere: k_PB = 1/λ + 1/μ ≈ 0.113, f(k*) = 1.00085.
pub const DEFAULT_MU: f64 = -0.53;

/// Which method, without its numbers: what `--method` and the viewer's T/G keys choose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum MethodKind {
    Taubin,
    Gaussian,
}

impl MethodKind {
    /// The method of this kind with `lambda` (and `mu`, which only Taubin takes).
    pub fn with(self, lambda: f64, mu: f64) -> Method {
        match self {
            MethodKind::Taubin => Method::Taubin { lambda, mu },
            MethodKind::Gaussian => Method::Gaussian { lambda },
        }
    }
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
    /// Taubin with [`DEFAULT_LAMBDA`] and [`DEFAULT_MU`]: what every command runs by default.
    pub const DEFAULT: Method = Method::Taubin {
        lambda: DEFAULT_LAMBDA,
        mu: DEFAULT_MU,
    };

    /// The scale factors of one iteration's sub-steps.
    pub fn sub_steps(&self) -> Vec<f64> {
        match *self {
            Method::Taubin { lambda, mu } => vec![lambda, mu],
            Method::Gaussian { lambda } => vec![lambda],
        }
    }

    /// Checks the thesis' constraints; the error says which value is wrong, and
    /// [`ParamError::suggestion`] a value that would do.
    pub fn validate(&self) -> Result<(), ParamError> {
        let finite = |param: Param, value: f64| {
            if value.is_finite() {
                Ok(())
            } else {
                Err(ParamError::NotFinite { param, value })
            }
        };
        match *self {
            Method::Taubin { lambda, mu } => {
                finite(Param::Lambda, lambda)?;
                finite(Param::Mu, mu)?;
                if lambda <= 0.0 {
                    return Err(ParamError::LambdaNotPositive {
                        lambda,
                        taubin: true,
                    });
                }
                if mu >= 0.0 {
                    return Err(ParamError::MuNotNegative { mu });
                }
                if -mu <= lambda {
                    return Err(ParamError::MuNotBeyondLambda { lambda, mu });
                }
            }
            Method::Gaussian { lambda } => {
                finite(Param::Lambda, lambda)?;
                if lambda <= 0.0 {
                    return Err(ParamError::LambdaNotPositive {
                        lambda,
                        taubin: false,
                    });
                }
            }
        }
        Ok(())
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Method::Taubin { lambda, mu } => {
                write!(f, "taubin (λ={}, μ={})", num(*lambda), num(*mu))
            }
            Method::Gaussian { lambda } => write!(f, "gaussian (λ={})", num(*lambda)),
        }
    }
}

/// A number as a user reads it in a message: Rust's shortest round-trip form where that is
/// short, scientific notation where the magnitude is extreme (`1e300`, not 301 digits).
pub fn num(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-4..1e9).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// `v` with `digits` decimals when that reads well (|v| in 1e-4 … 1e9, or 0), else in
/// scientific notation with as many: k_PB at λ = 1e-300 is `2.0000e300`, not 300 digits.
pub fn fixed(v: f64, digits: usize) -> String {
    let a = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-4..1e9).contains(&a) {
        format!("{v:.digits$}")
    } else {
        format!("{v:.digits$e}")
    }
}

/// `s` with control characters escaped (`\n`, `\u{1b}`, …), for names from files and
/// paths put into messages: a terminal escape or a newline in a name is shown, not obeyed.
pub fn printable(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

/// `s` as a terminal may show it: control characters escaped (an escape sequence in a
/// file name prints as `\u{1b}[31m`, not as red), except the line breaks and tabs of a
/// message's own layout. For whole messages (`error: …`); a name alone takes [`printable`].
pub fn terminal_safe(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_control() && c != '\n' && c != '\t' {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

/// `s` with each line cut to `max` characters (`… (N more)`) and control characters
/// escaped: a message quoting a file's line stays readable whatever the line holds.
pub fn cut_lines(s: &str, max: usize) -> String {
    s.lines()
        .map(|l| {
            let n = l.chars().count();
            let head: String = l.chars().take(max).collect();
            if n > max {
                format!("{} … ({} more characters)", printable(&head), n - max)
            } else {
                printable(&head)
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// `v` rounded to three significant digits and printed by [`num`], if the rounded value is
/// still beyond `limit` in magnitude (so a suggested fix is itself valid); else `None`.
pub fn suggest_beyond(v: f64, limit: f64) -> Option<String> {
    let rounded: f64 = format!("{v:.2e}").parse().ok()?;
    (rounded.is_finite() && rounded.abs() > limit.abs()).then(|| num(rounded))
}

/// Which smoothing scale a message is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Param {
    Lambda,
    Mu,
}

impl Param {
    /// λ or μ, as messages write it.
    pub fn symbol(self) -> &'static str {
        match self {
            Param::Lambda => "λ",
            Param::Mu => "μ",
        }
    }
}

/// A λ/μ that cannot be used, with the values (the command line adds how to pass better ones).
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("{} = {} is not a finite number", .param.symbol(), num(*.value))]
    NotFinite { param: Param, value: f64 },
    #[error("λ = {} must be > 0{}", num(*.lambda), if *.taubin { " (Taubin needs 0 < λ < −μ)" } else { "" })]
    LambdaNotPositive { lambda: f64, taubin: bool },
    #[error("μ = {} must be < 0 (Taubin needs 0 < λ < −μ)", num(*.mu))]
    MuNotNegative { mu: f64 },
    #[error("|μ| = {} must exceed λ = {} (Taubin needs 0 < λ < −μ, else it shrinks like Gaussian)", num(-*.mu), num(*.lambda))]
    MuNotBeyondLambda { lambda: f64, mu: f64 },
}

impl ParamError {
    /// A value to try instead (printed by [`num`], itself valid), or `None`: the defaults.
    pub fn suggestion(&self) -> Option<(Param, String)> {
        match *self {
            ParamError::NotFinite { .. } => None,
            ParamError::LambdaNotPositive { .. } => Some((Param::Lambda, num(DEFAULT_LAMBDA))),
            ParamError::MuNotNegative { .. } => Some((Param::Mu, num(DEFAULT_MU))),
            ParamError::MuNotBeyondLambda { lambda, .. } => {
                suggest_beyond(-(lambda * 1.06), lambda).map(|m| (Param::Mu, m))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn taubin_constraints() {
        let cases = [
            (0.5, -0.53, true),
            (0.0, -0.53, false),
            (0.5, 0.1, false),
            (0.5, -0.5, false),
            (f64::NAN, -0.53, false),
        ];
        for (lambda, mu, ok) in cases {
            let valid = Method::Taubin { lambda, mu }.validate().is_ok();
            assert_eq!(valid, ok, "λ {lambda}, μ {mu}");
        }
        assert!(Method::Gaussian { lambda: -1.0 }.validate().is_err());
    }

    #[test]
    fn extreme_numbers_print_in_scientific_notation() {
        assert_eq!(num(1e300), "1e300");
        assert_eq!(num(-1.5e-300), "-1.5e-300");
        assert_eq!(num(0.53), "0.53");
        assert_eq!(num(0.0), "0");
        let tiny = Method::Taubin {
            lambda: 1e-300,
            mu: -1e-301,
        }
        .validate()
        .unwrap_err();
        let e = tiny.to_string();
        assert!(e.len() < 200, "{e}");
        let suggested = tiny.suggestion();
        assert_eq!(suggested, Some((Param::Mu, "-1.06e-300".to_string())));
        let e = Method::Taubin {
            lambda: 1e300,
            mu: -1.0,
        }
        .validate()
        .unwrap_err()
        .to_string();
        assert!(e.contains("λ = 1e300") && e.len() < 200, "{e}");
    }

    #[test]
    fn a_suggested_mu_is_itself_valid() {
        // Fixed-point "{:.3}" once suggested --mu -0.001 for λ = 0.001 (|μ| = λ: refused).
        for lambda in [1e-3, 0.01, 0.5, 0.9, 7.0, 1e-12, 1e12] {
            let m = suggest_beyond(-(lambda * 1.06), lambda).unwrap();
            let mu: f64 = m.parse().unwrap();
            assert!(
                Method::Taubin { lambda, mu }.validate().is_ok(),
                "λ {lambda}: suggested {m}"
            );
        }
    }
}
