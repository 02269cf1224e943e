//! Mesh formats behind one seam: the one place that maps a file name to a reader and a
//! writer, and that says which names are accepted when none matches.
//!
//! Each format's reader and writer live in its own module (`obj`, `ply/`, `gltf/`); everything
//! else (`Mesh::load`, `write`, the output claim in `crate::output`, the CLI) reaches them
//! only through [`MeshFormat`]. Adding a format (say `mesh/gltf/` with `load(path)` and
//! `save(w, mesh, positions, normals, header)`) adds, outside its own folder, exactly:
//!
//! - `mesh/mod.rs`: `pub mod gltf;`
//! - here: a variant (`Gltf`), its entry in [`MeshFormat::ALL`], one arm in each of
//!   [`MeshFormat::extension`], [`MeshFormat::written_as`], [`MeshFormat::load`] and
//!   [`MeshFormat::save`].
//!
//! The "unknown mesh format" errors, for inputs and outputs, list [`MeshFormat::ALL`], so
//! they name the new format with no further change.

use std::io::{self, Write};
use std::path::Path;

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
        Self::named_by(path).ok_or_else(|| {
            let exts: Vec<&str> = Self::ALL.iter().map(|f| f.extension()).collect();
            let (last, rest) = exts.split_last().expect("formats exist");
            MeshError::new(
                path,
                None,
                "unknown mesh format",
                format!("give a file ending in {} or {last}", rest.join(", ")),
            )
        })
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

    /// Reads `path` (a `.ply.gz` is inflated on the fly).
    pub fn load(self, path: &Path) -> Result<Mesh, MeshError> {
        match self {
            MeshFormat::Obj => obj::load(path),
            MeshFormat::Ply | MeshFormat::PlyGz => ply::load(path),
            MeshFormat::Gltf | MeshFormat::Glb => gltf::load(path),
        }
    }

    /// Writes `mesh`'s faces (and UVs, and what else the format keeps) with `positions` and
    /// `normals`; `header` becomes comment lines.
    pub fn save(
        self,
        w: &mut dyn Write,
        mesh: &Mesh,
        positions: &[[f64; 3]],
        normals: &[[f64; 3]],
        header: &str,
    ) -> io::Result<()> {
        match self {
            MeshFormat::Obj => write::write_obj(w, mesh, positions, normals, header),
            MeshFormat::Ply => ply::save(w, mesh, positions, normals, header, false),
            MeshFormat::PlyGz => ply::save(w, mesh, positions, normals, header, true),
            MeshFormat::Gltf => gltf::writer::write(w, false, mesh, positions, normals),
            MeshFormat::Glb => gltf::writer::write(w, true, mesh, positions, normals),
        }
    }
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
}
