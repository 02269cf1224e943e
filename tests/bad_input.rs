//! Bad input through the binary (issue 5): every case fails with a clear error (file, line or
//! value, and the fix), a non-zero exit, no panic, and nothing half-written — or, where the
//! input is legal (negative indices, CRLF, long lines), works.

mod common;

use std::path::{Path, PathBuf};

use common::cli::{assert_clean_failure, pbrcl, pbrcl_env, stderr};
use pbrcl::compute::chain::MeshInput;
use pbrcl::compute::ComputeError;
use pbrcl::compute::{program, Chain, ChainConfig, ClContext};
use pbrcl::mesh::{generate, Topology};

/// Runs `pbrcl smooth <input> -o <dir>/out.obj …` expecting a clean failure naming `what`,
/// and checks that nothing was written.
fn smooth_fails(dir: &Path, input: &Path, extra: &[&str], what: &str) {
    let out = dir.join("out.obj");
    let mut args = vec![
        "smooth",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--device",
        "pocl",
    ];
    args.extend_from_slice(extra);
    let o = pbrcl(&args);
    assert_clean_failure(&o, &[what]);
    assert_nothing_written(dir, &out);
}

fn assert_nothing_written(dir: &Path, out: &Path) {
    assert!(!out.exists(), "no output may be left after a failure");
    let temps: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(temps.is_empty(), "temporaries left: {temps:?}");
}

fn smooth_works(input: &Path, out: &Path) -> String {
    let o = pbrcl(&[
        "smooth",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "-n",
        "2",
        "--device",
        "pocl",
    ]);
    assert!(o.status.success(), "{}: {}", input.display(), stderr(&o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

const TRI: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 4 2\nf 2 4 3\nf 3 4 1\n";

#[test]
fn malformed_obj_files_fail_with_file_line_and_fix() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    smooth_fails(d, Path::new("/no/such/mesh.obj"), &[], "/no/such/mesh.obj");
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty.obj", b"".to_vec(), "empty"),
        ("blank.obj", b"\n\n# only a comment\n".to_vec(), "empty"),
        (
            "text.obj",
            b"hello world\nthis is not a mesh\n".to_vec(),
            "not an OBJ",
        ),
        (
            "binary.obj",
            b"\x7fELF\x02\x01\x01\x00\x00\x00".to_vec(),
            "binary.obj:1",
        ),
        (
            "nan.obj",
            b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n".to_vec(),
            "nan.obj:2",
        ),
        (
            "inf.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n".to_vec(),
            "inf.obj:3",
        ),
        (
            "overflow.obj",
            b"v 0 0 0\nv 1e999 0 0\nv 0 1 0\nf 1 2 3\n".to_vec(),
            "overflow.obj:2",
        ),
        (
            "short_v.obj",
            b"v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".to_vec(),
            "short_v.obj:1",
        ),
        (
            "range.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n".to_vec(),
            "range.obj:5",
        ),
        (
            "zero.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n".to_vec(),
            "index 0",
        ),
        (
            "before.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -4 -2 -1\n".to_vec(),
            "before.obj:4",
        ),
        (
            "word.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n".to_vec(),
            "not an integer",
        ),
        (
            "two.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n".to_vec(),
            "2 corner",
        ),
        (
            "none.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf\n".to_vec(),
            "0 corner",
        ),
        (
            "uv.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/2 3/3\n".to_vec(),
            "texture index",
        ),
        (
            "huge_index.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n".to_vec(),
            "huge_index.obj:4",
        ),
    ];
    for (name, bytes, what) in cases {
        let p = write(d, name, &bytes);
        smooth_fails(d, &p, &[], what);
    }
    // UTF-16, little and big endian, with and without a byte-order mark.
    let utf16 = |be: bool, bom: bool| {
        let mut v = Vec::new();
        if bom {
            v.extend_from_slice(if be { &[0xFE, 0xFF] } else { &[0xFF, 0xFE] });
        }
        for u in TRI.encode_utf16() {
            v.extend_from_slice(&if be { u.to_be_bytes() } else { u.to_le_bytes() });
        }
        v
    };
    for (be, bom) in [(false, true), (true, true), (false, false), (true, false)] {
        let p = write(d, &format!("utf16_{be}_{bom}.obj"), &utf16(be, bom));
        smooth_fails(d, &p, &[], "UTF-16");
    }
    // A line beyond the loader's limit (16 MiB) is refused, not buffered.
    let mut huge = b"v 0 0 0\nv 1 0 0\nv 0 1 0\n# ".to_vec();
    huge.resize(huge.len() + (17 << 20), b'x');
    huge.extend_from_slice(b"\nf 1 2 3\n");
    let p = write(d, "huge_line.obj", &huge);
    smooth_fails(d, &p, &[], "huge_line.obj:4");
    // An unknown extension.
    let p = write(d, "mesh.stl", b"solid x\n");
    smooth_fails(d, &p, &[], "unknown mesh format");
}

#[test]
fn legal_but_unusual_obj_files_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("out.obj");
    let lf = write(d, "lf.obj", TRI.as_bytes());
    smooth_works(&lf, &out);
    let reference = std::fs::read_to_string(&out).unwrap();
    let v_lines = |s: &str| -> Vec<String> {
        s.lines()
            .filter(|l| l.starts_with("v ") || l.starts_with("f "))
            .map(str::to_owned)
            .collect()
    };
    // CRLF, a BOM, tabs, trailing spaces, no final newline: the same mesh, the same result.
    let crlf = TRI.replace('\n', "\r\n");
    let odd = format!("\u{feff}{}", TRI.replace(' ', " \t ").trim_end());
    for (name, text) in [("crlf.obj", crlf), ("odd.obj", odd)] {
        let p = write(d, name, text.as_bytes());
        smooth_works(&p, &out);
        assert_eq!(
            v_lines(&std::fs::read_to_string(&out).unwrap()),
            v_lines(&reference),
            "{name}"
        );
    }
    // Negative (relative) indices mean the same faces.
    let rel =
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf -4 -3 -2\nf -4 -1 -3\nf -3 -1 -2\nf -2 -1 -4\n";
    let p = write(d, "relative.obj", rel.as_bytes());
    smooth_works(&p, &out);
    assert_eq!(
        v_lines(&std::fs::read_to_string(&out).unwrap()),
        v_lines(&reference)
    );
    // A long but legal line: one polygon of 100,000 corners (fan-triangulated).
    let mut big = String::new();
    let k = 100_000;
    for i in 0..k {
        let a = std::f64::consts::TAU * i as f64 / k as f64;
        big.push_str(&format!("v {} {} 0\n", a.cos(), a.sin()));
    }
    big.push('f');
    for i in 1..=k {
        big.push_str(&format!(" {i}"));
    }
    big.push('\n');
    let p = write(d, "long_line.obj", big.as_bytes());
    let s = smooth_works(&p, &out);
    assert!(s.contains("100000 vertices, 99998 faces"), "{s}");
}

