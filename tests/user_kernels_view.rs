//! `pbrcl view --kernel` in a real window (Xvfb through `xvfb-run`, Mesa llvmpipe): the
//! kernel runs, its files are watched, and the screenshot carries the field's legend.
//! `xvfb-run` missing fails the test with the package to install, never a skip.

use std::path::PathBuf;
use std::process::Command;

#[test]
fn view_runs_a_kernel_and_its_screenshot_has_the_legend() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let shot = std::env::temp_dir().join(format!("pbrcl-view-kernel-{}.png", std::process::id()));
    let out = Command::new("xvfb-run")
        .args([
            "-a",
            "-s",
            "-screen 0 1280x720x24",
            "env",
            "LIBGL_ALWAYS_SOFTWARE=1",
        ])
        .arg(env!("CARGO_BIN_EXE_pbrcl"))
        .args([
            "view",
            "assets/bunny.obj",
            "--device",
            "pocl",
            "--kernel",
            "kernels/examples/heat.cl",
        ])
        .args([
            "--param",
            "seed=0",
            "--param",
            "rate=0.9",
            "--field-range",
            "0,0.05",
        ])
        .args([
            "--frames",
            "20",
            "--width",
            "640",
            "--height",
            "360",
            "--screenshot",
        ])
        .arg(&shot)
        .env_remove("WAYLAND_DISPLAY")
        .current_dir(&root)
        .output()
        .unwrap_or_else(|e| {
            panic!("xvfb-run: {e} (apt-get install xvfb xauth; `make test` installs them)")
        });
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("kernels heat on") && text.contains("watching for saves"),
        "{text}"
    );
    assert!(
        text.contains("no smoothing (the mesh runs user kernels"),
        "{text}"
    );
    let img = image::open(&shot).unwrap().to_rgb8();
    let _ = std::fs::remove_file(&shot);
    // The legend's bar, bottom left (legend::draw at 360 px: 8 px margin, panel 42 px high,
    // bar from 17 to 26 px below its top): its left end dark violet, its right end yellow.
    let (h, bar_y) = (img.height(), 360 - 8 - 42 + 21);
    assert_eq!(h, 360);
    let left = img.get_pixel(8 + 6, bar_y);
    let right = img.get_pixel(8 + 190, bar_y);
    assert!(
        left[2] > left[1] && left[0] > left[1],
        "viridis starts violet: {left:?}"
    );
    assert!(
        right[0] > 200 && right[1] > 200 && right[2] < 100,
        "and ends yellow: {right:?}"
    );
}

#[test]
fn view_smooths_before_the_kernel_with_smooth() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let out = Command::new("xvfb-run")
        .args([
            "-a",
            "-s",
            "-screen 0 1280x720x24",
            "env",
            "LIBGL_ALWAYS_SOFTWARE=1",
        ])
        .arg(env!("CARGO_BIN_EXE_pbrcl"))
        .args([
            "view",
            "assets/bunny.obj",
            "--device",
            "pocl",
            "--smooth",
            "--kernel",
            "kernels/examples/mean_curvature.cl",
            "--param",
            "cotangent=0",
        ])
        .args(["--frames", "10", "--width", "640", "--height", "360"])
        .env_remove("WAYLAND_DISPLAY")
        .current_dir(&root)
        .output()
        .unwrap_or_else(|e| {
            panic!("xvfb-run: {e} (apt-get install xvfb xauth; `make test` installs them)")
        });
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{text}");
    assert!(text.contains("kernels mean_curvature on"), "{text}");
    assert!(text.contains("then the user kernels"), "{text}");
    assert!(!text.contains("no smoothing"), "{text}");
}

