//! Mesh I/O (issue 11 items 3–4): the output format follows the extension, round trips are
//! exact both ways with the vertex order kept, and the parallel OBJ reader agrees with a
//! line-by-line reading (same mesh, same error line) across its task boundaries.

mod common;

use std::path::Path;

use pbrcl::mesh::write::{self, MeshFormat};
use pbrcl::mesh::{obj, ply, reference, Mesh, Topology};
use pbrcl::output::MeshOutput;
use pbrcl::params::NormalWeighting;

fn normals(m: &Mesh) -> Vec<[f64; 3]> {
    let topo = Topology::build(m.positions.len(), &m.triangles);
    reference::vertex_normals(&m.positions, &m.triangles, &topo, NormalWeighting::Area)
}

fn to_bytes(m: &Mesh, f: MeshFormat) -> Vec<u8> {
    let mut out = Vec::new();
    write::write_mesh(&mut out, f, m, &m.positions, &normals(m), "test").unwrap();
    out
}

fn obj_of(b: &[u8]) -> Mesh {
    obj::parse(&mut &b[..], Path::new("t.obj"), None).unwrap()
}

fn ply_of(b: &[u8]) -> Mesh {
    ply::parse(&mut &b[..], Path::new("t.ply")).unwrap()
}

#[test]
fn obj_to_ply_to_obj_is_exact_and_keeps_order() {
    let src = common::load_asset("dragon_5k.obj");
    let ply_bytes = to_bytes(&src, MeshFormat::Ply);
    assert!(ply_bytes.starts_with(b"ply\nformat binary_little_endian 1.0\n"));
    let text = String::from_utf8_lossy(&ply_bytes[..600]);
    // OBJ decimals are not float32 values: positions must go out as double.
    assert!(text.contains("property double x"), "{text}");
    let p = ply_of(&ply_bytes);
    assert_eq!(p.positions, src.positions);
    assert_eq!(p.triangles, src.triangles);
    let back = obj_of(&to_bytes(&p, MeshFormat::Obj));
    assert_eq!(back.positions, src.positions);
    assert_eq!(back.triangles, src.triangles);
}

#[test]
fn float_ply_to_obj_to_ply_is_exact_and_stays_float() {
    // A scan stored as float32 (as the Stanford PLYs are): the dragon rounded to f32.
    let mut f = common::load_asset("dragon_23k.obj");
    for p in &mut f.positions {
        *p = p.map(|x| x as f32 as f64);
    }
    let src = ply_of(&to_bytes(&f, MeshFormat::Ply));
    assert_eq!(src.positions, f.positions);
    let o = obj_of(&to_bytes(&src, MeshFormat::Obj));
    assert_eq!(o.positions, src.positions);
    assert_eq!(o.triangles, src.triangles);
    let p_bytes = to_bytes(&o, MeshFormat::Ply);
    let text = String::from_utf8_lossy(&p_bytes[..600]);
    // Every coordinate is a float32 value: float loses nothing and halves the bytes.
    assert!(text.contains("property float x"), "{text}");
    let p = ply_of(&p_bytes);
    assert_eq!(p.positions, src.positions);
    assert_eq!(p.triangles, src.triangles);
}

#[test]
fn per_vertex_uvs_survive_ply_and_obj() {
    let src = obj_of(
        b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 0.1 0\nvt 1 1\nvt 0 0.3\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n",
    );
    let p = ply_of(&to_bytes(&src, MeshFormat::Ply));
    assert_eq!(p.texcoords, src.texcoords);
    assert_eq!(p.triangle_texcoords, src.triangle_texcoords);
    let o = obj_of(&to_bytes(&p, MeshFormat::Obj));
    assert_eq!(o.texcoords, src.texcoords);
    assert_eq!(o.triangle_texcoords, src.triangle_texcoords);
}

