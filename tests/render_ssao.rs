//! Screen-space AO (issue 25, `[settings] ao = "ssao"`) on llvmpipe: a floor point beside a
//! resting ball loses the ball's analytic form factor of the ambient light, an open plane
//! loses nothing, `ao = "none"` is bit-identical to the golden drawn before AO existed (and
//! allocates nothing), the AO follows vertices written into the GL buffer, a golden of the
//! default scene with AO, and bad values name the file, key, value and fix.

mod common;

use std::path::Path;

use glam::DVec3;
use pbrcl::engine::{scene_file, Scene};
use pbrcl::platform::GlContext;
use pbrcl::render::tonemap::{linear_to_srgb, tonemap_aces};
use pbrcl::render::PbrPass;

const W: u32 = 400;
const H: u32 = 300;
/// The ball's radius; it rests on the floor at the origin.
const R: f64 = 0.5;

/// A ball of radius 0.5 resting on a 6 × 6 floor at the origin, lit by a uniform ambient
/// (sky = ground, so without AO every floor pixel is the same) and nothing else.
fn ball_scene(ao: &str, ball: bool) -> String {
    let ball = match ball {
        true => {
            r#"
[[actor]]
name = "ball"
position = [0.0, 0.5, 0.0]
scale = 0.5
mesh = { path = "builtin:icosphere" }
material = { albedo = [0.8, 0.8, 0.8], roughness = 0.6 }
"#
        }
        false => "",
    };
    format!(
        r#"
[settings]
ao = "{ao}"
ambient_sky = [0.6, 0.6, 0.6]
background = [0.0, 0.0, 0.0]
ambient_ground = [0.6, 0.6, 0.6]
{ball}
{floor}"#,
        floor = common::FLOOR_AND_CAMERA
    )
}

fn build(gl: &glow::Context, text: &str) -> Scene {
    let def = scene_file::parse(text, "test scene").unwrap();
    scene_file::build(gl, &def, Path::new(".")).unwrap()
}

/// The frame and the bytes the AO targets held.
fn render(gl: &glow::Context, text: &str) -> (image::RgbaImage, u64, Scene) {
    let pass = PbrPass::new(gl).unwrap();
    let mut scene = build(gl, text);
    let img = scene.render_to_image(gl, &pass, W, H, 1).unwrap();
    let bytes = pass.ao_bytes();
    pass.destroy(gl);
    (img, bytes, scene)
}

/// The radiance × exposure a display value `v`/255 came from (ACES then sRGB, inverted by
/// bisection).
fn linear(v: u8) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 64.0f64);
    for _ in 0..80 {
        let m = 0.5 * (lo + hi);
        if linear_to_srgb(tonemap_aces(m)) * 255.0 < v as f64 {
            lo = m;
        } else {
            hi = m;
        }
    }
    0.5 * (lo + hi)
}

/// Whether the camera's ray to floor point `p` passes through the ball first.
fn behind_the_ball(scene: &Scene, p: DVec3) -> bool {
    let (_, world) = scene.camera().unwrap();
    let eye = world.transform_point3(DVec3::ZERO);
    let (d, c) = ((p - eye).normalize(), DVec3::new(0.0, R, 0.0));
    let t = (c - eye).dot(d);
    (eye + t * d - c).length() < R * 1.02 && t < (p - eye).length()
}

/// The cosine-weighted occlusion of a sphere of radius r whose centre is at distance D from
/// a receiver, seen at angle θ from its normal, wholly above its tangent plane: the form
/// factor (r/D)² cos θ. For the floor at distance d from the contact, D² = d² + r² and
/// cos θ = r/D, so the AO there is 1 − (r/D)³. The AO radius (0.25 × the diagonal of the
/// ball and floor, 2.1 world units; samples count fully to 0.6 of it) reaches every point of
/// the ball that decides the horizons (within √(D² − r²) = d ≤ 1.3), so the ball's whole form
/// factor is what GTAO should find.
fn analytic_ao(d: f64) -> f64 {
    1.0 - (R / (d * d + R * R).sqrt()).powi(3)
}

