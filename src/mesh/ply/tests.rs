use std::fs::File;

use super::block::TASK_RECORDS;
use super::*;

const QUAD_HEADER: &str = "element vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";

fn ascii(body: &str) -> String {
    format!("ply\nformat ascii 1.0\n{QUAD_HEADER}{body}")
}

fn parse_bytes(b: &[u8]) -> Result<Mesh, MeshError> {
    parse(&mut &b[..], Path::new("q.ply"))
}

/// The unit quad as binary PLY, positions as `float` or `double`.
fn binary_quad(big: bool, double: bool) -> Vec<u8> {
    let ty = if double { "double" } else { "float" };
    let mut b = format!(
        "ply\nformat binary_{}_endian 1.0\ncomment made by a test\nelement vertex 4\nproperty {ty} x\nproperty {ty} y\nproperty {ty} z\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\nelement extra 2\nproperty list ushort short junk\nend_header\n",
        if big { "big" } else { "little" }
    )
    .into_bytes();
    let v = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.25],
    ];
    for p in v {
        for x in p {
            if double {
                let x: f64 = x;
                b.extend(if big {
                    x.to_be_bytes()
                } else {
                    x.to_le_bytes()
                });
            } else {
                let x = x as f32;
                b.extend(if big {
                    x.to_be_bytes()
                } else {
                    x.to_le_bytes()
                });
            }
        }
        b.push(200); // red, ignored
    }
    b.push(4);
    for i in [0i32, 1, 2, 3] {
        b.extend(if big {
            i.to_be_bytes()
        } else {
            i.to_le_bytes()
        });
    }
    for _ in 0..2 {
        let n = 2u16;
        b.extend(if big {
            n.to_be_bytes()
        } else {
            n.to_le_bytes()
        });
        b.extend([0u8; 4]);
    }
    b
}

#[test]
fn ascii_ply_with_quad() {
    let src = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";
    let m = parse(&mut src.as_bytes(), Path::new("q.ply")).unwrap();
    assert_eq!(m.positions.len(), 4);
    assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    assert!(m.triangle_texcoords.is_none());
}

#[test]
fn ascii_floats_read_as_the_declared_type() {
    // `float` values go through f32 exactly as the binary form would store them.
    let m = parse_bytes(ascii("0.1 0 0\n1 0 0\n1 1 0\n0 1 1e-3\n3 0 1 2\n").as_bytes()).unwrap();
    assert_eq!(m.positions[0][0], 0.1f32 as f64);
    assert_eq!(m.positions[3][2], 1e-3f32 as f64);
}

#[test]
fn ascii_uv_and_skipped_properties() {
    let src = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float s\nproperty float t\nelement face 1\nproperty list uchar uint vertex_indices\nproperty uchar flags\nend_header\n0 0 0 9 0.25 0.5\n1 0 0 9 1 0\n\n1 1 0 9 1 1\n3 2 1 0 7\n";
    let m = parse_bytes(src.as_bytes()).unwrap();
    assert_eq!(m.texcoords[0], [0.25, 0.5]);
    assert_eq!(m.triangles, vec![[2, 1, 0]]);
    assert_eq!(m.triangle_texcoords, Some(vec![[2, 1, 0]]));
}

#[test]
fn binary_little_and_big_endian_agree_with_ascii() {
    let want = parse_bytes(ascii("0 0 0\n1 0 0\n1 1 0\n0 1 0.25\n4 0 1 2 3\n").as_bytes()).unwrap();
    for big in [false, true] {
        for double in [false, true] {
            let m = parse_bytes(&binary_quad(big, double)).unwrap();
            assert_eq!(m.positions, want.positions, "big {big} double {double}");
            assert_eq!(m.triangles, want.triangles);
        }
    }
}

