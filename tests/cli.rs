//! The command line as a user meets it: round trips, and bad input that fails cleanly.

mod common;

use std::path::Path;

use common::cli::{assert_clean_failure, pbrcl};

fn v_lines(path: &Path) -> Vec<[f64; 3]> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter_map(|l| l.strip_prefix("v "))
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect()
}

#[test]
fn smooth_keeps_vertex_count_and_order() {
    let dir = tempfile::tempdir().unwrap();
    let input = common::asset("dragon_5k.obj");
    let out = dir.path().join("out.obj");
    let o = pbrcl(&[
        "smooth",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "-n",
        "3",
        "--device",
        "pocl",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["vertices"], 5205);
    assert!(summary["ms_per_iteration"].as_f64().unwrap() > 0.0);
    let a = v_lines(&input);
    let b = v_lines(&out);
    assert_eq!(a.len(), b.len());
    // Order kept: every vertex moved far less than the mesh's size (a permutation would not).
    let diag = pbrcl::mesh::Mesh::load(&input).unwrap().diagonal();
    let moved = common::max_deviation(&a, &b);
    assert!(
        moved > 0.0 && moved < 0.05 * diag,
        "moved {moved} of diagonal {diag}"
    );
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(
        text.lines().filter(|l| l.starts_with("vn ")).count(),
        a.len()
    );
    // The written mesh loads again.
    assert_eq!(
        pbrcl::mesh::Mesh::load(&out).unwrap().triangles.len(),
        11_102
    );
}

#[test]
fn bad_paths_and_malformed_files_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let o = pbrcl(&["smooth", "/no/such/mesh.obj"]);
    assert_clean_failure(&o, &["/no/such/mesh.obj"]);

    let bad = dir.path().join("bad.obj");
    std::fs::write(&bad, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n").unwrap();
    let o = pbrcl(&["smooth", bad.to_str().unwrap()]);
    assert_clean_failure(&o, &["bad.obj:4"]);

    let out = dir.path().join("none.obj");
    std::fs::write(&bad, "v 0 0 nan\n").unwrap();
    let o = pbrcl(&["smooth", bad.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_clean_failure(&o, &["bad.obj:1"]);
    assert!(!out.exists(), "no output may be left after a failure");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "no temporary left behind"
    );

    let o = pbrcl(&["smooth", "-o", "/nonexistent-dir/out.obj"]);
    assert_clean_failure(&o, &["/nonexistent-dir/out.obj"]);
}

#[test]
fn smooth_layouts_agree_vertex_by_vertex_and_pinning_picks_csr() {
    let dir = tempfile::tempdir().unwrap();
    let input = common::asset("dragon_5k.obj");
    let run = |extra: &[&str], name: &str| {
        let out = dir.path().join(name);
        let mut a = vec![
            "smooth",
            input.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "-n",
            "10",
            "--device",
            "pocl",
            "--json",
        ];
        a.extend_from_slice(extra);
        let o = pbrcl(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        (summary, v_lines(&out))
    };
    let (default, ring) = run(&[], "ring.obj");
    assert_eq!(default["layout"], "ring", "the ring layout is the default");
    let (csr_summary, csr) = run(&["--layout", "csr"], "csr.obj");
    assert_eq!(csr_summary["layout"], "csr");
    // The RCM order is undone on output: the two files agree vertex by vertex.
    let diag = pbrcl::mesh::Mesh::load(&input).unwrap().diagonal();
    let d = common::max_deviation(&ring, &csr);
    assert!(d <= 1e-6 * diag, "ring vs csr: {d:e} of diagonal {diag}");
    let (pinned, _) = run(&["--pin-boundary"], "pinned.obj");
    assert_eq!(pinned["layout"], "csr", "pinning runs the csr layout");
    let o = pbrcl(&[
        "smooth",
        input.to_str().unwrap(),
        "--pin-boundary",
        "--layout",
        "ring",
    ]);
    assert_clean_failure(&o, &["--layout ring"]);
}

#[test]
fn ply_inputs_load_and_a_truncated_one_fails_cleanly() {
    use std::io::Write;
    let dir = tempfile::tempdir().unwrap();
    // An octahedron as ASCII PLY, and the same gzipped.
    let header = "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\nproperty float z\nelement face 8\nproperty list uchar int vertex_indices\nend_header\n";
    let body = "1 0 0\n-1 0 0\n0 1 0\n0 -1 0\n0 0 1\n0 0 -1\n3 0 2 4\n3 2 1 4\n3 1 3 4\n3 3 0 4\n3 2 0 5\n3 1 2 5\n3 3 1 5\n3 0 3 5\n";
    let ply = dir.path().join("octa.ply");
    std::fs::write(&ply, format!("{header}{body}")).unwrap();
    let gz = dir.path().join("octa.ply.gz");
    let mut e = flate2::write::GzEncoder::new(
        std::fs::File::create(&gz).unwrap(),
        flate2::Compression::default(),
    );
    e.write_all(format!("{header}{body}").as_bytes()).unwrap();
    e.finish().unwrap();
    for input in [&ply, &gz] {
        let o = pbrcl(&["smooth", input.to_str().unwrap(), "-n", "2", "--json"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(summary["vertices"], 6);
        assert_eq!(summary["faces"], 8);
    }
    let cut = dir.path().join("cut.ply");
    std::fs::write(&cut, format!("{header}{}", &body[..40])).unwrap();
    let o = pbrcl(&["smooth", cut.to_str().unwrap()]);
    assert_clean_failure(&o, &["cut.ply:"]);
    assert_clean_failure(&o, &["`face`"]);
}

#[test]
fn bad_parameters_fail_cleanly() {
    for (args, what) in [
        (vec!["--lambda", "0"], "λ"),
        (vec!["--mu", "0.2"], "μ"),
        (vec!["--lambda", "0.6", "--mu", "-0.5"], "|μ|"),
        (vec!["--lambda", "NaN"], "not a finite number"),
        (vec!["--iterations", "0"], "--iterations 0"),
    ] {
        let mut a = vec!["smooth"];
        a.extend(args);
        let o = pbrcl(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        println!("{}", err.trim());
        assert!(!o.status.success());
        assert!(err.contains(what), "{what}: {err}");
        assert!(!err.contains("panicked"));
    }
}

#[test]
fn info_lists_pocl_with_its_extensions() {
    let o = pbrcl(&["info", "--json"]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let devices = v["devices"].as_array().unwrap();
    let pocl = devices
        .iter()
        .find(|d| {
            d["platform"]
                .as_str()
                .unwrap()
                .contains("Portable Computing Language")
        })
        .expect("PoCL listed");
    assert_eq!(pocl["gl_sharing"], false);
    assert!(pocl["fp64"].is_boolean());
}

#[test]
fn the_main_job_smooths_the_embedded_mesh() {
    let o = pbrcl(&["smooth", "--device", "pocl"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("1839 vertices"), "{s}");
}
