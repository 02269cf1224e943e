//! Stanford PLY loading (ASCII and binary of either endianness, optionally gzipped).
//!
//! The header goes through `ply-rs-bw`'s grammar; the body is streamed straight into the
//! [`Mesh`]'s arrays, reserved from the header's counts. `ply-rs-bw`'s own payload readers
//! build one element object per vertex and face first (a `HashMap` each with
//! `DefaultElement`, a `Vec` per face even with typed elements): 571 MB of peak RSS for the
//! 437k dragon, whose final arrays are 21 MB. Streaming keeps the peak at the arrays.
//!
//! Binary bodies of the common layouts (a `vertex` element of scalars; a `face` element of
//! one index list with the same corner count in every record) are read in rounds and
//! decoded on all cores; anything else, and the rest of a face element from the first
//! record that breaks the layout, goes through the per-element reader, whose results and
//! errors the block readers reproduce exactly (the tests compare the two).

use std::cell::Cell;
use std::fs::File;
use std::io::{self, BufRead, BufReader, Read};
use std::mem::MaybeUninit;
use std::path::Path;
use std::rc::Rc;

use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{DefaultElement, ElementDef, Encoding, PropertyType, ScalarType};
use rayon::prelude::*;

use super::obj::{Progress, MAX_COORDINATE, MAX_LINE_BYTES};
use super::{Mesh, MeshError};

/// Loads `vertex` x/y/z (and s/t or u/v if present) and `face` vertex_indices (polygons
/// fan-triangulated) from a `.ply` or `.ply.gz`. A progress bar (on the file's bytes)
/// appears only once a load has taken over a second, as for OBJ.
pub fn load(path: &Path) -> Result<Mesh, MeshError> {
    let file = File::open(path).map_err(|e| {
        MeshError::new(
            path,
            None,
            format!("cannot open: {e}"),
            "check the path and that the file is readable",
        )
    })?;
    let len = file.metadata().map(|m| m.len()).unwrap_or(0);
    let done = Rc::new(Cell::new(0u64));
    let counted = Counting {
        inner: file,
        done: done.clone(),
    };
    let gz = path.to_string_lossy().to_lowercase().ends_with(".gz");
    // Every member of a multi-member gzip (valid, `zcat` reads them all).
    let inner: Box<dyn Read> = if gz {
        Box::new(flate2::read::MultiGzDecoder::new(BufReader::new(counted)))
    } else {
        Box::new(counted)
    };
    let mut reader = BufReader::with_capacity(1 << 20, inner);
    let progress = Progress::new(len, path);
    let tick = || progress.update(done.get());
    let limits = Limits {
        // A plain file holds at most its length in elements; a gzip'd one is unknown.
        elements_hint: if gz || len == 0 { None } else { Some(len) },
        memory: available_memory(),
    };
    let mesh = parse_limited(&mut reader, path, Some(&tick), limits)?;
    if gz {
        // The CRC and length of each member are checked only at its end: read to the end.
        io::copy(&mut reader, &mut io::sink()).map_err(|e| {
            MeshError::new(
                path,
                None,
                format!("the gzip data is corrupt: {e}"),
                "the file is damaged (`gzip -t` rejects it too); download or export it again",
            )
        })?;
    }
    progress.finish();
    Ok(mesh)
}

/// What a load may reserve and grow to.
#[derive(Clone, Copy, Debug)]
struct Limits {
    /// An upper bound on the elements the data can hold (a plain file's byte length).
    elements_hint: Option<u64>,
    /// Bytes one array may grow to (the memory available when the load began).
    memory: Option<u64>,
}

/// Reserved up front when the data's size is unknown (gzip): beyond it, arrays grow as the
/// elements arrive, so a header claiming 2³²−1 vertices costs nothing until they come.
const INITIAL_RESERVE: usize = 1 << 20;

/// Pushes onto a body array, growing it (doubling, up to the declared count first) only as
/// elements arrive, and failing cleanly rather than aborting when the memory available at
/// the start would not hold the larger array.
fn push_within<T>(
    v: &mut Vec<T>,
    x: T,
    limits: Limits,
    path: &Path,
    name: &str,
    declared: usize,
) -> Result<(), MeshError> {
    if v.len() == v.capacity() {
        grow_step(v, limits, path, name, declared)?;
    }
    v.push(x);
    Ok(())
}

/// Grows `v` to hold `target` elements by exactly the steps [`push_within`] takes one push
/// at a time, so the block readers fail where, and as, the per-element reader would. On
/// failure, also returns the element count at which that push would have failed.
fn grow_within<T>(
    v: &mut Vec<T>,
    target: usize,
    limits: Limits,
    path: &Path,
    name: &str,
    declared: usize,
) -> Result<(), (usize, MeshError)> {
    while v.capacity() < target {
        let at = v.capacity();
        grow_step(v, limits, path, name, declared).map_err(|e| (at, e))?;
    }
    Ok(())
}

/// One growth of a full `v` (its capacity is the element count a push would fail at).
fn grow_step<T>(
    v: &mut Vec<T>,
    limits: Limits,
    path: &Path,
    name: &str,
    declared: usize,
) -> Result<(), MeshError> {
    let cap = v.capacity();
    let mut want = (cap * 2).max(1024);
    if cap < declared {
        want = want.min(declared);
    }
    let bytes = (want as u64).saturating_mul(std::mem::size_of::<T>() as u64);
    let fail = |extra: String| {
        MeshError::new(
            path,
            None,
            format!(
                "the PLY declares {declared} `{name}` elements; after {cap} of them the mesh needs more memory than is available{extra}"
            ),
            "the header's count is probably corrupt (check the file, e.g. `gzip -t`), or free memory for a mesh this large",
        )
    };
    if let Some(limit) = limits.memory {
        if bytes > limit {
            return Err(fail(format!(
                " ({:.2} GiB needed, {:.2} GiB free)",
                bytes as f64 / (1u64 << 30) as f64,
                limit as f64 / (1u64 << 30) as f64
            )));
        }
    }
    v.try_reserve_exact(want - v.len())
        .map_err(|_| fail(String::new()))
}

/// `MemAvailable` from /proc/meminfo, where there is one.
fn available_memory() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = s.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}

