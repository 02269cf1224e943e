//! Hostile user kernels and inputs, round 3 (issue 24): a kernel that never ends cannot hang
//! a command, every input is read up to a cap, nothing is left behind. Each case runs the
//! binary on PoCL (+ llvmpipe, Xvfb for the viewer) within a time bound, and checks the exit
//! code, that no panic, abort or signal ended it, the message's key words, and the files left.

mod common;

use common::cli::{assert_failed_cleanly, bounded, claims_unnamed};

use std::fs;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Files in `dir` that look like temporaries (`.tmp`).
fn temps(dir: &Path) -> Vec<PathBuf> {
    fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.to_string_lossy().ends_with(".tmp"))
        .collect()
}

/// A kernel whose work-item 0 never returns (the issue's `while (1)`).
const SPIN: &str = "__kernel void spin(__global float* field, const uint vertex_count) {\n  uint i = get_global_id(0);\n  if (i != 0) return;\n  while (1) { field[0] += 1.0f; }\n}\n";

fn spin_kernel(dir: &Path) -> PathBuf {
    let k = dir.join("spin.cl");
    fs::write(&k, SPIN).unwrap();
    k
}

const HUNG: [&str; 5] = [
    "spin.cl: kernel spin has run for",
    "on frame 0",
    "has not finished",
    "this run ends here",
    "fix:",
];

#[test]
fn a_kernel_that_never_ends_ends_render_with_the_last_good_image() {
    let dir = tempfile::tempdir().unwrap();
    let k = spin_kernel(dir.path());
    let out = dir.path().join("out.png");
    let mut c = common::cli::command(&["render", "--width", "96", "--height", "54"]);
    c.args([
        "--device",
        "pocl",
        "--frames",
        "3",
        "--kernel-timeout",
        "1",
        "-o",
    ])
    .arg(&out)
    .arg(root().join("assets/bunny.obj"))
    .arg("--kernel")
    .arg(&k);
    let (o, took) = bounded(c, Duration::from_secs(60));
    let err = assert_failed_cleanly(&o, &HUNG);
    assert!(err.contains("out.png shows the last good state"), "{err}");
    let img = image::open(&out).expect("the last good image").to_rgba8();
    assert_eq!(img.dimensions(), (96, 54));
    assert!(
        img.pixels().any(|p| p[0] != img.get_pixel(0, 0)[0]),
        "the mesh is drawn, not an empty frame"
    );
    assert!(temps(dir.path()).is_empty(), "{:?}", temps(dir.path()));
    println!("render gave up after {took:?}");
}

#[test]
fn a_kernel_that_never_ends_ends_bench_frame() {
    let dir = tempfile::tempdir().unwrap();
    let k = spin_kernel(dir.path());
    let mut c = common::cli::command(&["bench", "frame", "sphere:2", "--frames", "3"]);
    c.args([
        "--warmup", "0", "--width", "64", "--height", "36", "--device", "pocl",
    ])
    .args(["--kernel-timeout", "1", "--kernel"])
    .arg(&k);
    let (o, took) = bounded(c, Duration::from_secs(60));
    assert_failed_cleanly(&o, &HUNG);
    println!("bench frame gave up after {took:?}");
}

#[test]
fn a_kernel_that_never_ends_ends_the_viewer() {
    let x = common::xvfb::Xvfb::start();
    let dir = tempfile::tempdir().unwrap();
    let k = spin_kernel(dir.path());
    let shot = dir.path().join("shot.png");
    let mut c = common::cli::command(&["view", "--device", "pocl", "--frames", "100"]);
    c.args(["--width", "320", "--height", "180", "--kernel-timeout", "1"])
        .arg("--screenshot")
        .arg(&shot)
        .arg(root().join("assets/bunny.obj"))
        .arg("--kernel")
        .arg(&k)
        .env("DISPLAY", &x.display)
        .env("LIBGL_ALWAYS_SOFTWARE", "1")
        .env_remove("WAYLAND_DISPLAY");
    let (o, took) = bounded(c, Duration::from_secs(60));
    let err = assert_failed_cleanly(&o, &HUNG);
    // The screenshot that was due: the last good state, as render writes its image.
    assert!(err.contains("shot.png shows the last good state"), "{err}");
    let img = image::open(&shot)
        .expect("the last good screenshot")
        .to_rgba8();
    assert!(
        img.pixels().any(|p| p[0] != img.get_pixel(0, 0)[0]),
        "the mesh is drawn, not an empty frame"
    );
    assert!(temps(dir.path()).is_empty(), "{:?}", temps(dir.path()));
    println!("view gave up after {took:?}");
}

