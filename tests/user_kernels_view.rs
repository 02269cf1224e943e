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