/// The header, read line by line with the same 16 MiB cap as OBJ lines (for each line and
/// for the whole header), so a header of endless bytes (/dev/zero, a 3 GB comment, a binary
/// body with no `end_header`) fails with a message instead of exhausting memory. Also
/// refuses an element declared twice. Returns the header's bytes and its line count.
fn read_header_bytes<R: BufRead>(r: &mut R, path: &Path) -> Result<(Vec<u8>, usize), MeshError> {
    let fix_end = "a PLY header is text lines ending with `end_header`; re-export the file";
    let magic = r.fill_buf().map_err(|e| {
        MeshError::new(
            path,
            None,
            format!("read failed: {e}"),
            "check the file (a .gz must be complete)",
        )
    })?;
    if !(magic.starts_with(b"ply\n") || magic.starts_with(b"ply\r\n") || magic == b"ply") {
        return Err(MeshError::new(
            path,
            Some(1),
            "not a readable PLY header: the file does not start with a `ply` line",
            "give an ASCII or binary PLY with `vertex` and `face` elements (gzip allowed)",
        ));
    }
    let mut bytes = Vec::with_capacity(1024);
    let mut elements: Vec<(String, usize)> = Vec::new();
    let mut line = 0usize;
    loop {
        let start = bytes.len();
        let budget = MAX_LINE_BYTES + 1 - (start as u64).min(MAX_LINE_BYTES);
        let n = r
            .by_ref()
            .take(budget)
            .read_until(b'\n', &mut bytes)
            .map_err(|e| {
                MeshError::new(
                    path,
                    Some(line + 1),
                    format!("read failed: {e}"),
                    "check the file (a .gz must be complete)",
                )
            })?;
        if n == 0 {
            return Err(MeshError::new(
                path,
                Some(line),
                format!(
                    "the header has no `end_header` line (the file ends at header line {line})"
                ),
                fix_end,
            ));
        }
        line += 1;
        if bytes.len() as u64 > MAX_LINE_BYTES {
            return Err(MeshError::new(
                path,
                Some(line),
                format!("the header is longer than {} MiB", MAX_LINE_BYTES >> 20),
                "this is not a PLY header (or it is corrupt); re-export the file",
            ));
        }
        let text = match std::str::from_utf8(&bytes[start..]) {
            Ok(t) if !t.contains('\0') => t.trim(),
            _ => {
                return Err(MeshError::new(
                    path,
                    Some(line),
                    "binary data in the header: there is no `end_header` line before it",
                    fix_end,
                ))
            }
        };
        let mut words = text.split_ascii_whitespace();
        match words.next() {
            Some("end_header") => return Ok((bytes, line)),
            Some("element") => {
                let name = words.next().unwrap_or("").to_string();
                if let Some((_, first)) = elements.iter().find(|(n, _)| *n == name) {
                    return Err(MeshError::new(
                        path,
                        Some(line),
                        format!("element `{name}` is declared twice (lines {first} and {line})"),
                        "each element may appear once in a PLY header; fix or re-export the file",
                    ));
                }
                elements.push((name, line));
            }
            _ => {}
        }
    }
}

/// Parses PLY from any reader; `path` only names the file in messages.
pub fn parse<R: BufRead>(reader: &mut R, path: &Path) -> Result<Mesh, MeshError> {
    let limits = Limits {
        elements_hint: None,
        memory: available_memory(),
    };
    parse_limited(reader, path, None, limits)
}

/// Counts the bytes read from the file (compressed, for `.gz`) for the progress bar.
struct Counting<R> {
    inner: R,
    done: Rc<Cell<u64>>,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.done.set(self.done.get() + n as u64);
        Ok(n)
    }
}

/// What a property of an element means to the mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Role {
    Coord(usize),
    U,
    V,
    Indices,
    Ignore,
}

#[derive(Clone, Debug)]
struct Prop {
    name: String,
    /// `None` for a scalar, else the list's count type.
    count: Option<ScalarType>,
    item: ScalarType,
    role: Role,
}

/// Elements are processed every this many for the progress bar.
const TICK: usize = 1 << 16;

fn parse_limited<R: BufRead>(
    reader: &mut R,
    path: &Path,
    tick: Option<&dyn Fn()>,
    limits: Limits,
) -> Result<Mesh, MeshError> {
    parse_with(reader, path, tick, limits, Some(ROUND_BYTES))
}

/// `block`: binary bodies of the common fixed-size layouts are read in rounds of this many
/// bytes and decoded on all cores; `None` sends every element through the per-element
/// reader (the reference the tests compare the block readers with).
fn parse_with<R: BufRead>(
    reader: &mut R,
    path: &Path,
    tick: Option<&dyn Fn()>,
    limits: Limits,
    block: Option<usize>,
) -> Result<Mesh, MeshError> {
    let (header_bytes, header_lines) = read_header_bytes(reader, path)?;
    let mut rd = Reader::new(&header_bytes[..]);
    let header = Parser::<DefaultElement>::new()
        .read_header(&mut rd)
        .map_err(|e| {
            MeshError::new(
                path,
                e.line(),
                format!("not a readable PLY header: {}", e.to_string().trim()),
                "give an ASCII or binary PLY with `vertex` and `face` elements (gzip allowed)",
            )
        })?;

    let vertex_def = header.elements.get("vertex").ok_or_else(|| {
        MeshError::new(
            path,
            None,
            "the PLY has no `vertex` element",
            "export the mesh with its vertices",
        )
    })?;
    if vertex_def.count > u32::MAX as usize {
        return Err(MeshError::new(
            path,
            None,
            format!("the PLY declares {} vertices", vertex_def.count),
            "split the mesh: indices are 32-bit (at most 4,294,967,295 vertices)",
        ));
    }
    let has = |n: &str| vertex_def.properties.contains_key(n);
    let has_uv = (has("s") && has("t")) || has("u");

    let mut mesh = Mesh {
        source: path.display().to_string(),
        ..Default::default()
    };
    let mut st = State {
        path,
        ascii: header.encoding == Encoding::Ascii,
        big: header.encoding == Encoding::BinaryBigEndian,
        line: header_lines,
        buf: Vec::with_capacity(256),
        has_uv,
        vertices: 0,
        max_index: None,
        tick,
        limits,
        block,
    };
    for (name, def) in &header.elements {
        let props = plan(path, name, def, has_uv)?;
        match name.as_str() {
            "vertex" => {
                let n = st.initial(def.count);
                reserve(&mut mesh.positions, n);
                if has_uv {
                    reserve(&mut mesh.texcoords, n);
                }
                st.read_vertices(reader, def, &props, &mut mesh)?;
                st.vertices = def.count;
            }
            "face" => {
                reserve(&mut mesh.triangles, st.initial(def.count));
                st.read_faces(reader, def, &props, &mut mesh.triangles)?;
            }
            _ => st.skip(reader, def, &props)?,
        }
    }
    if let Some((bad, f)) = st.max_index {
        if bad as usize >= st.vertices {
            return Err(MeshError::new(
                path,
                None,
                format!(
                    "face {f} uses vertex {bad}, but the file has {} vertices",
                    st.vertices
                ),
                "fix the face indices (PLY indices start at 0)",
            ));
        }
    }
    if has_uv {
        // Per-vertex UVs: each corner's UV index is its vertex index.
        mesh.triangle_texcoords = Some(mesh.triangles.clone());
    }
    Ok(mesh)
}