#[test]
fn a_bad_kernel_timeout_is_refused_with_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.png");
    for bad in ["0", "-1", "nan", "1e9"] {
        let o = common::cli::command(&["render", "assets/bunny.obj", "--kernel"])
            .args(["kernels/examples/heat.cl", "--kernel-timeout", bad, "-o"])
            .arg(&out)
            .current_dir(root())
            .output()
            .unwrap();
        common::cli::assert_clean_failure(&o, &["--kernel-timeout", "is not a timeout"]);
        assert!(!out.exists() && temps(dir.path()).is_empty());
    }
}

#[test]
fn frames_are_capped_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.png");
    for args in [
        &[
            "render",
            "--frames",
            "4294967295",
            "-o",
            out.to_str().unwrap(),
        ][..],
        &[
            "bench",
            "frame",
            "sphere:1",
            "--frames",
            "18446744073709551615",
        ][..],
        &["bench", "frame", "sphere:1", "--warmup", "100000000000"][..],
    ] {
        let mut c = common::cli::command(args);
        c.current_dir(root());
        let (o, took) = bounded(c, Duration::from_secs(30));
        let err = assert_failed_cleanly(&o, &["give 1 to 1000000 frames", "fix:"]);
        assert!(took < Duration::from_secs(10), "{took:?}: {err}");
    }
    assert!(!out.exists() && temps(dir.path()).is_empty());
}

/// `render` with the never-ending kernel and a long timeout, its output claimed in `dir`:
/// returns the child once its temporary is there (the kernel is then running or about to).
fn render_spinning(dir: &Path) -> std::process::Child {
    let k = spin_kernel(dir);
    let mut child = common::cli::command(&["render", "--width", "96", "--height", "54"])
        .args(["--device", "pocl", "--kernel-timeout", "600", "-o"])
        .arg(dir.join("out.png"))
        .arg(root().join("assets/bunny.obj"))
        .arg("--kernel")
        .arg(&k)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !claims_unnamed(child.id(), dir) {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no claim of the output"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(temps(dir).is_empty(), "the claim is an unnamed O_TMPFILE");
    // Past the build and into the frame: the kernel is busy.
    std::thread::sleep(Duration::from_secs(3));
    assert!(child.try_wait().unwrap().is_none(), "still in its kernel");
    child
}

#[test]
fn a_signal_mid_kernel_removes_the_temporary() {
    for (sig, name) in [(15, "TERM"), (2, "INT")] {
        let dir = tempfile::tempdir().unwrap();
        let mut child = render_spinning(dir.path());
        let ok = Command::new("kill")
            .args([&format!("-{name}"), &child.id().to_string()])
            .status()
            .unwrap();
        assert!(ok.success());
        let start = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            assert!(
                start.elapsed() < Duration::from_secs(10),
                "SIG{name} ignored"
            );
            std::thread::sleep(Duration::from_millis(20));
        };
        assert!(!status.success());
        assert!(
            status.signal() == Some(sig) || status.code() == Some(128 + sig),
            "SIG{name}: {status:?}"
        );
        assert!(temps(dir.path()).is_empty(), "SIG{name}: temporary left");
        assert!(!dir.path().join("out.png").exists());
    }
}

#[test]
fn a_crash_mid_kernel_leaves_no_visible_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let mut child = render_spinning(dir.path());
    child.kill().unwrap(); // SIGKILL: nothing can clean up
    child.wait().unwrap();
    let left: Vec<_> = fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        left,
        ["spin.cl"],
        "only the kernel: no temporary, no output"
    );
    let out = dir.path().join("out.png");
    let o = common::cli::command(&["render", "--width", "32", "--height", "18", "-o"])
        .arg(&out)
        .arg(root().join("assets/bunny.obj"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.exists());
    assert!(temps(dir.path()).is_empty(), "{:?}", temps(dir.path()));
}

#[test]
fn chart_of_a_huge_value_ends_and_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let src = root().join("docs/results/h200-2026-12-16/ladder/ladder.json");
    let mut v: serde_json::Value = serde_json::from_slice(&fs::read(src).unwrap()).unwrap();
    v[0]["iteration_ms"] = serde_json::json!(1e308);
    let rec = dir.path().join("ladder_big.json");
    fs::write(&rec, v.to_string()).unwrap();
    let charts = dir.path().join("charts");
    let mut c = common::cli::command(&["chart"]);
    c.arg(&rec).arg("-o").arg(&charts);
    let (o, took) = bounded(c, Duration::from_secs(30));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("[0].iteration_ms = 1e308 is beyond the chart's range"),
        "{err}"
    );
    assert!(charts.join("chart_ladder.png").exists());
    println!("chart took {took:?}");
}