/// The tolerance on the AO at the ball's foot: GTAO sees only the surfaces the camera sees,
/// and 4 samples a side of each slice find a horizon a little off the true tangent (measured
/// here: within 0.06 on every side at 0.53 to 1.5 from the contact); the display's 1/255
/// adds 0.006 at these values. The WIP's Alchemy estimator (175 → 173/255, AO 0.98 where the
/// form factor says 0.68) fails it by far.
const FOOT_TOLERANCE: f64 = 0.08;

#[test]
fn ssao_at_a_balls_foot_matches_the_spheres_form_factor() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let (off, bytes_off, mut scene) = render(gl, &ball_scene("none", true));
    let (on, bytes_on, _) = render(gl, &ball_scene("ssao", true));
    assert_eq!(bytes_off, 0, "ao = \"none\" allocates no AO target");
    assert!(bytes_on > 0);
    let mut checked = 0;
    for d in [0.4, 0.53, 0.7, 1.0, 1.5] {
        for (name, dir) in [
            ("towards the camera", DVec3::Z),
            ("right", DVec3::X),
            ("left", -DVec3::X),
            ("diagonal", DVec3::new(1.0, 0.0, 1.0).normalize()),
        ] {
            let p = dir * d;
            if behind_the_ball(&scene, p) {
                continue;
            }
            let (x, y) = common::pixel_of(&scene, p, (W, H));
            let (a, b) = (off.get_pixel(x, y).0[0], on.get_pixel(x, y).0[0]);
            let ao = linear(b) / linear(a);
            let want = analytic_ao(d);
            println!("d = {d} {name}: {a} → {b}/255, AO {ao:.3}, form factor says {want:.3}");
            assert!(
                (ao - want).abs() <= FOOT_TOLERANCE,
                "floor at {d} from the contact ({name}): AO {ao:.3}, want {want:.3} ± {FOOT_TOLERANCE}"
            );
            checked += 1;
        }
    }
    assert!(checked >= 12, "only {checked} floor points were in view");
    scene.destroy(gl);
}

/// An open plane occludes nothing: every pixel within 1/255 of the frame without AO.
#[test]
fn ssao_leaves_an_open_plane_as_it_was() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let (off, _, mut a) = render(gl, &ball_scene("none", false));
    let (on, _, mut b) = render(gl, &ball_scene("ssao", false));
    let worst = off
        .pixels()
        .zip(on.pixels())
        .map(|(p, q)| (0..3).map(|k| p.0[k].abs_diff(q.0[k])).max().unwrap())
        .max()
        .unwrap();
    println!("open plane: largest |Δ| {worst}/255");
    assert!(worst <= 1, "an open plane changed by {worst}/255 with ssao");
    a.destroy(gl);
    b.destroy(gl);
}

fn default_scene_with(ao: &str) -> String {
    let text = scene_file::DEFAULT_SCENE.replace(
        "ground = \"shadow\"",
        &format!("ground = \"shadow\"\nao = \"{ao}\""),
    );
    assert!(text.contains("ao = "));
    text
}

/// `ao = "none"` draws the very frame main's golden holds, bit for bit, also on a pass that
/// drew AO the frame before (its targets stay, its program variant is not used).
#[test]
fn ao_none_is_bit_identical_to_the_golden() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let golden = image::open(common::golden::golden_dir().join("default_scene.png"))
        .unwrap()
        .to_rgba8();
    let pass = PbrPass::new(gl).unwrap();
    let mut none = build(gl, &default_scene_with("none"));
    let first = none.render_to_image(gl, &pass, 320, 240, 4).unwrap();
    assert_eq!(pass.ao_bytes(), 0);
    let mut ssao = build(gl, &default_scene_with("ssao"));
    let with_ao = ssao.render_to_image(gl, &pass, 320, 240, 4).unwrap();
    let again = none.render_to_image(gl, &pass, 320, 240, 4).unwrap();
    let differing = |a: &image::RgbaImage| {
        a.pixels()
            .zip(golden.pixels())
            .filter(|(p, q)| p != q)
            .count()
    };
    println!(
        "ao = none: {} and {} pixels differ from the golden; with ssao {}",
        differing(&first),
        differing(&again),
        differing(&with_ao)
    );
    assert_eq!(differing(&first), 0);
    assert_eq!(differing(&again), 0);
    assert!(differing(&with_ao) > 100, "ssao changed nothing");
    none.destroy(gl);
    ssao.destroy(gl);
    pass.destroy(gl);
}

