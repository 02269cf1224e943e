//! glTF 2.0 in (issue 21 items 1, 2, 5, 6, 7): the hand-made edge cases of
//! scripts/make-gltf-assets.py and obj2gltf's bunny read as the same geometry the OBJ reader
//! gives; welding joins a mesh's primitives and never two meshes; unsupported required
//! extensions and hostile files are refused naming the file, the JSON pointer and the fix.
//! Every committed asset passes the Khronos gltf-validator (tools/gltf/validate.js).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::cli::{assert_clean_failure, pbrcl};
use pbrcl::mesh::{Mesh, RenderVertices};

fn gltf_asset(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/gltf")
        .join(name)
}

fn load(name: &str) -> Mesh {
    let p = gltf_asset(name);
    Mesh::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn load_err(path: &Path) -> String {
    match Mesh::load(path) {
        Ok(m) => panic!(
            "{} should be refused, read {} triangles",
            path.display(),
            m.triangles.len()
        ),
        Err(e) => e.to_string(),
    }
}

/// Runs gltf-validator on `files`; fails (never skips) when the tool is not installed.
fn validate(files: &[PathBuf]) -> Vec<serde_json::Value> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    assert!(
        root.join("tools/gltf/node_modules/gltf-validator").is_dir(),
        "gltf-validator missing: run scripts/make-gltf-assets.sh --tools-only (make test does)"
    );
    let o = Command::new("node")
        .arg(root.join("tools/gltf/validate.js"))
        .args(files)
        .output()
        .expect("gltf-validator missing: node is not installed (apt-get install nodejs npm)");
    let text = String::from_utf8_lossy(&o.stdout);
    let reports: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON report a line"))
        .collect();
    assert_eq!(
        reports.len(),
        files.len(),
        "{text}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    reports
}

fn assert_valid(files: &[PathBuf]) {
    for r in validate(files) {
        assert_eq!(r["errors"], 0, "gltf-validator: {r}");
    }
}

/// The committed octahedron variants: 6 positions, 8 outward triangles, volume 4/3.
#[test]
fn index_types_and_data_uris_read_the_same_octahedron() {
    let names = [
        "octa_u8.gltf",
        "octa_u16.glb",
        "octa_u32.gltf",
        "octa_data_uri.gltf",
        "nonindexed.glb",
    ];
    assert_valid(&names.map(gltf_asset));
    for n in names {
        let m = load(n);
        assert_eq!(m.positions.len(), 6, "{n}: welded positions");
        assert_eq!(m.triangles.len(), 8, "{n}");
        assert!(
            (m.volume() - 4.0 / 3.0).abs() < 1e-12,
            "{n}: volume {}",
            m.volume()
        );
        assert!(m.triangle_texcoords.is_none(), "{n}: no TEXCOORD_0");
    }
}

#[test]
fn strips_and_fans_become_consistently_wound_triangles() {
    assert_valid(&[gltf_asset("strip_fan.gltf")]);
    let m = load("strip_fan.gltf");
    // 6-vertex strip → 4 triangles, 6-vertex fan → 4; the two sit at z = 0 and z = 1.
    assert_eq!(m.triangles.len(), 8);
    assert_eq!(m.positions.len(), 12);
    for t in &m.triangles {
        let [a, b, c] = t.map(|i| m.positions[i as usize]);
        let n = pbrcl::mesh::cross(pbrcl::mesh::sub(b, a), pbrcl::mesh::sub(c, a));
        let want = if a[2] == 0.0 { -1.0 } else { 1.0 };
        assert_eq!(
            n[2].signum(),
            want,
            "triangle {t:?} wound against its neighbours"
        );
        assert!(n[2].abs() > 0.0);
    }
}

#[test]
fn sparse_accessor_substitutes_its_values() {
    assert_valid(&[gltf_asset("sparse.gltf")]);
    let m = load("sparse.gltf");
    let (lo, hi) = m.bounds();
    assert_eq!(hi[2], 2.0, "the sparse value moved the top vertex");
    assert_eq!(lo[2], -1.0);
    assert_eq!(m.positions.len(), 6);
}

#[test]
fn primitives_of_one_mesh_weld_at_their_seam_with_normalized_uvs() {
    assert_valid(&[gltf_asset("seam_two_primitives.glb")]);
    let m = load("seam_two_primitives.glb");
    // 24 split vertices over two primitives weld to the cube's 8 corners: one closed surface.
    assert_eq!(m.positions.len(), 8);
    assert_eq!(m.triangles.len(), 12);
    assert!((m.volume() - 8.0).abs() < 1e-12, "volume {}", m.volume());
    let uv = m.triangle_texcoords.as_ref().expect("TEXCOORD_0 read");
    assert_eq!(uv.len(), 12);
    // Normalized u16: 65535 → 1.0 exactly, 0 → 0.0; v flipped to the renderer's convention.
    assert!(m
        .texcoords
        .iter()
        .all(|t| (t[0] == 0.0 || t[0] == 1.0) && (t[1] == 0.0 || t[1] == 1.0)));
    assert!(m.texcoords.contains(&[0.0, 0.0]) && m.texcoords.contains(&[1.0, 1.0]));
    // The render vertices split where UVs differ but every one maps onto a welded corner.
    let rv = RenderVertices::build(&m);
    assert!(rv.len() > 8 && rv.position_of.iter().all(|&p| p < 8));
}

#[test]
fn two_meshes_are_never_welded_and_node_transforms_apply() {
    assert_valid(&[gltf_asset("two_meshes.gltf")]);
    let m = load("two_meshes.gltf");
    // The cubes touch along x = 1 (the right one is translated by 2): 16 positions, not 12.
    assert_eq!(m.positions.len(), 16);
    assert_eq!(m.triangles.len(), 24);
    let (lo, hi) = m.bounds();
    assert_eq!((lo[0], hi[0]), (-1.0, 3.0));
    assert!((m.volume() - 16.0).abs() < 1e-12);
    let shared = m.positions.iter().filter(|p| p[0] == 1.0).count();
    assert_eq!(shared, 8, "x = 1 corners of both cubes, kept apart");
}

#[test]
fn obj2gltf_bunny_matches_the_obj() {
    let files = [gltf_asset("bunny.glb"), gltf_asset("bunny.gltf")];
    assert_valid(&files);
    let obj = common::load_asset("bunny.obj");
    for f in &files {
        let m = Mesh::load(f).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(m.positions.len(), obj.positions.len(), "{}", f.display());
        assert_eq!(m.triangles.len(), obj.triangles.len());
        // obj2gltf stores f32: the same surface to float32 precision.
        let rel = (m.volume() - obj.volume()).abs() / obj.volume().abs();
        assert!(rel < 1e-5, "volume {} vs {}", m.volume(), obj.volume());
        let (a, b) = (m.bounds(), obj.bounds());
        for k in 0..3 {
            assert!((a.0[k] - b.0[k]).abs() < 1e-6 && (a.1[k] - b.1[k]).abs() < 1e-6);
        }
        let mat = m.material.expect("obj2gltf wrote the MTL's material");
        let d = mat.diffuse.unwrap();
        assert!(
            (d[0] - 0.8).abs() < 1e-3 && (d[2] - 0.3).abs() < 1e-3,
            "{d:?}"
        );
    }
}

#[test]
fn a_required_extension_we_do_not_read_is_refused_by_name() {
    let p = gltf_asset("required_draco.glb");
    let e = load_err(&p);
    assert!(e.contains("KHR_draco_mesh_compression"), "{e}");
    assert!(e.contains("/extensionsRequired/0"), "{e}");
    assert!(
        e.contains("gltf-transform") && e.contains("gltfpack"),
        "{e}"
    );
    assert!(e.contains("required_draco.glb"), "{e}");
    // The same through the CLI, before any device work.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.ply");
    let o = pbrcl(&["smooth", p.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_clean_failure(&o, &["KHR_draco_mesh_compression"]);
    assert!(!out.exists(), "nothing written");
}

/// `pbrcl smooth INPUT -o OUT -n N --device pocl EXTRA…`.
fn smooth(input: &Path, out: &Path, n: &str, extra: &[&str]) -> std::process::Output {
    let (i, o) = (input.to_str().unwrap(), out.to_str().unwrap());
    let mut args = vec!["smooth", i, "-o", o, "-n", n, "--device", "pocl"];
    args.extend_from_slice(extra);
    pbrcl(&args)
}

/// A copy of octa_u8.gltf (+ .bin) in a temp folder with its JSON and BIN edited.
fn hostile(
    edit_json: impl Fn(&mut serde_json::Value),
    edit_bin: impl Fn(&mut Vec<u8>),
) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let mut json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(gltf_asset("octa_u8.gltf")).unwrap()).unwrap();
    let mut bin = std::fs::read(gltf_asset("octa_u8.bin")).unwrap();
    edit_json(&mut json);
    edit_bin(&mut bin);
    let p = dir.path().join("hostile.gltf");
    std::fs::write(&p, serde_json::to_vec(&json).unwrap()).unwrap();
    std::fs::write(dir.path().join("octa_u8.bin"), bin).unwrap();
    (dir, p)
}

fn assert_refused(p: &Path, what: &[&str]) {
    let e = load_err(p);
    assert!(e.contains(&p.display().to_string()), "names the file: {e}");
    assert!(e.contains("fix:"), "says the fix: {e}");
    for w in what {
        assert!(e.contains(w), "should name {w:?}: {e}");
    }
}

#[test]
fn uris_outside_the_folder_and_missing_buffers_are_refused() {
    for (uri, why) in [
        ("../../etc/passwd", "leaves the file's folder"),
        ("/etc/passwd", "absolute"),
        ("file:///etc/passwd", "not a relative file name"),
        ("sub/../../x.bin", "leaves the file's folder"),
        ("missing.bin", "cannot read"),
    ] {
        let (_d, p) = hostile(|j| j["buffers"][0]["uri"] = uri.into(), |_| {});
        assert_refused(&p, &["/buffers/0", why]);
    }
    let (_d, p) = hostile(|j| j["buffers"][0]["byteLength"] = 4096.into(), |_| {});
    assert_refused(&p, &["/buffers/0", "byteLength is 4096"]);
}

#[test]
fn bad_indices_nan_positions_and_huge_accessors_name_their_json_pointer() {
    // Indices are the last 24 bytes (u8); one points past the 6 vertices.
    let (_d, p) = hostile(
        |_| {},
        |b| {
            let n = b.len();
            b[n - 24] = 200;
        },
    );
    assert_refused(&p, &["/meshes/0/primitives/0/indices", "is 200"]);
    // POSITION is first: vertex 2's y becomes NaN.
    let (_d, p) = hostile(
        |_| {},
        |b| b[28..32].copy_from_slice(&f32::NAN.to_le_bytes()),
    );
    assert_refused(
        &p,
        &[
            "/meshes/0/primitives/0/attributes/POSITION",
            "vertex 2",
            "finite",
        ],
    );
    // A 2³²-element accessor over 72 bytes: refused before any allocation.
    let (_d, p) = hostile(|j| j["accessors"][0]["count"] = (1u64 << 32).into(), |_| {});
    assert_refused(
        &p,
        &[
            "/meshes/0/primitives/0/attributes/POSITION",
            "4294967296 elements",
        ],
    );
    // A bufferView past its buffer, and a stride shorter than an element.
    let (_d, p) = hostile(|j| j["bufferViews"][0]["byteLength"] = 1000.into(), |_| {});
    assert_refused(&p, &["POSITION", "runs past its buffer"]);
    let (_d, p) = hostile(|j| j["bufferViews"][0]["byteStride"] = 4.into(), |_| {});
    let e = load_err(&p);
    assert!(
        e.contains("byteStride") || e.contains("/bufferViews/0"),
        "{e}"
    );
    // Schema errors (a dangling accessor index) arrive as JSON pointers from the crate's check.
    let (_d, p) = hostile(
        |j| j["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 99.into(),
        |_| {},
    );
    assert_refused(&p, &["/meshes/0/primitives/0/attributes/POSITION"]);
}

#[test]
fn cli_smooths_a_glb_into_ply() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cube.ply");
    let input = gltf_asset("seam_two_primitives.glb");
    let o = smooth(&input, &out, "2", &["--json"]);
    let summary = common::cli::json_of(&o, "smooth a .glb");
    assert_eq!(
        summary["vertices"], 8,
        "welded across the primitives: {summary}"
    );
    let m = Mesh::load(&out).unwrap();
    assert_eq!((m.positions.len(), m.triangles.len()), (8, 12));
    // Taubin shrinks the cube's corners towards the centre a little, but keeps it closed.
    assert!(
        m.volume() > 0.0 && m.volume() < 8.0,
        "volume {}",
        m.volume()
    );
}

fn json_of_gltf(p: &Path) -> serde_json::Value {
    let b = std::fs::read(p).unwrap();
    let json = if b.starts_with(b"glTF") {
        let n = u32::from_le_bytes([b[12], b[13], b[14], b[15]]) as usize;
        b[20..20 + n].to_vec()
    } else {
        b
    };
    serde_json::from_slice(&json).unwrap()
}

fn smooth_to(input: &Path, out: &Path) {
    let o = smooth(input, out, "3", &[]);
    assert!(o.status.success(), "{}", common::cli::stderr(&o));
}

#[test]
fn smooth_writes_gltf_that_keeps_the_file_and_validates() {
    let dir = tempfile::tempdir().unwrap();
    for (input, out) in [
        ("two_meshes.gltf", "two.gltf"),
        ("bunny.gltf", "bunny.glb"),
        ("seam_two_primitives.glb", "cube.glb"),
    ] {
        let input = gltf_asset(input);
        let out = dir.path().join(out);
        let ply = dir.path().join("same.ply");
        smooth_to(&input, &out);
        smooth_to(&input, &ply);
        assert_valid(std::slice::from_ref(&out));
        // The smoothed positions read back (float32 in glTF) as the PLY of the same run has them.
        let (g, p) = (Mesh::load(&out).unwrap(), Mesh::load(&ply).unwrap());
        assert_eq!(g.triangles, p.triangles, "{}", out.display());
        let moved = common::max_deviation(&g.positions, &p.positions);
        assert!(moved < 1e-6 * p.diagonal(), "{}: {moved}", out.display());
        let orig = Mesh::load(&input).unwrap();
        assert!(
            common::max_deviation(&orig.positions, &g.positions) > 1e-3 * p.diagonal(),
            "smoothed"
        );
        // Everything else of the file is kept: nodes, meshes' names, materials.
        let (a, b) = (json_of_gltf(&input), json_of_gltf(&out));
        assert_eq!(a["nodes"], b["nodes"]);
        assert_eq!(a["materials"], b["materials"]);
        assert_eq!(a["scenes"], b["scenes"]);
        let prims = |j: &serde_json::Value| {
            j["meshes"]
                .as_array()
                .unwrap()
                .iter()
                .map(|m| m["primitives"].as_array().unwrap().len())
                .collect::<Vec<_>>()
        };
        assert_eq!(prims(&a), prims(&b));
        assert!(
            b["meshes"][0]["primitives"][0]["attributes"]["NORMAL"].is_u64(),
            "normals written"
        );
    }
}

#[test]
fn obj_converts_to_glb_in_vertex_order() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d.glb");
    let input = common::asset("dragon_5k.obj");
    let o = pbrcl(&[
        "mesh",
        "convert",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::cli::stderr(&o));
    assert_valid(std::slice::from_ref(&out));
    let (g, obj) = (
        Mesh::load(&out).unwrap(),
        common::load_asset("dragon_5k.obj"),
    );
    assert_eq!(g.positions.len(), obj.positions.len());
    assert_eq!(g.triangles, obj.triangles);
    let moved = common::max_deviation(&g.positions, &obj.positions);
    assert!(
        moved < 1e-6 * obj.diagonal(),
        "float32 rounding only: {moved}"
    );
}

/// `pbrcl render x.glb` (item 1): the scene is framed (a good part of the picture shows the
/// mesh, not the corner's background), with and without smoothing.
#[test]
fn render_frames_a_glb_and_a_gltf() {
    let dir = tempfile::tempdir().unwrap();
    for (input, extra) in [
        ("bunny.glb", &[][..]),
        ("two_meshes.gltf", &["--smooth", "2"][..]),
    ] {
        let out = dir.path().join(format!("{input}.png"));
        let o = common::cli::command(&[
            "render",
            "--width",
            "160",
            "--height",
            "120",
            "--samples",
            "1",
            "--device",
            "pocl",
            "-o",
        ])
        .arg(&out)
        .arg(gltf_asset(input))
        .args(extra)
        .output()
        .expect("run pbrcl");
        assert!(o.status.success(), "{input}: {}", common::cli::stderr(&o));
        let img = image::open(&out).expect("a PNG").to_rgba8();
        let corner = *img.get_pixel(2, 2);
        let covered = img.pixels().filter(|p| **p != corner).count() as f64 / (160.0 * 120.0);
        assert!(
            covered > 0.05 && covered < 0.95,
            "{input}: the mesh covers {covered} of the frame"
        );
    }
}

/// The primitives of `p`'s mesh 0 as the renderer reads them (file NORMAL and TANGENT).
fn primitives_of(p: &Path) -> Vec<pbrcl::mesh::gltf::primitives::Primitive> {
    let bytes = pbrcl::mesh::gltf::read_file(p).unwrap();
    let file = pbrcl::mesh::gltf::parse(&bytes, p).unwrap();
    pbrcl::mesh::gltf::primitives::read(&file, 0).unwrap()
}

/// Item 4: `smooth in.glb -o out.glb` on a file with TANGENTs writes new ones for the smoothed
/// mesh (MikkTSpace on the new normals): unit, perpendicular to the new normals, still along
/// the file's u direction with the same handedness. The file's own tangents are not
/// perpendicular to the smoothed normals, so keeping them would fail here.
#[test]
fn smooth_recomputes_the_tangents_of_a_file_that_had_them() {
    let dir = tempfile::tempdir().unwrap();
    let input = gltf_asset("tangent_sphere.glb");
    assert_valid(std::slice::from_ref(&input));
    let out = dir.path().join("sphere.glb");
    let o = smooth(&input, &out, "10", &[]);
    assert!(o.status.success(), "{}", common::cli::stderr(&o));
    assert_valid(std::slice::from_ref(&out));
    let (a, b) = (json_of_gltf(&input), json_of_gltf(&out));
    let (ta, tb) = (
        &a["meshes"][0]["primitives"][0]["attributes"]["TANGENT"],
        &b["meshes"][0]["primitives"][0]["attributes"]["TANGENT"],
    );
    assert!(
        tb.is_u64() && ta != tb,
        "a new TANGENT accessor: {ta} → {tb}"
    );
    assert_eq!(a["materials"], b["materials"]);
    assert_eq!(a["nodes"], b["nodes"]);
    let (old, new) = (&primitives_of(&input)[0], &primitives_of(&out)[0]);
    let (old_t, new_t) = (
        old.tangents.as_ref().expect("the input has TANGENT"),
        new.tangents.as_ref().expect("the output has TANGENT"),
    );
    assert!(new.file_normals);
    assert_eq!(old_t.len(), new_t.len());
    let dot = |t: &[f32; 4], n: &[f64; 3]| (0..3).map(|c| f64::from(t[c]) * n[c]).sum::<f64>();
    let stale = (old_t.iter().zip(&new.normals))
        .map(|(t, n)| dot(t, n).abs())
        .fold(0.0, f64::max);
    assert!(stale > 0.05, "the smoothing changed the normals: {stale}");
    for (k, ((t, n), o)) in new_t.iter().zip(&new.normals).zip(old_t).enumerate() {
        let len = (0..3).map(|c| t[c] * t[c]).sum::<f32>().sqrt();
        assert!((len - 1.0).abs() < 1e-4, "vertex {k}: |t| = {len}");
        assert!(dot(t, n).abs() < 1e-4, "vertex {k}: t·n = {}", dot(t, n));
        assert_eq!(t[3], o[3], "vertex {k}: handedness");
        let along = (0..3).map(|c| t[c] * o[c]).sum::<f32>();
        assert!(along > 0.8, "vertex {k}: new·old tangent {along}");
    }
}