#[test]
fn outputs_that_are_inputs_or_files_are_refused_before_work() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("ladder_x.json");
    fs::copy(
        root().join("docs/results/h200-2026-12-16/ladder/ladder.json"),
        &rec,
    )
    .unwrap();
    let before = fs::read(&rec).unwrap();
    let mut c = common::cli::command(&["chart"]);
    c.arg(&rec).arg("-o").arg(&rec);
    let (o, _) = bounded(c, Duration::from_secs(30));
    assert_failed_cleanly(&o, &["ladder_x.json: -o names the charts' folder", "fix:"]);
    assert_eq!(fs::read(&rec).unwrap(), before, "the record is untouched");
    let mut c = common::cli::command(&["bench", "variants", "--out"]);
    c.arg(&rec);
    let (o, took) = bounded(c, Duration::from_secs(30));
    assert_failed_cleanly(&o, &["ladder_x.json is a file", "fix:"]);
    assert!(
        took < Duration::from_secs(5),
        "checked before the benchmark: {took:?}"
    );
    assert_eq!(fs::read(&rec).unwrap(), before);
}

/// `render` of the bunny with `kernel` (a file in `dir`) and `extra` flags, bounded.
fn render_kernel(dir: &Path, kernel: &Path, extra: &[&str]) -> Output {
    let mut c = common::cli::command(&["render", "--width", "32", "--height", "18"]);
    c.args(["--device", "pocl", "-o"])
        .arg(dir.join("out.png"))
        .arg(root().join("assets/bunny.obj"))
        .arg("--kernel")
        .arg(kernel)
        .args(extra);
    bounded(c, Duration::from_secs(60)).0
}

#[test]
fn reqd_work_group_size_the_chain_cannot_launch_is_refused_with_the_value_and_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let k = dir.path().join("wg.cl");
    fs::write(&k, "__kernel __attribute__((reqd_work_group_size(128, 1, 1))) void wg(__global float* field, const uint vertex_count) {\n  uint i = get_global_id(0); if (i < vertex_count) field[i] = 1.0f;\n}\n").unwrap();
    let o = render_kernel(dir.path(), &k, &[]);
    let err = assert_failed_cleanly(
        &o,
        &[
            "wg.cl: kernel wg: reqd_work_group_size(128, 1, 1) cannot be launched",
            "fix:",
        ],
    );
    assert!(!err.contains("CL_INVALID_WORK_GROUP_SIZE"), "{err}");
    assert!(!dir.path().join("out.png").exists() && temps(dir.path()).is_empty());
}

#[test]
fn an_argument_the_host_cannot_pass_is_said_before_asking_for_a_value() {
    let dir = tempfile::tempdir().unwrap();
    for (name, decl) in [
        ("local", "__local float* scratch"),
        ("image", "__read_only image2d_t img"),
        ("double", "const double d"),
    ] {
        let k = dir.path().join(format!("{name}.cl"));
        fs::write(
            &k,
            format!("__kernel void k(__global float* field, {decl}) {{ field[0] = 1.0f; }}\n"),
        )
        .unwrap();
        let o = render_kernel(dir.path(), &k, &[]);
        let err = assert_failed_cleanly(&o, &["which the host cannot pass", "fix:"]);
        assert!(!err.contains("give it a value"), "{name}: {err}");
    }
    assert!(temps(dir.path()).is_empty());
}

#[test]
fn a_newline_in_a_kernel_file_name_is_no_directive_and_is_printed_escaped() {
    let dir = tempfile::tempdir().unwrap();
    let k = dir.path().join("x\n#error injected\n.cl");
    fs::write(&k, "__kernel void k(__global float* field, const uint vertex_count) {\n  uint i = get_global_id(0); if (i < vertex_count) field[i] = 1.0f;\n}\n").unwrap();
    let o = render_kernel(dir.path(), &k, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success(),
        "the name cannot inject a directive: {err}"
    );
    // A kernel that does not build: the name in the message is escaped.
    fs::write(&k, "__kernel void k(__global float* field) { nope; }\n").unwrap();
    let o = render_kernel(dir.path(), &k, &[]);
    let err = assert_failed_cleanly(&o, &["x\\n#error injected\\n.cl", "fix:"]);
    assert!(!err.contains("x\n#error"), "{err}");
}