#[test]
fn output_files_by_extension_round_trip_through_load() {
    let dir = tempfile::tempdir().unwrap();
    let src = common::load_asset("bunny.obj");
    for (name, magic) in [
        ("b.obj", &b"# test"[..]),
        ("b.ply", &b"ply\n"[..]),
        ("b.PLY.GZ", &[0x1f, 0x8b][..]),
    ] {
        let path = dir.path().join(name);
        let out = MeshOutput::create(&path).unwrap();
        out.commit(&src, &src.positions, &normals(&src), "test")
            .unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert!(bytes.starts_with(magic), "{name}");
        let back = Mesh::load(&path).unwrap();
        assert_eq!(back.positions, src.positions, "{name}");
        assert_eq!(back.triangles, src.triangles, "{name}");
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 3);
}

/// An OBJ of `n` quads in one strip (positive and negative indices), several MiB so the
/// parallel reader cuts it into many tasks and rounds.
fn strip(n: usize, negative: bool) -> String {
    let mut s = String::new();
    for i in 0..n {
        s += &format!("v {} 0 0.1\nv {} 1 0.{}\n", i, i, i % 10);
        if i > 0 {
            if negative {
                s += "f -4 -2 -1 -3\n";
            } else {
                let b = 2 * i - 1;
                s += &format!("f {} {} {} {}\n", b, b + 2, b + 3, b + 1);
            }
        }
    }
    s
}

#[test]
fn parallel_obj_reader_agrees_across_task_boundaries() {
    let n = 200_000; // ≈ 9 MiB: nine tasks
    let pos = obj_of(strip(n, false).as_bytes());
    let neg = obj_of(strip(n, true).as_bytes());
    assert_eq!(pos.positions.len(), 2 * n);
    assert_eq!(pos.triangles.len(), 2 * (n - 1));
    assert_eq!(neg.triangles, pos.triangles);
    assert_eq!(pos.positions[2 * n - 1], [(n - 1) as f64, 1.0, 0.9]);
    for (k, t) in pos.triangles.iter().enumerate().step_by(9973) {
        let i = k / 2 + 1;
        let b = (2 * i - 2) as u32;
        let want = if k % 2 == 0 {
            [b, b + 2, b + 3]
        } else {
            [b, b + 3, b + 1]
        };
        assert_eq!(*t, want, "triangle {k}");
    }
}

#[test]
fn parallel_obj_reader_names_the_first_bad_line() {
    let mut s = strip(150_000, true);
    let lines: Vec<&str> = s.lines().collect();
    let total = lines.len();
    // A bad value late in the file, and a face earlier pointing out of range forward: the
    // value error (line-by-line, the first that fails) wins.
    let mut v: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    v[total - 10] = "v 1 nan 0".into();
    s = v.join("\n");
    let e = obj::parse(&mut s.as_bytes(), Path::new("s.obj"), None).unwrap_err();
    assert_eq!(e.line, Some(total - 9), "{e}");
    // A relative index pointing before the first vertex, deep in a later task.
    let mut v: Vec<String> = strip(150_000, false).lines().map(str::to_owned).collect();
    let at = v.len() - 5000;
    v.insert(at, "f -1 -2 -999999999".into());
    let e = obj::parse(&mut v.join("\n").as_bytes(), Path::new("s.obj"), None).unwrap_err();
    assert_eq!(e.line, Some(at + 1), "{e}");
    assert!(e.message.contains("before the first element"), "{e}");
    // A line over 16 MiB, without a newline.
    let long = format!("v 0 0 0\n# {}", "x".repeat(17 << 20));
    let e = obj::parse(&mut long.as_bytes(), Path::new("l.obj"), None).unwrap_err();
    assert_eq!(e.line, Some(2), "{e}");
    assert!(e.message.contains("longer than 16 MiB"), "{e}");
}

#[test]
fn mtllib_on_dev_zero_is_refused_and_the_mesh_still_loads() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("z.obj");
    std::fs::write(&p, "mtllib /dev/zero\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let m = Mesh::load(&p).unwrap();
    assert!(m.material.is_none());
    assert_eq!(m.triangles.len(), 1);
}