/// Every OBJ of Debian's `assimp-testmodels` (four of which make tobj fail) either smooths or
/// fails cleanly. The package is required: without it this test fails, naming it.
#[test]
fn assimp_testmodels_obj_files_work_or_fail_cleanly() {
    let root = ["/usr/share/assimp-testmodels", "/usr/share/assimp/models"]
        .into_iter()
        .map(Path::new)
        .find(|p| p.is_dir())
        .unwrap_or_else(|| {
            panic!(
                "Debian's `assimp-testmodels` is not installed (no /usr/share/assimp/models): \
                 `apt-get install assimp-testmodels` (scripts/install-deps.sh installs it)"
            )
        });
    let mut files = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("obj")) {
                files.push(p);
            }
        }
    }
    files.sort();
    assert!(
        files.len() >= 20,
        "only {} OBJ files under {}",
        files.len(),
        root.display()
    );
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.obj");
    let (mut ok, mut failed) = (0, 0);
    for f in &files {
        let o = pbrcl(&[
            "smooth",
            f.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "-n",
            "3",
            "--device",
            "pocl",
        ]);
        let err = stderr(&o);
        assert!(!err.contains("panicked"), "{}: {err}", f.display());
        if o.status.success() {
            assert!(out.exists(), "{}", f.display());
            std::fs::remove_file(&out).unwrap();
            ok += 1;
            println!("ok     {}", f.display());
        } else {
            let name = f.file_name().unwrap().to_string_lossy();
            assert!(
                err.contains(&*name) && err.contains("fix:"),
                "{}: {err}",
                f.display()
            );
            assert_nothing_written(dir.path(), &out);
            failed += 1;
            println!(
                "failed {}: {}",
                f.display(),
                err.lines().next().unwrap_or("")
            );
        }
    }
    println!(
        "{} OBJ files: {ok} smoothed, {failed} failed cleanly",
        files.len()
    );
}

