//! Wavefront OBJ loading.
//!
//! Written by hand rather than through `tobj::load_obj`, because tobj re-indexes every
//! `o`/`g` group separately in first-use order: positions shared by two groups are
//! duplicated (a seam that tears under smoothing), unreferenced `v` lines vanish, and the
//! output's vertex order no longer matches the input's. Here every `v` line becomes one
//! welded position in file order, faces keep global indices, and every error names its line.
//! Materials are still read with `tobj::load_mtl`.

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::time::{Duration, Instant};

use rayon::prelude::*;

use super::{Mesh, MeshError};
use mtl::load_material;

mod mtl;

/// Coordinates beyond ±this are refused (OBJ and PLY): the device stores positions as float32
/// relative to the centre, and cross products of larger edges (≥ 1.8e19) overflow it.
pub const MAX_COORDINATE: f64 = 1e18;

/// Lines longer than this are refused rather than buffered (a corrupt or binary file).
pub const MAX_LINE_BYTES: u64 = 16 << 20;

/// Loads an OBJ file: `v`, `vt`, `f` (polygons fan-triangulated, negative indices relative),
/// `mtllib`/`usemtl` for the first material. `vn` lines are read past: normals are recomputed.
/// `file` holds the bytes of `path`, `len` long where known (0: a stream); the caller opens
/// and caps it ([`crate::mesh::format`]).
pub fn load_from(file: impl Read, len: u64, path: &Path) -> Result<Mesh, MeshError> {
    let mut reader = BufReader::with_capacity(1 << 20, file);
    let progress = Progress::new(len, path);
    let mesh = parse(&mut reader, path, Some(&progress))?;
    progress.finish();
    Ok(mesh)
}

/// Bytes read per round; each round is cut at its last newline and parsed on all cores.
const ROUND_BYTES: u64 = 32 << 20;
/// Bytes per parallel task (cut at newlines).
const TASK_BYTES: usize = 1 << 20;

/// Parses OBJ text from any reader; `path` is only used in messages and to resolve `mtllib`.
///
/// The text is read in rounds of 32 MiB, cut into line-aligned tasks of ~1 MiB that rayon
/// parses on all cores, and merged in order: positions keep the file's order, relative
/// (negative) indices are resolved against the vertices defined before their line, and
/// every error names the same line (the first bad one) that a line-by-line read would.
pub fn parse<R: BufRead>(
    reader: &mut R,
    path: &Path,
    progress: Option<&Progress>,
) -> Result<Mesh, MeshError> {
    let mut acc = Merged {
        mesh: Mesh {
            source: path.display().to_string(),
            ..Default::default()
        },
        ..Default::default()
    };
    let mut buf: Vec<u8> = Vec::new();
    let (mut eof, mut first, mut bytes_read) = (false, true, 0u64);
    loop {
        if !eof {
            let before = buf.len();
            reader
                .by_ref()
                .take(ROUND_BYTES)
                .read_to_end(&mut buf)
                .map_err(|e| {
                    MeshError::new(
                        path,
                        Some(acc.lines + 1),
                        format!("read failed: {e}"),
                        "check the file",
                    )
                })?;
            let got = (buf.len() - before) as u64;
            bytes_read += got;
            eof = got < ROUND_BYTES;
        }
        let cut = if eof {
            buf.len()
        } else {
            match memchr::memrchr(b'\n', &buf) {
                Some(i) => i + 1,
                None if buf.len() as u64 > MAX_LINE_BYTES => {
                    return Err(MeshError::new(
                        path,
                        Some(acc.lines + 1),
                        format!("line is longer than {} MiB", MAX_LINE_BYTES >> 20),
                        "this is not a text OBJ, or it is corrupt; re-export it",
                    ))
                }
                None => continue,
            }
        };
        if cut == 0 {
            break;
        }
        let tasks = split_lines(&buf[..cut], TASK_BYTES);
        let chunks: Vec<Chunk> = tasks
            .par_iter()
            .enumerate()
            .map(|(k, t)| parse_chunk(t, path, first && k == 0))
            .collect();
        for c in chunks {
            acc.merge(c, path)?;
        }
        first = false;
        if let Some(p) = progress {
            p.update(bytes_read);
        }
        buf.drain(..cut);
        if eof && buf.is_empty() {
            break;
        }
    }
    acc.finish(path)
}

