//! The OBJ's material library (`mtllib`): read with `tobj::load_mtl_buf` after a size cap,
//! the `usemtl` material (or the first) as a [`MtlMaterial`]; a broken library is a warning.

use std::fs::File;
use std::io::Read;
use std::path::Path;

use super::MAX_LINE_BYTES;
use crate::mesh::MtlMaterial;

/// The material a mesh uses: the `usemtl` one, else the MTL's first. A broken MTL is a
/// warning, not an error: the mesh still loads with default material constants.
pub(super) fn load_material(lib: &Path, usemtl: Option<&str>) -> Option<MtlMaterial> {
    let materials = match read_mtl(lib) {
        Ok(m) => m,
        Err(e) => {
            log::warn!(
                "{}: material library not loaded ({e}); using default material",
                lib.display()
            );
            return None;
        }
    };
    let m = usemtl
        .and_then(|name| materials.iter().find(|m| m.name == name))
        .or(materials.first())?;
    let dir = lib.parent().unwrap_or(Path::new("."));
    let tex = |t: &Option<String>| t.as_ref().map(|t| dir.join(t.trim()));
    let param = |k: &str| m.unknown_param.get(k).map(|s| s.trim().to_string());
    Some(MtlMaterial {
        name: m.name.clone(),
        diffuse: m.diffuse,
        diffuse_texture: tex(&m.diffuse_texture),
        normal_texture: tex(&m.normal_texture).or_else(|| param("map_Bump").map(|t| dir.join(t))),
        roughness: param("Pr").and_then(|s| s.parse().ok()),
        roughness_texture: param("map_Pr").map(|t| dir.join(t)),
        metallic: param("Pm").and_then(|s| s.parse().ok()),
        metallic_texture: param("map_Pm").map(|t| dir.join(t)),
    })
}

/// Reads a material library, capped at [`MAX_LINE_BYTES`] in all (so at most that per line,
/// as OBJ lines are): `mtllib /dev/zero` or a runaway file is refused, not buffered.
fn read_mtl(lib: &Path) -> Result<Vec<tobj::Material>, MtlError> {
    let file = File::open(lib)?;
    let mut bytes = Vec::new();
    file.take(MAX_LINE_BYTES + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > MAX_LINE_BYTES {
        return Err(MtlError::TooLong {
            limit_mib: MAX_LINE_BYTES >> 20,
        });
    }
    Ok(tobj::load_mtl_buf(&mut &bytes[..])?.0)
}

/// Why a material library was not loaded (a warning: the mesh loads without it).
#[derive(Debug, thiserror::Error)]
enum MtlError {
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error("it is longer than {limit_mib} MiB, which no material library needs")]
    TooLong { limit_mib: u64 },
    #[error("{0}")]
    Parse(#[from] tobj::LoadError),
}
