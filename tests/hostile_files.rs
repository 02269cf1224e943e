//! Hostile files and paths (issue 14 items 2, 4–9, 13's PLY messages): no hang, no abort, no
//! silently wrong output, no data loss. Each case runs the binary (or the loader) and checks
//! the exit, the message and what is left on disk.

mod common;

use std::fs;
use std::io::Write;
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::cli::{assert_clean_failure, pbrcl, stderr};
use pbrcl::mesh::Mesh;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn temps(dir: &Path) -> Vec<PathBuf> {
    fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.to_string_lossy().ends_with(".tmp"))
        .collect()
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    gz.write_all(bytes).unwrap();
    gz.finish().unwrap()
}

/// A binary little-endian PLY: one triangle, header `extra` lines before `end_header`.
fn tri_ply(vertices: u64, extra: &str) -> Vec<u8> {
    let mut b = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {vertices}\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\n{extra}end_header\n"
    )
    .into_bytes();
    for p in [[0f32, 0., 0.], [1., 0., 0.], [0., 1., 0.]] {
        for x in p {
            b.extend(x.to_le_bytes());
        }
    }
    b.push(3);
    for i in [0i32, 1, 2] {
        b.extend(i.to_le_bytes());
    }
    b
}

/// `text` written to `dir/name`, its path.
fn written(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    fs::write(&p, text).unwrap();
    p
}

fn load_bytes(dir: &Path, name: &str, bytes: &[u8]) -> Result<Mesh, String> {
    let p = dir.join(name);
    fs::write(&p, bytes).unwrap();
    Mesh::load(&p).map_err(|e| e.to_string())
}

