//! User kernels through the renderer on PoCL + llvmpipe: `render --kernel` and a scene's
//! `[[actor.compute]]` against golden PNGs (field colour map and legend), bad kernels as
//! command errors (no panic, the last good image written), and the hot-reload watcher.

mod common;

use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

use pbrcl::compute::user::{Clock, UserKernelSpec};
use pbrcl::compute::DeviceChoice;
use pbrcl::engine::components::{ComputeRequest, ReloadError, Reloaded, UserCompute};
use pbrcl::interop::InteropChoice;
use pbrcl::mesh::generate;
use pbrcl::platform::GlContext;
use pbrcl::render::GpuMesh;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn out_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("pbrcl-user-render-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `pbrcl render ARGS -o OUT` at 480×270 and compares OUT with tests/golden/NAME.png.
fn golden(name: &str, args: &[&str]) {
    let out = out_dir().join(format!("{name}.png"));
    let o = Command::new(env!("CARGO_BIN_EXE_pbrcl"))
        .args([
            "render", "--width", "480", "--height", "270", "--device", "pocl", "-o",
        ])
        .arg(&out)
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{name}: {stderr}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("kernels "), "the summary line: {stdout}");
    let actual = image::open(&out).unwrap().to_rgba8();
    common::golden::check_image(name, &actual, "the pbrcl binary's GL");
}

#[test]
fn mean_curvature_golden() {
    golden(
        "user_mean_curvature",
        &[
            "assets/bunny.obj",
            "--kernel",
            "kernels/examples/mean_curvature.cl",
            "--param",
            "cotangent=1",
            "--field-range",
            "0,2",
        ],
    );
}

/// The angle defect (issue 22 item 6a) on the scanned bunny.
#[test]
fn gaussian_curvature_golden() {
    golden(
        "user_gaussian_curvature",
        &[
            "assets/bunny.obj",
            "--kernel",
            "kernels/examples/gaussian_curvature.cl",
            // `=`: a value starting with `-` is not read as a flag.
            "--field-range=-0.2,0.2",
        ],
    );
}

/// Feature-preserving smoothing (item 6b): the noisy cube after 50 frames of Taubin steered
/// by the kernel's weights, its creases kept (the field is κ, bright on the creases).
#[test]
fn feature_preserving_golden() {
    golden(
        "user_feature_preserving",
        &[
            "assets/scenes/feature_cube.toml",
            "--kernel",
            "kernels/examples/feature_preserving.cl",
            "--param",
            "threshold=0.17",
            "--smooth",
            "50",
            "--frames",
            "50",
            "--field-range",
            "0,0.4",
        ],
    );
}

#[test]
fn heat_golden_from_a_scene() {
    let scene = out_dir().join("heat.toml");
    let kernel = root().join("kernels/examples/heat.cl");
    std::fs::write(
        &scene,
        format!(
            r#"
[[actor]]
name = "camera"
position = [0.0, 0.3, 4.0]
look_at = [0.0, 0.0, 0.0]
camera = {{ fov_deg = 35.0 }}

[[actor]]
light = {{ kind = "directional", intensity = 3.0 }}
rotation_deg = [-40.0, 30.0, 0.0]

[[actor]]
name = "bunny"
mesh = {{ path = "embedded:bunny", fit = 2.0 }}
material = {{ roughness = 0.5 }}

[[actor.compute]]
kernel = "{}"
params = {{ seed = 0, rate = 0.9 }}
field_range = [0.0, 0.3]
"#,
            kernel.display()
        ),
    )
    .unwrap();
    golden("user_heat", &[scene.to_str().unwrap(), "--frames", "300"]);
}

fn render_err(name: &str, kernel_text: &str, extra: &[&str]) -> (bool, String, PathBuf) {
    let dir = out_dir();
    let k = dir.join(format!("{name}.cl"));
    std::fs::write(&k, kernel_text).unwrap();
    let out = dir.join(format!("{name}.png"));
    let _ = std::fs::remove_file(&out);
    let o = Command::new(env!("CARGO_BIN_EXE_pbrcl"))
        .args([
            "render", "--width", "160", "--height", "90", "--device", "pocl", "-o",
        ])
        .arg(&out)
        .arg(root().join("assets/bunny.obj"))
        .arg("--kernel")
        .arg(&k)
        .args(extra)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!stderr.contains("panicked"), "{stderr}");
    (o.status.success(), stderr, out)
}

#[test]
fn a_kernel_that_does_not_build_is_a_clear_command_error() {
    let (ok, err, out) = render_err(
        "nobuild",
        "__kernel void k(__global float* field)\n{\n    field[0] = nope;\n}\n",
        &[],
    );
    assert!(!ok);
    assert!(err.contains("nobuild.cl:3:"), "file:line in\n{err}");
    assert!(err.contains("fix:"), "{err}");
    assert!(!out.exists(), "no image for a kernel that never ran");
}