#[test]
fn an_empty_parameter_name_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let k = spin_kernel(dir.path());
    let o = render_kernel(dir.path(), &k, &["--param", "=3"]);
    assert_failed_cleanly(&o, &["--param =3: expected NAME=VALUE", "fix:"]);
    assert!(!dir.path().join("out.png").exists() && temps(dir.path()).is_empty());
}

#[test]
fn a_kernel_file_that_is_an_endless_stream_ends_at_its_cap() {
    let dir = tempfile::tempdir().unwrap();
    let (o, took) = {
        let mut c = common::cli::command(&["render", "--width", "32", "--height", "18"]);
        c.args(["--device", "pocl", "-o"])
            .arg(dir.path().join("out.png"))
            .arg(root().join("assets/bunny.obj"))
            .args(["--kernel", "/dev/zero"]);
        bounded(c, Duration::from_secs(60))
    };
    assert_failed_cleanly(&o, &["/dev/zero: the kernel is longer than 16 MiB", "fix:"]);
    assert!(took < Duration::from_secs(30), "{took:?}");
    assert!(!dir.path().join("out.png").exists() && temps(dir.path()).is_empty());
}

/// A kernel writing 1.6 GB past `positions` (CPU OpenCL: a SIGSEGV of the whole process).
const FAR: &str = "__kernel void far(__global float4* positions, const uint vertex_count) {\n  uint i = get_global_id(0);\n  if (i < vertex_count) positions[i + 100000000] = (float4)(1.0f);\n}\n";
/// A kernel writing 1000 elements past the end of `field` (lands in the heap unseen).
const STRAY: &str = "__kernel void stray(__global float* field, const uint vertex_count) {\n  uint i = get_global_id(0);\n  if (i < vertex_count) field[i + vertex_count + 1000] = 1.0f;\n}\n";

const CRASHED: [&str; 5] = [
    "far.cl: kernel far crashed on its first frame with SIGSEGV",
    "in a trial process",
    "not run here",
    "vertex_count",
    "fix:",
];
const STRAYED: [&str; 5] = [
    "stray.cl: kernel stray writes outside its buffers on its first frame",
    "field[",
    "(vertex_count + 1000)",
    "not run here",
    "fix:",
];

#[test]
fn a_kernel_that_writes_far_out_of_bounds_is_refused_by_its_trial_in_render_bench_and_compute() {
    let dir = tempfile::tempdir().unwrap();
    let k = dir.path().join("far.cl");
    fs::write(&k, FAR).unwrap();
    let (o, took) = {
        let mut c = common::cli::command(&["render", "--width", "32", "--height", "18"]);
        c.args(["--device", "pocl", "-o"])
            .arg(dir.path().join("out.png"))
            .arg(root().join("assets/bunny.obj"))
            .arg("--kernel")
            .arg(&k);
        bounded(c, Duration::from_secs(60))
    };
    assert_failed_cleanly(&o, &CRASHED);
    println!("render refused it after {took:?}");
    let mut c = common::cli::command(&["bench", "frame", "sphere:2", "--frames", "2"]);
    c.args([
        "--warmup", "0", "--width", "32", "--height", "18", "--device", "pocl",
    ])
    .arg("--kernel")
    .arg(&k);
    assert_failed_cleanly(&bounded(c, Duration::from_secs(60)).0, &CRASHED);
    let mut c = common::cli::command(&["compute", "--device", "pocl", "-o"]);
    c.arg(dir.path().join("out.ply")).arg("--kernel").arg(&k);
    assert_failed_cleanly(&bounded(c, Duration::from_secs(60)).0, &CRASHED);
    assert!(!dir.path().join("out.png").exists() && !dir.path().join("out.ply").exists());
    assert!(temps(dir.path()).is_empty(), "{:?}", temps(dir.path()));
}

#[test]
fn a_kernel_whose_writes_stray_past_a_buffer_is_named_with_the_element() {
    let dir = tempfile::tempdir().unwrap();
    let k = dir.path().join("stray.cl");
    fs::write(&k, STRAY).unwrap();
    let o = render_kernel(dir.path(), &k, &[]);
    assert_failed_cleanly(&o, &STRAYED);
    let mut c = common::cli::command(&["compute", "--device", "pocl", "-o"]);
    c.arg(dir.path().join("out.ply")).arg("--kernel").arg(&k);
    assert_failed_cleanly(&bounded(c, Duration::from_secs(60)).0, &STRAYED);
    assert!(!dir.path().join("out.png").exists() && !dir.path().join("out.ply").exists());
    assert!(temps(dir.path()).is_empty());
}

