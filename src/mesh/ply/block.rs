//! The fixed-stride block decoder: binary bodies of the common layouts (a `vertex` element
//! of scalars; a `face` element of one index list with the same corner count in every
//! record) read in rounds and decoded on all cores, with the per-element reader's results
//! and errors (it takes over from the first record that breaks the layout).

use std::io::{self, BufRead, Read};
use std::mem::MaybeUninit;

use ply_rs_bw::ply::{ElementDef, ScalarType};
use rayon::prelude::*;

use super::super::obj::MAX_COORDINATE;
use super::super::{Mesh, MeshError};
use super::element::State;
use super::header::{scalar_size, Prop, Role};
use super::limits::grow_within;

/// One binary scalar at the start of `b`, as f64 (exact for every PLY type).
#[inline]
pub(super) fn decode(t: &ScalarType, big: bool, b: &[u8]) -> f64 {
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
pub(super) fn read_partial<R: Read>(r: &mut R, buf: &mut [u8]) -> (usize, Option<io::Error>) {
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
pub(super) struct Failed(Option<io::Error>);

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
pub(super) const ROUND_BYTES: usize = 4 << 20;

/// Records per parallel task of a round.
pub(super) const TASK_RECORDS: usize = 1 << 14;

/// The largest fixed corner count the face block reader takes (others go per element).
pub(super) const MAX_BLOCK_CORNERS: usize = 16;

/// One binary integer at the start of `b` (`None` for a float type).
#[inline]
pub(super) fn int_at(t: &ScalarType, big: bool, b: &[u8]) -> Option<i64> {
    match t {
        ScalarType::Float | ScalarType::Double => None,
        // Every integer type fits an f64 exactly.
        _ => Some(decode(t, big, b) as i64),
    }
}

/// A vertex record's position and UV, or the first bad coordinate (axis, value), checked
/// as the per-element reader checks it.
#[inline]
pub(super) fn decode_vertex(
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
pub(super) fn decode_vertices(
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

/// Decodes the kept scalar properties (`(offset, type)`, one per `out` array) of the
/// records of `bytes` into `out` on all cores, as the per-element reader converts them
/// (the number as f64, then f32).
pub(super) fn decode_extras(
    bytes: &[u8],
    rec: usize,
    extras: &[(usize, ScalarType)],
    big: bool,
    out: Vec<&mut [MaybeUninit<f32>]>,
) {
    for ((off, ty), out) in extras.iter().zip(out) {
        out.par_chunks_mut(TASK_RECORDS)
            .enumerate()
            .for_each(|(c, out)| {
                let base = c * TASK_RECORDS;
                for (k, slot) in out.iter_mut().enumerate() {
                    slot.write(decode(ty, big, &bytes[(base + k) * rec + off..]) as f32);
                }
            });
    }
}

/// The fixed layout of the face records the block reader takes.
pub(super) struct FaceShape {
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
pub(super) fn decode_faces(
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

impl State<'_> {
    /// Between two rounds of a block reader: the progress tick, and the round read ahead
    /// becomes the one to decode.
    fn next_round(&self, buf: &mut Vec<u8>, next: &mut Vec<u8>) {
        if let Some(t) = self.tick {
            t();
        }
        std::mem::swap(buf, next);
    }

    /// Binary vertices whose properties are all scalars: fixed-size records, read a round
    /// of up to [`ROUND_BYTES`] at a time and decoded on all cores at precomputed offsets,
    /// straight into the mesh's arrays. Errors are those of the per-element reader, in its
    /// order: the first bad coordinate, a failed growth, or the end of the file.
    pub(super) fn read_vertex_records<R: BufRead>(
        &mut self,
        r: &mut R,
        count: usize,
        props: &[Prop],
        mesh: &mut Mesh,
    ) -> Result<(), MeshError> {
        let mut fields = Vec::with_capacity(props.len());
        let mut extras = Vec::new();
        let mut rec = 0usize;
        for p in props {
            match p.role {
                Role::Ignore => {}
                Role::Extra(_) => extras.push((rec, p.item.clone())),
                _ => fields.push((rec, p.item.clone(), p.role)),
            }
            rec += scalar_size(&p.item);
        }
        let (big, has_uv) = (self.big, self.has_uv);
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
            for prop in &mut mesh.vertex_properties {
                if let Err((at, e)) =
                    grow_within(&mut prop.values, len + room, limits, path, "vertex", count)
                {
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
            let kept: Vec<_> = mesh
                .vertex_properties
                .iter_mut()
                .map(|p| &mut p.values.spare_capacity_mut()[..room])
                .collect();
            rayon::in_place_scope(|sc| {
                sc.spawn(|_| {
                    bad = decode_vertices(bytes, rec, &fields, big, pos, uv);
                    decode_extras(bytes, rec, &extras, big, kept);
                });
                if let Some(len) = ahead {
                    read = read_partial(r, &mut next[..len]);
                }
            });
            if let Some((k, a, x)) = bad {
                return Err(self.bad_coordinate(i + k, a, x));
            }
            // SAFETY: with no bad coordinate, `decode_vertices` wrote all `room` slots of
            // the spare capacity (of both arrays when `has_uv`), `decode_extras` those of
            // every kept property, and `grow_within` made each capacity at least
            // `len + room`.
            unsafe {
                mesh.positions.set_len(len + room);
                if has_uv {
                    mesh.texcoords.set_len(len + room);
                }
                for prop in &mut mesh.vertex_properties {
                    prop.values.set_len(len + room);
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
            self.next_round(&mut buf, &mut next);
            (got, fail) = read;
        }
        Ok(())
    }

    /// Binary faces whose one property is the index list, while every record has the
    /// first record's corner count k (3 ≤ k ≤ [`MAX_BLOCK_CORNERS`]): records of a fixed
    /// size, read a round at a time and fan-triangulated on all cores. From the first
    /// record that is not such a clean face (another count, an index out of range, a
    /// growth that fails, the end of the file), the per-element reader goes on with the
    /// bytes already read and then the rest of the file, so it yields exactly its result
    /// and its error; the faces before were decoded as it would have.
    pub(super) fn read_face_records<R: BufRead>(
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
            return self.read_faces_from(r, (0, count), props, triangles);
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
            _ => {
                return self.faces_after([&head[..got], &[]], fail, r, (0, count), props, triangles)
            }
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
                return self.faces_after(tail, fail, r, (i + clean, count), props, triangles);
            }
            i += n;
            self.next_round(&mut buf, &mut next);
            (got, fail) = read;
        }
        Ok(())
    }

    /// The per-element face reader from face `rows.0` of `rows.1` on, over the bytes a block read took
    /// (`tail`) and then the rest of the file, or the error that read met.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn faces_after<R: BufRead>(
        &mut self,
        tail: [&[u8]; 2],
        fail: Option<io::Error>,
        r: &mut R,
        rows: (usize, usize),
        props: &[Prop],
        triangles: &mut Vec<[u32; 3]>,
    ) -> Result<(), MeshError> {
        let tail = io::Read::chain(io::Cursor::new(tail[0]), io::Cursor::new(tail[1]));
        match fail {
            Some(e) => {
                let mut rest = io::Read::chain(tail, Failed(Some(e)));
                self.read_faces_from(&mut rest, rows, props, triangles)
            }
            None => {
                let mut rest = io::Read::chain(tail, &mut *r);
                self.read_faces_from(&mut rest, rows, props, triangles)
            }
        }
    }
}
