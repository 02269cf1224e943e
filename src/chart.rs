//! Charts (PNG + SVG) with plotters, drawing text with an embedded font so that no system
//! fonts are needed (DejaVu Sans, `assets/fonts/`, its licence beside it).

use std::sync::Once;

/// The family name every chart uses.
pub const FONT: &str = "sans-serif";

/// Registers the embedded font with plotters once per process; call before drawing text.
pub fn init_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        const DEJAVU: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
        // Other styles fall back to Normal. The font is embedded and known-good.
        if plotters::style::register_font(FONT, plotters::style::FontStyle::Normal, DEJAVU).is_err()
        {
            log::error!("embedded chart font could not be registered");
        }
    });
}