#[test]
fn gzipped_file_loads() {
    use std::io::Write;
    let dir = std::env::temp_dir().join(format!("pbrcl-ply-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("quad.ply.gz");
    let mut gz =
        flate2::write::GzEncoder::new(File::create(&path).unwrap(), flate2::Compression::fast());
    gz.write_all(&binary_quad(false, false)).unwrap();
    gz.finish().unwrap();
    let m = Mesh::load(&path).unwrap();
    assert_eq!(m.positions.len(), 4);
    assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    assert_eq!(m.source, path.display().to_string());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn out_of_range_face_is_an_error() {
    let src = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n3 0 1 5\n";
    let e = parse(&mut src.as_bytes(), Path::new("q.ply")).unwrap_err();
    assert!(e.message.contains("uses vertex 5"), "{e}");
    assert!(e.to_string().contains("fix:"), "{e}");
}

#[test]
fn bad_header_names_the_line() {
    let src = "ply\nformat ascii 1.0\nelement vertex 3\nproperty floot x\nend_header\n";
    let e = parse_bytes(src.as_bytes()).unwrap_err();
    assert_eq!(e.line, Some(4), "{e}");
    assert!(e.message.contains("header"), "{e}");
    assert!(e.to_string().starts_with("q.ply:4: "), "{e}");
    let e = parse_bytes(b"OFF\n3 1 0\n").unwrap_err();
    assert!(e.message.contains("header"), "{e}");
    let e = parse_bytes(b"ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n").unwrap_err();
    assert!(e.message.contains("no `vertex` element"), "{e}");
    let e = parse_bytes(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n").unwrap_err();
    assert!(e.message.contains("`z`"), "{e}");
}

#[test]
fn truncated_ascii_body_names_element_and_line() {
    let e = parse_bytes(ascii("0 0 0\n1 0 0\n1 1 0\n").as_bytes()).unwrap_err();
    assert!(e.message.contains("3 of its 4 `vertex`"), "{e}");
    assert!(e.fix.contains("truncated"), "{e}");
    let e = parse_bytes(ascii("0 0 0\n1 0 0\n1 1\n0 1 0\n4 0 1 2 3\n").as_bytes()).unwrap_err();
    assert_eq!(e.line, Some(12), "{e}");
    assert!(e.message.contains("vertex` 2"), "{e}");
    let e = parse_bytes(ascii("0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2\n").as_bytes()).unwrap_err();
    assert_eq!(e.line, Some(14), "{e}");
    let e = parse_bytes(ascii("0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3 4\n").as_bytes()).unwrap_err();
    assert!(e.message.contains("more values"), "{e}");
}

#[test]
fn truncated_binary_body_names_the_element() {
    for big in [false, true] {
        let b = binary_quad(big, false);
        let header_end = b.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        for cut in [header_end + 5, header_end + 40, b.len() - 20, b.len() - 1] {
            let e = parse_bytes(&b[..cut]).unwrap_err();
            assert!(e.message.contains("the file ends after"), "{cut}: {e}");
            assert!(e.line.is_none());
        }
        assert!(parse_bytes(&b[..header_end + 5])
            .unwrap_err()
            .message
            .contains("0 of its 4 `vertex`"));
        assert!(parse_bytes(&b[..b.len() - 1])
            .unwrap_err()
            .message
            .contains("1 of its 2 `extra`"));
    }
}

#[test]
fn nan_and_infinite_coordinates_are_refused() {
    for bad in ["nan", "NaN", "inf", "-infinity", "1e39"] {
        let e =
            parse_bytes(ascii(&format!("0 0 0\n1 {bad} 0\n1 1 0\n0 1 0\n3 0 1 2\n")).as_bytes())
                .unwrap_err();
        assert!(e.message.starts_with("vertex 1 has y = "), "{bad}: {e}");
        assert_eq!(e.line, Some(11));
    }
    let mut b = binary_quad(false, true);
    let header_end = b.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let z = header_end + 3 * 25 + 16; // vertex 3's z
    b[z..z + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    let e = parse_bytes(&b).unwrap_err();
    assert!(e.message.starts_with("vertex 3 has z = NaN"), "{e}");
    let e = parse_bytes(
        ascii("0 0 0\n1 0 0\n1 1 0\n0 1 1e300\n3 0 1 2\n")
            .replace("float", "double")
            .as_bytes(),
    )
    .unwrap_err();
    assert!(e.message.contains("1e300"), "{e}");
}

#[test]
fn growth_past_the_available_memory_is_a_clean_error() {
    let mut b = binary_quad(false, false);
    let at = b.windows(8).position(|w| w == b"vertex 4").unwrap();
    b.splice(at..at + 8, b"vertex 4000000000".iter().copied());
    b.extend(vec![0u8; 13 * 100_000]);
    let limits = Limits {
        elements_hint: None,
        memory: Some(1 << 20),
    };
    let e = parse_limited(&mut &b[..], Path::new("m.ply"), None, limits).unwrap_err();
    assert!(e.message.contains("more memory than is available"), "{e}");
    assert!(e.message.contains("4000000000 `vertex`"), "{e}");
    assert!(e.fix.contains("corrupt"), "{e}");
}

#[test]
fn short_and_negative_faces_are_errors() {
    let e = parse_bytes(ascii("0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 1\n").as_bytes()).unwrap_err();
    assert!(e.message.contains("2 corner(s)"), "{e}");
    let e = parse_bytes(ascii("0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 -1 2\n").as_bytes()).unwrap_err();
    assert!(e.message.contains("vertex -1"), "{e}");
    let e = parse_bytes(ascii("0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1.5 2\n").as_bytes()).unwrap_err();
    assert!(e.message.contains("1.5"), "{e}");
}

/// A binary PLY written field by field: `extra` adds a leading uchar flag, normals
/// and uchar colours around x/y/z (skipped properties at several offsets).
struct Spec {
    big: bool,
    count: &'static str,
    index: &'static str,
    extra: bool,
    uv: bool,
}

/// `x` as the binary PLY scalar `ty`. Integers go through i64 and wrap as `as` does, so a
/// test's out-of-range index stays out of range.
pub(super) fn put_scalar(b: &mut Vec<u8>, ty: &str, x: f64, big: bool) {
    macro_rules! put {
        ($v:expr) => {{
            let v = $v;
            b.extend(if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            })
        }};
    }
    let i = x as i64;
    match ty {
        "uchar" => put!(i as u8),
        "char" => put!(i as i8),
        "ushort" => put!(i as u16),
        "short" => put!(i as i16),
        "int" => put!(i as i32),
        "uint" => put!(i as u32),
        "float" => put!(x as f32),
        "double" => put!(x),
        _ => unreachable!("{ty}"),
    }
}

fn put_f32(b: &mut Vec<u8>, x: f32, big: bool) {
    b.extend(if big {
        x.to_be_bytes()
    } else {
        x.to_le_bytes()
    });
}

fn build(spec: &Spec, verts: &[[f32; 3]], faces: &[Vec<i64>]) -> Vec<u8> {
    let big = spec.big;
    let mut h = format!(
        "ply\nformat binary_{}_endian 1.0\nelement vertex {}\n",
        if big { "big" } else { "little" },
        verts.len()
    );
    if spec.extra {
        h += "property uchar flag\n";
    }
    h += "property float x\nproperty float y\nproperty float z\n";
    if spec.extra {
        h += "property float nx\nproperty float ny\nproperty float nz\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n";
    }
    if spec.uv {
        h += "property float s\nproperty float t\n";
    }
    h += &format!(
        "element face {}\nproperty list {} {} vertex_indices\nend_header\n",
        faces.len(),
        spec.count,
        spec.index
    );
    let mut b = h.into_bytes();
    for (i, p) in verts.iter().enumerate() {
        if spec.extra {
            b.push(i as u8);
        }
        for &x in p {
            put_f32(&mut b, x, big);
        }
        if spec.extra {
            for x in [0.25f32, -0.5, 1.0] {
                put_f32(&mut b, x, big);
            }
            b.extend([i as u8, 7, 255]);
        }
        if spec.uv {
            put_f32(&mut b, p[0] * 0.5, big);
            put_f32(&mut b, p[1] * 0.25, big);
        }
    }
    for f in faces {
        put_scalar(&mut b, spec.count, f.len() as f64, big);
        for &v in f {
            put_scalar(&mut b, spec.index, v as f64, big);
        }
    }
    b
}

/// `n` pseudo-random vertices and `2n` triangles over them.
fn random_mesh(n: usize) -> (Vec<[f32; 3]>, Vec<Vec<i64>>) {
    let mut x = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let verts = (0..n)
        .map(|_| [0; 3].map(|_: i32| (next() % 20001) as f32 / 1000.0 - 10.0))
        .collect();
    let faces = (0..2 * n)
        .map(|_| (0..3).map(|_| (next() % n as u64) as i64).collect())
        .collect();
    (verts, faces)
}

fn header_len(b: &[u8]) -> usize {
    b.windows(11).position(|w| w == b"end_header\n").unwrap() + 11
}

pub(super) fn limits() -> Limits {
    Limits {
        elements_hint: None,
        memory: None,
    }
}

/// Parses through the block readers (default rounds and rounds of `round` bytes) and
/// the per-element reader; asserts the results are identical, bit for bit, or the
/// errors are; returns the per-element result.
pub(super) fn same_both_ways(b: &[u8], round: usize, lim: Limits) -> Result<Mesh, MeshError> {
    let path = Path::new("f.ply");
    let want = parse_with(&mut &b[..], path, None, lim, None);
    for r in [ROUND_BYTES, round] {
        let got = parse_with(&mut &b[..], path, None, lim, Some(r));
        match (&want, &got) {
            (Ok(w), Ok(g)) => {
                let bits = |m: &Mesh| -> Vec<[u64; 3]> {
                    m.positions.iter().map(|p| p.map(f64::to_bits)).collect()
                };
                assert_eq!(bits(w), bits(g), "positions, round {r}");
                assert_eq!(w.triangles, g.triangles, "triangles, round {r}");
                assert_eq!(w.texcoords, g.texcoords, "uv, round {r}");
                assert_eq!(w.triangle_texcoords, g.triangle_texcoords);
                assert!(
                    property_bits(w) == property_bits(g),
                    "vertex properties differ, round {r}"
                );
            }
            (Err(w), Err(g)) => {
                assert_eq!(w.to_string(), g.to_string(), "round {r}");
                assert_eq!((&w.fix, w.line), (&g.fix, g.line), "round {r}");
            }
            _ => panic!(
                "round {r}: per element {:?}, block {:?}",
                want.as_ref().err(),
                got.as_ref().err()
            ),
        }
    }
    want
}

/// Each kept vertex property's name, type and values as bits (NaN compares equal).
pub(super) fn property_bits(m: &Mesh) -> Vec<(String, String, Vec<u32>)> {
    m.vertex_properties
        .iter()
        .map(|p| {
            let bits = p.values.iter().map(|x| x.to_bits()).collect();
            (p.name.clone(), p.file_type.clone(), bits)
        })
        .collect()
}

/// [`same_both_ways`], which must fail (a mesh is not printed: it is large).
fn fails(b: &[u8], round: usize, lim: Limits) -> MeshError {
    match same_both_ways(b, round, lim) {
        Ok(m) => panic!("parsed ({} vertices), expected an error", m.positions.len()),
        Err(e) => e,
    }
}

fn specs() -> Vec<Spec> {
    let mut v = Vec::new();
    for big in [false, true] {
        for count in ["uchar", "int"] {
            for index in ["int", "uint"] {
                for extra in [false, true] {
                    v.push(Spec {
                        big,
                        count,
                        index,
                        extra,
                        uv: extra && big,
                    });
                }
            }
        }
    }
    v
}

#[test]
fn block_readers_match_the_per_element_reader() {
    // 20k vertices, 40k faces: several parallel tasks; rounds of 1000 bytes split records.
    let (verts, faces) = random_mesh(20_000);
    for spec in specs() {
        let b = build(&spec, &verts, &faces);
        let m = same_both_ways(&b, 1000, limits()).unwrap();
        assert_eq!(m.positions.len(), verts.len());
        assert_eq!(m.positions[123], verts[123].map(|x| x as f64));
        let tris: Vec<[u32; 3]> = faces
            .iter()
            .map(|f| [0, 1, 2].map(|j| f[j] as u32))
            .collect();
        assert_eq!(m.triangles, tris);
        assert_eq!(m.texcoords.len(), if spec.uv { verts.len() } else { 0 });
    }
}

#[test]
fn a_quad_among_triangles_falls_back_to_the_per_element_reader() {
    let (verts, faces) = random_mesh(20_000);
    let n = faces.len();
    // First face, one at a task boundary, one at the end; and a quad-only mesh.
    for at in [0, 1, TASK_RECORDS, n / 2 + 7, n - 1] {
        let mut f = faces.clone();
        f[at].push(3);
        for spec in [&specs()[0], &specs()[13]] {
            let m = same_both_ways(&build(spec, &verts, &f), 4096, limits()).unwrap();
            assert_eq!(m.triangles.len(), n + 1, "quad at {at}");
            assert_eq!(m.triangles[at + 1], [f[at][0] as u32, f[at][2] as u32, 3]);
        }
    }
    let quads: Vec<Vec<i64>> = faces
        .iter()
        .map(|f| [f.clone(), vec![9]].concat())
        .collect();
    let m = same_both_ways(&build(&specs()[5], &verts, &quads), 4096, limits()).unwrap();
    assert_eq!(m.triangles.len(), 2 * n);
}

#[test]
fn block_readers_keep_the_per_element_errors() {
    let (verts, faces) = random_mesh(20_000);
    let (nv, nf) = (verts.len(), faces.len());
    for spec in [&specs()[0], &specs()[7], &specs()[10], &specs()[15]] {
        let b = build(spec, &verts, &faces);
        let start = header_len(&b);
        // Truncated: inside the vertices, at a record boundary, inside the faces.
        for cut in [start + 5, start + 30_001, b.len() - 13 * 1000, b.len() - 1] {
            let e = fails(&b[..cut], 4096, limits());
            assert!(e.message.contains("the file ends after"), "{cut}: {e}");
        }
        // A NaN coordinate (first vertex, later, and two: the first one is named).
        for at in [0, 17_000] {
            let mut v = verts.clone();
            v[at][1] = f32::NAN;
            v[at + 900][0] = f32::INFINITY;
            let e = fails(&build(spec, &v, &faces), 4096, limits());
            assert!(
                e.message.starts_with(&format!("vertex {at} has y = NaN")),
                "{e}"
            );
        }
        // Out of range: negative (signed types only), too large, too few corners.
        let mut f = faces.clone();
        f[nf - 3][1] = nv as i64;
        let e = fails(&build(spec, &verts, &f), 4096, limits());
        assert!(e.message.contains(&format!("uses vertex {nv}")), "{e}");
        f[30_000] = vec![0, 1];
        let e = fails(&build(spec, &verts, &f), 4096, limits());
        assert!(e.message.contains("face 30000 has 2 corner(s)"), "{e}");
        if spec.index == "int" {
            f[20_000][2] = -1;
            let e = fails(&build(spec, &verts, &f), 4096, limits());
            assert!(e.message.contains("face 20000 uses vertex -1"), "{e}");
        }
    }
    // A first face of two corners, and a negative list length (char count).
    let mut f = faces.clone();
    f[0] = vec![1, 2];
    let e = fails(&build(&specs()[0], &verts, &f), 4096, limits());
    assert!(e.message.contains("face 0 has 2 corner(s)"), "{e}");
    let spec = Spec {
        count: "char",
        ..specs()[0]
    };
    let mut f = faces.clone();
    f[500] = vec![0; 200];
    let e = fails(&build(&spec, &verts, &f), 4096, limits());
    assert!(e.message.contains("has length -56"), "{e}");
}

#[test]
fn block_readers_fail_where_the_per_element_growth_would() {
    // Five faces a vertex: the faces' growth fails where the vertices' passes.
    let (verts, mut faces) = random_mesh(20_000);
    faces = faces.iter().cycle().take(100_000).cloned().collect();
    for spec in [&specs()[0], &specs()[15]] {
        let b = build(spec, &verts, &faces);
        // Fails in the vertices, in the faces, and in the faces after a round.
        for (memory, name) in [
            (100_000u64, "vertex"),
            (500_000, "face"),
            (1_000_000, "face"),
        ] {
            let lim = Limits {
                elements_hint: None,
                memory: Some(memory),
            };
            let e = fails(&b, 4096, lim);
            assert!(e.message.contains("more memory than is available"), "{e}");
            assert!(e.message.contains(&format!("`{name}` elements")), "{e}");
        }
    }
}

/// Yields `n` bytes, then fails as a corrupt gzip stream does.
struct FailsAfter<'a>(&'a [u8], usize);

impl Read for FailsAfter<'_> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if self.1 == 0 {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                "corrupt deflate stream",
            ));
        }
        let k = buf.len().min(self.1).min(self.0.len());
        buf[..k].copy_from_slice(&self.0[..k]);
        self.0 = &self.0[k..];
        self.1 -= k;
        Ok(k)
    }
}