#[test]
fn ssao_default_scene_matches_its_golden() {
    common::golden::check(
        "ssao_default_scene",
        |gl| {
            let text = default_scene_with("ssao");
            scene_file::build(gl, &scene_file::parse(&text, "ssao")?, Path::new("."))
        },
        320,
        240,
    );
}

#[test]
fn bad_ao_settings_name_the_file_key_value_and_the_fix() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    // Each case: the scene's line, the bad one, the value its message names, a hint it gives.
    let cases = [
        ("ao = \"none\"", "ao = \"hbao\"", "\"hbao\"", "\"ssao\""),
        (
            "ao = \"none\"",
            "ao = \"vertex\"",
            "\"vertex\"",
            "--vertex-ao",
        ),
        (
            "ao = \"none\"",
            "ao = \"none\"\nao_distance = 0.0",
            "ao_distance = 0",
            "fix:",
        ),
        (
            "ao = \"none\"",
            "ao = \"none\"\nao_distance = 20.0",
            "ao_distance = 20",
            "fix:",
        ),
    ];
    let dir = std::env::temp_dir().join(format!("pbrcl-ssao-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (i, (from, to, value, hint)) in cases.iter().enumerate() {
        let path = dir.join(format!("bad{i}.toml"));
        std::fs::write(&path, ball_scene("none", true).replace(from, to)).unwrap();
        let e = match scene_file::load_file(gl, &path) {
            Ok(_) => panic!("{to} was accepted"),
            Err(e) => format!("{e:#}"),
        };
        let named = [path.display().to_string().as_str(), value, hint, "fix:"]
            .iter()
            .all(|w| e.contains(w));
        assert!(named, "{to}: {e}");
    }
    std::fs::remove_dir_all(&dir).ok();
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("bad_ssao.png");
    let out = out.to_str().unwrap();
    for (args, want) in [
        (&["--ao", "hbao"][..], "--ao \"hbao\""),
        (&["--ao", "vertex"][..], "--vertex-ao"),
        (
            &["--ao", "ssao", "--ao-distance", "-1"][..],
            "--ao-distance -1",
        ),
    ] {
        let o = common::cli::pbrcl(&[&["render", "-o", out][..], args].concat());
        common::cli::assert_clean_failure(&o, &[want]);
    }
}

/// The prepass draws the meshes' own GL buffers: the ball moved in its vertex buffer (as the
/// smoothing kernels write it) moves the darkening with no other call.
#[test]
fn ssao_follows_vertices_written_into_the_gl_buffer() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let pass = PbrPass::new(gl).unwrap();
    let mut scene = build(gl, &ball_scene("ssao", true));
    let before = scene.render_to_image(gl, &pass, W, H, 1).unwrap();
    // +3 in the ball's units: 1.5 world units along x.
    common::shift_first_mesh_x(gl, &mut scene.root, 3.0);
    let after = scene.render_to_image(gl, &pass, W, H, 1).unwrap();
    let foot = common::pixel_of(&scene, DVec3::new(0.0, 0.0, 0.53), (W, H));
    let new_foot = common::pixel_of(&scene, DVec3::new(1.5, 0.0, 0.53), (W, H));
    let v = |img: &image::RgbaImage, (x, y): (u32, u32)| img.get_pixel(x, y).0[0];
    println!(
        "old foot {} → {}, new foot {} → {}",
        v(&before, foot),
        v(&after, foot),
        v(&before, new_foot),
        v(&after, new_foot)
    );
    assert!(
        v(&after, foot) > v(&before, foot) + 10,
        "the old foot stayed dark"
    );
    assert!(
        v(&after, new_foot) + 10 < v(&before, new_foot),
        "the new foot is not dark"
    );
    scene.destroy(gl);
    pass.destroy(gl);
}