/// Reserves `count` where the allocator agrees (the vector otherwise grows as elements
/// actually arrive, through [`State::grow`]).
fn reserve<T>(v: &mut Vec<T>, count: usize) {
    let _ = v.try_reserve_exact(count.min(u32::MAX as usize));
}

/// Maps an element's properties to their roles, refusing the shapes the mesh cannot use.
fn plan(
    path: &Path,
    element: &str,
    def: &ElementDef,
    has_uv: bool,
) -> Result<Vec<Prop>, MeshError> {
    let mut props = Vec::with_capacity(def.properties.len());
    for (pname, p) in &def.properties {
        let (count, item) = match &p.data_type {
            PropertyType::Scalar(t) => (None, t.clone()),
            PropertyType::List(c, t) => (Some(c.clone()), t.clone()),
        };
        let role = match (element, pname.as_str()) {
            ("vertex", "x") => Role::Coord(0),
            ("vertex", "y") => Role::Coord(1),
            ("vertex", "z") => Role::Coord(2),
            ("vertex", "s") if has_uv => Role::U,
            ("vertex", "u") if has_uv && !def.properties.contains_key("s") => Role::U,
            ("vertex", "t") if has_uv => Role::V,
            ("vertex", "v") if has_uv && !def.properties.contains_key("t") => Role::V,
            ("face", "vertex_indices") => Role::Indices,
            ("face", "vertex_index") if !def.properties.contains_key("vertex_indices") => {
                Role::Indices
            }
            _ => Role::Ignore,
        };
        if let Some(c) = &count {
            if matches!(c, ScalarType::Float | ScalarType::Double) {
                return Err(MeshError::new(
                    path,
                    None,
                    format!("`{element}` property `{pname}` is a list counted by a float"),
                    "a PLY list's count type must be an integer type (uchar, int, …); fix the header",
                ));
            }
        }
        match role {
            Role::Coord(_) | Role::U | Role::V if count.is_some() => {
                return Err(MeshError::new(
                    path,
                    None,
                    format!("vertex property `{pname}` is a list, not a number"),
                    "a PLY vertex needs scalar x, y and z; fix the header",
                ));
            }
            Role::Indices
                if count.is_none() || matches!(item, ScalarType::Float | ScalarType::Double) =>
            {
                return Err(MeshError::new(
                    path,
                    None,
                    format!("face property `{pname}` is not a list of integers"),
                    "a PLY face needs a `vertex_indices` list of non-negative integers",
                ));
            }
            _ => {}
        }
        props.push(Prop {
            name: pname.clone(),
            count,
            item,
            role,
        });
    }
    if element == "vertex" {
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            if !props.iter().any(|p| p.role == Role::Coord(k)) && def.count > 0 {
                return Err(MeshError::new(
                    path,
                    None,
                    format!("the `vertex` element has no numeric `{axis}` property"),
                    "a PLY vertex needs x, y and z",
                ));
            }
        }
    }
    if element == "face" && def.count > 0 && !props.iter().any(|p| p.role == Role::Indices) {
        return Err(MeshError::new(
            path,
            None,
            "the `face` element has no integer `vertex_indices` list",
            "a PLY face needs a `vertex_indices` list of non-negative integers",
        ));
    }
    Ok(props)
}

fn scalar_size(t: &ScalarType) -> usize {
    match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}

/// One binary scalar at the start of `b`, as f64 (exact for every PLY type).
#[inline]
fn decode(t: &ScalarType, big: bool, b: &[u8]) -> f64 {
    macro_rules! get {
        ($ty:ty, $n:expr) => {{
            let a: [u8; $n] = b[..$n].try_into().unwrap();
            (if big {
                <$ty>::from_be_bytes(a)
            } else {
                <$ty>::from_le_bytes(a)
            }) as f64
        }};
    }
    match t {
        ScalarType::Char => b[0] as i8 as f64,
        ScalarType::UChar => b[0] as f64,
        ScalarType::Short => get!(i16, 2),
        ScalarType::UShort => get!(u16, 2),
        ScalarType::Int => get!(i32, 4),
        ScalarType::UInt => get!(u32, 4),
        ScalarType::Float => get!(f32, 4),
        ScalarType::Double => get!(f64, 8),
    }
}

/// Reads until `buf` is full, the data ends or a read fails; returns the bytes read and
/// the failure, so a block reader can hand the bytes before it to the per-element reader.
fn read_partial<R: Read>(r: &mut R, buf: &mut [u8]) -> (usize, Option<io::Error>) {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return (got, Some(e)),
        }
    }
    (got, None)
}

/// A reader that fails once with a stored error (the one a block read met), then ends.
struct Failed(Option<io::Error>);

impl Read for Failed {
    fn read(&mut self, _: &mut [u8]) -> io::Result<usize> {
        self.0.take().map_or(Ok(0), Err)
    }
}

impl BufRead for Failed {
    fn fill_buf(&mut self) -> io::Result<&[u8]> {
        self.0.take().map_or(Ok(&[]), Err)
    }
    fn consume(&mut self, _: usize) {}
}

