//! The Rust mirror of `glsl/tonemap.glsl`: exposure, ACES (Narkowicz's fit), sRGB encoding.

/// Narkowicz 2015 ACES fit, input pre-scaled by 0.6, clamped to [0, 1].
pub fn tonemap_aces(x: f64) -> f64 {
    let x = x * 0.6;
    let (a, b, c, d, e) = (2.51, 0.03, 2.43, 0.59, 0.14);
    ((x * (a * x + b)) / (x * (c * x + d) + e)).clamp(0.0, 1.0)
}

/// IEC 61966-2-1 sRGB encoding.
pub fn linear_to_srgb(c: f64) -> f64 {
    if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// IEC 61966-2-1 sRGB decoding (what the GPU does when it samples an sRGB texture).
pub fn srgb_to_linear(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}
