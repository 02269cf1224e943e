//! Hostile parameters and scenes (issue 14, items 1, 11, 12, 13): sizes past what GL or the
//! window system allow, NaN/inf/huge scene values, generator parameters that wrote NaN,
//! negative numbers in scientific notation, 300-digit numbers in messages, warnings printed
//! twice. Every case: a clear error naming the value and the allowed range, a "fix:" line, a
//! non-zero exit, no panic, nothing written.

mod common;

use std::path::Path;
use std::process::Output;

use common::cli::{assert_clean_failure, stderr};
use common::xvfb::Xvfb;

use pbrcl::engine::scene_file;

/// The binary with no display at all (no Wayland, an empty `DISPLAY`).
fn pbrcl(args: &[&str]) -> Output {
    common::cli::command(args)
        .env_remove("WAYLAND_DISPLAY")
        .env("DISPLAY", "")
        .output()
        .expect("run pbrcl")
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

const CAMERA: &str = "[[actor]]\nname = \"camera\"\nposition = [0.0, 0.3, 3.0]\nlook_at = [0.0, 0.0, 0.0]\ncamera = { fov_deg = 35.0 }\n";
const BALL: &str = "[[actor]]\nname = \"ball\"\nmesh = { path = \"builtin:icosphere\" }\n";

// ---------------------------------------------------------------------------------------------
// Item 1: window and framebuffer sizes

#[test]
fn render_wider_than_gl_allows_is_refused_with_the_limits() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("big.png");
    let o = pbrcl(&[
        "render",
        "--width",
        "65536",
        "--height",
        "16",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_clean_failure(
        &o,
        &["65536", "GL_MAX_RENDERBUFFER_SIZE", "GL_MAX_VIEWPORT_DIMS"],
    );
    assert!(!out.exists());
}

#[test]
fn render_samples_beyond_gl_max_samples_and_zero_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.png");
    let o = pbrcl(&["render", "--samples", "1000", "-o", out.to_str().unwrap()]);
    assert_clean_failure(&o, &["--samples 1000", "GL_MAX_SAMPLES"]);
    let o = pbrcl(&["render", "--samples", "0", "-o", out.to_str().unwrap()]);
    assert_clean_failure(&o, &["--samples 0"]);
    assert!(!out.exists());
}

/// 16384² with 4× MSAA is within llvmpipe's limits but past the memory it gives one buffer:
/// the failure says how big and what to do, instead of "framebuffer incomplete (0x8cd6)".
/// A driver that can allocate it renders it.
#[test]
fn a_framebuffer_the_driver_cannot_allocate_is_explained() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("huge.png");
    let scene = write(dir.path(), "s.toml", CAMERA);
    let o = pbrcl(&[
        "render",
        &scene,
        "--width",
        "16384",
        "--height",
        "16384",
        "-o",
        out.to_str().unwrap(),
    ]);
    if o.status.success() {
        let (w, h) = image::image_dimensions(&out).unwrap();
        assert_eq!((w, h), (16384, 16384));
    } else {
        assert_clean_failure(&o, &["16384×16384", "GiB"]);
        assert!(!out.exists());
    }
}

#[test]
fn view_wider_than_the_window_system_allows_is_refused_before_winit() {
    // Before any display is opened: no panic inside winit (TryFromIntError) even without X.
    for (w, h) in [("65536", "720"), ("1280", "4294967295"), ("0", "720")] {
        let o = pbrcl(&["view", "--width", w, "--height", h, "--frames", "1"]);
        assert_clean_failure(&o, &[&format!("--width {w} --height {h}"), "65535"]);
    }
}

/// Past winit's check but beyond GL's: under Xvfb (llvmpipe, 16384 px), a 20000 px wide
/// window opens, and the viewer refuses it with the GL limits before the first frame.
#[test]
fn view_wider_than_gl_allows_is_refused_with_the_limits() {
    let xvfb = Xvfb::with_screen("640x480x24");
    let o = common::cli::command(&[
        "view", "--width", "20000", "--height", "64", "--frames", "1",
    ])
    .env_remove("WAYLAND_DISPLAY")
    .env_remove("WAYLAND_SOCKET")
    .env("DISPLAY", &xvfb.display)
    .env("LIBGL_ALWAYS_SOFTWARE", "1")
    .output()
    .expect("run pbrcl view");
    assert_clean_failure(&o, &["20000×64", "GL_MAX_RENDERBUFFER_SIZE"]);
}

// ---------------------------------------------------------------------------------------------
// Item 13: numbers on the command line

