//! Mesh formats behind one seam: the one place that maps a file name (or, for a name
//! with no known ending such as a pipe `<(zcat m.ply.gz)`, the file's first bytes) to a
//! reader and a writer, and that says which names are accepted when none matches. The
//! input is opened, capped ([`crate::input::mesh_cap`]) and read once here: a pipe cannot
//! be reopened, so the sniffed first bytes are handed on to the reader.
//!
//! Each format's reader and writer live in its own module (`obj`, `ply/`, `gltf/`); everything
//! else (`Mesh::load`, `write`, the output claim in `crate::output`, the CLI) reaches them
//! only through [`MeshFormat`]. Adding a format (say `mesh/gltf/` with `load(path)` and
//! `save(w, mesh, positions, normals, header)`) adds, outside its own folder, exactly:
//!
//! - `mesh/mod.rs`: `pub mod gltf;`
//! - here: a variant (`Gltf`), its entry in [`MeshFormat::ALL`], one arm in each of
//!   [`MeshFormat::extension`], [`MeshFormat::written_as`], `MeshFormat::read_from` and
//!   [`MeshFormat::save`].
//!
//! The "unknown mesh format" errors, for inputs and outputs, list [`MeshFormat::ALL`], so
//! they name the new format with no further change.

use std::io::{self, Read, Write};
use std::path::Path;
use std::sync::atomic::Ordering;

use super::write::MeshToWrite;
use super::{gltf, obj, ply, write, Mesh, MeshError};

/// Mesh formats, chosen by the file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// Wavefront OBJ text (`v`, `vt`, `vn`, `f`).
    Obj,
    /// Binary little-endian PLY (read: ASCII or binary of either endianness).
    Ply,
    /// Binary little-endian PLY, gzip'd.
    PlyGz,
    /// glTF 2.0 JSON (written with its buffer as a data URI: one self-contained file).
    Gltf,
    /// Binary glTF 2.0.
    Glb,
}

impl MeshFormat {
    /// Every format, in the order messages list them.
    pub const ALL: [MeshFormat; 5] = [
        MeshFormat::Obj,
        MeshFormat::Ply,
        MeshFormat::PlyGz,
        MeshFormat::Gltf,
        MeshFormat::Glb,
    ];

    /// The file-name ending that selects the format (lower case; matched case-insensitively).
    pub fn extension(self) -> &'static str {
        match self {
            MeshFormat::Obj => ".obj",
            MeshFormat::Ply => ".ply",
            MeshFormat::PlyGz => ".ply.gz",
            MeshFormat::Gltf => ".gltf",
            MeshFormat::Glb => ".glb",
        }
    }

    /// What the writer produces, for the list of output choices.
    pub fn written_as(self) -> &'static str {
        match self {
            MeshFormat::Obj => "text",
            MeshFormat::Ply => "binary little-endian",
            MeshFormat::PlyGz => "gzip'd PLY",
            MeshFormat::Gltf => "glTF 2.0 JSON",
            MeshFormat::Glb => "binary glTF 2.0",
        }
    }

    /// The format `path`'s name ends with (case-insensitive), if any.
    pub fn named_by(path: &Path) -> Option<MeshFormat> {
        let name = path.to_string_lossy().to_lowercase();
        Self::ALL
            .into_iter()
            .find(|f| name.ends_with(f.extension()))
    }

    /// The format to read `path` with, or an error listing the extensions.
    pub fn for_input(path: &Path) -> Result<MeshFormat, MeshError> {
        Self::named_by(path).ok_or_else(|| unknown_input(path, "unknown mesh format"))
    }

    /// The format to write `path` in, or an error listing the choices.
    pub fn from_path(path: &Path) -> Result<MeshFormat, MeshError> {
        Self::named_by(path).ok_or_else(|| {
            MeshError::new(
                path,
                None,
                "unknown mesh output format",
                format!("name the output with one of {}", output_choices()),
            )
        })
    }

    /// Reads `file`, the bytes of `path` (`len` long where known, 0 for a stream), in this
    /// format (a `.ply.gz` is inflated on the fly).
    fn read_from(self, file: Box<dyn Read + '_>, len: u64, path: &Path) -> Result<Mesh, MeshError> {
        match self {
            MeshFormat::Obj => obj::load_from(file, len, path),
            MeshFormat::Ply => ply::load_from(file, len, path, false),
            MeshFormat::PlyGz => ply::load_from(file, len, path, true),
            MeshFormat::Gltf | MeshFormat::Glb => {
                let mut bytes = Vec::new();
                let mut file = file;
                file.read_to_end(&mut bytes).map_err(|e| {
                    MeshError::new(path, None, format!("cannot read: {e}"), "check the path")
                })?;
                gltf::from_bytes(&bytes, path)
            }
        }
    }

    /// The format `head`, a file's first bytes, shows: PLY's and glTF's magic, gzip's
    /// (`PlyGz` stands for any gzip here), a glTF JSON's `{` … `"asset"`, or OBJ text.
    pub fn sniff(head: &[u8]) -> Option<MeshFormat> {
        let text = head.trim_ascii_start();
        if head.starts_with(b"ply\n") || head.starts_with(b"ply\r\n") {
            Some(MeshFormat::Ply)
        } else if head.starts_with(b"glTF") {
            Some(MeshFormat::Glb)
        } else if head.starts_with(&[0x1f, 0x8b]) {
            Some(MeshFormat::PlyGz)
        } else if text.starts_with(b"{") && memchr::memmem::find(head, b"\"asset\"").is_some() {
            Some(MeshFormat::Gltf)
        } else if looks_like_obj(head) {
            Some(MeshFormat::Obj)
        } else {
            None
        }
    }

    /// Writes `mesh`'s faces (and UVs, and what else the format keeps) with `positions` and
    /// `normals`; `header` becomes comment lines.
    pub fn save(self, w: &mut dyn Write, data: &MeshToWrite) -> io::Result<()> {
        match self {
            MeshFormat::Obj => write::write_obj(w, data),
            MeshFormat::Ply => ply::save(w, data, false),
            MeshFormat::PlyGz => ply::save(w, data, true),
            MeshFormat::Gltf => gltf::writer::write(w, false, data),
            MeshFormat::Glb => gltf::writer::write(w, true, data),
        }
    }
}