#[test]
fn convert_writes_the_format_its_extension_names() {
    let dir = tempfile::tempdir().unwrap();
    let bunny = common::asset("bunny.obj");
    let ply = dir.path().join("b.ply");
    let o = pbrcl(&["mesh", "convert", s(&bunny), "-o", s(&ply)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(fs::read(&ply)
        .unwrap()
        .starts_with(b"ply\nformat binary_little_endian 1.0\n"));
    // PLY → OBJ gives the same text as OBJ → OBJ: nothing was rounded, the order is kept.
    let (a, b) = (dir.path().join("a.obj"), dir.path().join("b.obj"));
    assert!(pbrcl(&["mesh", "convert", s(&bunny), "-o", s(&a)])
        .status
        .success());
    assert!(pbrcl(&["mesh", "convert", s(&ply), "-o", s(&b)])
        .status
        .success());
    let body = |p: &Path| {
        fs::read_to_string(p)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(str::to_owned)
            .collect::<Vec<_>>()
    };
    assert_eq!(body(&a), body(&b));
    let gz = dir.path().join("b.ply.gz");
    assert!(pbrcl(&["mesh", "convert", s(&ply), "-o", s(&gz)])
        .status
        .success());
    assert_eq!(&fs::read(&gz).unwrap()[..2], &[0x1f, 0x8b]);
}

#[test]
fn unknown_output_extensions_fail_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let bunny = common::asset("bunny.obj");
    for out in ["x.stl", "x.obj.gz", "x"] {
        let o = pbrcl(&["mesh", "convert", s(&bunny), "-o", s(&dir.path().join(out))]);
        assert_clean_failure(&o, &[".ply.gz"]);
    }
    let start = Instant::now();
    let o = pbrcl(&["render", "-o", s(&dir.path().join("x.bmp"))]);
    assert_clean_failure(&o, &[".jpg"]);
    let o = pbrcl(&["render", "-o", "/nonexistent-dir/x.png"]);
    assert_clean_failure(&o, &["cannot write here"]);
    // Checked before GL, a scene or a mesh load: well under the time a render takes.
    assert!(start.elapsed() < Duration::from_secs(20));
    assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn render_writes_jpeg_and_png_atomically_keeping_the_mode() {
    let dir = tempfile::tempdir().unwrap();
    let jpg = dir.path().join("r.jpg");
    let args = |out: &Path| {
        pbrcl(&[
            "render",
            "--width",
            "64",
            "--height",
            "48",
            "--samples",
            "1",
            "-o",
            s(out),
        ])
    };
    let o = args(&jpg);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(&fs::read(&jpg).unwrap()[..2], &[0xFF, 0xD8]);
    let png = dir.path().join("r.png");
    fs::write(&png, b"old").unwrap();
    fs::set_permissions(&png, fs::Permissions::from_mode(0o600)).unwrap();
    let o = args(&png);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    assert_eq!(
        fs::metadata(&png).unwrap().permissions().mode() & 0o777,
        0o600
    );
    assert!(temps(dir.path()).is_empty());
}

#[test]
fn symlinks_are_followed_and_modes_kept() {
    let dir = tempfile::tempdir().unwrap();
    let bunny = common::asset("bunny.obj");
    let real = dir.path().join("real.obj");
    fs::write(&real, b"old").unwrap();
    fs::set_permissions(&real, fs::Permissions::from_mode(0o600)).unwrap();
    let link = dir.path().join("link.obj");
    std::os::unix::fs::symlink("real.obj", &link).unwrap();
    let o = pbrcl(&["mesh", "convert", s(&bunny), "-o", s(&link)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(fs::read_to_string(&real).unwrap().contains("\nv "));
    assert_eq!(
        fs::metadata(&real).unwrap().permissions().mode() & 0o777,
        0o600
    );
    assert!(temps(dir.path()).is_empty());
}

/// Needs root for mknod: CI runs as root, so it runs there; a developer who is not root is told.
#[test]
fn as_root_only_a_device_node_is_written_through_not_replaced() {
    let uid = Command::new("id").arg("-u").output().unwrap();
    if String::from_utf8_lossy(&uid.stdout).trim() != "0" {
        eprintln!(
            "as_root_only_a_device_node_is_written_through_not_replaced: checks nothing as a \
             non-root user (mknod needs root); it runs in CI, which is root"
        );
        return;
    }
    println!("running as root: mknod of a character device");
    let dir = tempfile::tempdir().unwrap();
    let null = dir.path().join("null.obj");
    let ok = Command::new("mknod")
        .args([s(&null), "c", "1", "3"])
        .status()
        .unwrap();
    assert!(ok.success(), "mknod needs root");
    let o = pbrcl(&[
        "mesh",
        "convert",
        s(&common::asset("bunny.obj")),
        "-o",
        s(&null),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(fs::metadata(&null).unwrap().file_type().is_char_device());
    assert!(temps(dir.path()).is_empty());
}

#[test]
fn a_symlink_to_dev_null_is_written_through() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("n.obj");
    std::os::unix::fs::symlink("/dev/null", &link).unwrap();
    let o = pbrcl(&[
        "mesh",
        "convert",
        s(&common::asset("bunny.obj")),
        "-o",
        s(&link),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device());
    assert!(fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
}

#[test]
fn a_fifo_is_written_through() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe.obj");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || fs::read_to_string(fifo).unwrap())
    };
    let o = pbrcl(&[
        "mesh",
        "convert",
        s(&common::asset("bunny.obj")),
        "-o",
        s(&fifo),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = reader.join().unwrap();
    assert_eq!(text.lines().filter(|l| l.starts_with("v ")).count(), 1839);
    assert!(fs::metadata(&fifo).unwrap().file_type().is_fifo());
    assert!(temps(dir.path()).is_empty());
}

#[test]
fn sigterm_and_sigint_remove_the_temporary() {
    for sig in ["TERM", "INT"] {
        let dir = tempfile::tempdir().unwrap();
        // The input is a FIFO nobody writes: the command waits in its load, output claimed.
        let input = dir.path().join("in.ply");
        assert!(Command::new("mkfifo")
            .arg(&input)
            .status()
            .unwrap()
            .success());
        let out = dir.path().join("out.obj");
        let mut child = Command::new(env!("CARGO_BIN_EXE_pbrcl"))
            .args(["mesh", "convert", s(&input), "-o", s(&out)])
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let start = Instant::now();
        // The claim is an unnamed O_TMPFILE: seen in /proc, not in the folder.
        while !common::cli::claims_unnamed(child.id(), dir.path()) {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "no claim of the output appeared"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(
            temps(dir.path()).is_empty(),
            "nothing visible while it waits"
        );
        let ok = Command::new("kill")
            .args([&format!("-{sig}"), &child.id().to_string()])
            .status()
            .unwrap();
        assert!(ok.success());
        let status = child.wait().unwrap();
        assert!(!status.success());
        assert_eq!(status.signal(), Some(if sig == "TERM" { 15 } else { 2 }));
        assert!(temps(dir.path()).is_empty(), "{sig}: temporary left");
        assert!(!out.exists());
    }
}

#[test]
fn element_without_properties_and_a_huge_count_does_not_hang() {
    let dir = tempfile::tempdir().unwrap();
    let m = load_bytes(
        dir.path(),
        "e.ply",
        &tri_ply(3, "element junk 1000000000000000000\n"),
    )
    .unwrap();
    assert_eq!(m.triangles, vec![[0, 1, 2]]);
}

#[test]
fn gzip_claiming_four_billion_vertices_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = tri_ply(u32::MAX as u64, "");
    b.extend(vec![0u8; 12 << 20]); // 1M more zero vertices
    let input = dir.path().join("huge.ply.gz");
    fs::write(&input, gzip(&b)).unwrap();
    let out = dir.path().join("out.obj");
    let o = pbrcl(&["mesh", "convert", s(&input), "-o", s(&out)]);
    assert_clean_failure(&o, &["of its 4294967295 `vertex` elements"]);
    assert!(!out.exists());
    assert!(temps(dir.path()).is_empty());
    let e = load_bytes(dir.path(), "over.ply", &tri_ply(u32::MAX as u64 + 1, "")).unwrap_err();
    assert!(e.contains("4294967296 vertices"), "{e}");
}

#[test]
fn header_lines_are_capped_and_dev_zero_is_not_a_ply() {
    let dir = tempfile::tempdir().unwrap();
    let e = load_bytes(
        dir.path(),
        "c.ply",
        &tri_ply(3, &format!("comment {}\n", "x".repeat(17 << 20))),
    )
    .unwrap_err();
    assert!(e.contains("longer than 16 MiB"), "{e}");
    let z = dir.path().join("z.ply");
    std::os::unix::fs::symlink("/dev/zero", &z).unwrap();
    let e = Mesh::load(&z).unwrap_err().to_string();
    assert!(e.contains("does not start with a `ply` line"), "{e}");
    assert!(e.contains("fix:"), "{e}");
}

#[test]
fn gzip_crc_is_verified_and_multi_member_gzip_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let b = tri_ply(3, "");
    let mut gz = gzip(&b);
    let n = gz.len();
    gz[n - 8] ^= 0x40; // the CRC32 of the (only) member
    let e = load_bytes(dir.path(), "crc.ply.gz", &gz).unwrap_err();
    assert!(e.contains("gzip data is corrupt"), "{e}");
    let mut two = gzip(&b[..100]);
    two.extend(gzip(&b[100..]));
    let m = load_bytes(dir.path(), "two.ply.gz", &two).unwrap();
    assert_eq!(m.positions.len(), 3);
    assert_eq!(m.triangles, vec![[0, 1, 2]]);
}

#[test]
fn binary_ply_without_end_header_and_duplicate_elements_say_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let b = tri_ply(3, "");
    let cut = String::from_utf8_lossy(&b).replace("end_header\n", "");
    let mut nb = cut.as_bytes()[..cut.find("property list").unwrap()].to_vec();
    nb.extend(b"property list uchar int vertex_indices\n\x00\x00\x80\x3f\xff\xfe");
    let e = load_bytes(dir.path(), "noend.ply", &nb).unwrap_err();
    assert!(e.contains("no `end_header`"), "{e}");
    let e = load_bytes(dir.path(), "noend2.ply", b"ply\nformat ascii 1.0\n").unwrap_err();
    assert!(e.contains("no `end_header`"), "{e}");
    let e = load_bytes(
        dir.path(),
        "dup.ply",
        &tri_ply(3, "element vertex 3\nproperty float x\n"),
    )
    .unwrap_err();
    assert!(e.contains("element `vertex` is declared twice"), "{e}");
}

/// Issue 24: a PLY with no vertices is refused as an empty OBJ is; a property declared
/// twice is named (not "more values than the header declares").
#[test]
fn a_ply_with_no_vertices_or_a_property_twice_is_refused_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let e = load_bytes(
        dir.path(),
        "empty.ply",
        b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n",
    )
    .unwrap_err();
    assert!(e.contains("empty.ply: the file has no vertices"), "{e}");
    assert!(e.contains("fix:"), "{e}");
    let b = String::from_utf8_lossy(&tri_ply(3, ""))
        .replace("property float z\n", "property float z\nproperty float x\n");
    let e = load_bytes(dir.path(), "twice.ply", b.as_bytes()).unwrap_err();
    assert!(
        e.contains("element `vertex` declares property `x` twice (lines 4 and 7)"),
        "{e}"
    );
    assert!(!e.contains("more values"), "{e}");
    // Through the binary: exit 1, the message, nothing written.
    let out = dir.path().join("o.ply");
    let o = pbrcl(&["smooth", s(&dir.path().join("empty.ply")), "-o", s(&out)]);
    assert_clean_failure(&o, &["no vertices"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(!out.exists() && temps(dir.path()).is_empty());
}

#[test]
fn an_obj_index_past_i64_is_out_of_range_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = written(
        dir.path(),
        "huge.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n",
    );
    let e = Mesh::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("index 99999999999999999999 is out of range"),
        "{e}"
    );
    assert!(e.contains(":4") && e.contains("fix:"), "{e}");
    assert!(!e.contains("not an integer"), "{e}");
}

/// Three faces on one edge: the volume before is 0, so no relative change is printed.
#[test]
fn a_zero_volume_prints_an_absolute_change() {
    let dir = tempfile::tempdir().unwrap();
    let p = written(
        dir.path(),
        "fin.obj",
        "v 0 0 0\nv 1 0 0\nv 0.5 1 0\nv 0.5 -1 0\nv 0.5 0 1\nf 1 2 3\nf 2 1 4\nf 1 2 5\n",
    );
    let out = dir.path().join("o.obj");
    let o = pbrcl(&["smooth", s(&p), "-o", s(&out), "--device", "cpu"]);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{}", stderr(&o));
    let line = text.lines().find(|l| l.starts_with("volume")).unwrap();
    println!("{line}");
    assert!(line.contains("no relative change"), "{line}");
    assert!(!line.contains('%'), "{line}");
}

/// Huge and tiny λ/μ: every number in scientific notation when it needs it, no NaN, and a
/// suggested fix `smooth` accepts.
#[test]
fn extreme_lambda_and_mu_give_readable_numbers() {
    let o = pbrcl(&["stability", "--lambda", "1e-300"]);
    let out = String::from_utf8_lossy(&o.stdout).into_owned() + &stderr(&o);
    println!("{out}");
    assert!(!out.contains("panicked"), "{out}");
    assert!(
        out.lines().all(|l| l.len() < 400),
        "a line of digits: {out}"
    );
    let o = pbrcl(&["stability", "--lambda", "1e308", "--mu", "-1e308"]);
    let out = String::from_utf8_lossy(&o.stdout).into_owned() + &stderr(&o);
    println!("{out}");
    assert!(!out.contains("NaN") && !out.contains("panicked"), "{out}");
    assert!(out.contains("fix:") || o.status.success(), "{out}");
    // The pair suggested is one `smooth` takes: |μ| = λ is not.
    assert!(out.contains("use the defaults λ = 0.5 μ = -0.53"), "{out}");
    assert!(!out.contains("same μ/λ"), "{out}");
}

#[test]
fn smooth_under_force_does_not_offer_force() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.obj");
    let mut args: Vec<&str> =
        "smooth --lambda 0.9 --mu -1.5 --iterations 3 --force --device cpu -o"
            .split(' ')
            .collect();
    args.push(s(&out));
    let o = pbrcl(&args);
    let err = stderr(&o);
    println!("{err}");
    assert!(err.contains("warning (--force)"), "{err}");
    assert!(!err.contains("pass --force"), "{err}");
}

#[test]
fn a_huge_scene_line_is_cut_and_escapes_in_names_are_shown_escaped() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("big.toml");
    let line = format!("x = {}{}\n", "[".repeat(1_400_000), "]".repeat(1_400_000));
    fs::write(&scene, line).unwrap();
    let out = dir.path().join("o.png");
    let o = pbrcl(&["render", s(&scene), "-o", s(&out)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{}", &err[..err.len().min(2000)]);
    assert!(err.len() < 4000, "{} bytes of message", err.len());
    assert!(!err.contains("panicked"), "{}", &err[..err.len().min(2000)]);
    let named = dir.path().join("named.toml");
    fs::write(
        &named,
        "[[actor]]\nname = \"\\u001b[31mred\"\nmesh = { path = \"builtin:icosphere\" }\nposition = [0.0, nan, 0.0]\n",
    )
    .unwrap();
    let o = pbrcl(&["render", s(&named), "-o", s(&out)]);
    let err = stderr(&o);
    println!("{err}");
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains('\u{1b}'), "a raw escape: {err:?}");
    assert!(err.contains("\\u{1b}[31mred"), "{err}");
    assert!(!out.exists() && temps(dir.path()).is_empty());
}

#[test]
fn bench_kernels_takes_a_sphere_as_the_other_benches_do() {
    let o = pbrcl(&[
        "bench", "kernels", "sphere:3", "--device", "pocl", "--repeat", "1",
    ]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("sphere"),
        "{err}"
    );
}
