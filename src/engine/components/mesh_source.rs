//! Where an actor's mesh came from (the scene's `mesh.path` and the folder it is relative
//! to): the GPU keeps only welded, centred float32 vertices, so writing the shown mesh back
//! (`--save-mesh`) reads the file's faces and vertex properties from here again.

use std::path::PathBuf;

use super::super::component::Component;

/// The scene's `mesh.path` as written (a built-in name or a file) and the scene's folder.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MeshSource {
    pub path: String,
    pub base: PathBuf,
}

impl MeshSource {
    /// The mesh as the scene loaded it ([`crate::engine::scene_file::read_mesh`]).
    pub fn read(&self) -> anyhow::Result<crate::mesh::Mesh> {
        crate::engine::scene_file::read_mesh(&self.path, &self.base)
    }
}

impl Component for MeshSource {}