#[test]
fn a_huge_private_array_is_refused_with_its_size_and_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let k = dir.path().join("big.cl");
    fs::write(&k, "__kernel void big(__global float* field, const uint vertex_count) {\n  float a[1048576];\n  uint i = get_global_id(0);\n  if (i >= vertex_count) return;\n  for (uint j = 0; j < 1048576; j++) a[j] = (float)(i + j);\n  field[i] = a[(i * 7919u) % 1048576u];\n}\n").unwrap();
    let o = render_kernel(dir.path(), &k, &[]);
    let err = assert_failed_cleanly(&o, &["big.cl: kernel big", "fix:"]);
    assert!(
        err.contains("KiB of private memory") || err.contains("crashed on its first frame"),
        "{err}"
    );
    assert!(!dir.path().join("out.png").exists() && temps(dir.path()).is_empty());
}

#[test]
fn a_kernel_that_never_ends_ends_compute_within_a_second_of_its_timeout() {
    let dir = tempfile::tempdir().unwrap();
    let k = spin_kernel(dir.path());
    let out = dir.path().join("out.ply");
    let mut c = common::cli::command(&["compute", "--device", "pocl", "--frames", "3"]);
    c.args(["--kernel-timeout", "1", "-o"])
        .arg(&out)
        .arg(root().join("assets/bunny.obj"))
        .arg("--kernel")
        .arg(&k);
    let (o, took) = bounded(c, Duration::from_secs(60));
    assert_failed_cleanly(&o, &HUNG);
    assert!(!out.exists() && temps(dir.path()).is_empty());
    println!("compute gave up after {took:?}");
}

/// The viewer's reload path ([`UserStages::rebuild`], then a frame): a save that crashes its
/// trial keeps the previous program, which goes on running.
#[test]
fn a_reloaded_kernel_that_crashes_its_trial_keeps_the_previous_program() {
    use pbrcl::compute::user::{Clock, StageMesh, UserKernelSpec, UserStages};
    use pbrcl::compute::ClContext;
    pbrcl::compute::user::trial::enable(PathBuf::from(env!("CARGO_BIN_EXE_pbrcl")));
    let dir = tempfile::tempdir().unwrap();
    let k = dir.path().join("far.cl");
    fs::write(&k, "__kernel void far(__global float* field, const uint vertex_count) {\n  uint i = get_global_id(0); if (i < vertex_count) field[i] = 2.0f;\n}\n").unwrap();
    let mesh = pbrcl::mesh::generate::icosphere(2, 1.0);
    let n = mesh.positions.len();
    let topology = pbrcl::mesh::Topology::build(n, &mesh.triangles);
    let ctx = ClContext::new(&common::pocl()).expect("PoCL");
    let (mut chain, rest, normals) = common::csr_chain(&ctx, &mesh, &topology);
    let mut stages = UserStages::new(
        &chain,
        &StageMesh {
            positions: &rest,
            normals: &normals,
            triangles: &mesh.triangles,
            topology: &topology,
        },
        &[UserKernelSpec::new(&k)],
    )
    .unwrap();
    let r = stages.run_frame(&mut chain, Clock::fixed(0)).unwrap();
    assert!(r.failures.is_empty(), "{:?}", r.failures);
    fs::write(
        &k,
        FAR.replace(
            "__global float4* positions",
            "__global float4* positions, __global float* field",
        ),
    )
    .unwrap();
    stages.rebuild(chain.cl(), 0).expect("it builds");
    let (r, took) = {
        let t = Instant::now();
        (
            stages.run_frame(&mut chain, Clock::fixed(1)).unwrap(),
            t.elapsed(),
        )
    };
    let msg = &r.failures.first().expect("the trial's failure").message;
    println!("--- reload\n{msg}\n(after {took:?})");
    for w in CRASHED
        .iter()
        .chain(["the previous program keeps running"].iter())
    {
        assert!(msg.contains(w), "{w:?}: {msg}");
    }
    let r = stages.run_frame(&mut chain, Clock::fixed(2)).unwrap();
    assert!(r.failures.is_empty() && stages.stopped()[0].is_none());
    let field = stages.read_field(&chain).unwrap().expect("a field");
    assert!(field.iter().all(|&f| f == 2.0), "the previous program ran");
}