/// Cuts `text` into pieces of about `size` bytes, each ending at a newline (or the end).
fn split_lines(text: &[u8], size: usize) -> Vec<&[u8]> {
    let mut out = Vec::with_capacity(text.len() / size + 1);
    let mut start = 0;
    while start < text.len() {
        let mut end = (start + size).min(text.len());
        if end < text.len() {
            end = memchr::memchr(b'\n', &text[end..]).map_or(text.len(), |i| end + i + 1);
        }
        out.push(&text[start..end]);
        start = end;
    }
    out
}

/// A relative (negative) index, resolved once the vertices before the chunk are counted.
struct Relative {
    /// Flat corner index into the chunk's `triangles` (or `corner_uv`).
    slot: usize,
    uv: bool,
    /// The index relative to the chunk's first element (negative: before the chunk).
    r: i64,
    /// Chunk-local line.
    line: usize,
    /// For the message, when `r` < 0: the corner's text, the index, the chunk's count so far.
    before: Option<Box<(String, i64, usize)>>,
}

/// What the end of the file checks and reports, noted as the lines go by (a chunk's, then
/// the file's).
#[derive(Default)]
struct Notes {
    /// Largest positive index and its line (positive indices may point forward).
    max_index: Option<(u64, usize)>,
    max_uv: Option<(u64, usize)>,
    mtllib: Option<std::path::PathBuf>,
    usemtl: Option<String>,
    first_unknown: Option<(usize, String)>,
    skipped_elements: usize,
}

impl Notes {
    /// Takes in a later chunk's notes, its lines shifted by `lbase`.
    fn merge(&mut self, c: Notes, lbase: usize) {
        let shift = |m: Option<(u64, usize)>| m.map(|(i, l)| (i, l + lbase));
        if let Some((i, l)) = shift(c.max_index) {
            if self.max_index.is_none_or(|(m, _)| i >= m) {
                self.max_index = Some((i, l));
            }
        }
        if let Some((i, l)) = shift(c.max_uv) {
            if self.max_uv.is_none_or(|(m, _)| i >= m) {
                self.max_uv = Some((i, l));
            }
        }
        if self.first_unknown.is_none() {
            self.first_unknown = c.first_unknown.map(|(l, w)| (l + lbase, w));
        }
        self.mtllib = self.mtllib.take().or(c.mtllib);
        self.usemtl = self.usemtl.take().or(c.usemtl);
        self.skipped_elements += c.skipped_elements;
    }
}

/// What one task parsed; lines are chunk-local until merged.
#[derive(Default)]
struct Chunk {
    lines: usize,
    content_lines: usize,
    positions: Vec<[f64; 3]>,
    texcoords: Vec<[f32; 2]>,
    triangles: Vec<[u32; 3]>,
    corner_uv: Vec<[u32; 3]>,
    any_uv: bool,
    relative: Vec<Relative>,
    notes: Notes,
    /// The chunk's first error (parsing stops there).
    error: Option<MeshError>,
}

fn parse_chunk(text: &[u8], path: &Path, file_start: bool) -> Chunk {
    let mut c = Chunk::default();
    if let Err(e) = parse_chunk_into(text, path, file_start, &mut c) {
        c.error = Some(e);
    }
    c
}

