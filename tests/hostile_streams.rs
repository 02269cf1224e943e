//! Hostile inputs, round 3, the rows an audit found open (issue 24): a kernel or a mesh that
//! is a one-shot FIFO (read exactly once), a mesh with no known ending (its first bytes
//! say the format), an endless mesh stream (ends at a cap named with its override), a
//! point-cloud OBJ, terminal escapes in a path, `compute --frames` past its cap. Each case
//! checks the exit code, that no panic, abort or signal ended it, the message's key words,
//! and that no file was left behind.

mod common;

use common::cli::{assert_failed_cleanly, bounded};

use std::fs::{self, OpenOptions};
use std::io::Write;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::thread::JoinHandle;
use std::time::Duration;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit 0, no signal, no panic.
fn assert_ok(o: &Output) {
    let err = stderr(o);
    assert_eq!(o.status.signal(), None, "{err}");
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A FIFO at `path` with one writer: `bytes` once, then closed (the writer's open waits
/// for the reader). A second open of the path would wait for a writer that never comes.
fn one_shot_fifo(path: &Path, bytes: Vec<u8>) -> JoinHandle<()> {
    let ok = Command::new("mkfifo").arg(path).status().unwrap();
    assert!(ok.success(), "mkfifo");
    let p = path.to_path_buf();
    std::thread::spawn(move || {
        if let Ok(mut f) = OpenOptions::new().write(true).open(&p) {
            let _ = f.write_all(&bytes);
        }
    })
}

const KERNEL: &str = "__kernel void one(__global float* field, const uint vertex_count) {\n  uint i = get_global_id(0); if (i < vertex_count) field[i] = 1.0f;\n}\n";

#[test]
fn a_kernel_that_is_a_one_shot_fifo_is_read_once_in_render_and_compute() {
    let dir = tempfile::tempdir().unwrap();
    let bunny = root().join("assets/bunny.obj");
    let k = dir.path().join("k_render");
    let writer = one_shot_fifo(&k, KERNEL.into());
    let out = dir.path().join("out.png");
    let mut c = common::cli::command(&["render", "--width", "32", "--height", "18"]);
    c.args(["--device", "pocl", "-o"])
        .arg(&out)
        .arg(&bunny)
        .arg("--kernel")
        .arg(&k);
    let (o, took) = bounded(c, Duration::from_secs(90));
    assert_ok(&o);
    writer.join().unwrap();
    assert!(image::open(&out).is_ok(), "the image is written");
    println!("render with a FIFO kernel: {took:?}");

    let k = dir.path().join("k_compute");
    let writer = one_shot_fifo(&k, KERNEL.into());
    let ply = dir.path().join("out.ply");
    let mut c = common::cli::command(&["compute", "--device", "pocl", "--frames", "2", "-o"]);
    c.arg(&ply).arg(&bunny).arg("--kernel").arg(&k);
    let (o, took) = bounded(c, Duration::from_secs(90));
    assert_ok(&o);
    writer.join().unwrap();
    let m = pbrcl::mesh::Mesh::load(&ply).expect("the output loads");
    let field = m.vertex_property("field").expect("the field is written");
    assert!(field.values.iter().all(|&f| f == 1.0), "the kernel ran");
    println!("compute with a FIFO kernel: {took:?}");
    assert_eq!(
        names(dir.path()),
        ["k_compute", "k_render", "out.ply", "out.png"]
    );
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    gz.write_all(bytes).unwrap();
    gz.finish().unwrap()
}

#[test]
fn a_mesh_through_a_fifo_with_no_ending_is_known_by_its_first_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let ply = fs::read(root().join("assets/noisy_cube.ply")).unwrap();
    let obj = fs::read(root().join("assets/bunny.obj")).unwrap();
    let glb = fs::read(root().join("assets/gltf/bunny.glb")).unwrap();
    let want = |b: &str| pbrcl::mesh::Mesh::load(&root().join(b)).unwrap();
    for (name, bytes, like) in [
        ("ply_gz", gzip(&ply), want("assets/noisy_cube.ply")),
        ("ply", ply.clone(), want("assets/noisy_cube.ply")),
        ("obj", obj.clone(), want("assets/bunny.obj")),
        ("obj_gz", gzip(&obj), want("assets/bunny.obj")),
        ("glb", glb, want("assets/gltf/bunny.glb")),
    ] {
        let fifo = dir.path().join(format!("in_{name}"));
        let writer = one_shot_fifo(&fifo, bytes);
        let out = dir.path().join(format!("{name}.ply"));
        let mut c = common::cli::command(&["smooth", "--device", "pocl", "-n", "2"]);
        c.arg(&fifo).arg("-o").arg(&out);
        let (o, took) = bounded(c, Duration::from_secs(60));
        assert_ok(&o);
        writer.join().unwrap();
        let m = pbrcl::mesh::Mesh::load(&out).unwrap();
        assert_eq!(
            (m.positions.len(), m.triangles.len()),
            (like.positions.len(), like.triangles.len()),
            "{name}"
        );
        println!("smooth <(FIFO of {name}): {took:?}");
        fs::remove_file(&fifo).unwrap();
        fs::remove_file(&out).unwrap();
    }
    // Bytes that are no mesh: refused by name, nothing written.
    let fifo = dir.path().join("noise");
    let writer = one_shot_fifo(&fifo, vec![0u8; 1 << 16]);
    let out = dir.path().join("out.ply");
    let mut c = common::cli::command(&["smooth", "--device", "pocl"]);
    c.arg(&fifo).arg("-o").arg(&out);
    let (o, _) = bounded(c, Duration::from_secs(60));
    assert_failed_cleanly(
        &o,
        &[
            "noise: unknown mesh format",
            "none of PLY, glTF, gzip or OBJ text",
            "fix: give a file ending in .obj",
        ],
    );
    writer.join().unwrap();
    assert_eq!(names(dir.path()), ["noise"]);
}

#[test]
fn an_endless_mesh_stream_ends_at_the_cap_naming_its_override() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("endless.obj");
    let ok = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(ok.success());
    let p = fifo.clone();
    // Fed until the reader goes away (EPIPE: the test harness ignores SIGPIPE).
    let writer = std::thread::spawn(move || {
        let mut f = OpenOptions::new().write(true).open(&p).unwrap();
        let chunk = "v 0 0 0\n".repeat(8192);
        while f.write_all(chunk.as_bytes()).is_ok() {}
    });
    let out = dir.path().join("out.ply");
    let mut c = common::cli::command(&["smooth", "--device", "pocl"]);
    c.arg(&fifo).arg("-o").arg(&out).env("PBRCL_MESH_CAP", "2M");
    let (o, took) = bounded(c, Duration::from_secs(60));
    assert_failed_cleanly(
        &o,
        &[
            "endless.obj: the mesh is longer than 2 MiB",
            "endless stream",
            "fix:",
            "PBRCL_MESH_CAP=",
        ],
    );
    writer.join().unwrap();
    assert!(took < Duration::from_secs(20), "{took:?}");
    assert_eq!(names(dir.path()), ["endless.obj"]);
    println!("an endless stream with a 2 MiB cap ended after {took:?}");
    // A bad override is refused with the fix.
    let o = common::cli::pbrcl_env(
        &["smooth", root().join("assets/bunny.obj").to_str().unwrap()],
        &[("PBRCL_MESH_CAP", "lots")],
    );
    assert_failed_cleanly(&o, &["PBRCL_MESH_CAP=lots: not a size", "fix:"]);
}