#[test]
fn negative_numbers_in_scientific_notation_parse_in_every_command() {
    // μ = −1e-3 is a legal number and a bad μ for λ = 0.5: each command must reach its own
    // Taubin check (not clap's "use '-- -1'" tip).
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.obj");
    let png = dir.path().join("o.png");
    let cases: Vec<Vec<&str>> = vec![
        vec!["smooth", "-o", out.to_str().unwrap(), "--mu", "-1e-3"],
        vec![
            "render",
            "--smooth",
            "1",
            "-o",
            png.to_str().unwrap(),
            "--mu",
            "-1e-3",
        ],
        vec!["view", "--frames", "1", "--mu", "-1e-3"],
        vec!["soak", "-n", "1", "--mu", "-1e-3"],
        vec!["smooth", "-o", out.to_str().unwrap(), "--lambda", "-1E+2"],
    ];
    for args in cases {
        let o = pbrcl(&args);
        let want = if args.contains(&"--lambda") {
            "λ = -100 must be > 0"
        } else {
            "|μ| = 0.001 must exceed λ = 0.5"
        };
        assert_clean_failure(&o, &[want]);
    }
    assert!(!out.exists() && !png.exists());
    // And a good one in the same notation runs.
    let o = pbrcl(&["stability", "--mu", "-5.3e-1", "-n", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("μ=-0.53"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
}

#[test]
fn negative_integers_get_a_parse_error_not_the_dash_dash_tip() {
    for args in [
        ["render", "--width", "-5"],
        ["smooth", "-n", "-3"],
        ["view", "--frames", "-1"],
    ] {
        let o = pbrcl(&args);
        let err = stderr(&o);
        println!("{err}");
        assert!(!o.status.success());
        assert!(
            err.contains(&format!("invalid value '{}'", args[2])),
            "{err}"
        );
        assert!(!err.contains("tip: to pass"), "{err}");
    }
}

#[test]
fn extreme_magnitudes_print_in_scientific_notation() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.obj");
    let tiny = format!("0.{}1", "0".repeat(299)); // 1e-300, written out
    let o = pbrcl(&[
        "smooth",
        "-o",
        out.to_str().unwrap(),
        "--lambda",
        &tiny,
        "--mu",
        "-1e-301",
    ]);
    assert_clean_failure(&o, &["λ = 1e-300", "try --mu -1.06e-300"]);
    assert!(stderr(&o).len() < 400, "{}", stderr(&o));
    let o = pbrcl(&[
        "smooth",
        "-o",
        out.to_str().unwrap(),
        "--lambda",
        "1e300",
        "--mu",
        "-1",
    ]);
    assert_clean_failure(&o, &["λ = 1e300", "try --mu -1.06e300"]);
    assert!(stderr(&o).len() < 400, "{}", stderr(&o));
}

// ---------------------------------------------------------------------------------------------
// Item 12: generators

#[test]
fn generators_refuse_parameters_that_would_write_nan_or_huge_coordinates() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g.obj");
    let o_str = out.to_str().unwrap();
    for (surface, extra, what) in [
        ("noisy-sphere", ["--sigma", "nan"], "--sigma NaN"),
        ("noisy-sphere", ["--sigma", "1e30"], "--sigma 1e30"),
        ("torus", ["--sigma", "inf"], "--sigma inf"),
        ("height-field", ["--sigma", "-1e-3"], "--sigma -0.001"),
        ("torus", ["--level", "7"], "--level 7"),
        ("height-field", ["--level", "9"], "--level 9"),
        ("noisy-sphere", ["--level", "10"], "--level 10"),
    ] {
        let o = pbrcl(&["mesh", "generate", surface, "-o", o_str, extra[0], extra[1]]);
        assert_clean_failure(&o, &[what]);
        assert!(!out.exists(), "{surface} {extra:?} wrote {}", out.display());
    }
    // The documented edges still work.
    let o = pbrcl(&[
        "mesh", "generate", "torus", "-o", o_str, "--level", "0", "--sigma", "1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(!text.to_lowercase().contains("nan") && text.contains("\nv "));
}

// ---------------------------------------------------------------------------------------------
// Item 11: scene values

/// Each bad value with the field its error must name (parse + validate, no GL).
const BAD_SCENES: &[(&str, &str)] = &[
    ("[[actor]]\nlight = { kind = \"point\", intensity = nan }\n", "light.intensity = NaN"),
    ("[[actor]]\nlight = { kind = \"point\", intensity = inf }\n", "light.intensity = inf"),
    ("[[actor]]\nlight = { kind = \"point\", intensity = -1.0 }\n", "light.intensity = -1"),
    ("[[actor]]\nlight = { kind = \"directional\", color = [1.0, nan, 1.0] }\n", "light.color"),
    ("[[actor]]\nlight = { kind = \"directional\", color = [1.0, -inf, 1.0] }\n", "light.color"),
    ("[[actor]]\nmesh = { path = \"builtin:plane\" }\nmaterial = { albedo = [nan, 0.5, 0.5] }\n", "material.albedo"),
    ("[[actor]]\nmesh = { path = \"builtin:plane\" }\nmaterial = { albedo = [255.0, 128.0, 0.0] }\n", "divide 8-bit values by 255"),
    ("[[actor]]\nmesh = { path = \"builtin:plane\" }\nmaterial = { roughness = nan }\n", "material.roughness = NaN"),
    ("[[actor]]\nmesh = { path = \"builtin:plane\" }\nmaterial = { metallic = 2.0 }\n", "material.metallic = 2"),
    ("[[actor]]\nmesh = { path = \"builtin:plane\", fit = 0.0 }\n", "mesh.fit = 0"),
    ("[[actor]]\nmesh = { path = \"builtin:plane\", fit = -2.0 }\n", "mesh.fit = -2"),
    ("[settings]\nexposure = nan\n", "[settings] exposure = NaN"),
    ("[settings]\nexposure = 0.0\n", "[settings] exposure = 0"),
    ("[settings]\nbackground = [0.1, inf, 0.1]\n", "[settings] background = [0.1, inf, 0.1]"),
    ("[[actor]]\nposition = [nan, 0.0, 1.0]\ncamera = {}\n", "position = [NaN, 0, 1]"),
    ("[[actor]]\nposition = [1e30, 0.0, 1.0]\ncamera = {}\n", "position = [1e30, 0, 1]"),
    ("[[actor]]\ncamera = { fov_deg = nan }\n", "camera.fov_deg = NaN"),
    ("[[actor]]\ncamera = { fov_deg = 180.0 }\n", "camera.fov_deg = 180"),
    ("[[actor]]\ncamera = { fov_deg = 0.0 }\n", "camera.fov_deg = 0"),
    ("[[actor]]\ncamera = { fov_deg = -30.0 }\n", "camera.fov_deg = -30"),
    ("[[actor]]\ncamera = { projection = \"orthographic\", height = 0.0 }\n", "camera.height = 0"),
    ("[[actor]]\ncamera = { projection = \"orthographic\", height = -3.0 }\n", "camera.height = -3"),
    ("[[actor]]\ncamera = { near = 1e-30, far = 1e30 }\n", "camera.near = 1e-30"),
    ("[[actor]]\ncamera = { near = 1e-3, far = 1e5 }\n", "camera.far / camera.near"),
    ("[[actor]]\ncamera = { near = 2.0, far = 1.0 }\n", "camera.far = 1"),
    ("[[actor]]\ncamera = { exposure = nan }\n", "camera.exposure = NaN"),
    ("[[actor]]\nscale = 0.0\n", "scale = 0"),
    ("[[actor]]\nscale = [1.0, nan, 1.0]\n", "scale = [1, NaN, 1]"),
    ("[[actor]]\nrotation_deg = [inf, 0.0, 0.0]\n", "rotation_deg"),
    ("[[actor]]\nposition = [1.0, 1.0, 1.0]\nlook_at = [1.0, 1.0, 1.0]\n", "look_at"),
    ("[[actor]]\norbit = { target = [nan, 0.0, 0.0] }\n", "orbit.target"),
    ("[[actor]]\norbit = { yaw_speed_deg = inf }\n", "orbit.yaw_speed_deg = inf"),
    ("[environment]\npath = \"builtin:uniform\"\nintensity = nan\n", "[environment] intensity = NaN"),
    ("[post]\nbloom_strength = nan\n", "[post] bloom_strength = NaN"),
    ("[post]\nwhite_balance_k = 500.0\n", "[post] white_balance_k = 500"),
    ("[[actor]]\nchildren = [{ light = { kind = \"point\", intensity = nan } }]\n", "actor[0].children[0]: light.intensity"),
    ("[[actor]]\nname = \"key\"\nlight = { kind = \"area\" }\n", "actor[0] \"key\": light.kind"),
];

#[test]
fn scene_values_out_of_range_are_rejected_with_field_value_and_range() {
    for (toml, needle) in BAD_SCENES {
        let err = scene_file::parse(toml, "bad.toml")
            .and_then(|d| scene_file::setup(&d))
            .expect_err(toml);
        let msg = format!("{err:#}");
        println!("{msg}");
        assert!(msg.contains(needle), "{toml:?}: {msg:?} lacks {needle:?}");
        assert!(msg.contains("allowed") || msg.contains("without"), "{msg}");
        assert!(msg.contains("fix:"), "{msg}");
    }
}

#[test]
fn the_shipped_scenes_pass_validation() {
    for (name, text) in [
        ("default", scene_file::DEFAULT_SCENE),
        ("material grid", scene_file::MATERIAL_GRID_SCENE),
        ("textured", include_str!("../assets/scenes/textured.toml")),
    ] {
        let def = scene_file::parse(text, name).unwrap();
        let s = scene_file::setup(&def).unwrap_or_else(|e| panic!("{name}: {e:#}"));
        assert!(s.warnings.is_empty(), "{name}: {:?}", s.warnings);
    }
}

#[test]
fn a_second_camera_is_a_warning_naming_both() {
    let toml = format!("{CAMERA}[[actor]]\nname = \"spare\"\ncamera = {{}}\n");
    let def = scene_file::parse(&toml, "two.toml").unwrap();
    let s = scene_file::setup(&def).unwrap();
    assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
    assert!(
        s.warnings[0].contains("\"spare\"") && s.warnings[0].contains("(\"camera\")"),
        "{:?}",
        s.warnings
    );
}

/// `pbrcl render SCENE_OR_MESH` at 32×32 into `out`.
fn render_32(scene: &str, out: &Path) -> Output {
    pbrcl(&[
        "render",
        scene,
        "--width",
        "32",
        "--height",
        "32",
        "-o",
        out.to_str().unwrap(),
    ])
}

#[test]
fn a_bad_scene_through_render_names_the_file_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.png");
    let scene = write(
        dir.path(),
        "bad.toml",
        &format!("{CAMERA}[[actor]]\nname = \"sun\"\nlight = {{ kind = \"directional\", intensity = nan }}\n{BALL}"),
    );
    let o = render_32(&scene, &out);
    assert_clean_failure(&o, &["bad.toml", "actor[1] \"sun\": light.intensity = NaN"]);
    assert!(!out.exists());
}

/// A 3-vector of four or two values was once cut to its first three (four) or refused with
/// serde's bare "invalid length" (two); both are refused naming the file, the line with the
/// field, the count and the fix, with exit code 1 and nothing written.
#[test]
fn a_position_of_four_or_two_values_is_refused_with_exit_code_1() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.png");
    for (v, n) in [("[0.0, 0.3, 3.0, 1.0]", 4), ("[0.0, 0.3]", 2)] {
        let scene = write(
            dir.path(),
            "vec.toml",
            &format!("[[actor]]\nname = \"camera\"\nposition = {v}\ncamera = {{ fov_deg = 35.0 }}\n{BALL}"),
        );
        let o = render_32(&scene, &out);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert_clean_failure(
            &o,
            &[
                "vec.toml",
                &format!("position = {v}"),
                &format!("{n} values where this field takes exactly three"),
                "fix: give three numbers",
            ],
        );
        assert!(!out.exists());
    }
}

#[test]
fn warnings_print_once() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.png");
    let scene = write(
        dir.path(),
        "tex.toml",
        &format!("{CAMERA}[[actor]]\nname = \"spare\"\ncamera = {{}}\n{BALL}material = {{ albedo_map = \"no/such/albedo.png\" }}\n"),
    );
    let o = render_32(&scene, &out);
    let err = stderr(&o);
    println!("{err}");
    assert!(o.status.success(), "{err}");
    let lines = |needle: &str| err.lines().filter(|l| l.contains(needle)).count();
    assert_eq!(lines("no/such/albedo.png"), 1, "{err}");
    assert_eq!(lines("second camera"), 1, "{err}");
}

#[test]
fn an_mtl_out_of_range_is_clamped_with_one_warning_not_refused() {
    // A mesh's MTL is another program's file: `render mesh.obj` still works.
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "m.mtl", "newmtl red\nKd 2.0 0.5 0.1\nPr -3.0\n");
    let obj = write(
        dir.path(),
        "tri.obj",
        "mtllib m.mtl\nusemtl red\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    );
    let out = dir.path().join("r.png");
    let o = render_32(&obj, &out);
    let err = stderr(&o);
    println!("{err}");
    assert!(o.status.success(), "{err}");
    assert_eq!(
        err.lines()
            .filter(|l| l.contains("MTL Kd 2 is outside 0–1; using 1"))
            .count(),
        1,
        "{err}"
    );
    assert!(err.contains("MTL Pr -3 is outside 0–1; using 0"), "{err}");
    assert!(out.exists());
}
