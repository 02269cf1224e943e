//! `pbrcl render --smooth`: the picture changes with smoothing, is the same across runs, and
//! an interop backend that cannot work here is a clean error, not a panic.

mod common;

use std::path::Path;

fn render(dir: &Path, name: &str, extra: &[&str]) -> std::process::Output {
    render_at(dir, name, "160", "120", extra)
}

fn render_at(dir: &Path, name: &str, w: &str, h: &str, extra: &[&str]) -> std::process::Output {
    let out = dir.join(name);
    common::cli::command(&["render", "--width", w, "--height", h, "--samples", "1"])
        .args(["--device", "pocl", "-o"])
        .arg(&out)
        .args(extra)
        .output()
        .expect("run pbrcl")
}

fn pixels(path: &Path) -> Vec<u8> {
    image::open(path).expect("a PNG").to_rgba8().into_raw()
}

#[test]
fn smooth_changes_the_picture_and_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    for (name, extra) in [
        ("plain.png", &[][..]),
        ("a.png", &["--smooth", "5"][..]),
        ("b.png", &["--smooth", "5", "--interop", "host-copy"][..]),
    ] {
        let o = render(dir.path(), name, extra);
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let (plain, a, b) = (
        pixels(&dir.path().join("plain.png")),
        pixels(&dir.path().join("a.png")),
        pixels(&dir.path().join("b.png")),
    );
    assert_eq!(a.len(), 160 * 120 * 4);
    assert_eq!(a, b, "two runs of --smooth 5 differ");
    let changed = plain
        .chunks_exact(4)
        .zip(a.chunks_exact(4))
        .filter(|(p, q)| p != q)
        .count();
    assert!(
        changed > 50,
        "smoothing changed only {changed} pixels of the bunny"
    );
}