/// The M key in a live window (issue 22, item 2): `view --kernel` under Xvfb, a real key press
/// through XTEST (xdotool), and the PLY it writes holds the same field, bit for bit, as
/// `render --save-mesh` after the same number of frames (the header says how many).
#[test]
fn the_m_key_saves_what_the_window_shows() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("pbrcl-view-mkey-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let bunny = root.join("assets/bunny.obj");
    let heat = root.join("kernels/examples/heat.cl");
    let kernel_args = |c: &mut Command| {
        c.arg(&bunny)
            .args(["--device", "pocl", "--kernel"])
            .arg(&heat)
            .args(["--param", "seed=0", "--param", "rate=0.9"]);
    };
    // The window runs until Q; the script presses M once the window is up, waits for the file,
    // then presses Q. Each wait is bounded (a missing window or file ends the script non-zero).
    let script = r#"
        "$PBRCL" view "$@" --width 320 --height 180 --no-vsync &
        pid=$!
        wid=$(timeout 60 xdotool search --sync --onlyvisible --name pbrcl | head -n 1)
        [ -n "$wid" ] || { echo "no pbrcl window appeared"; kill $pid; exit 3; }
        sleep 1
        xdotool windowfocus --sync "$wid"
        xdotool key --clearmodifiers m
        for i in $(seq 1 300); do ls pbrcl-*.ply >/dev/null 2>&1 && break; sleep 0.1; done
        ls pbrcl-*.ply >/dev/null 2>&1 || { echo "M wrote no pbrcl-*.ply"; kill $pid; exit 4; }
        sleep 0.5
        xdotool key --clearmodifiers q
        for i in $(seq 1 100); do kill -0 $pid 2>/dev/null || break; sleep 0.1; done
        kill -0 $pid 2>/dev/null && { echo "Q did not close the window"; kill $pid; exit 5; }
        wait $pid
    "#;
    let mut c = Command::new("xvfb-run");
    c.args([
        "-a",
        "-s",
        "-screen 0 1280x720x24",
        "bash",
        "-c",
        script,
        "view",
    ])
    .env("PBRCL", env!("CARGO_BIN_EXE_pbrcl"))
    .env("LIBGL_ALWAYS_SOFTWARE", "1")
    .env_remove("WAYLAND_DISPLAY")
    .current_dir(&dir);
    kernel_args(&mut c);
    let out = c.output().unwrap_or_else(|e| {
        panic!("xvfb-run: {e} (apt-get install xvfb xauth xdotool; `make test` installs them)")
    });
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        !text.contains("xdotool: command not found"),
        "xdotool is missing: apt-get install xdotool (`make test` installs it)\n{text}"
    );
    assert!(out.status.success(), "{text}");
    let saved: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ply"))
        .collect();
    assert_eq!(
        saved.len(),
        1,
        "one PLY from one M press: {saved:?}\n{text}"
    );
    let live = std::fs::read(&saved[0]).unwrap();
    let header = String::from_utf8_lossy(&live[..live.len().min(2048)]).to_string();
    let frames: u32 = header
        .split("view after ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no frame count in the header:\n{header}"));
    assert!(frames >= 1, "{header}");
    // The same frames through `render`, no window: the field must be the same bits.
    let again = dir.join("render.ply");
    let mut r = Command::new(env!("CARGO_BIN_EXE_pbrcl"));
    r.arg("render");
    kernel_args(&mut r);
    r.args([
        "--frames",
        &frames.to_string(),
        "--width",
        "64",
        "--height",
        "64",
    ])
    .arg("-o")
    .arg(dir.join("r.png"))
    .arg("--save-mesh")
    .arg(&again);
    let o = r.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let field = |p: &std::path::Path| -> Vec<f32> {
        let m = pbrcl::mesh::Mesh::load(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        m.vertex_property("field")
            .unwrap_or_else(|| panic!("{}: no property field", p.display()))
            .values
            .clone()
    };
    let (a, b) = (field(&saved[0]), field(&again));
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(a.len(), b.len());
    let differing = a
        .iter()
        .zip(&b)
        .filter(|(x, y)| x.to_bits() != y.to_bits())
        .count();
    assert_eq!(
        differing,
        0,
        "after {frames} frames: live vs render fields differ in {differing} of {} vertices",
        a.len()
    );
    let warm = a.iter().filter(|&&x| x > 0.0).count();
    assert!(
        warm > 1,
        "heat spread from the seed: {warm} vertices above 0"
    );
    eprintln!(
        "M after {frames} frames: {} vertices, {warm} warmed, the field bit for bit render's",
        a.len()
    );
}