/// Reads the mesh at `path`: in the format its name ends with, else in the one its first
/// bytes show ([`MeshFormat::sniff`]; a gzip by what it inflates to). Opened and read once,
/// at most [`crate::input::mesh_cap`] bytes.
pub fn read_mesh(path: &Path) -> Result<Mesh, MeshError> {
    let cap = crate::input::mesh_cap().map_err(|m| {
        let (message, fix) = m.split_once("\n  fix: ").unwrap_or((&m, "unset it"));
        MeshError::new(path, None, message, fix)
    })?;
    let (file, len) = MeshError::open(path)?;
    let bounded = crate::input::Bounded::new(file, path, "mesh", cap);
    let tripped = bounded.tripped();
    let too_long = bounded.too_long();
    let r = match MeshFormat::named_by(path) {
        Some(f) => f.read_from(Box::new(bounded), len, path),
        None => read_sniffed(bounded, path),
    };
    // A read past the cap, however the reader worded it: the cap's own message.
    r.map_err(|e| {
        if tripped.load(Ordering::Relaxed) {
            let m = too_long.to_string();
            let (message, fix) = m.split_once("\n  fix: ").unwrap_or((&m, ""));
            let message = message.split_once(": ").map_or(message, |(_, rest)| rest);
            MeshError::new(path, None, message, fix)
        } else {
            e
        }
    })
}

/// An input whose format is not known: `message`, and the endings that are.
fn unknown_input(path: &Path, message: &str) -> MeshError {
    let exts: Vec<&str> = MeshFormat::ALL.iter().map(|f| f.extension()).collect();
    let (last, rest) = exts.split_last().expect("formats exist");
    MeshError::new(
        path,
        None,
        message,
        format!("give a file ending in {} or {last}", rest.join(", ")),
    )
}

/// Bytes sniffed at the start of a file with no known ending (a mesh's magic and first lines).
const HEAD_BYTES: usize = 64 << 10;

fn read_sniffed(mut file: impl Read, path: &Path) -> Result<Mesh, MeshError> {
    let head = read_head(&mut file, path)?;
    let unknown = || {
        unknown_input(
            path,
            "unknown mesh format: the name has no known ending and the first bytes are none of PLY, glTF, gzip or OBJ text",
        )
    };
    let kind = MeshFormat::sniff(&head).ok_or_else(unknown)?;
    let whole = io::Cursor::new(head.clone()).chain(file);
    if kind != MeshFormat::PlyGz {
        return kind.read_from(Box::new(whole), 0, path);
    }
    // A gzip: what its start inflates to (a truncated stream inflates as far as it goes).
    let mut inner = Vec::new();
    let _ = flate2::read::GzDecoder::new(&head[..])
        .take(HEAD_BYTES as u64)
        .read_to_end(&mut inner);
    match MeshFormat::sniff(&inner) {
        Some(MeshFormat::Ply) => MeshFormat::PlyGz.read_from(Box::new(whole), 0, path),
        Some(f @ (MeshFormat::Obj | MeshFormat::Gltf | MeshFormat::Glb)) => {
            let inflated = flate2::read::MultiGzDecoder::new(io::BufReader::new(whole));
            f.read_from(Box::new(inflated), 0, path)
        }
        _ => Err(unknown()),
    }
}