#[test]
fn bad_parameters_fail_with_the_value_and_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let input = write(dir.path(), "t.obj", TRI.as_bytes());
    let i = input.to_str().unwrap();
    for (args, what) in [
        (vec!["--lambda", "0"], "λ = 0"),
        (vec!["--lambda", "-0.5"], "λ = -0.5"),
        (vec!["--mu", "0"], "μ = 0"),
        (vec!["--mu", "0.2"], "μ = 0.2"),
        (vec!["--lambda", "0.6", "--mu", "-0.5"], "|μ| = 0.5"),
        (vec!["--lambda", "0.5", "--mu", "-0.5"], "|μ| = 0.5"),
        (vec!["--lambda", "NaN"], "not a finite number"),
        (vec!["--mu", "nan"], "not a finite number"),
        (vec!["--lambda", "inf"], "not a finite number"),
        (
            vec!["--method", "gaussian", "--lambda", "NaN"],
            "not a finite number",
        ),
        (vec!["--method", "gaussian", "--lambda", "-1"], "λ = -1"),
        (vec!["--iterations", "0"], "--iterations 0"),
        (vec!["--iterations", "10000001"], "--iterations 10000001"),
        // Diverging on this mesh (k_max = 4/3 for a tetrahedron): refused with the prediction.
        (vec!["--lambda", "1.4", "--mu", "-1.5"], "diverges"),
        (vec!["--method", "gaussian", "--lambda", "1.6"], "f(k_max)"),
        // The whole spectrum in the pass band (the noise grows) over many iterations.
        (
            vec!["--lambda", "0.1", "--mu", "-0.34", "-n", "1000"],
            "inflates",
        ),
        // The defaults for 10⁵ iterations: e^85 growth of the pass band's peak.
        (vec!["-n", "100000"], "blow up"),
    ] {
        let mut a = vec!["smooth", i, "--device", "pocl", "-o"];
        let out = dir.path().join("out.obj");
        a.push(out.to_str().unwrap());
        a.extend(args);
        let o = pbrcl(&a);
        assert_clean_failure(&o, &[what]);
        assert_nothing_written(dir.path(), &out);
    }
    // Values clap itself rejects: non-zero exit naming the value, no panic.
    for args in [
        vec!["--iterations", "99999999999999999999999"],
        vec!["--iterations", "-1"],
        vec!["--lambda", "half"],
        vec!["--weights", "cotangent"],
    ] {
        let mut a = vec!["smooth", i];
        a.extend(args.iter().copied());
        let o = pbrcl(&a);
        let err = stderr(&o);
        println!("--- {args:?}\n{}", err.trim());
        assert!(!o.status.success() && !err.contains("panicked"));
        assert!(err.contains(args[1]), "{err}");
    }
    // NaN in the other commands' float flags too.
    let o = pbrcl(&["stability", i, "--device", "cpu", "--lambda", "nan"]);
    assert_clean_failure(&o, &["λ = NaN"]);
    let o = pbrcl(&["soak", i, "--device", "pocl", "--mu", "NaN", "-n", "10"]);
    assert_clean_failure(&o, &["not a finite number"]);
}

