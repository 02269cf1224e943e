//! `pbrcl bench read` (issue 21's read targets, src/bench/gltf_read.rs) on a small .glb: its
//! record says what it timed (the BIN chunk's size, the mesh read, the ratios from the
//! medians) and bad input is refused with the fix.

mod common;

use std::path::Path;

use common::cli::{assert_clean_failure, json_of, pbrcl};
use pbrcl::mesh::Mesh;

#[test]
fn bench_read_times_a_glb_beside_a_memcpy_of_its_bin_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let glb = common::asset("gltf/seam_two_primitives.glb");
    let ply = dir.path().join("same.ply");
    let o = pbrcl(&[
        "mesh",
        "convert",
        glb.to_str().unwrap(),
        "-o",
        ply.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::cli::stderr(&o));
    let out = dir.path().join("rec");
    let o = pbrcl(&[
        "bench",
        "read",
        glb.to_str().unwrap(),
        "--ply",
        ply.to_str().unwrap(),
        "--repeat",
        "3",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let r = json_of(&o, "bench read");
    let mesh = Mesh::load(&glb).unwrap();
    assert_eq!(r["vertices"], mesh.positions.len());
    assert_eq!(r["triangles"], mesh.triangles.len());
    let bytes = std::fs::read(&glb).unwrap();
    assert_eq!(r["file_bytes"], bytes.len());
    // The BIN chunk's length field: after the 12-byte header and the JSON chunk.
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let bin_len =
        u32::from_le_bytes(bytes[20 + json_len..24 + json_len].try_into().unwrap()) as u64;
    assert_eq!(r["bin_bytes"].as_u64().unwrap(), bin_len);
    let f = |k: &str| r[k].as_f64().unwrap();
    let med = |k: &str| r[k]["median"].as_f64().unwrap();
    assert_eq!(r["read_weld_ms"]["samples"], 3);
    assert!(med("read_weld_ms") > 0.0 && med("load_ply_ms") > 0.0);
    let ratio = med("read_weld_ms") / med("memcpy_fresh_ms");
    assert!((f("ratio_fresh") - ratio).abs() <= 1e-9 * ratio, "{r}");
    let arrays = 24 * mesh.positions.len()
        + 12 * mesh.triangles.len()
        + 8 * mesh.texcoords.len()
        + 12 * mesh.triangle_texcoords.as_ref().map_or(0, Vec::len);
    assert_eq!(r["mesh_array_bytes"], arrays);
    let peak = r["peak_load_bytes"].as_u64().unwrap() as f64;
    let over = peak / (bytes.len() + arrays) as f64;
    assert!((f("peak_over_file_and_arrays") - over).abs() < 1e-9, "{r}");
    assert!(out.join("gltf_read.json").is_file() && out.join("gltf_read.csv").is_file());
}

#[test]
fn bench_read_refuses_what_it_cannot_time() {
    let gltf = common::asset("gltf/two_meshes.gltf");
    let o = pbrcl(&["bench", "read", gltf.to_str().unwrap()]);
    assert_clean_failure(&o, &["two_meshes.gltf", "not a binary glTF"]);
    let glb = common::asset("gltf/octa_u16.glb");
    let o = pbrcl(&["bench", "read", glb.to_str().unwrap(), "--repeat", "0"]);
    assert_clean_failure(&o, &["--repeat 0"]);
    let missing = Path::new("no/such.glb");
    let o = pbrcl(&["bench", "read", missing.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(common::cli::stderr(&o).contains("such.glb"));
}
