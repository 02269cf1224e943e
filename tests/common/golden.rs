//! Golden-image comparison on llvmpipe, shared by tests/render_golden.rs and
//! tests/render_ibl.rs. Pass: |Δ| ≤ 5/255 in every channel on ≥ 99.9 % of pixels (Filament's
//! renderdiff threshold). A failure writes `<name>.actual.png` and `<name>.diff.png` beside the
//! golden. Goldens change only through `make goldens`: it sets `PBRCL_GOLDEN_OUT=DIR`, under
//! which each check also writes its render to `DIR/<name>.png` and still compares and fails
//! as always (no setting makes a check pass); the target then copies DIR into tests/golden.

use std::path::PathBuf;

use pbrcl::engine::Scene;
use pbrcl::platform::GlContext;
use pbrcl::render::PbrPass;

pub const TOLERANCE: u8 = 5;
pub const MIN_FRACTION: f64 = 0.999;

pub fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

/// Fraction of pixels within tolerance, the largest channel difference, and a difference image
/// (×8, so small errors show).
pub fn compare(
    actual: &image::RgbaImage,
    golden: &image::RgbaImage,
) -> (f64, u8, image::RgbaImage) {
    let mut ok = 0usize;
    let mut worst = 0u8;
    let mut diff = image::RgbaImage::new(actual.width(), actual.height());
    for ((a, g), d) in actual.pixels().zip(golden.pixels()).zip(diff.pixels_mut()) {
        let m = (0..3).map(|k| a.0[k].abs_diff(g.0[k])).max().unwrap_or(0);
        worst = worst.max(m);
        if m <= TOLERANCE {
            ok += 1;
        }
        let v = m.saturating_mul(8);
        *d = image::Rgba([
            v,
            if m > TOLERANCE { 0 } else { v },
            if m > TOLERANCE { 0 } else { v },
            255,
        ]);
    }
    (
        ok as f64 / (actual.width() * actual.height()) as f64,
        worst,
        diff,
    )
}

/// Renders the scene `make` builds at `width`×`height` (4× MSAA) and compares it with
/// `tests/golden/<name>.png`.
pub fn check(
    name: &str,
    make: impl FnOnce(&glow::Context) -> anyhow::Result<Scene>,
    width: u32,
    height: u32,
) {
    let ctx = super::gl_context();
    let gl = ctx.gl();
    let pass = PbrPass::new(gl).unwrap();
    let mut scene = make(gl).unwrap();
    let actual = scene.render_to_image(gl, &pass, width, height, 4).unwrap();
    check_image(name, &actual, &ctx.info().renderer);
}

/// Compares `actual` with `tests/golden/<name>.png`; on a miss writes `<name>.actual.png` and
/// `<name>.diff.png` beside it and panics. Under `PBRCL_GOLDEN_OUT=DIR` (`make goldens`) it
/// first writes `actual` to `DIR/<name>.png`, the candidate golden, then checks the same way.
/// `renderer` is only printed.
#[allow(dead_code)] // not every test binary that includes `common` compares images
pub fn check_image(name: &str, actual: &image::RgbaImage, renderer: &str) {
    let dir = golden_dir();
    let golden_path = dir.join(format!("{name}.png"));
    if let Some(out) = std::env::var_os("PBRCL_GOLDEN_OUT") {
        let out = PathBuf::from(out);
        std::fs::create_dir_all(&out).unwrap();
        let candidate = out.join(format!("{name}.png"));
        actual.save(&candidate).unwrap();
        println!("wrote the candidate golden {}", candidate.display());
    }
    let golden = image::open(&golden_path)
        .unwrap_or_else(|e| {
            panic!(
                "{}: {e} (`make goldens` writes it from this machine's render)",
                golden_path.display()
            )
        })
        .to_rgba8();
    assert_eq!(golden.dimensions(), actual.dimensions(), "golden size");
    let (fraction, worst, diff) = compare(actual, &golden);
    println!(
        "{name}: {:.3} % of pixels within {TOLERANCE}/255 (need {:.1} %), largest |Δ| {worst}/255 ({renderer})",
        fraction * 100.0,
        MIN_FRACTION * 100.0,
    );
    if fraction < MIN_FRACTION {
        let a = dir.join(format!("{name}.actual.png"));
        let d = dir.join(format!("{name}.diff.png"));
        actual.save(&a).unwrap();
        diff.save(&d).unwrap();
        panic!(
            "{name}: only {:.3} % of pixels within {TOLERANCE}/255; wrote {} and {}",
            fraction * 100.0,
            a.display(),
            d.display()
        );
    }
}