/// Up to [`HEAD_BYTES`] from `file` (less only at its end; a pipe gives them in pieces).
fn read_head(file: &mut impl Read, path: &Path) -> Result<Vec<u8>, MeshError> {
    let mut head = Vec::with_capacity(HEAD_BYTES);
    file.take(HEAD_BYTES as u64)
        .read_to_end(&mut head)
        .map_err(|e| MeshError::new(path, None, format!("cannot read: {e}"), "check the path"))?;
    Ok(head)
}

/// Whether `head` reads as OBJ text: UTF-8 (cut anywhere at its end), no control bytes but
/// tabs and line ends, and a first line (past blanks and `#` comments) that starts with an
/// OBJ keyword.
fn looks_like_obj(head: &[u8]) -> bool {
    let text = match std::str::from_utf8(head) {
        Ok(t) => t,
        Err(e) if e.error_len().is_none() => {
            std::str::from_utf8(&head[..e.valid_up_to()]).unwrap_or_default()
        }
        Err(_) => return false,
    };
    if text
        .bytes()
        .any(|b| b.is_ascii_control() && !b"\t\r\n\x0c".contains(&b))
    {
        return false;
    }
    const KEYWORDS: [&str; 12] = [
        "v", "vt", "vn", "vp", "f", "o", "g", "s", "l", "p", "mtllib", "usemtl",
    ];
    text.lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'))
        .and_then(|l| l.split_whitespace().next())
        .is_some_and(|w| KEYWORDS.contains(&w))
}

/// What `-o` accepts for meshes, for messages: `.obj (text), .ply (…), …`.
pub fn output_choices() -> String {
    let each: Vec<String> = MeshFormat::ALL
        .iter()
        .map(|f| format!("{} ({})", f.extension(), f.written_as()))
        .collect();
    each.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_from_extensions() {
        let at = |p: &str| MeshFormat::from_path(Path::new(p)).unwrap();
        assert_eq!(at("a/B.OBJ"), MeshFormat::Obj);
        assert_eq!(at("x.ply"), MeshFormat::Ply);
        assert_eq!(at("x.Ply.GZ"), MeshFormat::PlyGz);
        for bad in ["x.stl", "x.gz", "x", "x.obj.gz"] {
            let e = MeshFormat::from_path(Path::new(bad)).unwrap_err();
            assert!(e.fix.contains(".ply.gz"), "{bad}: {e}");
            assert!(MeshFormat::for_input(Path::new(bad)).is_err(), "{bad}");
        }
    }

    #[test]
    fn unknown_format_messages_list_every_format() {
        let e = MeshFormat::for_input(Path::new("m.stl")).unwrap_err();
        assert_eq!(e.message, "unknown mesh format");
        assert_eq!(
            e.fix,
            "give a file ending in .obj, .ply, .ply.gz, .gltf or .glb"
        );
        let e = MeshFormat::from_path(Path::new("m.stl")).unwrap_err();
        assert_eq!(e.message, "unknown mesh output format");
        assert_eq!(
            e.fix,
            "name the output with one of .obj (text), .ply (binary little-endian), .ply.gz \
             (gzip'd PLY), .gltf (glTF 2.0 JSON), .glb (binary glTF 2.0)"
        );
    }

    #[test]
    fn formats_from_first_bytes() {
        let s = |b: &[u8]| MeshFormat::sniff(b);
        assert_eq!(s(b"ply\nformat ascii 1.0\n"), Some(MeshFormat::Ply));
        assert_eq!(s(b"glTF\x02\0\0\0"), Some(MeshFormat::Glb));
        assert_eq!(s(&[0x1f, 0x8b, 8, 0]), Some(MeshFormat::PlyGz));
        assert_eq!(
            s(b" {\"asset\": {\"version\": \"2.0\"}}"),
            Some(MeshFormat::Gltf)
        );
        assert_eq!(
            s(b"# a comment\n\nv 0 0 0\nv 1 0 0\nf 1 2"),
            Some(MeshFormat::Obj)
        );
        assert_eq!(s(b"mtllib m.mtl\nv 0 0 0\n"), Some(MeshFormat::Obj));
        for bad in [
            &b"\0\0\0\0"[..],
            b"",
            b"solid stl\n",
            b"{\"not\": 1}",
            b"plywood\n",
            b"v 0 0 0\x01\n",
        ] {
            assert_eq!(s(bad), None, "{:?}", String::from_utf8_lossy(bad));
        }
        // A head cut inside a UTF-8 character is still text.
        assert_eq!(
            s("v 0 0 0 # é".as_bytes().split_last().unwrap().1),
            Some(MeshFormat::Obj)
        );
    }
}