/// Bytes of body the block readers read per round: the thread that reads the file reads
/// round k+1 while the pool decodes round k, so only the first round's read is not
/// overlapped.
const ROUND_BYTES: usize = 4 << 20;

/// Records per parallel task of a round.
const TASK_RECORDS: usize = 1 << 14;

/// The largest fixed corner count the face block reader takes (others go per element).
const MAX_BLOCK_CORNERS: usize = 16;

/// One binary integer at the start of `b` (`None` for a float type).
#[inline]
fn int_at(t: &ScalarType, big: bool, b: &[u8]) -> Option<i64> {
    macro_rules! get {
        ($ty:ty, $n:expr) => {{
            let a: [u8; $n] = b[..$n].try_into().unwrap();
            (if big {
                <$ty>::from_be_bytes(a)
            } else {
                <$ty>::from_le_bytes(a)
            }) as i64
        }};
    }
    Some(match t {
        ScalarType::Char => b[0] as i8 as i64,
        ScalarType::UChar => b[0] as i64,
        ScalarType::Short => get!(i16, 2),
        ScalarType::UShort => get!(u16, 2),
        ScalarType::Int => get!(i32, 4),
        ScalarType::UInt => get!(u32, 4),
        ScalarType::Float | ScalarType::Double => return None,
    })
}

/// A vertex record's position and UV, or the first bad coordinate (axis, value), checked
/// as the per-element reader checks it.
#[inline]
fn decode_vertex(
    b: &[u8],
    fields: &[(usize, ScalarType, Role)],
    big: bool,
) -> Result<([f64; 3], [f32; 2]), (usize, f64)> {
    let mut p = [0.0f64; 3];
    let mut uv = [0.0f32; 2];
    for (off, ty, role) in fields {
        let x = decode(ty, big, &b[*off..]);
        match role {
            Role::Coord(a) => {
                if !x.is_finite() || x.abs() > MAX_COORDINATE {
                    return Err((*a, x));
                }
                p[*a] = x;
            }
            Role::U => uv[0] = x as f32,
            Role::V => uv[1] = x as f32,
            _ => {}
        }
    }
    Ok((p, uv))
}

/// Decodes the records of `bytes` into `pos` (and `uv`) on all cores; returns the first
/// bad coordinate as (record, axis, value).
fn decode_vertices(
    bytes: &[u8],
    rec: usize,
    fields: &[(usize, ScalarType, Role)],
    big: bool,
    pos: &mut [MaybeUninit<[f64; 3]>],
    uv: Option<&mut [MaybeUninit<[f32; 2]>]>,
) -> Option<(usize, usize, f64)> {
    type Uv<'a> = Option<&'a mut [MaybeUninit<[f32; 2]>]>;
    let task = |c: usize, pos: &mut [MaybeUninit<[f64; 3]>], mut uv: Uv| {
        let base = c * TASK_RECORDS;
        let recs = bytes[base * rec..].chunks_exact(rec);
        for (k, (b, p)) in recs.zip(pos.iter_mut()).enumerate() {
            match decode_vertex(b, fields, big) {
                Ok((x, t)) => {
                    p.write(x);
                    if let Some(uv) = uv.as_deref_mut() {
                        uv[k].write(t);
                    }
                }
                Err((a, x)) => return Some((base + k, a, x)),
            }
        }
        None
    };
    match uv {
        Some(uv) => pos
            .par_chunks_mut(TASK_RECORDS)
            .zip(uv.par_chunks_mut(TASK_RECORDS))
            .enumerate()
            .filter_map(|(c, (p, t))| task(c, p, Some(t)))
            .min_by_key(|b| b.0),
        None => pos
            .par_chunks_mut(TASK_RECORDS)
            .enumerate()
            .filter_map(|(c, p)| task(c, p, None))
            .min_by_key(|b| b.0),
    }
}

/// The fixed layout of the face records the block reader takes.
struct FaceShape {
    count_type: ScalarType,
    index_type: ScalarType,
    corners: usize,
    stride: usize,
    big: bool,
}

/// Fan-triangulates the clean face records of `bytes` (faces `first`… of the element) into
/// `out` (corners − 2 triangles each) on all cores. Returns how many leading records are
/// clean (the corner count is the shape's and every index is within 0..=u32::MAX) and the
/// largest index among them with the first face using it, as the per-element reader
/// tracks it.
fn decode_faces(
    bytes: &[u8],
    shape: &FaceShape,
    first: usize,
    out: &mut [MaybeUninit<[u32; 3]>],
) -> (usize, Option<(u64, usize)>) {
    let (s, k, big) = (shape.stride, shape.corners, shape.big);
    let (cs, is) = (
        scalar_size(&shape.count_type),
        scalar_size(&shape.index_type),
    );
    let tris = k - 2;
    let records = bytes.len() / s;
    let tasks: Vec<(usize, Option<(u64, usize)>)> = out
        .par_chunks_mut(TASK_RECORDS * tris)
        .enumerate()
        .map(|(c, out)| {
            let base = c * TASK_RECORDS;
            let end = (base + TASK_RECORDS).min(records);
            let mut max: Option<(u64, usize)> = None;
            let mut idx = [0u32; MAX_BLOCK_CORNERS];
            for f in base..end {
                let b = &bytes[f * s..(f + 1) * s];
                if int_at(&shape.count_type, big, b) != Some(k as i64) {
                    return (f, max);
                }
                for (j, slot) in idx[..k].iter_mut().enumerate() {
                    match int_at(&shape.index_type, big, &b[cs + j * is..]) {
                        Some(v) if (0..=u32::MAX as i64).contains(&v) => *slot = v as u32,
                        _ => return (f, max),
                    }
                }
                for &v in &idx[..k] {
                    if max.is_none_or(|(m, _)| v as u64 > m) {
                        max = Some((v as u64, first + f));
                    }
                }
                let t = &mut out[(f - base) * tris..(f - base + 1) * tris];
                for (q, tri) in t.iter_mut().enumerate() {
                    tri.write([idx[0], idx[q + 1], idx[q + 2]]);
                }
            }
            (end, max)
        })
        .collect();
    let mut max: Option<(u64, usize)> = None;
    for (c, (clean, m)) in tasks.into_iter().enumerate() {
        if let Some((v, f)) = m {
            if max.is_none_or(|(x, _)| v > x) {
                max = Some((v, f));
            }
        }
        if clean < ((c + 1) * TASK_RECORDS).min(records) {
            return (clean, max);
        }
    }
    (records, max)
}

