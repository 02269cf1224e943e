//! `pbrcl soak`: its default mesh is looked up under the current directory (not the tree the
//! binary was built in), a missing one is a clean error with the fix, and a short run prints
//! measured columns only (no constant "CL bytes" column posing as a measurement).

mod common;

#[test]
fn soak_without_a_mesh_looks_in_the_current_directory_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let o = common::cli::command(&["soak", "--device", "pocl", "-n", "1"])
        .current_dir(dir.path())
        .output()
        .expect("run pbrcl");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains("assets/big/dragon_437k.obj is not under the current directory"),
        "{err}"
    );
    assert!(err.contains(&dir.path().display().to_string()), "{err}");
    assert!(err.contains("fix: run scripts/fetch-assets.sh"), "{err}");
    assert!(
        !err.contains(env!("CARGO_MANIFEST_DIR")),
        "the build tree's path leaked into the lookup: {err}"
    );
}

#[test]
fn a_short_soak_reports_rss_and_no_constant_cl_bytes_column() {
    let mesh = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/dragon_5k.obj");
    let o = common::cli::pbrcl(&[
        "soak", mesh, "--device", "pocl", "-n", "20", "--report", "10",
    ]);
    let out = common::cli::success_stdout(&o, "soak");
    assert!(!out.contains("CL bytes"), "{out}");
    assert!(
        out.contains("allocated when the smoother was built (not re-measured)"),
        "{out}"
    );
    let rows: Vec<&str> = out
        .lines()
        .filter(|l| l.trim_start().starts_with(['1', '2']))
        .collect();
    assert_eq!(rows.len(), 2, "one row per report: {out}");
    for r in rows {
        let cols: Vec<&str> = r.split_whitespace().collect();
        assert_eq!(cols.len(), 5, "{r}");
        let rss: f64 = cols[1].parse().expect("RSS MiB");
        assert!(rss > 1.0, "{r}");
        assert_eq!(cols[2], "0", "non-finite values: {r}");
    }
    assert!(out.contains("non-finite values 0"), "{out}");
}
