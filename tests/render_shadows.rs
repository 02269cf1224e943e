//! Shadow maps and the ground (issue 25) on llvmpipe: a plane in a sphere's shadow is black
//! with no ambient and lit beside it; `shadows = false` removes the shadow; the depth pass
//! reads the GL buffers the kernels write (moving the vertices in the buffer moves the
//! shadow); nothing is allocated without a casting light; bad settings name the file, key,
//! value and fix; a golden for each ground mode ("shadow" is the default scene's, in
//! tests/render_golden.rs).

mod common;

use std::path::Path;

use glam::DVec3;
use pbrcl::engine::{scene_file, Scene};
use pbrcl::platform::GlContext;
use pbrcl::render::PbrPass;

const W: u32 = 200;
const H: u32 = 150;

/// A unit sphere of radius 0.5 one unit above a 6 × 6 floor, a sun straight above, no ambient
/// and a black background: the shadow is a disk of radius 0.5 around the origin.
fn sphere_scene(shadows: bool) -> String {
    format!(
        r#"
[settings]
background = [0.0, 0.0, 0.0]
ambient_sky = [0.0, 0.0, 0.0]
ambient_ground = [0.0, 0.0, 0.0]
shadow_resolution = 1024

[[actor]]
name = "ball"
position = [0.0, 1.0, 0.0]
scale = 0.5
mesh = {{ path = "builtin:icosphere" }}
material = {{ albedo = [0.8, 0.8, 0.8], roughness = 0.6 }}

{floor}
[[actor]]
name = "sun"
rotation_deg = [-90.0, 0.0, 0.0]
light = {{ kind = "directional", intensity = 2.0, shadows = {shadows} }}
"#,
        floor = common::FLOOR_AND_CAMERA
    )
}

fn build(gl: &glow::Context, text: &str) -> Scene {
    let def = scene_file::parse(text, "test scene").unwrap();
    scene_file::build(gl, &def, Path::new(".")).unwrap()
}

/// The largest channel of the pixel at world point `p`.
fn value_at(img: &image::RgbaImage, scene: &Scene, p: DVec3) -> u8 {
    let (x, y) = common::pixel_of(scene, p, (W, H));
    let px = img.get_pixel(x, y).0;
    px[0].max(px[1]).max(px[2])
}

const IN_SHADOW: DVec3 = DVec3::new(0.0, 0.0, 0.15);
const BESIDE: DVec3 = DVec3::new(1.2, 0.0, 0.15);

#[test]
fn a_plane_in_a_spheres_shadow_is_black_and_lit_beside_it() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let pass = PbrPass::new(gl).unwrap();
    let mut on = build(gl, &sphere_scene(true));
    let img_on = on.render_to_image(gl, &pass, W, H, 1).unwrap();
    let mut off = build(gl, &sphere_scene(false));
    let pass_off = PbrPass::new(gl).unwrap();
    let img_off = off.render_to_image(gl, &pass_off, W, H, 1).unwrap();
    let (shadow_on, lit_on) = (
        value_at(&img_on, &on, IN_SHADOW),
        value_at(&img_on, &on, BESIDE),
    );
    let (shadow_off, lit_off) = (
        value_at(&img_off, &off, IN_SHADOW),
        value_at(&img_off, &off, BESIDE),
    );
    println!(
        "shadows on: in shadow {shadow_on}/255, beside {lit_on}/255; off: {shadow_off}/255, {lit_off}/255"
    );
    assert!(shadow_on <= 1, "in the shadow: {shadow_on}/255, want 0 ± 1");
    assert!(lit_on > 60, "beside the shadow: {lit_on}/255, want lit");
    // No acne: the lit point is what it is without shadows.
    assert!(lit_on.abs_diff(lit_off) <= 1, "{lit_on} vs {lit_off}");
    // shadows = false removes the shadow, and allocates no map.
    assert!(
        shadow_off > 60,
        "shadows = false: {shadow_off}/255, want lit"
    );
    assert!(pass.shadow_bytes() > 0);
    assert_eq!(pass_off.shadow_bytes(), 0);
    on.destroy(gl);
    off.destroy(gl);
    pass.destroy(gl);
    pass_off.destroy(gl);
}

