//! `pbrcl view` in a real window: under Xvfb with Mesa llvmpipe (GLX), and its clean failure
//! without a display. Xvfb missing fails the test with the package to install — never a skip.

mod common;

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::xvfb::Xvfb;

/// `pbrcl view ARGS` with only `display` set (no Wayland), killed after `limit`.
fn view(display: Option<&str>, args: &[&str], limit: Duration) -> Output {
    view_with(display, args, &[], limit)
}

fn view_with(
    display: Option<&str>,
    args: &[&str],
    env: &[(&str, &str)],
    limit: Duration,
) -> Output {
    let mut cmd = common::cli::command(&[]);
    cmd.envs(env.iter().copied());
    cmd.arg("view")
        .args(args)
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET")
        .env("RUST_LOG", "info")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if let Some(d) = display {
        // Xvfb has no GPU: Mesa's software rasteriser (llvmpipe) serves GLX.
        cmd.env("DISPLAY", d).env("LIBGL_ALWAYS_SOFTWARE", "1");
    }
    let mut child = cmd.spawn().expect("running pbrcl");
    let start = Instant::now();
    loop {
        if child.try_wait().expect("waiting for pbrcl").is_some() {
            break;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let out = child.wait_with_output().expect("collecting output");
            panic!(
                "pbrcl view ran past {limit:?}\nstdout:\n{}\nstderr:\n{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.wait_with_output().expect("collecting output")
}

fn text(out: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// What a screenshot shows: the fraction of pixels unlike the background (the corner colour),
/// and the standard deviation of those pixels' luma (shading, not a flat silhouette).
fn coverage_and_shading(path: &Path) -> (u32, u32, f64, f64) {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: not a readable PNG: {e}", path.display()))
        .to_rgb8();
    let bg = *img.get_pixel(0, 0);
    let mut lumas = Vec::new();
    for p in img.pixels() {
        let d: i32 = (0..3).map(|c| (p[c] as i32 - bg[c] as i32).abs()).sum();
        if d > 12 {
            lumas.push(0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64);
        }
    }
    let n = lumas.len().max(1) as f64;
    let mean = lumas.iter().sum::<f64>() / n;
    let var = lumas.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / n;
    let total = (img.width() * img.height()) as f64;
    (
        img.width(),
        img.height(),
        lumas.len() as f64 / total,
        var.sqrt(),
    )
}

#[test]
fn view_renders_30_frames_under_xvfb_and_saves_a_shaded_screenshot() {
    let x = Xvfb::start();
    let dir = tempfile::tempdir().expect("temp dir");
    let shot = dir.path().join("view.png");
    let out = view(
        Some(&x.display),
        &[
            "--frames",
            "30",
            "--screenshot",
            shot.to_str().expect("utf-8 temp path"),
        ],
        Duration::from_secs(240),
    );
    let log = text(&out);
    assert!(out.status.success(), "pbrcl view failed\n{log}");
    assert!(!log.contains("panicked"), "{log}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("llvmpipe") && stdout.contains("glx"),
        "expected Mesa llvmpipe through GLX\n{log}"
    );
    assert!(stdout.contains("keys:"), "no help line\n{log}");
    let (w, h, covered, shading) = coverage_and_shading(&shot);
    eprintln!(
        "mesh covers {:.1} % of the frame, luma σ {shading:.1}",
        covered * 100.0
    );
    assert_eq!(
        (w, h),
        (1280, 720),
        "screenshot size (Xvfb's scale factor is 1)"
    );
    assert!(
        covered > 0.05,
        "only {:.1} % of the screenshot differs from the background\n{log}",
        covered * 100.0
    );
    assert!(
        shading > 10.0,
        "the mesh is flat (luma σ {shading:.1}): lighting or normals are missing\n{log}"
    );
}

/// Mean absolute difference per channel (0–255) of two same-sized images.
fn mean_difference(a: &Path, b: &Path) -> f64 {
    let (a, b) = (
        image::open(a).expect("first PNG").to_rgb8(),
        image::open(b).expect("second PNG").to_rgb8(),
    );
    assert_eq!(a.dimensions(), b.dimensions());
    let sum: u64 = a
        .as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(x, y)| (*x as i64 - *y as i64).unsigned_abs())
        .sum();
    sum as f64 / a.as_raw().len() as f64
}

#[test]
fn the_window_shows_what_headless_rendering_shows() {
    let x = Xvfb::start();
    let dir = tempfile::tempdir().expect("temp dir");
    let (shot, headless) = (dir.path().join("view.png"), dir.path().join("render.png"));
    let out = view(
        Some(&x.display),
        &[
            "--frames",
            "2",
            "--screenshot",
            shot.to_str().expect("utf-8"),
        ],
        Duration::from_secs(240),
    );
    assert!(out.status.success(), "{}", text(&out));
    let out = Command::new(env!("CARGO_BIN_EXE_pbrcl"))
        .args([
            "render",
            "--width",
            "1280",
            "--height",
            "720",
            "--samples",
            "4",
            "-o",
        ])
        .arg(&headless)
        .output()
        .expect("running pbrcl render");
    assert!(out.status.success(), "{}", text(&out));
    let d = mean_difference(&shot, &headless);
    eprintln!("window vs headless: {d:.3} levels on average");
    assert!(
        d < 1.0,
        "window and headless frames differ by {d:.2} levels on average: two render paths?"
    );
}

#[test]
fn smoothing_runs_live_and_changes_the_picture() {
    let x = Xvfb::start();
    let dir = tempfile::tempdir().expect("temp dir");
    let (plain, smoothed) = (
        dir.path().join("plain.png"),
        dir.path().join("smoothed.png"),
    );
    let args = |shot: &Path, smooth: bool| {
        let mut a = vec![
            "--frames".to_string(),
            "20".into(),
            "--interop".into(),
            "host-copy".into(),
            "--iterations-per-frame".into(),
            "8".into(),
            "--screenshot".into(),
            shot.display().to_string(),
        ];
        if smooth {
            a.push("--smooth".into());
        }
        a
    };
    for (shot, smooth) in [(&plain, false), (&smoothed, true)] {
        let a = args(shot, smooth);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let out = view(Some(&x.display), &a, Duration::from_secs(300));
        let log = text(&out);
        assert!(out.status.success(), "--smooth {smooth}\n{log}");
        assert!(
            String::from_utf8_lossy(&out.stdout).contains("smoothing via host-copy"),
            "{log}"
        );
    }
    let (_, _, covered, shading) = coverage_and_shading(&smoothed);
    assert!(covered > 0.05 && shading > 10.0, "{covered} {shading}");
    let d = mean_difference(&plain, &smoothed);
    eprintln!("smoothed vs plain: {d:.3} levels on average");
    assert!(
        d > 0.2,
        "160 Taubin iterations changed the picture by only {d:.3} levels on average"
    );
}

#[test]
fn hidpi_renders_at_the_physical_size() {
    let x = Xvfb::start();
    let dir = tempfile::tempdir().expect("temp dir");
    let shot = dir.path().join("hidpi.png");
    let out = view_with(
        Some(&x.display),
        &[
            "--width",
            "640",
            "--height",
            "360",
            "--frames",
            "3",
            "--screenshot",
            shot.to_str().expect("utf-8"),
        ],
        &[("WINIT_X11_SCALE_FACTOR", "2")],
        Duration::from_secs(240),
    );
    assert!(out.status.success(), "{}", text(&out));
    let (w, h, covered, _) = coverage_and_shading(&shot);
    assert_eq!((w, h), (1280, 720), "640×360 logical at scale 2");
    assert!(covered > 0.05, "{covered}");
}

#[test]
fn view_without_a_display_fails_cleanly() {
    let out = view(None, &["--frames", "1"], Duration::from_secs(60));
    let log = text(&out);
    assert!(!out.status.success(), "{log}");
    assert!(!log.contains("panicked"), "{log}");
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no X11/Wayland display"),
        "{log}"
    );
    assert!(
        log.contains("pbrcl render"),
        "the message names the headless path\n{log}"
    );
}

#[test]
fn view_with_an_unreachable_display_fails_cleanly() {
    // A display number nobody serves (the highest X allows, by convention unused).
    let out = view(Some(":65530"), &["--frames", "1"], Duration::from_secs(60));
    let log = text(&out);
    assert!(!out.status.success(), "{log}");
    assert!(!log.contains("panicked"), "{log}");
    assert!(log.contains("no X11/Wayland display"), "{log}");
}

/// gl-sharing through GLX, as on the GPU machine's viewer: `--try-unlisted` asks every platform
/// the `--device` choice allows, in order, and the refusal gives each driver's answer to each
/// call; `--device gpu` asks no CPU platform at all (on the H200 it asked PoCL's CPU device and
/// stopped there).
#[test]
fn gl_sharing_under_glx_reports_each_drivers_answer_in_order() {
    let x = Xvfb::start();
    let args = [
        "--smooth",
        "--interop",
        "gl-sharing",
        "--try-unlisted",
        "--frames",
        "2",
    ];
    let out = view(Some(&x.display), &args, Duration::from_secs(120));
    let log = text(&out);
    assert_eq!(out.status.code(), Some(1), "{log}");
    assert!(!log.contains("panicked"), "{log}");
    // PoCL's answers, in the order the calls are made.
    let calls = [
        "[Portable Computing Language] clGetExtensionFunctionAddressForPlatform(clGetGLContextInfoKHR) → ",
        "; clGetGLContextInfoKHR(CL_CURRENT_DEVICE_FOR_GL_CONTEXT_KHR) → ",
        "; clCreateContext → CL_SUCCESS on ",
    ];
    let mut at = 0;
    for c in calls {
        let found = log[at..]
            .find(c)
            .unwrap_or_else(|| panic!("{c:?} not after byte {at}\n{log}"));
        at += found + c.len();
    }
    assert!(
        log.contains("pbrcl does not call clCreateFromGLBuffer on it"),
        "{log}"
    );
    // --device gpu leaves no device on this machine: said before any driver is asked.
    let mut gpu = args.to_vec();
    gpu.extend(["--device", "gpu"]);
    let out = view(Some(&x.display), &gpu, Duration::from_secs(120));
    let log = text(&out);
    assert_eq!(out.status.code(), Some(1), "{log}");
    assert!(!log.contains("clCreateContext →"), "{log}");
    assert!(
        log.contains("--device gpu leaves no OpenCL device to share the GL context with")
            || log.contains("no OpenCL GPU"),
        "{log}"
    );
}

/// winit's keyboard panics where xkbcommon finds no keymap data (seen on the GPU machine with a
/// carried Xvfb): the viewer checks first and says what to install or set.
#[test]
fn view_without_xkb_data_fails_cleanly_naming_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-xkb");
    let out = view_with(
        Some(":65530"),
        &["--frames", "1"],
        &[("XKB_CONFIG_ROOT", missing.to_str().unwrap())],
        Duration::from_secs(60),
    );
    let log = text(&out);
    assert_eq!(out.status.code(), Some(1), "{log}");
    assert!(!log.contains("panicked"), "{log}");
    assert!(log.contains("no XKB keyboard data"), "{log}");
    assert!(log.contains(missing.to_str().unwrap()), "{log}");
    assert!(log.contains("XKB_CONFIG_ROOT"), "{log}");
}

#[test]
fn view_rejects_bad_arguments_before_opening_a_window() {
    for args in [
        &["--frames", "0"][..],
        &["--iterations-per-frame", "0"],
        &["--lambda", "0.6", "--mu", "-0.5"],
        &["--width", "0"],
    ] {
        let out = view(None, args, Duration::from_secs(60));
        let log = text(&out);
        assert!(!out.status.success(), "{args:?}\n{log}");
        assert!(!log.contains("panicked"), "{args:?}\n{log}");
        assert!(
            !log.contains("no X11/Wayland display"),
            "{args:?}: arguments are checked first\n{log}"
        );
    }
}

#[test]
fn view_refuses_a_diverging_lambda_mu_with_the_prediction_unless_forced() {
    // λ = 0.99, μ = −1.0 satisfies 0 < λ < −μ, but f(k) = (1 − 0.99k)(1 + k) < −1 for
    // k > 1.38, and the default scene's mesh has k_max well above that: the transfer function
    // predicts divergence, so the viewer must refuse before the first frame.
    let x = Xvfb::start();
    let dir = tempfile::tempdir().expect("temp dir");
    let shot = dir.path().join("forced.png");
    let base = ["--frames", "2", "--interop", "host-copy", "--smooth"];
    let diverging = ["--lambda", "0.99", "--mu", "-1.0"];
    let args: Vec<&str> = base.iter().chain(diverging.iter()).copied().collect();
    let out = view(Some(&x.display), &args, Duration::from_secs(300));
    let log = text(&out);
    assert!(!out.status.success(), "{log}");
    assert!(!log.contains("panicked"), "{log}");
    assert!(
        log.contains("diverges") && log.contains("k_max") && log.contains("--force"),
        "the refusal carries the prediction and the way out\n{log}"
    );
    // The stable defaults print the prediction and run.
    let out = view(
        Some(&x.display),
        &["--frames", "2", "--interop", "host-copy", "--smooth"],
        Duration::from_secs(300),
    );
    let log = text(&out);
    assert!(out.status.success(), "{log}");
    assert!(log.contains("stability: k_max = "), "{log}");
    // --force runs it anyway, with a warning.
    let shot_arg = shot.display().to_string();
    let mut forced: Vec<&str> = args.clone();
    forced.extend(["--force", "--screenshot", shot_arg.as_str()]);
    let out = view(Some(&x.display), &forced, Duration::from_secs(300));
    let log = text(&out);
    assert!(out.status.success(), "{log}");
    assert!(log.contains("warning (--force)"), "{log}");
}

/// Issue 21 item 1: `pbrcl view x.glb` draws the file's own scene (its meshes, materials,
/// NORMALs and lights), the scene `pbrcl render x.glb` draws, not a welded single mesh.
#[test]
fn view_of_a_glb_shows_what_render_shows() {
    let x = Xvfb::start();
    let dir = tempfile::tempdir().expect("temp dir");
    let (shot, headless) = (dir.path().join("view.png"), dir.path().join("render.png"));
    let glb = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/gltf/showcase.glb");
    let glb = glb.to_str().expect("utf-8");
    let size = ["--width", "320", "--height", "240"];
    let mut args = vec![glb, "--frames", "2", "--screenshot"];
    args.push(shot.to_str().expect("utf-8"));
    args.extend(size);
    let out = view(Some(&x.display), &args, Duration::from_secs(240));
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("drawn as its own scene"),
        "smoothing is off on the unwelded scene: {}",
        text(&out)
    );
    let out = Command::new(env!("CARGO_BIN_EXE_pbrcl"))
        .args(["render", glb, "--samples", "4", "-o"])
        .arg(&headless)
        .args(size)
        .output()
        .expect("running pbrcl render");
    assert!(out.status.success(), "{}", text(&out));
    let d = mean_difference(&shot, &headless);
    eprintln!("view vs render of showcase.glb: {d:.3} levels on average");
    assert!(d < 1.0, "view and render of a .glb differ by {d:.2} levels");
}
