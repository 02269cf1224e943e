//! glTF 2.0 (`.gltf` with its `.bin` and images or data URIs, and `.glb`), read with the
//! `gltf` crate's parser and schema validation, the buffers and accessors then loaded here with
//! every size checked first (issue 21).
//!
//! - [`container`]: GLB/JSON, `extensionsRequired` (refused by name with the fix), buffers and
//!   URIs (nothing outside the file's folder);
//! - [`accessor`]: accessors (any component type, normalized, sparse), bounds before allocation;
//! - [`geometry`]: primitives → one welded [`Mesh`] per scene (weld across a mesh's primitives,
//!   never across meshes; node transforms applied);
//! - [`material`]: the core metal/roughness factors and the textures the welded mesh keeps;
//! - [`primitives`]: each primitive unwelded with its own normals, tangents ([`mikk`]), UV sets
//!   and colours, for the renderer's glTF scenes (src/engine/gltf_scene.rs).
//!
//! What may import it: `mesh::format` (the reader behind `.gltf`/`.glb`), the renderer's glTF
//! materials and images, the engine's glTF scenes and the command line.

pub mod accessor;
pub mod container;
pub mod geometry;
pub mod material;
pub mod mikk;
pub mod primitives;
pub mod writer;

use std::path::Path;

use super::{Mesh, MeshError};

pub use container::{parse, read_file, GltfFile};
pub use geometry::{Geometry, Instance};

/// True for the extensions this module reads (`.gltf`, `.glb`, any case).
pub fn is_gltf_path(path: &Path) -> bool {
    let name = path.to_string_lossy().to_lowercase();
    name.ends_with(".gltf") || name.ends_with(".glb")
}

/// Loads the scene of a `.gltf`/`.glb` as one welded [`Mesh`] (world space).
pub fn load(path: &Path) -> Result<Mesh, MeshError> {
    let bytes = read_file(path)?;
    from_bytes(&bytes, path)
}

/// Parses a glTF already in memory; `path` names it and resolves relative URIs.
pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Mesh, MeshError> {
    Ok(read_geometry(bytes, path)?.mesh)
}

/// The welded mesh and the map from the file's vertices onto it (the writer's input).
pub fn read_geometry(bytes: &[u8], path: &Path) -> Result<Geometry, MeshError> {
    let file = parse(bytes, path)?;
    let mut g = geometry::build(&file)?;
    if !g.skipped.is_empty() {
        log::info!(
            "{}: skipped {} primitive(s) that are points or lines: {}",
            path.display(),
            g.skipped.len(),
            g.skipped.join(", ")
        );
    }
    let skipped_ext: Vec<&str> = file
        .document
        .extensions_used()
        .filter(|e| !file.document.extensions_required().any(|r| r == *e))
        .collect();
    if !skipped_ext.is_empty() {
        log::info!(
            "{}: optional extensions not read: {}",
            path.display(),
            skipped_ext.join(", ")
        );
    }
    g.mesh.material = material::first_material(&file, &g)?;
    Ok(g)
}
