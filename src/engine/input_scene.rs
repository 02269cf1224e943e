//! The scene a command draws for its input path: one rule for `pbrcl render` and `pbrcl view`
//! (issue 21 item 1), so the window shows what a headless render shows. A `.toml` is a scene
//! file; a glTF file is drawn as its own scene (its meshes, materials, `NORMAL`s, lights and
//! cameras) unless the mesh is smoothed or runs kernels, which need the welded mesh (one Taubin
//! chain a glTF mesh, seams never tear); any other mesh replaces the default scene's bunny.

use std::path::Path;

use super::{gltf_scene, scene_file, Scene};

/// How an input is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Drawn {
    /// The embedded default scene (no input).
    Default,
    /// A scene file.
    SceneFile,
    /// A glTF file's own scene, its primitives unwelded.
    GltfScene,
    /// One welded mesh in the default scene (OBJ, PLY, or a glTF to be smoothed).
    WeldedMesh,
}

/// What [`scene_for_input`] builds for `input`; `welded` when the mesh will be smoothed or
/// run user kernels.
pub fn drawn(input: Option<&Path>, welded: bool) -> Drawn {
    match input {
        None => Drawn::Default,
        Some(p)
            if p.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("toml")) =>
        {
            Drawn::SceneFile
        }
        Some(p) if crate::mesh::gltf::is_gltf_path(p) && !welded => Drawn::GltfScene,
        Some(_) => Drawn::WeldedMesh,
    }
}

/// The scene of `input` (see [`drawn`]).
pub fn scene_for_input(
    gl: &glow::Context,
    input: Option<&Path>,
    welded: bool,
) -> anyhow::Result<Scene> {
    match (drawn(input, welded), input) {
        (Drawn::SceneFile, Some(p)) => scene_file::load_file(gl, p),
        (Drawn::GltfScene, Some(p)) => gltf_scene::scene_for_file(gl, p),
        (Drawn::WeldedMesh, Some(p)) => scene_file::scene_for_mesh(gl, p),
        _ => scene_file::default_scene(gl),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gltf_is_its_own_scene_unless_welded() {
        let glb = Path::new("a/Helmet.GLB");
        assert_eq!(drawn(Some(glb), false), Drawn::GltfScene);
        assert_eq!(drawn(Some(glb), true), Drawn::WeldedMesh);
        assert_eq!(drawn(Some(Path::new("x.gltf")), false), Drawn::GltfScene);
        assert_eq!(drawn(Some(Path::new("x.ply")), false), Drawn::WeldedMesh);
        assert_eq!(drawn(Some(Path::new("s.toml")), true), Drawn::SceneFile);
        assert_eq!(drawn(None, false), Drawn::Default);
    }
}