fn parse_chunk_into(
    text: &[u8],
    path: &Path,
    file_start: bool,
    c: &mut Chunk,
) -> Result<(), MeshError> {
    let err = |line: usize, msg: String, fix: &str| MeshError::new(path, Some(line), msg, fix);
    let mut polygon: Vec<(u32, Option<i64>, u32, Option<i64>)> = Vec::with_capacity(8);
    let mut rest = text;
    while !rest.is_empty() {
        let n = memchr::memchr(b'\n', rest).map_or(rest.len(), |i| i + 1);
        let (raw, tail) = rest.split_at(n);
        rest = tail;
        c.lines += 1;
        let line_no = c.lines;
        if n as u64 > MAX_LINE_BYTES {
            return Err(err(
                line_no,
                format!("line is longer than {} MiB", MAX_LINE_BYTES >> 20),
                "this is not a text OBJ, or it is corrupt; re-export it",
            ));
        }
        let mut bytes = raw;
        if file_start && line_no == 1 {
            if bytes.starts_with(&[0xFF, 0xFE]) || bytes.starts_with(&[0xFE, 0xFF]) {
                return Err(err(
                    1,
                    "the file is UTF-16 text".into(),
                    "convert it to UTF-8, e.g. `iconv -f UTF-16 -t UTF-8 in.obj > out.obj`",
                ));
            }
            if bytes.starts_with(&[0xEF, 0xBB, 0xBF]) {
                bytes = &bytes[3..];
            }
        }
        if memchr::memchr(0, bytes).is_some() {
            if file_start && line_no == 1 && looks_like_utf16(bytes) {
                return Err(err(
                    1,
                    "the file is UTF-16 text (no byte-order mark)".into(),
                    "convert it to UTF-8, e.g. `iconv -f UTF-16LE -t UTF-8 in.obj > out.obj` (UTF-16BE if big endian)",
                ));
            }
            return Err(err(
                line_no,
                "binary data (a NUL byte) in what should be OBJ text".into(),
                "give a text Wavefront OBJ file",
            ));
        }
        let text = String::from_utf8_lossy(bytes);
        let line = text.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        c.content_lines += 1;
        let mut words = line.split_ascii_whitespace();
        let keyword = words.next().unwrap_or("");
        match keyword {
            "v" => {
                let p = parse_floats::<3>(&mut words).map_err(|bad| {
                    err(
                        line_no,
                        format!("vertex position {bad} is not a finite number"),
                        "a `v` line needs three finite numbers: `v x y z`",
                    )
                })?;
                if let Some(x) = p.iter().find(|x| x.abs() > MAX_COORDINATE) {
                    return Err(err(
                        line_no,
                        format!("vertex coordinate {x:e} is beyond ±{:e}", MAX_COORDINATE),
                        "rescale the mesh (e.g. to metres): float32 face normals overflow beyond that",
                    ));
                }
                c.positions.push(p);
            }
            "vt" => {
                let mut w = words.clone();
                let t = match parse_floats::<2>(&mut words) {
                    Ok(t) => t,
                    // `vt u` with one coordinate is legal: v defaults to 0.
                    Err(_) if w.clone().count() == 1 => {
                        [parse_floats::<1>(&mut w).map(|u| u[0]).unwrap_or(0.0), 0.0]
                    }
                    Err(bad) => {
                        return Err(err(
                            line_no,
                            format!("texture coordinate {bad} is not a finite number"),
                            "a `vt` line needs finite numbers: `vt u v`",
                        ))
                    }
                };
                c.texcoords.push([t[0] as f32, t[1] as f32]);
            }
            "f" => {
                polygon.clear();
                for word in words {
                    let mut parts = word.split('/');
                    let v = parts.next().unwrap_or("");
                    let vt = parts.next().unwrap_or("");
                    // A corner's `v` or `vt` index, resolved; the largest absolute one is
                    // kept for the range check at the end of the file.
                    let index = |part: &str,
                                 (defined, what, tag): (usize, &str, &str),
                                 max: &mut Option<(u64, usize)>|
                     -> Result<(u32, Option<i64>), MeshError> {
                        let (i, rel) = chunk_index(part, defined).map_err(|m| {
                            err(
                                line_no,
                                format!("face corner `{word}`{what}: {m}"),
                                &format!(
                                    "OBJ indices start at 1; negative ones count back from the \
                                     last `{tag}`"
                                ),
                            )
                        })?;
                        if rel.is_none() && max.is_none_or(|(m, _)| i as u64 >= m) {
                            *max = Some((i as u64, line_no));
                        }
                        Ok((i, rel))
                    };
                    let (vi, vrel) =
                        index(v, (c.positions.len(), "", "v"), &mut c.notes.max_index)?;
                    let (ti, trel) = if vt.is_empty() {
                        (u32::MAX, None)
                    } else {
                        c.any_uv = true;
                        let defined = (c.texcoords.len(), " texture index", "vt");
                        index(vt, defined, &mut c.notes.max_uv)?
                    };
                    polygon.push((vi, vrel, ti, trel));
                }
                if polygon.len() < 3 {
                    return Err(err(
                        line_no,
                        format!("a face with {} corner(s)", polygon.len()),
                        "a face needs at least three vertex indices; use `l` for lines",
                    ));
                }
                let (vdef, tdef) = (c.positions.len(), c.texcoords.len());
                for k in 1..polygon.len() - 1 {
                    let tri = c.triangles.len();
                    let corners = [polygon[0], polygon[k], polygon[k + 1]];
                    c.triangles.push([corners[0].0, corners[1].0, corners[2].0]);
                    c.corner_uv.push([corners[0].2, corners[1].2, corners[2].2]);
                    for (slot, corner) in corners.iter().enumerate() {
                        for (rel, uv, defined) in [(corner.1, false, vdef), (corner.3, true, tdef)]
                        {
                            if let Some(r) = rel {
                                c.relative.push(Relative {
                                    slot: tri * 3 + slot,
                                    uv,
                                    r,
                                    line: line_no,
                                    before: (r < 0).then(|| {
                                        Box::new((line.to_string(), r - defined as i64, defined))
                                    }),
                                });
                            }
                        }
                    }
                }
            }
            "mtllib" if c.notes.mtllib.is_none() => {
                let rest = line["mtllib".len()..].trim();
                if !rest.is_empty() {
                    let dir = path.parent().unwrap_or(Path::new("."));
                    c.notes.mtllib = Some(dir.join(rest));
                }
            }
            "usemtl" if c.notes.usemtl.is_none() => {
                c.notes.usemtl = words.next().map(str::to_owned);
            }
            "vn" | "vp" | "o" | "g" | "s" | "mtllib" | "usemtl" => {}
            "l" | "p" | "curv" | "curv2" | "surf" => c.notes.skipped_elements += 1,
            other => {
                if c.notes.first_unknown.is_none() {
                    c.notes.first_unknown = Some((line_no, other.chars().take(40).collect()));
                }
            }
        }
    }
    Ok(())
}

