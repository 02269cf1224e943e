//! The OBJ reader's unit tests: typed errors, vertex order, shared groups, negative indices,
//! CRLF and BOM, errors that name their line.

use super::*;

fn parse_str(s: &str) -> Result<Mesh, MeshError> {
    parse(&mut s.as_bytes(), Path::new("t.obj"), None)
}

/// The helpers' typed errors print what the messages always said.
#[test]
fn typed_errors_print_their_messages() {
    assert_eq!(
        chunk_index("x", 0).unwrap_err().to_string(),
        "`x` is not an integer"
    );
    assert_eq!(
        chunk_index("0", 0).unwrap_err().to_string(),
        "index 0 (OBJ indices start at 1)"
    );
    assert_eq!(
        chunk_index("4294967297", 0).unwrap_err().to_string(),
        "index 4294967297 is out of range (at most 4294967295)"
    );
    assert_eq!(
        chunk_index("99999999999999999999", 0)
            .unwrap_err()
            .to_string(),
        "index 99999999999999999999 is out of range (at most 4294967295)"
    );
    let e = parse_str("v 1 nan 0\n").unwrap_err();
    assert!(e.message.contains("vertex position \"nan\" is not"), "{e}");
    let e = parse_str("v 1 2\n").unwrap_err();
    assert!(
        e.message.contains("vertex position \"(missing)\" is not"),
        "{e}"
    );
    let e = parse_str("v 0 0 0\nf 1 0 1\n").unwrap_err();
    assert_eq!(e.line, Some(2));
    assert!(e.message.contains("`0`: index 0 (OBJ"), "{e}");
}

#[test]
fn keeps_vertex_order_and_unreferenced_vertices() {
    let m = parse_str("v 0 0 0\nv 9 9 9\nv 1 0 0\nv 0 1 0\nf 1 3 4\n").unwrap();
    assert_eq!(m.positions.len(), 4);
    assert_eq!(m.positions[1], [9.0, 9.0, 9.0]);
    assert_eq!(m.triangles, vec![[0, 2, 3]]);
}

#[test]
fn groups_share_positions() {
    let m = parse_str("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\ng a\nf 1 2 3\ng b\nf 2 4 3\n").unwrap();
    assert_eq!(m.positions.len(), 4);
    assert_eq!(m.triangles, vec![[0, 1, 2], [1, 3, 2]]);
}

#[test]
fn quads_fan_and_negative_indices() {
    let m = parse_str("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4 -3 -2 -1\n").unwrap();
    assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
}

#[test]
fn crlf_and_bom_and_texcoords() {
    let m = parse_str(
        "\u{feff}v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nvt 0 0\r\nvt 1 0\r\nvt 0 1\r\nf 1/1 2/2 3/3\r\n",
    )
    .unwrap();
    assert_eq!(m.triangle_texcoords.unwrap(), vec![[0, 1, 2]]);
}

#[test]
fn errors_name_the_line() {
    let e = parse_str("v 0 0 0\nv 1 0 nan\n").unwrap_err();
    assert_eq!(e.line, Some(2));
    let e = parse_str("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n").unwrap_err();
    assert_eq!(e.line, Some(4));
    assert!(e.message.contains("out of range"), "{e}");
    let e = parse_str("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 0 2\n").unwrap_err();
    assert!(e.message.contains("index 0"), "{e}");
    let e = parse_str("v 0 0 0\nv 1 0 0\nf 1 2\n").unwrap_err();
    assert!(e.message.contains("2 corner"), "{e}");
    let e = parse_str("").unwrap_err();
    assert!(e.message.contains("empty"), "{e}");
    let e = parse_str("hello world\nthis is text\n").unwrap_err();
    assert!(e.message.contains("not an OBJ"), "{e}");
    // UTF-16 (either byte order, with or without a BOM) and binary files.
    for (bytes, file, what) in [
        (&b"\xff\xfev\x000\x00"[..], "u.obj", "UTF-16"),
        (&b"v\x00 \x000\x00 \x000\x00"[..], "u.obj", "UTF-16"),
        (&b"\x00v\x00 \x000\x00 \x000"[..], "u.obj", "UTF-16"),
        (&b"\x7fELF\x02\x01\x01\x00\x00\x00"[..], "b.obj", "binary"),
    ] {
        let mut reader = bytes;
        let e = parse(&mut reader, Path::new(file), None).unwrap_err();
        assert!(e.message.contains(what), "{file}: {e}");
    }
}