#[test]
fn an_obj_of_vertices_and_no_faces_is_refused_as_an_empty_one_is() {
    let dir = tempfile::tempdir().unwrap();
    let m = dir.path().join("two.obj");
    fs::write(&m, "v 0 0 0\nv 1 0 0\n").unwrap();
    let out = dir.path().join("out.obj");
    let mut c = common::cli::command(&["smooth"]);
    c.arg(&m).arg("-o").arg(&out);
    let (o, _) = bounded(c, Duration::from_secs(60));
    assert_failed_cleanly(
        &o,
        &["two.obj: the file has 2 vertices and no faces", "fix:"],
    );
    assert_eq!(names(dir.path()), ["two.obj"]);
}

#[test]
fn terminal_escapes_in_a_mesh_path_are_printed_escaped() {
    let dir = tempfile::tempdir().unwrap();
    let m = dir.path().join("red\u{1b}[31m.obj");
    fs::write(&m, "v 0 0 0\nv 1 0 0\n").unwrap();
    let out = dir.path().join("out.obj");
    for input in [m.clone(), dir.path().join("gone\u{1b}[2J.obj")] {
        let mut c = common::cli::command(&["smooth"]);
        c.arg(&input).arg("-o").arg(&out);
        let (o, _) = bounded(c, Duration::from_secs(60));
        let err = assert_failed_cleanly(&o, &["\\u{1b}[", ".obj", "fix:"]);
        assert!(!err.contains('\u{1b}'), "a raw escape: {err:?}");
    }
    assert_eq!(names(dir.path()), ["red\u{1b}[31m.obj"]);
}

#[test]
fn compute_frames_past_the_cap_name_the_cap_and_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.ply");
    for flag in ["--frames", "--smooth"] {
        let mut c = common::cli::command(&["compute", flag, "4294967295", "-o"]);
        c.arg(&out).args(["--kernel", "kernels/examples/heat.cl"]);
        c.current_dir(root());
        let (o, took) = bounded(c, Duration::from_secs(30));
        assert_failed_cleanly(
            &o,
            &[
                &format!("{flag} 4294967295 is above the cap of 10000000 frames"),
                &format!("fix: give {flag} 1 to 10000000"),
            ],
        );
        assert!(took < Duration::from_secs(10), "{took:?}");
    }
    assert!(names(dir.path()).is_empty());
}