/// A face index within a chunk: positive → (0-based, None); negative → (0, Some(r)) with `r`
/// relative to the chunk's first element (`defined` are defined in the chunk so far).
fn chunk_index(word: &str, defined: usize) -> Result<(u32, Option<i64>), BadIndex> {
    let digits = word.strip_prefix('-').unwrap_or(word);
    let i: i64 = word.parse().map_err(|_| {
        // All digits but past i64: a huge index, not a word (issue 24).
        if !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) {
            BadIndex::TooLarge(word.to_string())
        } else {
            BadIndex::NotInteger(word.to_string())
        }
    })?;
    if i == 0 {
        return Err(BadIndex::Zero);
    }
    if i < 0 {
        return Ok((0, Some(defined as i64 + i)));
    }
    u32::try_from(i - 1)
        .ok()
        .filter(|&z| z != u32::MAX)
        .map(|z| (z, None))
        .ok_or_else(|| BadIndex::TooLarge(i.to_string()))
}

/// Why a face corner's index is unusable; the caller adds the line and the fix.
#[derive(Debug, thiserror::Error)]
enum BadIndex {
    #[error("`{0}` is not an integer")]
    NotInteger(String),
    #[error("index 0 (OBJ indices start at 1)")]
    Zero,
    #[error("index {0} is out of range (at most 4294967295)")]
    TooLarge(String),
}