#[test]
fn unavailable_interop_is_a_clean_error() {
    let dir = tempfile::tempdir().unwrap();
    for backend in ["gl-sharing", "external-memory"] {
        let o = render(
            dir.path(),
            "x.png",
            &["--smooth", "2", "--interop", backend],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{backend}: {err}");
        assert!(!err.contains("panicked"), "{backend}: {err}");
        assert!(
            err.contains(&format!("the {backend} interop backend is not available")),
            "{backend}: {err}"
        );
        assert!(!dir.path().join("x.png").exists());
    }
    // Without the flag gl-sharing refuses before asking the driver, and says how to ask it.
    let o = render(
        dir.path(),
        "x.png",
        &["--smooth", "2", "--interop", "gl-sharing"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no OpenCL device lists cl_khr_gl_sharing"),
        "{err}"
    );
    assert!(
        err.contains("--try-unlisted asks the driver anyway"),
        "{err}"
    );
    // With it, PoCL is asked: it accepts the GL properties (its answer), and pbrcl stops
    // before PoCL's unimplemented clCreateFromGLBuffer, which would exit the process.
    let o = render(
        dir.path(),
        "x.png",
        &["--smooth", "2", "--interop", "gl-sharing", "--try-unlisted"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--try-unlisted: clCreateContext with the GL context's properties succeeded"),
        "{err}"
    );
    assert!(err.contains("Portable Computing Language"), "{err}");
    assert!(!dir.path().join("x.png").exists());
    let o = render(
        dir.path(),
        "y.png",
        &["--smooth", "2", "--method", "taubin", "--mu", "-0.1"],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("|μ|"));
}

/// `--layout ring` and `--layout csr` both smooth the picture and give nearly the same image
/// (they differ only in float32 summation order), and the default is ring. At 160 × 120 with 5
/// frames the two layouts' PNGs are byte-identical, so nothing there could tell them apart:
/// at 320 × 240 after 50 frames they differ in some pixels, so `default == ring` and
/// `default != csr` both say which layout ran. The ring layout cannot pin, so
/// `--layout ring --pin-boundary` is refused with the fix.
#[test]
fn both_layouts_render_the_default_is_ring_and_ring_refuses_pinning() {
    let dir = tempfile::tempdir().unwrap();
    for (name, extra) in [
        ("ring.png", &["--smooth", "50", "--layout", "ring"][..]),
        ("csr.png", &["--smooth", "50", "--layout", "csr"][..]),
        ("default.png", &["--smooth", "50"][..]),
        ("pinned.png", &["--smooth", "5", "--pin-boundary"][..]),
    ] {
        let o = render_at(dir.path(), name, "320", "240", extra);
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let (ring, csr, default) = (
        pixels(&dir.path().join("ring.png")),
        pixels(&dir.path().join("csr.png")),
        pixels(&dir.path().join("default.png")),
    );
    assert_eq!(ring.len(), 320 * 240 * 4);
    let differing = ring
        .chunks_exact(4)
        .zip(csr.chunks_exact(4))
        .filter(|(p, q)| p != q)
        .count();
    assert!(
        differing > 0,
        "ring and csr give identical pixels here: this size no longer tells the layouts apart"
    );
    assert!(default == ring, "the live default layout is ring");
    assert!(default != csr, "the live default layout is not csr");
    let max = ring
        .iter()
        .zip(&csr)
        .map(|(a, b)| a.abs_diff(*b))
        .max()
        .unwrap_or(0);
    assert!(
        max <= 8 && differing < 800,
        "ring vs csr: max |Δ| {max}, {differing} pixels differ"
    );
    let o = render(
        dir.path(),
        "refused.png",
        &["--smooth", "2", "--layout", "ring", "--pin-boundary"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("--layout ring cannot pin boundaries"), "{err}");
    assert!(!dir.path().join("refused.png").exists());
}

/// `pbrcl interop-probe`, the GPU machine's check, runs here too (host-copy on PoCL): GL buffers
/// bit-exact against the kernels alone in both layouts, and GL still works after each
/// teardown step (on NVIDIA that step caught the last Vulkan instance taking EGL with it).
#[test]
fn interop_probe_is_bit_exact_and_gl_survives_teardown_here() {
    for layout in ["csr", "ring"] {
        let o = common::cli::pbrcl(&[
            "interop-probe",
            "assets/dragon_5k.obj",
            "--interop",
            "host-copy",
            "--device",
            "pocl",
            "--gl",
            "auto",
            "--frames",
            "3",
            "--cycles",
            "5",
            "--layout",
            layout,
        ]);
        let r = common::cli::json_of(&o, layout);
        assert_eq!(r["layout"], layout);
        assert_eq!(r["host-copy_vs_kernels_alone"]["bit_exact"], true, "{r}");
        assert_eq!(r["gl_survives_teardown"], true, "{r}");
        let steps = r["teardown"].as_array().expect("teardown steps");
        assert!(steps.len() >= 6, "{r}");
        assert!(steps.iter().all(|s| s["gl"] == "ok"), "{r}");
    }
}

/// `value unit` of the stage line (`12.3 ms`) in ms.
fn stage_ms(text: &str) -> f64 {
    let v = text.trim().trim_end_matches(" ms");
    v.parse()
        .unwrap_or_else(|_| panic!("a stage time in ms, not '{text}'"))
}

#[test]
fn the_stages_of_render_smooth_add_up_to_its_wall_time() {
    let dir = tempfile::tempdir().unwrap();
    let t = std::time::Instant::now();
    let o = render(dir.path(), "s.png", &["assets/bunny.obj", "--smooth", "3"]);
    let wall_ms = t.elapsed().as_secs_f64() * 1e3;
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix("stages: "))
        .unwrap_or_else(|| panic!("no stages line in:\n{stdout}"));
    println!("{line}; the test saw {wall_ms:.0} ms");
    let mut named = 0.0;
    let mut total = None;
    let mut names = Vec::new();
    for part in line.split(", ") {
        let i = part
            .find(|c: char| c.is_ascii_digit())
            .unwrap_or_else(|| panic!("NAME VALUE ms, not '{part}'"));
        let (name, value) = (part[..i].trim(), &part[i..]);
        if name == "total" {
            total = Some(stage_ms(value));
        } else {
            named += stage_ms(value);
            names.push(name.to_string());
        }
    }
    let total = total.expect("a total");
    for want in ["GL context", "scene", "smoothing set-up", "render", "write"] {
        assert!(names.iter().any(|n| n == want), "no '{want}' in {line}");
    }
    // Stages under 0.5 ms are left out of the line: at most one a name.
    assert!(
        (total - named).abs() <= 0.05 * total,
        "named {named:.1} ms of {total:.1} ms"
    );
    // The command's own total is the process, less its start and exit.
    assert!(
        total <= wall_ms && total >= 0.5 * wall_ms,
        "total {total:.0} ms, process {wall_ms:.0} ms"
    );
}
