//! The per-element reader: every element, ASCII or binary, one value at a time. It is the
//! reference the block decoder reproduces, and it takes every layout the decoder does not.

use std::io::{self, BufRead, Read};
use std::path::Path;

use ply_rs_bw::ply::{ElementDef, ScalarType};

use super::super::obj::{MAX_COORDINATE, MAX_LINE_BYTES};
use super::super::{Mesh, MeshError};
use super::header::{scalar_size, Prop, Role};
use super::limits::{push_within, Limits, INITIAL_RESERVE};

/// Elements are processed every this many for the progress bar.
pub(super) const TICK: usize = 1 << 16;

/// A number from the body: integers stay exact.
#[derive(Clone, Copy, Debug)]
pub(super) enum Num {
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

pub(super) struct State<'a> {
    pub(super) path: &'a Path,
    pub(super) ascii: bool,
    pub(super) big: bool,
    /// The last line read (ASCII), for messages.
    pub(super) line: usize,
    pub(super) buf: Vec<u8>,
    pub(super) has_uv: bool,
    pub(super) vertices: usize,
    /// Largest face index seen and its face (checked once every element is read: the
    /// `face` element may come first).
    pub(super) max_index: Option<(u64, usize)>,
    pub(super) tick: Option<&'a dyn Fn()>,
    pub(super) limits: Limits,
    /// Round size of the block readers, where the layout allows them (see [`super::parse_with`]).
    pub(super) block: Option<usize>,
}

impl State<'_> {
    /// How many of `declared` elements to reserve before any arrives: no more than the
    /// data can hold.
    pub(super) fn initial(&self, declared: usize) -> usize {
        let bound = match self.limits.elements_hint {
            Some(len) => len.min(usize::MAX as u64) as usize,
            None => INITIAL_RESERVE,
        };
        // …and no more than the memory could hold (24 B is the largest element: a position).
        let memory = self.limits.memory.map_or(usize::MAX, |m| (m / 24) as usize);
        declared.min(bound).min(memory)
    }

    pub(super) fn push<T>(
        &self,
        v: &mut Vec<T>,
        x: T,
        name: &str,
        declared: usize,
    ) -> Result<(), MeshError> {
        push_within(v, x, self.limits, self.path, name, declared)
    }

    pub(super) fn err(&self, msg: String, fix: &str) -> MeshError {
        MeshError::new(self.path, self.ascii.then_some(self.line), msg, fix)
    }

    pub(super) fn truncated(&self, name: &str, i: usize, count: usize) -> MeshError {
        self.err(
            format!("the file ends after {i} of its {count} `{name}` elements"),
            "the file is truncated; download or export it again",
        )
    }

    pub(super) fn progress(&self, i: usize) {
        if i % TICK == TICK - 1 {
            if let Some(t) = self.tick {
                t();
            }
        }
    }

    /// ASCII: reads the next non-blank line into `buf`; false at the end of the file.
    pub(super) fn next_line<R: BufRead>(&mut self, r: &mut R) -> Result<bool, MeshError> {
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
    pub(super) fn read_bin<R: Read>(&self, r: &mut R, t: &ScalarType) -> io::Result<Num> {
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
    pub(super) fn element<R: BufRead>(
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

    pub(super) fn ascii_element(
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

    pub(super) fn read_vertices<R: BufRead>(
        &mut self,
        r: &mut R,
        def: &ElementDef,
        props: &[Prop],
        mesh: &mut Mesh,
    ) -> Result<(), MeshError> {
        if self.block.is_some() && !self.ascii && props.iter().all(|p| p.count.is_none()) {
            return self.read_vertex_records(r, def.count, props, mesh);
        }
        let roles: Vec<Role> = props.iter().map(|p| p.role).collect();
        let has_uv = self.has_uv;
        let mut extra = vec![0.0f32; mesh.vertex_properties.len()];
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
                    Role::Extra(j) => extra[j] = x.as_f64() as f32,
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
            for (prop, &x) in mesh.vertex_properties.iter_mut().zip(&extra) {
                self.push(&mut prop.values, x, "vertex", def.count)?;
            }
            self.progress(i);
        }
        Ok(())
    }

    pub(super) fn bad_coordinate(&self, i: usize, a: usize, x: f64) -> MeshError {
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

    pub(super) fn read_faces<R: BufRead>(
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
        self.read_faces_from(r, (0, def.count), props, triangles)
    }

    /// The per-element face reader, from face `from` of the `count` on.
    pub(super) fn read_faces_from<R: BufRead>(
        &mut self,
        r: &mut R,
        (from, count): (usize, usize),
        props: &[Prop],
        triangles: &mut Vec<[u32; 3]>,
    ) -> Result<(), MeshError> {
        let roles: Vec<Role> = props.iter().map(|p| p.role).collect();
        let mut max_index = self.max_index;
        let (limits, path) = (self.limits, self.path);
        for f in from..count {
            // Fan triangulation as the indices arrive: (first, previous, current).
            let (mut first, mut prev, mut corners) = (0u32, 0u32, 0usize);
            let mut negative: Option<i64> = None;
            self.element(r, "face", f, count, props, &mut |k, j, x| {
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
                    _ => push_within(triangles, [first, prev, v], limits, path, "face", count)?,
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

    pub(super) fn skip<R: BufRead>(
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