/// The file so far: chunks merged in order.
#[derive(Default)]
struct Merged {
    mesh: Mesh,
    corner_uv: Vec<[u32; 3]>,
    any_uv: bool,
    lines: usize,
    content_lines: usize,
    notes: Notes,
}

impl Merged {
    /// Appends a chunk: resolves its relative indices and reports its first error (a bad
    /// relative index or a parse error, whichever line comes first) with the file's line.
    fn merge(&mut self, mut c: Chunk, path: &Path) -> Result<(), MeshError> {
        let (vbase, tbase, lbase) = (
            self.mesh.positions.len(),
            self.mesh.texcoords.len(),
            self.lines,
        );
        let mut first_err: Option<MeshError> = c.error.take().map(|mut e| {
            e.line = e.line.map(|l| l + lbase);
            e
        });
        for f in &c.relative {
            let base = if f.uv { tbase } else { vbase };
            let g = base as i64 + f.r;
            if g < 0 {
                if first_err
                    .as_ref()
                    .is_none_or(|e| e.line.is_none_or(|l| l > f.line + lbase))
                {
                    let (word, i, defined) = f
                        .before
                        .as_deref()
                        .cloned()
                        .unwrap_or_else(|| (String::new(), f.r, 0));
                    let what = if f.uv { "`vt`" } else { "`v`" };
                    first_err = Some(MeshError::new(
                        path,
                        Some(f.line + lbase),
                        format!(
                            "face `{word}`: relative index {i} points before the first element ({} defined so far)",
                            base + defined
                        ),
                        format!("OBJ indices start at 1; negative ones count back from the last {what}"),
                    ));
                }
                break;
            }
            let (tri, k) = (f.slot / 3, f.slot % 3);
            if f.uv {
                c.corner_uv[tri][k] = g as u32;
            } else {
                c.triangles[tri][k] = g as u32;
            }
        }
        if let Some(e) = first_err {
            return Err(e);
        }
        self.notes.merge(std::mem::take(&mut c.notes), lbase);
        self.any_uv |= c.any_uv;
        self.lines += c.lines;
        self.content_lines += c.content_lines;
        self.mesh.positions.append(&mut c.positions);
        self.mesh.texcoords.append(&mut c.texcoords);
        self.mesh.triangles.append(&mut c.triangles);
        self.corner_uv.append(&mut c.corner_uv);
        Ok(())
    }

