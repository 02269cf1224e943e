//! `pbrcl bench` through the binary on tiny meshes (a few frames), so the benchmark commands
//! and the chart cannot rot: each writes its records, and they hold what the table promises.

use std::process::Command;

fn pbrcl(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_pbrcl"))
        .args(args)
        .env("PBRCL_COMMIT", "smoke-test")
        .output()
        .expect("pbrcl runs");
    assert!(
        out.status.success(),
        "pbrcl {args:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("record written")).expect("JSON")
}

#[test]
fn frame_table_with_rendering_writes_json_and_csv() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let table = pbrcl(&[
        "bench", "sphere:2", "--frames", "4", "--warmup", "1", "--width", "64", "--height", "36",
        "--device", "pocl", "--out", d,
    ]);
    for row in [
        "smoothing kernel (λ+μ), with rendering",
        "interop overhead",
        "fps: smoothing off",
    ] {
        assert!(table.contains(row), "table lacks {row:?}:\n{table}");
    }
    let r = &json(&dir.path().join("frame.json"))[0];
    assert_eq!(r["commit"], "smoke-test");
    assert_eq!(r["vertices"], 162);
    for k in ["device", "driver", "mesh", "backend", "gl_renderer"] {
        assert!(!r[k].as_str().unwrap_or("").is_empty(), "{k} empty: {r}");
    }
    assert_eq!(r["smoothing_alone_ms"]["samples"], 4);
    assert_eq!(r["smoothing_with_render_ms"]["samples"], 4);
    let med = r["smoothing_alone_ms"]["median"].as_f64().unwrap();
    let p95 = r["smoothing_alone_ms"]["p95"].as_f64().unwrap();
    assert!(med > 0.0 && p95 >= med, "{med} {p95}");
    assert!(r["fps_on"].as_f64().unwrap() > 0.0);
    let csv = std::fs::read_to_string(dir.path().join("frame.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "{csv}");
    assert!(csv
        .lines()
        .next()
        .unwrap()
        .contains("smoothing_alone_ms.median"));
}

#[test]
fn variants_and_chart_and_memory_run_on_a_tiny_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let table = pbrcl(&[
        "bench",
        "variants",
        "sphere:3",
        "--quick",
        "--repeat",
        "2",
        "--iterations",
        "5",
        "--sphere-frames",
        "2",
        "--device",
        "pocl",
        "--out",
        d,
    ]);
    assert!(table.contains("ring rcm"), "{table}");
    let v = json(&dir.path().join("variants.json"));
    let v = v.as_array().unwrap();
    assert_eq!(v.len(), 9, "3 layouts × 3 orders");
    for r in v {
        let e = r["error_vs_reference"].as_f64().unwrap();
        assert!(e.is_finite() && e < 1e-5, "{}: {e}", r["label"]);
        assert!(r["error_vs_sphere"].as_f64().unwrap() > 0.0);
    }
    let img = dir.path().join("img");
    let out = pbrcl(&["chart", d, "-o", img.to_str().unwrap()]);
    assert!(out.contains("cheapest invisible variant"), "{out}");
    let pngs: Vec<_> = std::fs::read_dir(&img)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "png"))
        .collect();
    assert_eq!(pngs.len(), 1, "one device, one PNG");
    assert!(std::fs::metadata(pngs[0].path()).unwrap().len() > 10_000);
    let mem = pbrcl(&[
        "bench", "memory", "sphere:3", "--device", "pocl", "--out", d,
    ]);
    assert!(mem.contains("peak / final"), "{mem}");
    let m = &json(&dir.path().join("memory.json"))[0];
    let ring = m["layouts"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["layout"] == "ring")
        .unwrap();
    let two = m["layouts"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["layout"] == "twopass")
        .unwrap();
    assert!(
        ring["state_bytes_per_vertex"].as_f64().unwrap()
            < two["state_bytes_per_vertex"].as_f64().unwrap(),
        "{m}"
    );
}
