//! The scalar field of user kernels on screen: the range a mesh's field is shown over
//! ([`FieldDisplay`], set by the compute side each frame, read by the PBR pass), and the
//! legend (viridis bar, its ends, a title) drawn into screenshots and PNGs on the CPU, so
//! every image that shows a field says what its colours mean. The embedded font it draws with
//! is registered here ([`init_fonts`]), for the charts too.

use std::cell::Cell;
use std::rc::Rc;
use std::sync::Once;

/// The family name every plotters text uses (the legend's here, the charts' in `chart`).
pub const FONT: &str = "sans-serif";

/// Registers the embedded font (DejaVu Sans, `assets/fonts/`, its licence beside it) with
/// plotters once per process, so no system fonts are needed; call before drawing text.
pub fn init_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        const DEJAVU: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        // Other styles fall back to Normal. The font is embedded and known-good.
        if plotters::style::register_font(FONT, plotters::style::FontStyle::Normal, DEJAVU).is_err()
        {
            log::error!("embedded chart font could not be registered");
        }
    });
}

/// How a mesh's field (normals.w) is coloured: viridis from `lo` to `hi`.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldDisplay {
    pub lo: f32,
    pub hi: f32,
    /// What the field is (the kernel's name), for the legend.
    pub label: String,
}

/// Shared between a mesh (the renderer reads it) and its compute component (which sets it).
pub type FieldSlot = Rc<Cell<Option<FieldDisplay>>>;

/// Reads a slot without taking it.
pub fn peek(slot: &FieldSlot) -> Option<FieldDisplay> {
    let v = slot.take();
    slot.set(v.clone());
    v
}

/// Viridis as sRGB in [0, 1]: the polynomial glsl/colormap.glsl uses.
pub fn viridis_srgb(t: f64) -> [f64; 3] {
    const C: [[f64; 3]; 7] = [
        [0.2777273272234177, 0.005407344544966578, 0.3340998053353061],
        [0.1050930431085774, 1.404613529898575, 1.384590162594685],
        [-0.3308618287255563, 0.214847559468213, 0.09509516302823659],
        [-4.634230498983486, -5.799100973351585, -19.33244095627987],
        [6.228269936347081, 14.17993336680509, 56.69055260068105],
        [4.776384997670288, -13.74514537774601, -65.35303263337234],
        [-5.435455855934631, 4.645852612178535, 26.3124352495832],
    ];
    let t = t.clamp(0.0, 1.0);
    let mut out = [0.0; 3];
    for (c, o) in out.iter_mut().enumerate() {
        let mut v = C[6][c];
        for k in (0..6).rev() {
            v = C[k][c] + t * v;
        }
        *o = v.clamp(0.0, 1.0);
    }
    out
}

/// A number for the legend: short, and exact enough to read the ends.
fn label(x: f32) -> String {
    let a = x.abs();
    if x == 0.0 {
        "0".into()
    } else if !(1e-3..1e4).contains(&a) {
        format!("{x:.2e}")
    } else {
        format!("{:.4}", x)
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    }
}

/// Draws one legend per field, stacked up from the bottom-left corner of `img` (the first
/// lowest): see [`draw`].
pub fn draw_all(img: &mut image::RgbaImage, fields: &[FieldDisplay]) {
    for (k, d) in fields.iter().enumerate() {
        draw_at(img, d, k as u32);
    }
}

/// Draws the legend into the bottom-left corner of `img`: a viridis bar from `d.lo` to
/// `d.hi` with both ends and the label. Scales with the image height; skipped on images
/// too small to hold it.
pub fn draw(img: &mut image::RgbaImage, d: &FieldDisplay) {
    draw_at(img, d, 0);
}

