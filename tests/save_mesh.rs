//! `render --save-mesh` and `view --save-mesh` (the M key's writer) as a user runs them on
//! PoCL + llvmpipe: the mesh read back from the live GL buffers equals what `pbrcl compute`
//! writes for the same frames (fields and weights bit for bit, positions within float32's
//! rounding), in the input's vertex order and frame; outputs that cannot hold the fields
//! and scenes with several meshes are refused with the fix.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::cli::{assert_clean_failure, pbrcl, success_stdout};
use pbrcl::mesh::Mesh;

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("pbrcl-save-mesh-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn bits(m: &Mesh, name: &str) -> Vec<u32> {
    m.vertex_property(name)
        .unwrap_or_else(|| panic!("{}: no property {name}", m.source))
        .values
        .iter()
        .map(|x| x.to_bits())
        .collect()
}

/// `pbrcl compute` of the same kernels and frames on `input`.
fn computed(input: &str, kernel_args: &[&str], tag: &str) -> Mesh {
    let out = dir().join(format!("compute-{tag}.ply"));
    let mut args = vec![
        "compute",
        input,
        "--device",
        "pocl",
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend(kernel_args);
    let o = Command::new(env!("CARGO_BIN_EXE_pbrcl"))
        .args(&args)
        .current_dir(root())
        .output()
        .unwrap();
    success_stdout(&o, "compute");
    Mesh::load(&out).expect("compute's output loads")
}

/// The saved mesh equals compute's: same faces and vertex count, fields (and weights)
/// bit for bit, positions within 1e-6 of the diagonal.
fn assert_same(saved: &Mesh, want: &Mesh, weights: bool) {
    assert_eq!(saved.positions.len(), want.positions.len());
    assert_eq!(
        saved.triangles, want.triangles,
        "the input's faces, in order"
    );
    for name in ["quality", "field"] {
        assert_eq!(bits(saved, name), bits(want, name), "{name} bit for bit");
    }
    if weights {
        assert_eq!(bits(saved, "smooth_weight"), bits(want, "smooth_weight"));
    }
    let d = common::max_deviation(&saved.positions, &want.positions);
    assert!(d <= 1e-6 * want.diagonal(), "positions differ by {d:e}");
}

#[test]
fn render_save_mesh_is_computes_mesh_with_smoothing_and_weights() {
    let kernel = [
        "--kernel",
        "kernels/examples/feature_preserving.cl",
        "--param",
        "threshold=0.2",
        "--smooth",
        "6",
        "--frames",
        "8",
    ];
    let saved = dir().join("render.ply");
    let png = dir().join("render.png");
    let mut args = vec![
        "render",
        "assets/bunny.obj",
        "--device",
        "pocl",
        "--width",
        "64",
        "--height",
        "64",
        "-o",
        png.to_str().unwrap(),
        "--save-mesh",
        saved.to_str().unwrap(),
    ];
    args.extend(kernel);
    let o = Command::new(env!("CARGO_BIN_EXE_pbrcl"))
        .args(&args)
        .current_dir(root())
        .output()
        .unwrap();
    let stdout = success_stdout(&o, "render --save-mesh");
    assert!(
        stdout.contains("saved \"bunny.obj\"") && stdout.contains("field min"),
        "{stdout}"
    );
    let saved = Mesh::load(&saved).expect("the saved mesh loads");
    let input = Mesh::load(&root().join("assets/bunny.obj")).unwrap();
    // The file's frame: the same bounding box as the input's, not the GL buffers' centred one.
    let (s, i) = (saved.bounds(), input.bounds());
    for k in 0..3 {
        assert!(
            (s.0[k] - i.0[k]).abs() < 0.05 * input.diagonal(),
            "{s:?} vs {i:?}"
        );
    }
    assert_same(
        &saved,
        &computed("assets/bunny.obj", &kernel, "render"),
        true,
    );
}

#[test]
fn view_save_mesh_writes_the_shown_mesh_after_the_last_frame() {
    let saved = dir().join("view.ply");
    let kernel = ["--kernel", "kernels/examples/gaussian_curvature.cl"];
    let x = common::xvfb::Xvfb::start();
    let out = Command::new(env!("CARGO_BIN_EXE_pbrcl"))
        .args(["view", "assets/bunny.obj", "--device", "pocl"])
        .args(kernel)
        .args(["--frames", "3", "--width", "320", "--height", "180"])
        .arg("--save-mesh")
        .arg(&saved)
        .env("DISPLAY", &x.display)
        .env("LIBGL_ALWAYS_SOFTWARE", "1")
        .env_remove("WAYLAND_DISPLAY")
        .current_dir(root())
        .output()
        .unwrap();
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{text}");
    assert!(text.contains("M: save the mesh"), "the keys line: {text}");
    assert!(text.contains("saved \"bunny.obj\""), "{text}");
    let saved = Mesh::load(&saved).expect("the saved mesh loads");
    // The angle defect depends on the positions alone: any frame count gives the same field.
    assert_same(
        &saved,
        &computed("assets/bunny.obj", &kernel, "view"),
        false,
    );
}

#[test]
fn view_help_names_the_save_key() {
    let o = pbrcl(&["view", "--help"]);
    let help = success_stdout(&o, "view --help");
    assert!(help.contains("M: save the mesh"), "{help}");
    assert!(help.contains("--save-mesh"), "{help}");
}

#[test]
fn save_mesh_refuses_obj_and_scenes_of_several_meshes() {
    let o = pbrcl(&[
        "render",
        "--save-mesh",
        dir().join("x.obj").to_str().unwrap(),
        "-o",
        dir().join("x.png").to_str().unwrap(),
    ]);
    assert_clean_failure(&o, &["x.obj", "PLY vertex properties", ".ply"]);
    let scene: &Path = Path::new("assets/scenes/user_kernels.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_pbrcl"))
        .args(["render", scene.to_str().unwrap(), "--device", "pocl"])
        .args(["--width", "32", "--height", "32", "-o"])
        .arg(dir().join("two.png"))
        .arg("--save-mesh")
        .arg(dir().join("two.ply"))
        .current_dir(root())
        .output()
        .unwrap();
    assert_clean_failure(&o, &["--save-mesh", "2 meshes", "a mesh file holds one"]);
    assert!(!dir().join("two.ply").exists(), "nothing half-written");
}