/// The depth pass draws the mesh's own GL buffers: positions written into the buffer (as the
/// smoothing kernels write them) move the shadow with no other call.
#[test]
fn the_shadow_follows_vertices_written_into_the_gl_buffer() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let pass = PbrPass::new(gl).unwrap();
    let mut scene = build(gl, &sphere_scene(true));
    let before = scene.render_to_image(gl, &pass, W, H, 1).unwrap();
    // Shift the ball by +2.4 in its own units (1.2 world units, scale 0.5) along x.
    common::shift_first_mesh_x(gl, &mut scene.root, 2.4);
    let after = scene.render_to_image(gl, &pass, W, H, 1).unwrap();
    let (a, b) = (
        value_at(&after, &scene, IN_SHADOW),
        value_at(&after, &scene, BESIDE),
    );
    println!(
        "before: {} / {}; after moving the buffer: {a} / {b}",
        value_at(&before, &scene, IN_SHADOW),
        value_at(&before, &scene, BESIDE)
    );
    assert!(value_at(&before, &scene, IN_SHADOW) <= 1);
    assert!(a > 60, "the old shadow is lit once the ball moved: {a}");
    assert!(b <= 1, "the new shadow under the moved ball: {b}");
    scene.destroy(gl);
    pass.destroy(gl);
}

/// A spot light casts a perspective shadow: the floor under the ball is dark, beside it lit.
#[test]
fn a_spot_light_casts_a_shadow() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let pass = PbrPass::new(gl).unwrap();
    let text = sphere_scene(true).replace(
        "rotation_deg = [-90.0, 0.0, 0.0]\nlight = { kind = \"directional\", intensity = 2.0, shadows = true }",
        "position = [0.0, 4.0, 0.0]\nrotation_deg = [-90.0, 0.0, 0.0]\nlight = { kind = \"spot\", intensity = 40.0, outer_deg = 60.0, shadows = true }",
    );
    assert!(text.contains("spot"));
    let mut scene = build(gl, &text);
    let img = scene.render_to_image(gl, &pass, W, H, 1).unwrap();
    let (s, l) = (
        value_at(&img, &scene, IN_SHADOW),
        value_at(&img, &scene, BESIDE),
    );
    println!("spot: in shadow {s}/255, beside {l}/255");
    assert!(s <= 1, "{s}");
    assert!(l > 60, "{l}");
    scene.destroy(gl);
    pass.destroy(gl);
}

