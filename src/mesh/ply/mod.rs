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
//!
//! What may import it: `mesh::format` (the reader and writer behind `.ply`/`.ply.gz`) only;
//! everyone else loads through [`crate::mesh::Mesh::load`].

mod block;
mod element;
mod header;
mod limits;
mod writer;

pub use writer::write_ply;

use std::cell::Cell;
use std::io::{self, BufRead, BufReader, Read};
use std::path::Path;
use std::rc::Rc;

use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{DefaultElement, Encoding};

use super::obj::Progress;
use super::write::MeshToWrite;
use super::{Mesh, MeshError, VertexProperty};
use block::ROUND_BYTES;
use element::State;
use header::{plan, read_header_bytes, type_name, Prop, Role};
use limits::{available_memory, reserve, Limits};

/// Loads `vertex` x/y/z (and s/t or u/v if present) and `face` vertex_indices (polygons
/// fan-triangulated) from `file`, the bytes of a `.ply` (`gz`: a `.ply.gz`) at `path`, `len`
/// bytes long where known (0: a stream). The caller opens it and caps it
/// ([`crate::mesh::format`]). A progress bar (on the file's bytes) appears only once a load
/// has taken over a second, as for OBJ.
pub fn load_from(file: impl Read, len: u64, path: &Path, gz: bool) -> Result<Mesh, MeshError> {
    let done = Rc::new(Cell::new(0u64));
    let counted = Counting {
        inner: file,
        done: done.clone(),
    };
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
    if mesh.positions.is_empty() {
        // As an empty OBJ is: nothing to smooth or draw (issue 24).
        return Err(MeshError::new(
            path,
            None,
            "the file has no vertices (`element vertex 0`, or no vertex element)",
            "give a PLY with `vertex` and `face` elements",
        ));
    }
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

/// Writes binary little-endian PLY ([`write_ply`]), gzip'd when `gzip`.
pub fn save(w: &mut dyn io::Write, data: &MeshToWrite, gzip: bool) -> io::Result<()> {
    if !gzip {
        return write_ply(w, data);
    }
    // Level 1: several times faster than the default for ~10 % more bytes on meshes.
    let mut gz = flate2::write::GzEncoder::new(w, flate2::Compression::fast());
    write_ply(&mut gz, data)?;
    io::Write::flush(gz.finish()?)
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
                mesh.vertex_properties = kept_properties(&props);
                for prop in &mut mesh.vertex_properties {
                    reserve(&mut prop.values, n);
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

/// The scalar vertex properties the mesh keeps ([`Role::Extra`]), empty, in file order.
fn kept_properties(props: &[Prop]) -> Vec<VertexProperty> {
    props
        .iter()
        .filter(|p| matches!(p.role, Role::Extra(_)))
        .map(|p| VertexProperty {
            name: p.name.clone(),
            values: Vec::new(),
            file_type: type_name(&p.item).into(),
        })
        .collect()
}

#[cfg(test)]
mod property_tests;
#[cfg(test)]
mod tests;
