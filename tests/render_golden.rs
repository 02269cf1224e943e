//! Golden images on llvmpipe: the default scene and the material grid against the PNGs in
//! tests/golden/. Pass: |Δ| ≤ 5/255 in every channel on ≥ 99.9 % of pixels (Filament's
//! renderdiff threshold); the comparison lives in tests/common/golden.rs. A failure writes
//! `<name>.actual.png` and `<name>.diff.png` beside the golden; `make goldens` is the only
//! way the goldens change.

mod common;

use pbrcl::platform::GlContext;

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

/// The ring layout renumbers a GpuMesh's welded vertices in RCM order: the same triangles over
/// the same vertex values in other slots must give the very same image.
#[test]
fn renumbering_the_welded_vertices_leaves_the_image_unchanged() {
    use pbrcl::mesh::reorder::{self, Order};
    use pbrcl::mesh::Topology;
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let pass = pbrcl::render::PbrPass::new(gl).unwrap();
    let mut plain = scene_file::default_scene(gl).unwrap();
    let before = plain.render_to_image(gl, &pass, 320, 240, 4).unwrap();
    let mut scene = scene_file::default_scene(gl).unwrap();
    let gpu = common::first_mesh(&mut scene.root).expect("the default scene draws a mesh");
    // The same permutation the ring layout would take, from the bunny as loaded.
    let bunny = common::load_asset("bunny.obj");
    assert_eq!(bunny.positions.len(), gpu.welded_count);
    let topo = Topology::build(bunny.positions.len(), &bunny.triangles);
    let perm = reorder::permutation(Order::Rcm, &bunny.positions, &topo);
    let moved = (0..perm.len())
        .filter(|&k| perm.new_to_old[k] as usize != k)
        .count();
    assert!(moved > perm.len() / 2, "RCM moved only {moved} vertices");
    gpu.renumber_welded(gl, &perm).unwrap();
    assert_eq!(gpu.uploaded_vertex(0), perm.new_to_old[0] as usize);
    let after = scene.render_to_image(gl, &pass, 320, 240, 4).unwrap();
    let differing = before
        .pixels()
        .zip(after.pixels())
        .filter(|(a, b)| a != b)
        .count();
    println!(
        "renumbered {moved} of {} welded vertices: {differing} pixels differ",
        perm.len()
    );
    assert_eq!(differing, 0);
    // A wrong renumbering (slots moved, indices not) must show: swap two far-apart slots'
    // positions by hand and the image changes.
    let mut wrong = scene_file::default_scene(gl).unwrap();
    let g = common::first_mesh(&mut wrong.root).unwrap();
    let far = [[0.3f32, 0.3, 0.3, 1.0]; 64];
    g.write_positions(gl, 0, &far);
    let broken = wrong.render_to_image(gl, &pass, 320, 240, 4).unwrap();
    assert!(before.pixels().zip(broken.pixels()).any(|(a, b)| a != b));
    plain.destroy(gl);
    scene.destroy(gl);
    wrong.destroy(gl);
    pass.destroy(gl);
}