#[test]
fn a_nan_kernel_fails_the_command_after_writing_the_last_good_image() {
    let (ok, err, out) = render_err(
        "nan",
        "__kernel void k(__global float4* positions, const uint frame) {\n  if (frame == 1 && get_global_id(0) == 3) positions[3].x = 0.0f / 0.0f;\n}\n",
        &["--frames", "3"],
    );
    assert!(!ok);
    assert!(err.contains("NaN or Inf at vertex 3 (frame 1)"), "{err}");
    assert!(err.contains("last good state"), "{err}");
    assert!(out.exists(), "the image of the last good state");
}

/// The viewer's watcher: saving the file rebuilds it; a broken save keeps the old program.
#[test]
fn saving_a_kernel_reloads_it() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let mut gpu = GpuMesh::upload(gl, &generate::icosphere(2, 1.0)).unwrap();
    let dir = out_dir().join("watch");
    std::fs::create_dir_all(&dir).unwrap();
    let k = dir.join("live.cl");
    let text = |v: &str| {
        format!("__kernel void live(__global float* field, const uint vertex_count) {{ uint i = get_global_id(0); if (i < vertex_count) field[i] = {v}; }}\n")
    };
    std::fs::write(&k, text("1.0f")).unwrap();
    let request = ComputeRequest {
        specs: vec![UserKernelSpec::new(&k)],
        ..Default::default()
    };
    let mut c = UserCompute::new(
        &ctx,
        &mut gpu,
        &request,
        InteropChoice::Auto,
        DeviceChoice::Pocl,
    )
    .unwrap();
    c.watch().unwrap();
    c.step(gl, Clock::fixed(0)).unwrap();
    let field = |gpu: &GpuMesh| -> Vec<f32> {
        gpu.read_vec4_words(gl, gpu.normal_vbo)
            .chunks_exact(4)
            .map(|w| f32::from_bits(w[3]))
            .collect()
    };
    // Through interop: the field reached the GL normal buffer's w.
    let vbo_field = field(&gpu);
    assert!(vbo_field.iter().all(|&f| f == 1.0), "{:?}", &vbo_field[..4]);
    // Saved as editors do: a new file renamed over the old one.
    let save = |v: &str| {
        let tmp = dir.join("live.cl.tmp");
        std::fs::write(&tmp, text(v)).unwrap();
        std::fs::rename(&tmp, &k).unwrap();
    };
    // Every rebuild until one satisfies `done` (10 s at most).
    let wait_for = |c: &mut UserCompute, done: &dyn Fn(&Result<Reloaded, ReloadError>) -> bool| {
        let t = Instant::now();
        let mut seen = Vec::new();
        while t.elapsed() < Duration::from_secs(10) {
            for r in c.poll_reload() {
                if done(&r) {
                    return Some(r);
                }
                seen.push(r);
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        panic!("no such rebuild in 10 s: {seen:?}");
    };
    save("oops");
    let r = wait_for(&mut c, &|r| r.is_err());
    assert!(
        matches!(&r, Some(Err(e)) if e.to_string().contains("live.cl:1:") && e.to_string().contains("previous build keeps running")),
        "{r:?}"
    );
    c.step(gl, Clock::fixed(0)).unwrap();
    assert!(
        field(&gpu).iter().all(|&f| f == 1.0),
        "the last good program still runs"
    );
    save("2.0f");
    wait_for(&mut c, &|r| r.is_ok());
    c.step(gl, Clock::fixed(0)).unwrap();
    assert!(
        field(&gpu).iter().all(|&f| f == 2.0),
        "the saved program runs"
    );
    c.destroy(gl);
}

#[test]
fn bench_frame_times_user_kernels_in_a_phase_of_their_own() {
    let o = Command::new(env!("CARGO_BIN_EXE_pbrcl"))
        .args([
            "bench", "frame", "sphere:3", "--frames", "3", "--warmup", "1", "--width", "64",
        ])
        .args(["--height", "36", "--device", "pocl", "--json", "--kernel"])
        .arg(root().join("kernels/examples/heat.cl"))
        .args(["--param", "seed=0", "--param", "rate=0.5"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let u = &v["user_kernels"];
    assert_eq!(u["entries"], serde_json::json!(["heat"]), "{u}");
    assert!(
        u["kernels_ms"]["median"].as_f64().is_some_and(|m| m > 0.0),
        "{u}"
    );
    assert!(
        u["frame_ms"]["median"].as_f64().is_some_and(|m| m > 0.0),
        "{u}"
    );
    // And the same kernel after Taubin on one chain, each stage timed.
    let w = &u["with_smoothing"];
    for stage in ["laplacian_ms", "kernels_ms", "normals_ms", "frame_ms"] {
        assert!(
            w[stage]["median"].as_f64().is_some_and(|m| m > 0.0),
            "{stage}: {w}"
        );
    }
    // The smoothing chain (pong, CSRs, faces, face normals) costs device memory the
    // kernels alone do not.
    assert!(
        w["device_bytes_per_vertex"].as_f64().unwrap()
            > u["device_bytes_per_vertex"].as_f64().unwrap() + 16.0,
        "{u}"
    );
    // The Taubin phases still ran, as without --kernel.
    assert!(v["smoothing_with_render_ms"]["median"]
        .as_f64()
        .is_some_and(|m| m > 0.0));
}

/// A kernel moving positions and writing the field (NaN at vertex 11 on frame 3), five frames
/// through backend `a` and through `b` on `device`: the GL buffers must agree bit for bit
/// (the field in normals.w, the NaN frame undone in both).
fn backends_agree(a: InteropChoice, b: InteropChoice, device: DeviceChoice) {
    let dir = out_dir().join(format!("agree-{a:?}"));
    std::fs::create_dir_all(&dir).unwrap();
    let k = dir.join("move.cl");
    std::fs::write(
        &k,
        "__kernel void mv(__global float4* positions, __global float* field, const uint vertex_count, const uint frame) {\n  uint i = get_global_id(0);\n  if (i >= vertex_count) return;\n  positions[i].y += 0.001f * (float)(i % 7);\n  field[i] = (float)i * 0.25f + (float)frame;\n  if (frame == 3 && i == 11) positions[i].x = 1.0f / 0.0f;\n}\n",
    )
    .unwrap();
    let run = |choice: InteropChoice| -> (Vec<u32>, Vec<u32>, String) {
        let ctx = common::gl_context();
        let gl = ctx.gl();
        let mut gpu = GpuMesh::upload(gl, &generate::icosphere(4, 1.0)).unwrap();
        let request = ComputeRequest {
            specs: vec![UserKernelSpec::new(&k)],
            ..Default::default()
        };
        let mut c = UserCompute::new(&ctx, &mut gpu, &request, choice, device).unwrap();
        assert_eq!(c.backend().to_string(), choice.to_string());
        for frame in 0..5 {
            c.step(gl, Clock::fixed(frame)).unwrap();
        }
        let errors = c.take_errors().join("\n");
        let out = (
            gpu.read_vec4_words(gl, gpu.position_vbo),
            gpu.read_vec4_words(gl, gpu.normal_vbo),
            errors,
        );
        c.destroy(gl);
        out
    };
    let (p_ext, n_ext, e_ext) = run(a);
    let (p_host, n_host, e_host) = run(b);
    assert!(
        e_ext.contains("NaN or Inf at vertex 11 (frame 3)"),
        "{e_ext}"
    );
    assert!(
        e_host.contains("NaN or Inf at vertex 11 (frame 3)"),
        "{e_host}"
    );
    assert!(
        p_ext.iter().all(|&w| f32::from_bits(w).is_finite()),
        "no NaN reached GL"
    );
    assert_eq!(p_ext, p_host, "positions");
    assert_eq!(n_ext, n_host, "normals and the field in w");
    // Frames 0..2 ran (frame 3 undone, then stopped): the field is i/4 + 2.
    assert_eq!(f32::from_bits(n_ext[4 * 8 + 3]), 8.0 * 0.25 + 2.0);
}

#[test]
fn mapped_gives_host_copys_buffers_bit_for_bit() {
    backends_agree(
        InteropChoice::Mapped,
        InteropChoice::HostCopy,
        DeviceChoice::Pocl,
    );
}

/// The GPU machine's check (scripts/device/ignored-tests.sh).
#[test]
#[ignore = "needs an OpenCL GPU with cl_khr_external_memory_opaque_fd and GL_EXT_memory_object_fd (NVIDIA); scripts/device/ignored-tests.sh"]
fn external_memory_gives_host_copys_buffers_bit_for_bit() {
    backends_agree(
        InteropChoice::ExternalMemory,
        InteropChoice::HostCopy,
        DeviceChoice::Gpu,
    );
}

#[test]
fn the_example_scene_runs_two_meshes_with_a_legend_each() {
    let out = out_dir().join("scene.png");
    let o = Command::new(env!("CARGO_BIN_EXE_pbrcl"))
        .args([
            "render",
            "assets/scenes/user_kernels.toml",
            "--frames",
            "30",
            "--device",
            "pocl",
        ])
        .args(["--width", "640", "--height", "360", "-o"])
        .arg(&out)
        .current_dir(root())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{text}");
    assert!(
        text.contains("kernels heat on \"bunny\"") && text.contains("kernels wave on \"sphere\""),
        "{text}"
    );
    let img = image::open(&out).unwrap().to_rgb8();
    // Two legend panels stacked bottom left (42 px high at 360 px, 4 px apart): the right
    // end of each bar is viridis' yellow.
    for slot in 0..2 {
        let y = 360 - 8 - 42 + 21 - slot * 46;
        let p = img.get_pixel(8 + 190, y);
        assert!(
            p[0] > 200 && p[1] > 200 && p[2] < 100,
            "legend {slot}: {p:?}"
        );
    }
}