#[test]
fn bad_shadow_settings_name_the_file_key_value_and_fix() {
    let dir = std::env::temp_dir().join(format!("pbrcl-shadows-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let cases = [
        ("shadow_resolution = 1024", "shadow_resolution = 0", "0"),
        (
            "shadow_resolution = 1024",
            "shadow_resolution = 100000",
            "100000",
        ),
        (
            "shadow_resolution = 1024",
            "shadow_resolution = 1024\nground = \"grass\"",
            "\"grass\"",
        ),
    ];
    for (i, (from, to, value)) in cases.iter().enumerate() {
        let path = dir.join(format!("bad{i}.toml"));
        std::fs::write(&path, sphere_scene(true).replace(from, to)).unwrap();
        let e = match scene_file::load_file(gl, &path) {
            Ok(_) => panic!("{to} was accepted"),
            Err(e) => format!("{e:#}"),
        };
        let key = to.lines().last().unwrap().split(' ').next().unwrap();
        assert!(
            e.contains(&path.display().to_string())
                && e.contains(key)
                && e.contains(value)
                && e.contains("fix:"),
            "{to}: {e}"
        );
    }
    // A point light cannot cast yet: refused, not silently unshadowed.
    let path = dir.join("point.toml");
    std::fs::write(
        &path,
        sphere_scene(true).replace("kind = \"directional\"", "kind = \"point\""),
    )
    .unwrap();
    let e = format!("{:#}", scene_file::load_file(gl, &path).err().unwrap());
    assert!(e.contains("light.shadows") && e.contains("fix:"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The default scene with `ground = "tile"`.
#[test]
fn tile_ground_matches_its_golden() {
    common::golden::check(
        "ground_tile",
        |gl| {
            let text =
                scene_file::DEFAULT_SCENE.replace("ground = \"shadow\"", "ground = \"tile\"");
            assert!(text.contains("ground = \"tile\""));
            scene_file::build(gl, &scene_file::parse(&text, "tile")?, Path::new("."))
        },
        320,
        240,
    );
}

/// A spot light's shadow on the shadow-catching ground.
#[test]
fn spot_shadow_on_the_catcher_matches_its_golden() {
    common::golden::check(
        "ground_shadow_spot",
        |gl| {
            let text = sphere_scene(true)
                .replace("background = [0.0, 0.0, 0.0]", "background = [0.5, 0.5, 0.5]\nground = \"shadow\"")
                .replace("[[actor]]\nname = \"floor\"\nscale = 3.0\nmesh = { path = \"builtin:plane\" }\nmaterial = { albedo = [0.8, 0.8, 0.8], roughness = 0.6 }\n", "")
                .replace(
                    "rotation_deg = [-90.0, 0.0, 0.0]\nlight = { kind = \"directional\", intensity = 2.0, shadows = true }",
                    "position = [1.5, 3.0, 0.5]\nlook_at = [0.0, 0.0, 0.0]\nlight = { kind = \"spot\", intensity = 30.0, outer_deg = 40.0, shadows = true }",
                );
            assert!(!text.contains("builtin:plane") && text.contains("spot"));
            scene_file::build(gl, &scene_file::parse(&text, "spot")?, Path::new("."))
        },
        200,
        150,
    );
}

/// The sphere scene with the ball swapped for `showcase.glb`'s alpha-masked leaf (a 2 × 2 quad
/// whose texture keeps a disc of radius 0.875), lying flat one unit above the floor.
fn leaf_scene() -> String {
    sphere_scene(true).replace(
        "name = \"ball\"\nposition = [0.0, 1.0, 0.0]\nscale = 0.5\nmesh = { path = \"builtin:icosphere\" }\nmaterial = { albedo = [0.8, 0.8, 0.8], roughness = 0.6 }",
        "name = \"leaf\"\nposition = [0.0, 1.0, 0.0]\nrotation_deg = [-90.0, 0.0, 0.0]\nmesh = { path = \"showcase.glb\", mesh = \"leaf\" }",
    )
}

/// An alpha-masked material casts a masked shadow: the floor under the leaf's disc is black,
/// and under the quad's corner (inside the quad, outside the disc, where alpha < cutoff) it is
/// as lit as with no leaf at all; a golden of the whole picture.
#[test]
fn an_alpha_masked_leaf_casts_a_masked_shadow() {
    let text = leaf_scene();
    assert!(text.contains("mesh = \"leaf\""), "the ball was replaced");
    let gltf_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/gltf");
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let pass = PbrPass::new(gl).unwrap();
    let def = scene_file::parse(&text, "leaf scene").unwrap();
    let mut scene = scene_file::build(gl, &def, &gltf_dir).unwrap();
    let img = scene.render_to_image(gl, &pass, W, H, 1).unwrap();
    let no_leaf = sphere_scene(false);
    let mut bare = build(gl, &no_leaf);
    let pass_bare = PbrPass::new(gl).unwrap();
    let img_bare = bare.render_to_image(gl, &pass_bare, W, H, 1).unwrap();
    // Under the disc (r = 0.55 < 0.875) where the camera sees the floor past the leaf's edge.
    let under_disc = DVec3::new(0.0, 0.0, 0.55);
    let under_corner = DVec3::new(0.94, 0.0, 0.94);
    let (disc, corner) = (
        value_at(&img, &scene, under_disc),
        value_at(&img, &scene, under_corner),
    );
    let corner_bare = value_at(&img_bare, &bare, under_corner);
    println!("masked leaf: under the disc {disc}/255, under the corner {corner}/255 (no leaf {corner_bare}/255)");
    assert!(disc <= 1, "under the disc: {disc}/255, want 0 ± 1");
    assert!(
        corner.abs_diff(corner_bare) <= 1 && corner > 60,
        "under the quad's masked-out corner: {corner}/255, want {corner_bare} (lit, as without the leaf)"
    );
    scene.destroy(gl);
    bare.destroy(gl);
    pass.destroy(gl);
    pass_bare.destroy(gl);
    common::golden::check(
        "shadow_masked_leaf",
        |gl| scene_file::build(gl, &scene_file::parse(&leaf_scene(), "leaf")?, &gltf_dir),
        W,
        H,
    );
}