/// A number from the body: integers stay exact.
#[derive(Clone, Copy, Debug)]
enum Num {
    Int(i64),
    Float(f64),
}

impl Num {
    fn as_f64(self) -> f64 {
        match self {
            Num::Int(i) => i as f64,
            Num::Float(x) => x,
        }
    }
}

struct State<'a> {
    path: &'a Path,
    ascii: bool,
    big: bool,
    /// The last line read (ASCII), for messages.
    line: usize,
    buf: Vec<u8>,
    has_uv: bool,
    vertices: usize,
    /// Largest face index seen and its face (checked once every element is read: the
    /// `face` element may come first).
    max_index: Option<(u64, usize)>,
    tick: Option<&'a dyn Fn()>,
    limits: Limits,
    /// Round size of the block readers, where the layout allows them (see [`parse_with`]).
    block: Option<usize>,
}

impl State<'_> {
    /// How many of `declared` elements to reserve before any arrives: no more than the
    /// data can hold.
    fn initial(&self, declared: usize) -> usize {
        let bound = match self.limits.elements_hint {
            Some(len) => len.min(usize::MAX as u64) as usize,
            None => INITIAL_RESERVE,
        };
        // …and no more than the memory could hold (24 B is the largest element: a position).
        let memory = self.limits.memory.map_or(usize::MAX, |m| (m / 24) as usize);
        declared.min(bound).min(memory)
    }

    fn push<T>(&self, v: &mut Vec<T>, x: T, name: &str, declared: usize) -> Result<(), MeshError> {
        push_within(v, x, self.limits, self.path, name, declared)
    }

    fn err(&self, msg: String, fix: &str) -> MeshError {
        MeshError::new(self.path, self.ascii.then_some(self.line), msg, fix)
    }

    fn truncated(&self, name: &str, i: usize, count: usize) -> MeshError {
        self.err(
            format!("the file ends after {i} of its {count} `{name}` elements"),
            "the file is truncated; download or export it again",
        )
    }

    fn progress(&self, i: usize) {
        if i % TICK == TICK - 1 {
            if let Some(t) = self.tick {
                t();
            }
        }
    }

    /// ASCII: reads the next non-blank line into `buf`; false at the end of the file.
    fn next_line<R: BufRead>(&mut self, r: &mut R) -> Result<bool, MeshError> {
        loop {
            self.buf.clear();
            let n = r
                .by_ref()
                .take(MAX_LINE_BYTES + 1)
                .read_until(b'\n', &mut self.buf)
                .map_err(|e| {
                    MeshError::new(
                        self.path,
                        Some(self.line + 1),
                        format!("read failed: {e}"),
                        "check the file (a .gz must be complete)",
                    )
                })?;
            if n == 0 {
                return Ok(false);
            }
            self.line += 1;
            if n as u64 > MAX_LINE_BYTES {
                return Err(self.err(
                    format!("line is longer than {} MiB", MAX_LINE_BYTES >> 20),
                    "this is not an ASCII PLY body, or it is corrupt; re-export it",
                ));
            }
            if self.buf.iter().any(|b| !b.is_ascii_whitespace()) {
                return Ok(true);
            }
        }
    }

    /// Binary: one scalar.
    fn read_bin<R: Read>(&self, r: &mut R, t: &ScalarType) -> io::Result<Num> {
        let mut b = [0u8; 8];
        let s = scalar_size(t);
        r.read_exact(&mut b[..s])?;
        let big = self.big;
        macro_rules! get {
            ($ty:ty, $n:expr) => {{
                let a: [u8; $n] = b[..$n].try_into().unwrap();
                if big {
                    <$ty>::from_be_bytes(a)
                } else {
                    <$ty>::from_le_bytes(a)
                }
            }};
        }
        Ok(match t {
            ScalarType::Char => Num::Int(b[0] as i8 as i64),
            ScalarType::UChar => Num::Int(b[0] as i64),
            ScalarType::Short => Num::Int(get!(i16, 2) as i64),
            ScalarType::UShort => Num::Int(get!(u16, 2) as i64),
            ScalarType::Int => Num::Int(get!(i32, 4) as i64),
            ScalarType::UInt => Num::Int(get!(u32, 4) as i64),
            ScalarType::Float => Num::Float(get!(f32, 4) as f64),
            ScalarType::Double => Num::Float(get!(f64, 8)),
        })
    }

    /// Reads one element's properties, handing each value to `sink(property index, list
    /// position, value)`; list counts come as position `usize::MAX`.
    fn element<R: BufRead>(
        &mut self,
        r: &mut R,
        name: &str,
        i: usize,
        count: usize,
        props: &[Prop],
        sink: &mut dyn FnMut(usize, usize, Num) -> Result<(), MeshError>,
    ) -> Result<(), MeshError> {
        if self.ascii {
            if !self.next_line(r)? {
                return Err(self.truncated(name, i, count));
            }
            let buf = std::mem::take(&mut self.buf);
            let result = self.ascii_element(&buf, name, i, props, sink);
            self.buf = buf;
            return result;
        }
        let eof = |e: io::Error, st: &Self| {
            if e.kind() == io::ErrorKind::UnexpectedEof {
                st.truncated(name, i, count)
            } else {
                st.err(
                    format!("read failed in `{name}` {i}: {e}"),
                    "check the file (a .gz must be complete)",
                )
            }
        };
        for (k, p) in props.iter().enumerate() {
            match &p.count {
                None => {
                    let x = self.read_bin(r, &p.item).map_err(|e| eof(e, self))?;
                    sink(k, 0, x)?;
                }
                Some(c) => {
                    let n = match self.read_bin(r, c).map_err(|e| eof(e, self))? {
                        Num::Int(n) if n >= 0 => n as usize,
                        other => return Err(self.err(
                            format!(
                                "`{name}` {i}: list `{}` has length {}",
                                p.name,
                                other.as_f64()
                            ),
                            "the body does not match the header (binary PLY); re-export the file",
                        )),
                    };
                    sink(k, usize::MAX, Num::Int(n as i64))?;
                    for j in 0..n {
                        let x = self.read_bin(r, &p.item).map_err(|e| eof(e, self))?;
                        sink(k, j, x)?;
                    }
                }
            }
        }
        Ok(())
    }

    fn ascii_element(
        &self,
        line: &[u8],
        name: &str,
        i: usize,
        props: &[Prop],
        sink: &mut dyn FnMut(usize, usize, Num) -> Result<(), MeshError>,
    ) -> Result<(), MeshError> {
        let text = String::from_utf8_lossy(line);
        let mut words = text.split_ascii_whitespace();
        let mismatch = |what: String| {
            self.err(
                format!("`{name}` {i}: {what}"),
                "each line of an ASCII PLY body holds one element, its values in the header's property order",
            )
        };
        let parse = |w: &str, t: &ScalarType, pname: &str| -> Result<Num, MeshError> {
            let bad = || mismatch(format!("`{pname}` = `{w}` is not a {t:?}"));
            Ok(match t {
                ScalarType::Float => Num::Float(w.parse::<f32>().map_err(|_| bad())? as f64),
                ScalarType::Double => Num::Float(w.parse::<f64>().map_err(|_| bad())?),
                _ => Num::Int(w.parse::<i64>().map_err(|_| bad())?),
            })
        };
        for (k, p) in props.iter().enumerate() {
            let mut next = |what: &str| {
                words
                    .next()
                    .ok_or_else(|| mismatch(format!("the line ends before {what} `{}`", p.name)))
            };
            match &p.count {
                None => {
                    let w = next("property")?;
                    sink(k, 0, parse(w, &p.item, &p.name)?)?;
                }
                Some(c) => {
                    let w = next("the length of list")?;
                    let n = match parse(w, c, &p.name)? {
                        Num::Int(n) if n >= 0 => n as usize,
                        _ => return Err(mismatch(format!("list `{}` has length {w}", p.name))),
                    };
                    sink(k, usize::MAX, Num::Int(n as i64))?;
                    for j in 0..n {
                        let w = next("an entry of list")?;
                        sink(k, j, parse(w, &p.item, &p.name)?)?;
                    }
                }
            }
        }
        if let Some(extra) = words.next() {
            return Err(mismatch(format!(
                "more values than the header declares (`{extra}` …)"
            )));
        }
        Ok(())
    }

    fn read_vertices<R: BufRead>(
        &mut self,
        r: &mut R,
        def: &ElementDef,
        props: &[Prop],
        mesh: &mut Mesh,
    ) -> Result<(), MeshError> {
        if self.block.is_some() && !self.ascii && props.iter().all(|p| p.count.is_none()) {
            return self.read_vertex_records(r, def, props, mesh);
        }
        let roles: Vec<Role> = props.iter().map(|p| p.role).collect();
        let has_uv = self.has_uv;
        for i in 0..def.count {
            let mut p = [0.0f64; 3];
            let mut uv = [0.0f32; 2];
            let mut bad: Option<(usize, f64)> = None;
            self.element(r, "vertex", i, def.count, props, &mut |k, _, x| {
                match roles[k] {
                    Role::Coord(a) => {
                        let x = x.as_f64();
                        if (!x.is_finite() || x.abs() > MAX_COORDINATE) && bad.is_none() {
                            bad = Some((a, x));
                        }
                        p[a] = x;
                    }
                    Role::U => uv[0] = x.as_f64() as f32,
                    Role::V => uv[1] = x.as_f64() as f32,
                    _ => {}
                }
                Ok(())
            })?;
            if let Some((a, x)) = bad {
                let x = if x.is_finite() {
                    format!("{x:e}")
                } else {
                    x.to_string()
                };
                return Err(self.err(
                    format!("vertex {i} has {} = {x}", ["x", "y", "z"][a]),
                    "every coordinate must be a finite number within ±1e18; repair, rescale or re-export the scan",
                ));
            }
            self.push(&mut mesh.positions, p, "vertex", def.count)?;
            if has_uv {
                self.push(&mut mesh.texcoords, uv, "vertex", def.count)?;
            }
            self.progress(i);
        }
        Ok(())
    }

    /// Binary vertices whose properties are all scalars: fixed-size records, read a round
    /// of up to [`ROUND_BYTES`] at a time and decoded on all cores at precomputed offsets,
    /// straight into the mesh's arrays. Errors are those of the per-element reader, in its
    /// order: the first bad coordinate, a failed growth, or the end of the file.
    fn read_vertex_records<R: BufRead>(
        &mut self,
        r: &mut R,
        def: &ElementDef,
        props: &[Prop],
        mesh: &mut Mesh,
    ) -> Result<(), MeshError> {
        let mut fields = Vec::with_capacity(props.len());
        let mut rec = 0usize;
        for p in props {
            if p.role != Role::Ignore {
                fields.push((rec, p.item.clone(), p.role));
            }
            rec += scalar_size(&p.item);
        }
        let (big, has_uv, count) = (self.big, self.has_uv, def.count);
        let batch = (self.block.unwrap_or(ROUND_BYTES) / rec).clamp(1, count.max(1));
        let mut buf = vec![0u8; rec * batch];
        let mut next = vec![0u8; if count > batch { rec * batch } else { 0 }];
        let (limits, path) = (self.limits, self.path);
        let mut i = 0usize;
        let (mut got, mut fail) = read_partial(r, &mut buf[..rec * batch.min(count)]);
        while i < count {
            let n = (count - i).min(batch);
            let want = n * rec;
            let m = got / rec;
            // Room for the round as the pushes would grow it; where a growth fails, the
            // records before it still decide (a bad coordinate there comes first).
            let len = mesh.positions.len();
            let mut room = m;
            let mut grow_err = None;
            if let Err((at, e)) =
                grow_within(&mut mesh.positions, len + m, limits, path, "vertex", count)
            {
                room = at - len;
                grow_err = Some(e);
            }
            if has_uv {
                if let Err((at, e)) = grow_within(
                    &mut mesh.texcoords,
                    len + room,
                    limits,
                    path,
                    "vertex",
                    count,
                ) {
                    if at - len < room {
                        room = at - len;
                        grow_err = Some(e);
                    }
                }
            }
            // Decoded into the spare capacity (no zeroing pass before the real values) on
            // the pool while this thread reads the next round.
            let pos = &mut mesh.positions.spare_capacity_mut()[..room];
            let uv = has_uv.then(|| &mut mesh.texcoords.spare_capacity_mut()[..room]);
            let bytes = &buf[..room * rec];
            let ahead = (got == want && i + n < count).then(|| (count - i - n).min(batch) * rec);
            let mut bad = None;
            let mut read = (0, None);
            rayon::in_place_scope(|sc| {
                sc.spawn(|_| bad = decode_vertices(bytes, rec, &fields, big, pos, uv));
                if let Some(len) = ahead {
                    read = read_partial(r, &mut next[..len]);
                }
            });
            if let Some((k, a, x)) = bad {
                return Err(self.bad_coordinate(i + k, a, x));
            }
            // SAFETY: with no bad coordinate, `decode_vertices` wrote all `room` slots of
            // the spare capacity (of both arrays when `has_uv`), and `grow_within` made
            // that capacity at least `len + room`.
            unsafe {
                mesh.positions.set_len(len + room);
                if has_uv {
                    mesh.texcoords.set_len(len + room);
                }
            }
            if let Some(e) = grow_err {
                // The vertex whose push fails is still checked before the push.
                let at = room * rec;
                if let Err((a, x)) = decode_vertex(&buf[at..at + rec], &fields, big) {
                    return Err(self.bad_coordinate(i + room, a, x));
                }
                return Err(e);
            }
            match fail {
                Some(e) if e.kind() != io::ErrorKind::UnexpectedEof => {
                    return Err(self.err(
                        format!("read failed in `vertex` {}: {e}", i + m),
                        "check the file (a .gz must be complete)",
                    ))
                }
                _ if got < want => return Err(self.truncated("vertex", i + m, count)),
                _ => {}
            }
            i += n;
            if let Some(t) = self.tick {
                t();
            }
            std::mem::swap(&mut buf, &mut next);
            (got, fail) = read;
        }
        Ok(())
    }

    fn bad_coordinate(&self, i: usize, a: usize, x: f64) -> MeshError {
        let x = if x.is_finite() {
            format!("{x:e}")
        } else {
            x.to_string()
        };
        self.err(
            format!("vertex {i} has {} = {x}", ["x", "y", "z"][a]),
            "every coordinate must be a finite number within ±1e18; repair, rescale or re-export the scan",
        )
    }

    fn read_faces<R: BufRead>(
        &mut self,
        r: &mut R,
        def: &ElementDef,
        props: &[Prop],
        triangles: &mut Vec<[u32; 3]>,
    ) -> Result<(), MeshError> {
        if self.block.is_some() && !self.ascii && props.len() == 1 && props[0].role == Role::Indices
        {
            return self.read_face_records(r, def, &props[0], props, triangles);
        }
        self.read_faces_from(r, def, props, triangles, 0)
    }

    /// Binary faces whose one property is the index list, while every record has the
    /// first record's corner count k (3 ≤ k ≤ [`MAX_BLOCK_CORNERS`]): records of a fixed
    /// size, read a round at a time and fan-triangulated on all cores. From the first
    /// record that is not such a clean face (another count, an index out of range, a
    /// growth that fails, the end of the file), the per-element reader goes on with the
    /// bytes already read and then the rest of the file, so it yields exactly its result
    /// and its error; the faces before were decoded as it would have.
    fn read_face_records<R: BufRead>(
        &mut self,
        r: &mut R,
        def: &ElementDef,
        list: &Prop,
        props: &[Prop],
        triangles: &mut Vec<[u32; 3]>,
    ) -> Result<(), MeshError> {
        let count = def.count;
        if count == 0 {
            return Ok(());
        }
        let Some(ct) = list.count.clone() else {
            return self.read_faces_from(r, def, props, triangles, 0);
        };
        let it = list.item.clone();
        let (cs, is, big) = (scalar_size(&ct), scalar_size(&it), self.big);
        let mut head = [0u8; 8];
        let (got, fail) = read_partial(r, &mut head[..cs]);
        let k = if got == cs {
            int_at(&ct, big, &head)
        } else {
            None
        };
        let k = match k {
            Some(k) if (3..=MAX_BLOCK_CORNERS as i64).contains(&k) => k as usize,
            _ => return self.faces_after([&head[..got], &[]], fail, r, def, props, triangles, 0),
        };
        let shape = FaceShape {
            count_type: ct,
            index_type: it,
            corners: k,
            stride: cs + k * is,
            big,
        };
        let (s, tris) = (shape.stride, k - 2);
        let batch = (self.block.unwrap_or(ROUND_BYTES) / s).clamp(1, count);
        let mut buf = vec![0u8; s * batch];
        let mut next = vec![0u8; if count > batch { s * batch } else { 0 }];
        buf[..cs].copy_from_slice(&head[..cs]);
        let (limits, path) = (self.limits, self.path);
        let mut i = 0usize;
        let (g, mut fail) = read_partial(r, &mut buf[cs..s * batch.min(count)]);
        let mut got = cs + g;
        while i < count {
            let n = (count - i).min(batch);
            let want = n * s;
            let m = got / s;
            let len = triangles.len();
            // Faces that fit the room a push-by-push growth would reach.
            let room = match grow_within(triangles, len + m * tris, limits, path, "face", count) {
                Ok(()) => m,
                Err((at, _)) => (at - len) / tris,
            };
            // Decoded on the pool while this thread reads the next round.
            let out = &mut triangles.spare_capacity_mut()[..room * tris];
            let bytes = &buf[..room * s];
            let ahead = (got == want && i + n < count).then(|| (count - i - n).min(batch) * s);
            let mut decoded = (0, None);
            let mut read = (0, None);
            rayon::in_place_scope(|sc| {
                sc.spawn(|_| decoded = decode_faces(bytes, &shape, i, out));
                if let Some(len) = ahead {
                    read = read_partial(r, &mut next[..len]);
                }
            });
            let (clean, max) = decoded;
            // SAFETY: `decode_faces` wrote the triangles of every clean face, the first
            // `clean * tris` slots, within the capacity `grow_within` made (`room` faces).
            unsafe { triangles.set_len(len + clean * tris) };
            if let Some((v, f)) = max {
                if self.max_index.is_none_or(|(m, _)| v > m) {
                    self.max_index = Some((v, f));
                }
            }
            if clean < n {
                // The round read ahead (if any) follows this one's bytes.
                let tail = [&buf[clean * s..got], &next[..read.0]];
                let fail = fail.or(read.1);
                return self.faces_after(tail, fail, r, def, props, triangles, i + clean);
            }
            i += n;
            if let Some(t) = self.tick {
                t();
            }
            std::mem::swap(&mut buf, &mut next);
            (got, fail) = read;
        }
        Ok(())
    }

    /// The per-element face reader from face `from` on, over the bytes a block read took
    /// (`tail`) and then the rest of the file, or the error that read met.
    #[allow(clippy::too_many_arguments)]
    fn faces_after<R: BufRead>(
        &mut self,
        tail: [&[u8]; 2],
        fail: Option<io::Error>,
        r: &mut R,
        def: &ElementDef,
        props: &[Prop],
        triangles: &mut Vec<[u32; 3]>,
        from: usize,
    ) -> Result<(), MeshError> {
        let tail = io::Read::chain(io::Cursor::new(tail[0]), io::Cursor::new(tail[1]));
        match fail {
            Some(e) => {
                let mut rest = io::Read::chain(tail, Failed(Some(e)));
                self.read_faces_from(&mut rest, def, props, triangles, from)
            }
            None => {
                let mut rest = io::Read::chain(tail, &mut *r);
                self.read_faces_from(&mut rest, def, props, triangles, from)
            }
        }
    }

    /// The per-element face reader, from face `from` on.
    fn read_faces_from<R: BufRead>(
        &mut self,
        r: &mut R,
        def: &ElementDef,
        props: &[Prop],
        triangles: &mut Vec<[u32; 3]>,
        from: usize,
    ) -> Result<(), MeshError> {
        let roles: Vec<Role> = props.iter().map(|p| p.role).collect();
        let mut max_index = self.max_index;
        let (limits, path) = (self.limits, self.path);
        for f in from..def.count {
            // Fan triangulation as the indices arrive: (first, previous, current).
            let (mut first, mut prev, mut corners) = (0u32, 0u32, 0usize);
            let mut negative: Option<i64> = None;
            self.element(r, "face", f, def.count, props, &mut |k, j, x| {
                if roles[k] != Role::Indices || j == usize::MAX {
                    return Ok(());
                }
                let Num::Int(v) = x else { return Ok(()) };
                if !(0..=u32::MAX as i64).contains(&v) {
                    negative.get_or_insert(v);
                    return Ok(());
                }
                let v = v as u32;
                if max_index.is_none_or(|(m, _)| v as u64 > m) {
                    max_index = Some((v as u64, f));
                }
                match corners {
                    0 => first = v,
                    1 => {}
                    _ => push_within(triangles, [first, prev, v], limits, path, "face", def.count)?,
                }
                prev = v;
                corners += 1;
                Ok(())
            })?;
            if let Some(v) = negative {
                return Err(self.err(
                    format!("face {f} uses vertex {v}"),
                    "fix the face indices (PLY indices start at 0 and are non-negative)",
                ));
            }
            if corners < 3 {
                return Err(self.err(
                    format!("face {f} has {corners} corner(s)"),
                    "every face needs at least three vertex indices",
                ));
            }
            self.progress(f);
        }
        self.max_index = max_index;
        Ok(())
    }

    fn skip<R: BufRead>(
        &mut self,
        r: &mut R,
        def: &ElementDef,
        props: &[Prop],
    ) -> Result<(), MeshError> {
        if props.is_empty() {
            // No properties: no bytes (binary) and no values (ASCII), whatever the count.
            return Ok(());
        }
        for i in 0..def.count {
            self.element(r, &def.name, i, def.count, props, &mut |_, _, _| Ok(()))?;
            self.progress(i);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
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
        let m =
            parse_bytes(ascii("0.1 0 0\n1 0 0\n1 1 0\n0 1 1e-3\n3 0 1 2\n").as_bytes()).unwrap();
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
        let want =
            parse_bytes(ascii("0 0 0\n1 0 0\n1 1 0\n0 1 0.25\n4 0 1 2 3\n").as_bytes()).unwrap();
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
        let mut gz = flate2::write::GzEncoder::new(
            File::create(&path).unwrap(),
            flate2::Compression::fast(),
        );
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
        let e =
            parse_bytes(ascii("0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3 4\n").as_bytes()).unwrap_err();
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
            let e = parse_bytes(
                ascii(&format!("0 0 0\n1 {bad} 0\n1 1 0\n0 1 0\n3 0 1 2\n")).as_bytes(),
            )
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
        let e =
            parse_bytes(ascii("0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 -1 2\n").as_bytes()).unwrap_err();
        assert!(e.message.contains("vertex -1"), "{e}");
        let e =
            parse_bytes(ascii("0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1.5 2\n").as_bytes()).unwrap_err();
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

    fn put_int(b: &mut Vec<u8>, ty: &str, v: i64, big: bool) {
        macro_rules! put {
            ($t:ty) => {{
                let x = v as $t;
                b.extend(if big {
                    x.to_be_bytes()
                } else {
                    x.to_le_bytes()
                })
            }};
        }
        match ty {
            "uchar" => b.push(v as u8),
            "char" => b.push(v as i8 as u8),
            "ushort" => put!(u16),
            "short" => put!(i16),
            "int" => put!(i32),
            "uint" => put!(u32),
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
            put_int(&mut b, spec.count, f.len() as i64, big);
            for &v in f {
                put_int(&mut b, spec.index, v, big);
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

    fn limits() -> Limits {
        Limits {
            elements_hint: None,
            memory: None,
        }
    }

    /// Parses through the block readers (default rounds and rounds of `round` bytes) and
    /// the per-element reader; asserts the results are identical, bit for bit, or the
    /// errors are; returns the per-element result.
    fn same_both_ways(b: &[u8], round: usize, lim: Limits) -> Result<Mesh, MeshError> {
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
}
