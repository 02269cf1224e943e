//! Golden images on llvmpipe: the default scene and the material grid against the PNGs in
//! tests/golden/. Pass: |Δ| ≤ 5/255 in every channel on ≥ 99.9 % of pixels (Filament's
//! renderdiff threshold); the comparison lives in tests/common/golden.rs. A failure writes
//! `<name>.actual.png` and `<name>.diff.png` beside the golden. `PBRCL_UPDATE_GOLDEN=1`
//! rewrites the goldens instead.

mod common;

use common::golden::{check, compare, MIN_FRACTION};
use pbrcl::engine::scene_file;

#[test]
fn default_scene_matches_its_golden() {
    check("default_scene", scene_file::default_scene, 320, 240);
}

#[test]
fn material_grid_matches_its_golden() {
    check("material_grid", scene_file::material_grid, 256, 256);
}

#[test]
fn the_comparison_fails_on_a_changed_image() {
    let golden = image::RgbaImage::from_pixel(100, 100, image::Rgba([100, 100, 100, 255]));
    let mut changed = golden.clone();
    for x in 0..20 {
        changed.put_pixel(x, 0, image::Rgba([110, 100, 100, 255]));
    }
    let (f, worst, _) = compare(&changed, &golden);
    assert_eq!(worst, 10);
    assert!(
        f < MIN_FRACTION,
        "20 of 10,000 pixels off by 10 must fail: {f}"
    );
    let (f, _, _) = compare(&golden, &golden);
    assert_eq!(f, 1.0);
}
