//! Per-vertex properties: kept by both readers alike, written and read back bit for bit.

use std::path::Path;

use super::parse;
use super::tests::{limits, property_bits, put_scalar, same_both_ways};
use crate::mesh::write::{write_mesh, MeshFormat};
use crate::mesh::{Mesh, VertexProperty};

/// `m` written as binary PLY with `m.positions` and `normals`.
fn ply_bytes(m: &Mesh, normals: &[[f64; 3]], header: &str) -> std::io::Result<Vec<u8>> {
    let mut out = Vec::new();
    write_mesh(&mut out, MeshFormat::Ply, m, &m.positions, normals, header)?;
    Ok(out)
}

/// The typed values of vertex `i`: (name, type, value) in header order, x y z first.
fn record(i: usize) -> Vec<(&'static str, &'static str, f64)> {
    let f = i as f64;
    vec![
        ("x", "float", f),
        ("flag", "uchar", (i * 97 % 256) as f64),
        ("y", "float", 0.5 * f),
        ("confidence", "float", 0.1 + f / 3.0),
        ("z", "float", -f),
        ("nx", "float", 1.0),
        ("intensity", "double", 1.0 / (f + 3.0)),
        ("red", "uchar", 200.0),
        ("label", "int", -70_000.0 * f),
        ("tilt", "char", -((i % 128) as f64)),
        ("depth", "ushort", 65_535.0 - f),
    ]
}

/// `n` vertices of [`record`] (and a list property, skipped) and one triangle, as ASCII or
/// binary PLY.
fn with_properties(n: usize, encoding: &str) -> Vec<u8> {
    let mut h = format!("ply\nformat {encoding} 1.0\nelement vertex {n}\n");
    for (name, ty, _) in record(0) {
        h += &format!("property {ty} {name}\n");
    }
    h += "property list uchar int neighbours\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
    let mut b = h.into_bytes();
    let big = encoding.contains("big");
    for i in 0..n {
        let mut line = Vec::new();
        for (_, ty, x) in record(i) {
            if encoding == "ascii" {
                // A float as its f32's shortest form: parsed to f32 with no double rounding.
                line.push(match ty {
                    "float" => format!("{}", x as f32),
                    _ => format!("{x}"),
                });
                continue;
            }
            put_scalar(&mut b, ty, x, big);
        }
        if encoding == "ascii" {
            line.push("2 0 1".into());
            b.extend((line.join(" ") + "\n").bytes());
        } else {
            b.push(2);
            for v in [0i32, 1] {
                put_scalar(&mut b, "int", v as f64, big);
            }
        }
    }
    if encoding == "ascii" {
        b.extend(b"3 0 1 2\n");
    } else {
        b.push(3);
        for v in [0i32, 1, 2] {
            put_scalar(&mut b, "int", v as f64, big);
        }
    }
    b
}

/// The first (property, vertex) where two meshes' properties differ, if any.
fn first_difference(
    a: &[(String, String, Vec<u32>)],
    b: &[(String, String, Vec<u32>)],
) -> Option<String> {
    if a.len() != b.len() {
        return Some(format!("{} vs {} properties", a.len(), b.len()));
    }
    a.iter().zip(b).find_map(|(p, q)| {
        if (&p.0, &p.1, p.2.len()) != (&q.0, &q.1, q.2.len()) {
            return Some(format!("{:?} vs {:?}", (&p.0, &p.1), (&q.0, &q.1)));
        }
        let i = p.2.iter().zip(&q.2).position(|(x, y)| x != y)?;
        Some(format!(
            "`{}` vertex {i}: {:#x} vs {:#x}",
            p.0, p.2[i], q.2[i]
        ))
    })
}

fn assert_same(a: &Mesh, b: &Mesh, what: &str) {
    let d = first_difference(&property_bits(a), &property_bits(b));
    assert!(d.is_none(), "{what}: {}", d.unwrap_or_default());
}