#[test]
fn a_failing_read_names_the_same_element() {
    let (verts, faces) = random_mesh(20_000);
    let b = build(&specs()[2], &verts, &faces);
    let start = header_len(&b);
    for at in [start + 100_001, b.len() - 100_003] {
        let path = Path::new("f.ply");
        let mut msgs = Vec::new();
        for block in [None, Some(ROUND_BYTES), Some(4096)] {
            let mut r = BufReader::with_capacity(1000, FailsAfter(&b, at));
            let Err(e) = parse_with(&mut r, path, None, limits(), block) else {
                panic!("parsed past a failing read")
            };
            assert!(e.message.contains("corrupt deflate stream"), "{e}");
            msgs.push(e.to_string());
        }
        assert_eq!(msgs[0], msgs[1]);
        assert_eq!(msgs[0], msgs[2]);
    }
}

#[test]
fn mutated_bodies_parse_alike_both_ways() {
    // Random byte changes and cuts in the body: every outcome, mesh or error, must be the
    // per-element reader's.
    let (verts, faces) = random_mesh(300);
    let mut x = 0x2545_F491_4F6C_DD1Du64;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let (mut ok, mut failed) = (0, 0);
    for (n, spec) in specs().iter().enumerate() {
        let clean = build(spec, &verts, &faces);
        let start = header_len(&clean);
        for _ in 0..40 {
            let mut b = clean.clone();
            for _ in 0..1 + next() % 3 {
                let at = start + (next() as usize) % (b.len() - start);
                b[at] = match next() % 4 {
                    0 => 0xff,
                    1 => 0,
                    2 => 4,
                    _ => next() as u8,
                };
            }
            if next() % 4 == 0 {
                b.truncate(start + (next() as usize) % (b.len() - start));
            }
            match same_both_ways(&b, 64 + n, limits()) {
                Ok(_) => ok += 1,
                Err(_) => failed += 1,
            }
        }
    }
    // Both kinds of outcome were exercised.
    assert!(ok > 20 && failed > 20, "{ok} parsed, {failed} refused");
}