#[test]
fn force_runs_a_refused_method_and_never_writes_non_finite_output() {
    let dir = tempfile::tempdir().unwrap();
    let input = write(dir.path(), "t.obj", TRI.as_bytes());
    let out = dir.path().join("out.obj");
    let args = |n: &'static str| {
        vec![
            "smooth".to_string(),
            input.display().to_string(),
            "--device".into(),
            "pocl".into(),
            "--lambda".into(),
            "1.4".into(),
            "--mu".into(),
            "-1.5".into(),
            "-n".into(),
            n.into(),
            "--force".into(),
            "-o".into(),
            out.display().to_string(),
        ]
    };
    // A few iterations: it runs, warns with the prediction, and the output is finite.
    let a = args("5");
    let o = pbrcl(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning (--force)"), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("k_max"));
    assert!(out.exists());
    std::fs::remove_file(&out).unwrap();
    // Enough to overflow float32: refused after the run, nothing written.
    let a = args("2000");
    let o = pbrcl(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_clean_failure(&o, &["non-finite"]);
    assert_nothing_written(dir.path(), &out);
}

#[test]
fn the_summary_prints_k_pb_k_max_and_the_predicted_growth() {
    let o = pbrcl(&["smooth", "--device", "pocl", "-n", "10", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let k_max = v["k_max"].as_f64().unwrap();
    let kpb = v["k_pass_band"].as_f64().unwrap();
    let g = v["predicted_low_frequency_growth"].as_f64().unwrap();
    assert!((kpb - (2.0 - 1.0 / 0.53)).abs() < 1e-9);
    assert!(k_max > 1.0 && k_max <= 2.0, "{k_max}");
    assert!((g - pbrcl::stability::max_inflation(0.5, -0.53).powi(10)).abs() < 1e-9);
    let o = pbrcl(&["smooth", "--device", "cpu", "-n", "10"]);
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("k_max") && s.contains("k_PB 0.1132"), "{s}");
}

#[test]
fn kernel_build_failure_prints_the_build_log() {
    let dev = common::pocl();
    let ctx = ClContext::new(&dev).unwrap();
    let broken = "__kernel void laplacian_uniform(__global float* p) { p[0] = undeclared_thing; }";
    let e = match program::build_text(&ctx, broken, "-cl-std=CL1.2") {
        Err(e) => e,
        Ok(_) => panic!("broken source built"),
    };
    let msg = e.to_string();
    println!("{msg}");
    assert!(matches!(e, ComputeError::Build { .. }));
    assert!(msg.contains("kernel build failed"), "{msg}");
    assert!(
        msg.contains("undeclared_thing"),
        "the compiler's log must be in it: {msg}"
    );
    assert!(msg.contains("fix:"));
}

#[test]
fn a_mesh_larger_than_the_device_allows_is_refused_before_allocating() {
    // Library: a fake small CL_DEVICE_MAX_MEM_ALLOC_SIZE.
    let mut dev = common::pocl();
    dev.max_alloc_bytes = 4096;
    let m = generate::icosphere(3, 1.0);
    let t = Topology::build(m.positions.len(), &m.triangles);
    let ctx = ClContext::new(&dev).unwrap();
    let e = match Chain::new(
        &ctx,
        MeshInput {
            positions: &m.positions,
            centre: m.centre(),
            triangles: &m.triangles,
            topology: &t,
            pinned: None,
        },
        ChainConfig::csr_f32(),
    ) {
        Err(e) => e,
        Ok(_) => panic!("a 642-vertex mesh fit in 4096 bytes"),
    };
    let msg = e.to_string();
    println!("{msg}");
    match e {
        ComputeError::TooLarge {
            needed, available, ..
        } => {
            assert_eq!(available, 4096);
            // The largest buffer: face normals, 1280 faces × 16 bytes.
            assert_eq!(needed, 1280 * 16);
        }
        other => panic!("{other}"),
    }
    // The library names the numbers and no flags; the command line adds the fix.
    assert!(msg.contains("20480") && msg.contains("4096") && !msg.contains("--"));
    // The binary, through the test seam: the refusal names both numbers, writes nothing.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.obj");
    let input = common::asset("dragon_5k.obj");
    let o = pbrcl_env(
        &[
            "smooth",
            input.to_str().unwrap(),
            "--device",
            "pocl",
            "-o",
            out.to_str().unwrap(),
        ],
        &[("PBRCL_FAKE_MAX_ALLOC_BYTES", "10000")],
    );
    assert_clean_failure(&o, &["allows 10000"]);
    assert!(stderr(&o).contains("bytes"));
    assert!(stderr(&o).contains("fix: use a smaller mesh, --precision f32"));
    assert_nothing_written(dir.path(), &out);
}

#[test]
fn no_opencl_platform_names_the_package() {
    let msg = ComputeError::NoPlatform("the ICD loader found no platform".into()).to_string();
    assert!(
        msg.contains("pocl-opencl-icd") && msg.contains("fix:"),
        "{msg}"
    );
    // The binary with an ICD loader that finds no vendor: the same message.
    let empty = tempfile::tempdir().unwrap();
    let o = pbrcl_env(
        &["smooth", "--device", "pocl", "-n", "1"],
        &[("OCL_ICD_VENDORS", empty.path().to_str().unwrap())],
    );
    assert_clean_failure(&o, &["pocl-opencl-icd"]);
    // `--device auto` falls back to the float64 reference instead of failing.
    let o = pbrcl_env(
        &["smooth", "-n", "1"],
        &[("OCL_ICD_VENDORS", empty.path().to_str().unwrap())],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("reference (float64 CPU)"));
}
