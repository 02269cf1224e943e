//! Fuzz (issue 21 item 6): the committed `.glb` files → `Mesh::load`, mutated as
//! tests/fuzz_ply.rs mutates PLY bytes (flipped bytes, truncation, spliced junk) and in the
//! places a hostile file would aim at: a number of the JSON chunk (counts, offsets, lengths,
//! indices) replaced by a large or negative one, or a BIN byte changed. Properties: no panic, no
//! hang, bounded memory; a loaded mesh has finite coordinates and in-range indices; a refusal
//! names the file and says how to fix it; an unmutated file reads as the clean load does.
//!
//! CI runs `PROPTEST_CASES` cases (default 300) from a fixed seed.

mod common;

use std::cell::Cell;
use std::path::{Path, PathBuf};

use proptest::prelude::*;

use pbrcl::mesh::Mesh;

const FILES: [&str; 4] = [
    "octa_u16.glb",
    "nonindexed.glb",
    "seam_two_primitives.glb",
    "bunny.glb",
];

#[derive(Clone, Debug)]
enum Mutation {
    None,
    Flip(usize, u8),
    Truncate(usize),
    Splice(usize, Vec<u8>),
    /// The `k`-th number of the JSON chunk replaced by this text (same chunk length kept by
    /// padding or not: both a consistent and an inconsistent GLB are worth reading).
    JsonNumber(usize, String),
    /// A byte of the BIN chunk (positions, indices) replaced.
    Bin(usize, u8),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let big = prop_oneof![
        Just("4294967296".to_string()),
        Just("4294967295".to_string()),
        Just("-1".to_string()),
        Just("1e30".to_string()),
        Just("0".to_string()),
        Just("65536".to_string()),
        (0u32..300).prop_map(|v| v.to_string()),
    ];
    prop_oneof![
        1 => Just(Mutation::None),
        2 => (any::<usize>(), 1u8..=255).prop_map(|(i, x)| Mutation::Flip(i, x)),
        1 => any::<usize>().prop_map(Mutation::Truncate),
        1 => (any::<usize>(), proptest::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(i, j)| Mutation::Splice(i, j)),
        4 => (any::<usize>(), big).prop_map(|(k, v)| Mutation::JsonNumber(k, v)),
        2 => (any::<usize>(), any::<u8>()).prop_map(|(i, x)| Mutation::Bin(i, x)),
    ]
}

/// The JSON chunk's byte range in a GLB (header 12 bytes, chunk header 8).
fn json_range(b: &[u8]) -> std::ops::Range<usize> {
    let len = u32::from_le_bytes([b[12], b[13], b[14], b[15]]) as usize;
    20..20 + len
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
        Mutation::JsonNumber(k, v) => {
            let r = json_range(&b);
            let json = String::from_utf8_lossy(&b[r.clone()]).into_owned();
            let numbers: Vec<(usize, usize)> = number_spans(&json);
            if numbers.is_empty() {
                return b;
            }
            let (s, e) = numbers[k % numbers.len()];
            let mut edited = format!("{}{}{}", &json[..s], v, &json[e..]);
            // Keep the chunk length when the new text is not longer (JSON allows trailing
            // spaces); a longer one leaves the GLB lengths inconsistent, also worth a try.
            while edited.len() < json.len() {
                edited.push(' ');
            }
            b.splice(r, edited.into_bytes());
        }
        Mutation::Bin(i, x) => {
            let r = json_range(&b);
            let start = r.end + 8;
            if start < b.len() {
                let i = start + i % (b.len() - start);
                b[i] = *x;
            }
        }
    }
    b
}

/// Byte spans of the plain integers in a JSON text.
fn number_spans(json: &str) -> Vec<(usize, usize)> {
    let bytes = json.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i].is_ascii_digit()
            && (i == 0 || !bytes[i - 1].is_ascii_alphanumeric() && bytes[i - 1] != b'.')
        {
            let s = i;
            while i < bytes.len() && bytes[i].is_ascii_digit() {
                i += 1;
            }
            if i < bytes.len() && (bytes[i] == b'.' || bytes[i] == b'e') {
                continue;
            }
            out.push((s, i));
        }
        i += 1;
    }
    out
}

fn check(loaded: &Result<Mesh, pbrcl::mesh::MeshError>, name: &str) -> Result<(), TestCaseError> {
    common::fuzz::check_loaded(loaded, name)?;
    // glTF's UVs come from their own accessors: their indices are checked too.
    if let Ok(m) = loaded {
        if let Some(uv) = &m.triangle_texcoords {
            prop_assert_eq!(uv.len(), m.triangles.len());
            for t in uv {
                prop_assert!(t.iter().all(|&i| (i as usize) < m.texcoords.len()));
            }
        }
    }
    Ok(())
}

#[test]
fn fuzz_gltf_reader() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/gltf");
    let originals: Vec<(Vec<u8>, Mesh)> = FILES
        .iter()
        .map(|f| {
            let p: PathBuf = root.join(f);
            (std::fs::read(&p).unwrap(), Mesh::load(&p).unwrap())
        })
        .collect();
    let mut runner = common::fuzz::runner(300, 21);
    let cases = runner.config().cases;
    let dir = tempfile::tempdir().unwrap();
    let (loaded, refused) = (Cell::new(0usize), Cell::new(0usize));
    runner
        .run(&(0..FILES.len(), mutation()), |(f, m)| {
            let (clean, mesh) = &originals[f];
            let bytes = mutate(clean.clone(), &m);
            let path = dir.path().join("f.glb");
            std::fs::write(&path, &bytes).unwrap();
            let r = Mesh::load(&path);
            check(&r, path.to_str().unwrap())?;
            if let Mutation::None = m {
                let got = r.as_ref().map_err(|e| TestCaseError::fail(e.to_string()))?;
                prop_assert_eq!(&got.positions, &mesh.positions);
                prop_assert_eq!(&got.triangles, &mesh.triangles);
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
    println!("fuzz_gltf: {loaded} loaded, {refused} refused");
    assert!(loaded > cases as usize / 10 && refused > cases as usize / 10);
}