#[test]
fn scalar_vertex_properties_are_kept_by_every_reader_alike() {
    let n = 3000;
    let ascii = parse(&mut &with_properties(n, "ascii")[..], Path::new("a.ply")).unwrap();
    let names: Vec<_> = ascii
        .vertex_properties
        .iter()
        .map(|p| &p.name[..])
        .collect();
    assert_eq!(
        names,
        ["flag", "confidence", "intensity", "label", "tilt", "depth"]
    );
    let types: Vec<_> = ascii
        .vertex_properties
        .iter()
        .map(|p| &p.file_type[..])
        .collect();
    assert_eq!(types, ["uchar", "float", "double", "int", "char", "ushort"]);
    for i in [0, 1, 7, n - 1] {
        let want: Vec<f32> = record(i)
            .into_iter()
            .filter(|(name, _, _)| names.contains(name))
            .map(|(_, _, x)| x as f32)
            .collect();
        let got: Vec<f32> = ascii
            .vertex_properties
            .iter()
            .map(|p| p.values[i])
            .collect();
        assert_eq!(got, want, "vertex {i}");
    }
    assert_eq!(
        ascii.vertex_property("label").unwrap().values[2],
        -140_000.0
    );
    assert!(ascii.vertex_property("neighbours").is_none());
    assert!(ascii.vertex_property("red").is_none());
    for encoding in ["binary_little_endian", "binary_big_endian"] {
        // The block decoder (two round sizes) and the per-element reader, as ASCII.
        let bin = same_both_ways(&with_properties(n, encoding), 4096, limits()).unwrap();
        assert_same(&bin, &ascii, encoding);
    }
}

#[test]
fn block_decoder_keeps_properties_as_the_per_element_reader() {
    // Scalar-only vertices (the block decoder's layout), properties at several offsets.
    let n = 20_000;
    let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 20000\nproperty uchar flag\nproperty float x\nproperty float y\nproperty float z\nproperty double w\nproperty short s2\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n".to_vec();
    for i in 0..n {
        b.push((i % 251) as u8);
        for x in [i as f32, 1.0, 2.0] {
            b.extend(x.to_le_bytes());
        }
        b.extend((1.0 / (i as f64 + 1.0)).to_le_bytes());
        b.extend((-(i as i16)).to_le_bytes());
    }
    let m = same_both_ways(&b, 4096, limits()).unwrap();
    assert_eq!(m.vertex_properties.len(), 3);
    assert_eq!(m.vertex_property("w").unwrap().values[9], 0.1f64 as f32);
    assert_eq!(m.vertex_property("s2").unwrap().values[n - 1], -19_999.0);
    assert_eq!(m.vertex_property("s2").unwrap().file_type, "short");
    // Cut short: the same error both ways.
    let e = same_both_ways(&b[..b.len() - 5], 4096, limits()).unwrap_err();
    assert!(e.message.contains("19999 of its 20000"), "{e}");
}

#[test]
fn written_properties_read_back_bit_for_bit() {
    let src = parse(&mut &with_properties(50, "ascii")[..], Path::new("a.ply")).unwrap();
    let mut m = src.clone();
    m.vertex_properties.push(VertexProperty {
        name: "quality".into(),
        values: (0..50).map(|i| f32::from_bits(0x3f80_0001 + i)).collect(),
        file_type: "float".into(),
    });
    let normals = vec![[0.0, 0.0, 1.0]; 50];
    let out = ply_bytes(&m, &normals, "test").unwrap();
    let text = String::from_utf8_lossy(&out);
    assert!(
        text.contains("property float t\n")
            || text.contains("property float nz\nproperty float flag\n")
    );
    let back = same_both_ways(&out, 1024, limits()).unwrap();
    let mut want = property_bits(&m);
    for p in &mut want {
        p.1 = "float".into(); // every property is written as float
    }
    let got = property_bits(&back);
    assert!(
        got == want,
        "read back: {:?}",
        first_difference(&got, &want)
    );
    assert_eq!(back.positions, m.positions);

    // Without properties the output is what it was: nothing is added to the header.
    let mut plain = m.clone();
    plain.vertex_properties.clear();
    let out = ply_bytes(&plain, &normals, "").unwrap();
    let text = String::from_utf8_lossy(&out);
    assert!(
        text.contains("property float nz\nelement face 1\n"),
        "{text}"
    );
    assert!(parse(&mut &out[..], Path::new("p.ply"))
        .unwrap()
        .vertex_properties
        .is_empty());
}

#[test]
fn properties_a_header_cannot_carry_are_refused() {
    let base = Mesh {
        positions: vec![[0.0; 3]; 2],
        ..Default::default()
    };
    for (name, len, why) in [
        ("quality", 3, "3 values for 2"),
        ("two words", 2, "printable ASCII"),
        ("", 2, "printable ASCII"),
        ("nx", 2, "twice"),
    ] {
        let mut m = base.clone();
        m.vertex_properties.push(VertexProperty {
            name: name.into(),
            values: vec![0.0; len],
            file_type: "float".into(),
        });
        let e = ply_bytes(&m, &[[0.0; 3]; 2], "").unwrap_err();
        assert!(e.to_string().contains(why), "{name}: {e}");
    }
}