    fn finish(self, path: &Path) -> Result<Mesh, MeshError> {
        let Merged {
            mut mesh,
            corner_uv,
            any_uv,
            content_lines,
            notes:
                Notes {
                    max_index,
                    max_uv,
                    mtllib,
                    usemtl,
                    first_unknown,
                    skipped_elements,
                },
            ..
        } = self;
        let err = |line: usize, msg: String, fix: &str| MeshError::new(path, Some(line), msg, fix);
        if content_lines == 0 {
            return Err(MeshError::new(
                path,
                None,
                "the file is empty (no vertices, no faces)",
                "give an OBJ with `v` and `f` lines",
            ));
        }
        if mesh.positions.is_empty() {
            let what = first_unknown
                .map(|(l, w)| format!(" (line {l} starts with `{w}`)"))
                .unwrap_or_default();
            return Err(MeshError::new(
                path,
                None,
                format!("not an OBJ: no `v` lines{what}"),
                "give a Wavefront OBJ file with `v` and `f` lines",
            ));
        }
        if mesh.triangles.is_empty() {
            // Nothing to smooth or draw, as an empty file (issue 24).
            return Err(MeshError::new(
                path,
                None,
                format!(
                    "the file has {} vertices and no faces (no `f` line of 3 or more vertices)",
                    mesh.positions.len()
                ),
                "give an OBJ with `f` lines: a mesh, not a point cloud",
            ));
        }
        if let Some((m, line)) = max_index {
            if !mesh.triangles.is_empty() && m >= mesh.positions.len() as u64 {
                return Err(err(
                    line,
                    format!(
                        "face index {} is out of range: the file has {} vertices",
                        m + 1,
                        mesh.positions.len()
                    ),
                    "fix the face's vertex index, or add the missing `v` lines",
                ));
            }
        }
        if let Some((m, line)) = max_uv {
            if any_uv && m >= mesh.texcoords.len() as u64 {
                return Err(err(
                    line,
                    format!(
                        "texture index {} is out of range: the file has {} `vt` lines",
                        m + 1,
                        mesh.texcoords.len()
                    ),
                    "fix the face's texture index, or add the missing `vt` lines",
                ));
            }
        }
        if skipped_elements > 0 {
            log::info!(
                "{}: skipped {skipped_elements} point/line/curve elements (only faces are smoothed)",
                path.display()
            );
        }
        if any_uv {
            mesh.triangle_texcoords = Some(corner_uv);
        }
        if let Some(lib) = mtllib {
            mesh.material = load_material(&lib, usemtl.as_deref());
        }
        Ok(mesh)
    }
}

/// ASCII text in UTF-16 without a byte-order mark: every other byte is NUL.
fn looks_like_utf16(line: &[u8]) -> bool {
    let bytes = &line[..line.len().min(256)];
    if bytes.len() < 4 {
        return false;
    }
    let zeros = |parity: usize| {
        bytes
            .iter()
            .skip(parity)
            .step_by(2)
            .filter(|&&b| b == 0)
            .count()
    };
    let half = bytes.len() / 2;
    let (even, odd) = (zeros(0), zeros(1));
    // One parity all (or nearly all) NUL, the other almost none.
    (even * 10 >= half * 9 && odd * 10 <= half) || (odd * 10 >= half * 9 && even * 10 <= half)
}

/// Parses exactly `N` leading finite floats; on failure returns the offending word.
fn parse_floats<const N: usize>(
    words: &mut std::str::SplitAsciiWhitespace,
) -> Result<[f64; N], BadFloat> {
    let mut out = [0.0; N];
    for slot in out.iter_mut() {
        let w = words.next().ok_or(BadFloat::Missing)?;
        let x: f64 = w.parse().map_err(|_| BadFloat::Word(w.to_string()))?;
        if !x.is_finite() {
            return Err(BadFloat::Word(w.to_string()));
        }
        *slot = x;
    }
    Ok(out)
}

/// The word that is not a finite float (quoted, as messages show it), or none at all.
#[derive(Debug, thiserror::Error)]
enum BadFloat {
    #[error("\"(missing)\"")]
    Missing,
    #[error("{0:?}")]
    Word(String),
}

/// A progress bar that appears only once a load has taken over a second.
pub struct Progress {
    total: u64,
    label: String,
    start: Instant,
    bar: std::cell::RefCell<Option<indicatif::ProgressBar>>,
}

impl Progress {
    pub fn new(total: u64, path: &Path) -> Self {
        Progress {
            total,
            label: path
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
            start: Instant::now(),
            bar: std::cell::RefCell::new(None),
        }
    }

    pub fn update(&self, done: u64) {
        if self.start.elapsed() < Duration::from_secs(1) {
            return;
        }
        let mut bar = self.bar.borrow_mut();
        let bar = bar.get_or_insert_with(|| {
            let b = indicatif::ProgressBar::new(self.total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "loading {msg} [{bar:30}] {bytes}/{total_bytes} ({eta})",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b.set_message(self.label.clone());
            b
        });
        bar.set_position(done);
    }

    pub fn finish(&self) {
        if let Some(b) = self.bar.borrow_mut().take() {
            b.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests;
