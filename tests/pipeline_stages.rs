//! The whole command explains its wall time: `smooth --json` carries every stage, the human
//! summary has a stage line, `render --smooth` prints one summary line without RUST_LOG, and
//! `bench e2e` times whole commands.

use std::process::Command;

fn pbrcl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pbrcl"))
}

#[test]
fn smooth_json_carries_every_stage_and_they_fit_in_the_total() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.obj");
    let o = pbrcl()
        .args([
            "smooth",
            "assets/bunny.obj",
            "-n",
            "3",
            "--device",
            "pocl",
            "--json",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    let s = &j["stages"];
    let get = |k: &str| {
        s[k].as_f64()
            .unwrap_or_else(|| panic!("stages.{k} missing: {s}"))
    };
    let names = [
        "read_ms",
        "topology_ms",
        "stability_ms",
        "layout_ms",
        "context_ms",
        "program_build_ms",
        "upload_ms",
        "kernels_ms",
        "read_back_ms",
        "write_ms",
    ];
    let mut sum = 0.0;
    for k in names {
        let v = get(k);
        assert!(v.is_finite() && v >= 0.0, "{k} = {v}");
        sum += v;
    }
    // Stages that must have done work on a real file with a device and an output.
    for k in [
        "read_ms",
        "topology_ms",
        "layout_ms",
        "kernels_ms",
        "write_ms",
    ] {
        assert!(get(k) > 0.0, "{k} is 0: {s}");
    }
    // The device, its context and program are made on the start-up thread while the file is
    // read: the thread's own time is reported beside the stages (it overlaps them, so it is
    // not in the sum), and the main thread's wait for it is the `context` stage.
    let thread = get("device_thread_ms");
    assert!(thread > 0.0, "device_thread_ms is 0: {s}");
    assert_eq!(get("program_build_ms"), 0.0, "{s}");
    let total = get("total_ms");
    assert!(
        sum <= total * 1.001 + 0.01,
        "stages {sum} ms > total {total} ms"
    );
    assert!(out.exists());
    // No progress escape codes on stdout or stderr when not a terminal / with --json.
    assert!(!o.stderr.contains(&0x1b), "stderr has escape codes");
}

#[test]
fn smooth_summary_has_a_stage_line() {
    let o = pbrcl()
        .args(["smooth", "-n", "2", "--device", "pocl"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text
        .lines()
        .find(|l| l.starts_with("stages "))
        .unwrap_or_else(|| panic!("no stage line in:\n{text}"));
    for k in ["topology", "kernels", "read-back", "total"] {
        assert!(line.contains(k), "{k} not in {line}");
    }
}

#[test]
fn render_smooth_says_what_it_did_without_rust_log() {
    let dir = tempfile::tempdir().unwrap();
    let o = pbrcl()
        .env_remove("RUST_LOG")
        .args([
            "render",
            "--width",
            "64",
            "--height",
            "48",
            "--samples",
            "1",
        ])
        .args(["--device", "pocl", "--smooth", "3", "-o"])
        .arg(dir.path().join("r.png"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text
        .lines()
        .find(|l| l.starts_with("smoothed "))
        .unwrap_or_else(|| panic!("no summary line in:\n{text}"));
    for k in [
        "vertices",
        "interop mapped",
        "ring layout",
        "3 frames",
        "median kernels",
        "frame",
    ] {
        assert!(line.contains(k), "{k:?} not in {line}");
    }
}

#[test]
fn bench_e2e_times_whole_commands_and_writes_records() {
    let dir = tempfile::tempdir().unwrap();
    let o = pbrcl()
        .args(["bench", "e2e", "--runs", "2", "--warmup", "0"])
        .args(["--cmd", "smooth -n 1 --device pocl --json", "--cmd", "info"])
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("e2e.json")).unwrap())
            .unwrap();
    assert_eq!(j.as_array().unwrap().len(), 2);
    assert_eq!(j[0]["wall_ms"]["samples"], 2);
    assert!(j[0]["wall_ms"]["median"].as_f64().unwrap() > 0.0);
    assert!(j[0]["stages"]["kernels_ms"].as_f64().unwrap() > 0.0);
    assert!(j[1]["stages"].is_null(), "`info` has no stage table");
    assert!(dir.path().join("e2e.csv").exists());
    // A failing command is an error naming it.
    let o = pbrcl()
        .args(["bench", "e2e", "--runs", "1", "--warmup", "0"])
        .args(["--cmd", "smooth /nonexistent.obj"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("smooth /nonexistent.obj"));
}

/// An error on the main thread while the start-up thread is still inside the OpenCL driver:
/// the process exits with the error's code, not a driver abort (PoCL's LLVM aborted or
/// segfaulted in about half of such exits before the start-up thread was joined on drop).
#[test]
fn an_error_exit_during_the_device_start_up_is_a_clean_exit() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.obj");
    std::fs::write(
        &bad,
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n",
    )
    .unwrap();
    let cases: [&[&str]; 2] = [
        // Refused at the read, while the thread starts the device.
        &["smooth", bad.to_str().unwrap(), "--device", "pocl"],
        // Refused after the read (a pair that diverges), the thread likely still busy.
        &[
            "smooth",
            "assets/bunny.obj",
            "--lambda",
            "0.9",
            "--mu",
            "-1.5",
            "-n",
            "100",
            "--device",
            "pocl",
        ],
    ];
    for args in cases {
        for run in 0..6 {
            let o = pbrcl().args(args).output().unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(
                o.status.code(),
                Some(1),
                "{args:?} run {run}: {:?}\n{err}",
                o.status
            );
            assert!(
                !err.contains("LLVM ERROR") && !err.contains("terminate called"),
                "{err}"
            );
        }
    }
}