/// [`draw`] in slot `slot` (0: the bottom one, each next one a panel higher).
fn draw_at(img: &mut image::RgbaImage, d: &FieldDisplay, slot: u32) {
    use plotters::prelude::*;
    let (w, h) = img.dimensions();
    let scale = (h as f64 / 540.0).clamp(0.5, 4.0);
    let pw = ((300.0 * scale) as u32).min(w);
    let ph = (64.0 * scale) as u32;
    let rise = slot * (ph + 4);
    if pw < 120 || ph < 32 || ph + 8 + rise > h {
        return;
    }
    let mut panel = vec![0u8; (pw * ph * 3) as usize];
    init_fonts();
    {
        let root = BitMapBackend::with_buffer(&mut panel, (pw, ph)).into_drawing_area();
        let _ = root.fill(&RGBColor(24, 24, 28));
        let pad = (8.0 * scale) as i32;
        let bar_top = (26.0 * scale) as i32;
        let bar_h = (14.0 * scale) as i32;
        let bar_w = pw as i32 - 2 * pad;
        for x in 0..bar_w {
            let c = viridis_srgb(x as f64 / (bar_w - 1).max(1) as f64);
            let rgb = RGBColor(
                (c[0] * 255.0).round() as u8,
                (c[1] * 255.0).round() as u8,
                (c[2] * 255.0).round() as u8,
            );
            let _ = root.draw(&Rectangle::new(
                [(pad + x, bar_top), (pad + x + 1, bar_top + bar_h)],
                rgb.filled(),
            ));
        }
        let size = (13.0 * scale).round();
        let font = (FONT, size).into_font().color(&WHITE);
        let _ = root.draw(&Text::new(
            d.label.clone(),
            (pad, (6.0 * scale) as i32),
            font.clone(),
        ));
        let y = bar_top + bar_h + (3.0 * scale) as i32;
        let _ = root.draw(&Text::new(label(d.lo), (pad, y), font.clone()));
        let hi = label(d.hi);
        let right = font.pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Right,
            plotters::style::text_anchor::VPos::Top,
        ));
        let _ = root.draw(&Text::new(hi, (pad + bar_w, y), right));
        let _ = root.present();
    }
    let (x0, y0) = (8u32.min(w - pw), h - ph - 8 - rise);
    for y in 0..ph {
        for x in 0..pw {
            let i = ((y * pw + x) * 3) as usize;
            img.put_pixel(
                x0 + x,
                y0 + y,
                image::Rgba([panel[i], panel[i + 1], panel[i + 2], 255]),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_ends_and_middle() {
        // matplotlib's table: #440154 at 0, #21918c at 0.5, #fde725 at 1.
        let near = |a: [f64; 3], b: [u8; 3]| {
            a.iter()
                .zip(b)
                .all(|(x, y)| (x * 255.0 - y as f64).abs() <= 5.0)
        };
        assert!(
            near(viridis_srgb(0.0), [0x44, 0x01, 0x54]),
            "{:?}",
            viridis_srgb(0.0)
        );
        assert!(
            near(viridis_srgb(0.5), [0x21, 0x91, 0x8c]),
            "{:?}",
            viridis_srgb(0.5)
        );
        assert!(
            near(viridis_srgb(1.0), [0xfd, 0xe7, 0x25]),
            "{:?}",
            viridis_srgb(1.0)
        );
    }

    #[test]
    fn the_shader_uses_the_same_coefficients() {
        let g = include_str!("../../glsl/colormap.glsl");
        for c in [
            "0.2777273272234177",
            "26.3124352495832",
            "-65.35303263337234",
        ] {
            assert!(g.contains(c), "colormap.glsl lacks {c}");
        }
    }

    #[test]
    fn the_legend_marks_the_corner_only() {
        let mut img = image::RgbaImage::from_pixel(640, 360, image::Rgba([255, 0, 0, 255]));
        draw(
            &mut img,
            &FieldDisplay {
                lo: 0.0,
                hi: 2.5,
                label: "mean_curvature".into(),
            },
        );
        assert_eq!(img.get_pixel(639, 0), &image::Rgba([255, 0, 0, 255]));
        // Inside the bar: a viridis colour, not the background.
        let p = img.get_pixel(20, 360 - 8 - 64 / 2 - 6);
        assert_ne!(p, &image::Rgba([255, 0, 0, 255]));
        assert_eq!(label(2.5), "2.5");
        assert_eq!(label(1.0e-5), "1.00e-5");
    }
}
