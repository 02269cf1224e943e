//! Fuzz (issue 14): PLY bytes → `ply::parse` / `Mesh::load`, over small generated meshes
//! encoded as ASCII, binary (either endianness, float or double) or gzip'd binary, then
//! mutated (flipped bytes, truncation, spliced junk, edited header lines). Properties: no
//! panic, no hang; a loaded mesh has finite coordinates and in-range indices; a refusal
//! names the file and says how to fix it; an unmutated file reads back exactly what was
//! written, and pbrcl's own writer's output reads back exactly.
//!
//! CI runs `PROPTEST_CASES` cases (default 300) from a fixed seed, a second or two.

mod common;

use std::cell::Cell;
use std::io::Write;
use std::path::Path;

use proptest::prelude::*;

use pbrcl::mesh::write::{write_mesh, MeshFormat};
use pbrcl::mesh::{ply, Mesh};

#[derive(Clone, Copy, Debug)]
enum Encoding {
    Ascii,
    Binary { big: bool, double: bool },
    Gzip { double: bool },
}

#[derive(Clone, Debug)]
enum Mutation {
    None,
    Flip(usize, u8),
    Truncate(usize),
    Splice(usize, Vec<u8>),
    HeaderLine(String),
}

fn encoding() -> impl Strategy<Value = Encoding> {
    prop_oneof![
        Just(Encoding::Ascii),
        (any::<bool>(), any::<bool>()).prop_map(|(big, double)| Encoding::Binary { big, double }),
        any::<bool>().prop_map(|double| Encoding::Gzip { double }),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        3 => Just(Mutation::None),
        4 => (any::<usize>(), 1u8..=255).prop_map(|(i, x)| Mutation::Flip(i, x)),
        2 => any::<usize>().prop_map(Mutation::Truncate),
        2 => (any::<usize>(), prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(i, b)| Mutation::Splice(i, b)),
        2 => prop::sample::select(vec![
            "element junk 1000000000000000000",
            "element vertex 4294967295",
            "element face 18446744073709551615",
            "property list float int bad",
            "property list uint uint vertex_indices",
            "comment \u{0}",
            "format binary_big_endian 1.0",
            "obj_info x",
            "end_header",
        ])
        .prop_map(|s| Mutation::HeaderLine(s.to_string())),
    ]
}

/// Positions (small floats, float32-exact so every encoding holds them) and faces.
fn mesh() -> impl Strategy<Value = (Vec<[f64; 3]>, Vec<Vec<u32>>)> {
    (3usize..24).prop_flat_map(|n| {
        let p = prop::collection::vec(
            prop::array::uniform3((-1000i32..1000).prop_map(|x| x as f64 / 8.0)),
            n,
        );
        let f = prop::collection::vec(prop::collection::vec(0..n as u32, 3..6), 0..30);
        (p, f)
    })
}

fn encode(p: &[[f64; 3]], faces: &[Vec<u32>], enc: Encoding) -> Vec<u8> {
    let (fmt, big, double) = match enc {
        Encoding::Ascii => ("ascii", false, false),
        Encoding::Binary { big, double } => (
            if big {
                "binary_big_endian"
            } else {
                "binary_little_endian"
            },
            big,
            double,
        ),
        Encoding::Gzip { double } => ("binary_little_endian", false, double),
    };
    let ty = if double { "double" } else { "float" };
    let mut b = format!(
        "ply\nformat {fmt} 1.0\ncomment fuzz\nelement vertex {}\nproperty {ty} x\nproperty {ty} y\nproperty {ty} z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        p.len(),
        faces.len()
    )
    .into_bytes();
    macro_rules! put {
        ($x:expr) => {
            b.extend(if big {
                $x.to_be_bytes()
            } else {
                $x.to_le_bytes()
            })
        };
    }
    for v in p {
        if let Encoding::Ascii = enc {
            b.extend(format!("{} {} {}\n", v[0], v[1], v[2]).bytes());
            continue;
        }
        for &x in v {
            if double {
                put!(x);
            } else {
                put!(x as f32);
            }
        }
    }
    for f in faces {
        if let Encoding::Ascii = enc {
            let idx: Vec<String> = f.iter().map(|i| i.to_string()).collect();
            b.extend(format!("{} {}\n", f.len(), idx.join(" ")).bytes());
            continue;
        }
        b.push(f.len() as u8);
        for &i in f {
            put!(i as i32);
        }
    }
    if let Encoding::Gzip { .. } = enc {
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        gz.write_all(&b).unwrap();
        return gz.finish().unwrap();
    }
    b
}

fn mutate(mut b: Vec<u8>, m: &Mutation) -> Vec<u8> {
    match m {
        Mutation::None => {}
        Mutation::Flip(i, x) => {
            let i = i % b.len();
            b[i] ^= x;
        }
        Mutation::Truncate(i) => b.truncate(i % b.len()),
        Mutation::Splice(i, junk) => {
            let i = i % (b.len() + 1);
            b.splice(i..i, junk.iter().copied());
        }
        Mutation::HeaderLine(line) => {
            // Before `end_header` of a plain file (gzip: the compressed bytes are left alone).
            if let Some(at) = b.windows(11).position(|w| w == b"end_header\n") {
                b.splice(at..at, format!("{line}\n").into_bytes());
            }
        }
    }
    b
}

#[test]
fn fuzz_ply_reader() {
    let mut runner = common::fuzz::runner(300, 14);
    let cases = runner.config().cases;
    let dir = tempfile::tempdir().unwrap();
    let (loaded, refused) = (Cell::new(0usize), Cell::new(0usize));
    runner
        .run(&(mesh(), encoding(), mutation()), |((p, faces), enc, m)| {
            let clean = encode(&p, &faces, enc);
            let bytes = mutate(clean, &m);
            let gz = matches!(enc, Encoding::Gzip { .. });
            let name = if gz { "f.ply.gz" } else { "f.ply" };
            let path = dir.path().join(name);
            std::fs::write(&path, &bytes).unwrap();
            let r = Mesh::load(&path);
            common::fuzz::check_loaded(&r, path.to_str().unwrap())?;
            if !gz {
                common::fuzz::check_loaded(&ply::parse(&mut &bytes[..], Path::new(name)), name)?;
            }
            if let Mutation::None = m {
                let mesh = r.as_ref().map_err(|e| TestCaseError::fail(e.to_string()))?;
                prop_assert_eq!(&mesh.positions, &p);
                let tris: usize = faces.iter().map(|f| f.len() - 2).sum();
                prop_assert_eq!(mesh.triangles.len(), tris);
                // pbrcl's own writer: exact back.
                let mut out = Vec::new();
                let n = vec![[0.0; 3]; mesh.positions.len()];
                write_mesh(&mut out, MeshFormat::Ply, mesh, &mesh.positions, &n, "").unwrap();
                let back = ply::parse(&mut &out[..], Path::new("w.ply"))
                    .map_err(|e| TestCaseError::fail(e.to_string()))?;
                prop_assert_eq!(&back.positions, &mesh.positions);
                prop_assert_eq!(&back.triangles, &mesh.triangles);
            }
            if r.is_ok() {
                loaded.set(loaded.get() + 1);
            } else {
                refused.set(refused.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    let (loaded, refused) = (loaded.get(), refused.get());
    println!("fuzz_ply: {loaded} loaded, {refused} refused");
    // Both sides are exercised: the generator is neither all-valid nor all-broken.
    assert!(loaded > cases as usize / 10 && refused > cases as usize / 10);
}
