//! Scenes as data: a small TOML format (actors, transforms, meshes, materials, lights,
//! cameras). Only what a scene names is loaded or allocated; a mesh named twice is loaded once.
//!
//! ```toml
//! [settings]                  # all optional
//! exposure = 1.0
//! background = [0.18, 0.19, 0.21]
//! energy_compensation = false # Filament's multiple-scattering term on every specular lobe
//! metallic_blend = "thesis"   # or "gltf": the diffuse weighted by F(0.04), not F(F0)
//! diffuse = "lambert"         # or "burley" (Disney 2012) for the direct lights
//! shadow_resolution = 2048    # shadow maps' texels a side (lights with shadows = true)
//! ground = "none"             # or "shadow" (a shadow catcher) or "tile", under the scene
//! ao = "none"                 # or "ssao": screen-space AO (GTAO) on the ambient/IBL term
//! ao_distance = 0.25          # its reach, a fraction of the scene bounds' diagonal
//!
//! [environment]              # optional: image-based lighting from an equirectangular HDR
//! path = "studio.hdr"         # relative to the scene; "builtin:uniform" = radiance 1 everywhere
//! intensity = 1.0
//! skybox = true               # draw the map as the background
//! energy_compensation = false # the same as [settings] energy_compensation (give it once)
//!
//! [post]                      # optional, all off by default
//! bloom = false
//! bloom_strength = 0.04
//! white_balance_k = 6504.0    # the light temperature to render neutral
//!
//! [[actor]]
//! name = "camera"
//! position = [0.0, 0.5, 4.0]
//! look_at = [0.0, 0.0, 0.0]   # or rotation_deg = [x, y, z] (applied X, then Y, then Z)
//! camera = { projection = "perspective", fov_deg = 35.0 }
//!
//! [[actor]]
//! name = "bunny"
//! mesh = { path = "embedded:bunny", fit = 2.0 }   # a file (relative to the scene), builtin:icosphere, builtin:plane
//! material = { albedo = [0.8, 0.5, 0.3], roughness = 0.4, normal_map = "maps/n.png" }
//!
//! [[actor]]
//! light = { kind = "directional", color = [1.0, 1.0, 1.0], intensity = 3.0 }
//! rotation_deg = [-45.0, 30.0, 0.0]   # a spot: kind = "spot", inner_deg = 20.0, outer_deg = 30.0
//!                                     # shadows = true: casts shadow maps (directional, spot)
//!                                     # range = 5.0: point and spot lights end there (glTF's window)
//!
//! [[gltf]]                    # a glTF file's default scene as actors (src/engine/gltf_scene.rs)
//! path = "helmet.glb"         # and in a mesh table: mesh = { path = "x.glb", mesh = "name" }
//!
//! [[actor.compute]]           # after a mesh actor: a user kernel run on its buffers every
//! kernel = "curv.cl"          # frame (docs/USER_KERNELS.md); several run in order
//! entry = "mean_curvature"    # optional when the file has one kernel
//! params = { cotangent = 1 }  # the kernel's non-ABI arguments by name
//! normals = false             # recompute vertex normals after it
//! field_range = [0.0, 2.0]    # the colour map's range, or "auto" (each frame's min..max)
//! max_ms = 1000.0             # a slower launch stops the kernel
//! timeout_s = 11.0            # a frame still running then ends the run (10 × max_ms + 1 s)
//! ```
//!
//! Every value is checked by [`setup`] before anything is loaded: NaN and ±inf nowhere;
//! distances within [`MIN_DISTANCE`]…[`MAX_DISTANCE`]; light quantities 0…[`MAX_RADIANCE`];
//! material values and albedo 0…1; `fov_deg` 0.001…179.999; perspective far/near ≤
//! [`MAX_DEPTH_RATIO`]. An error names the table or actor, the field, the value, the allowed
//! range and a fix; a second camera (only the first renders) is a warning.
//!
//! The parts: `schema.rs` is the file as serde reads it (the `*Def` structs, no checks);
//! `validation.rs` checks every value and derives the GL-free [`SceneSetup`] (a user-kernel
//! table through `compute_spec.rs`); `loading.rs` turns a checked scene into actors, uploading
//! meshes, materials and the environment.

use std::path::Path;

use anyhow::{anyhow, Context};

use super::scene::Scene;

mod compute_spec;
mod loading;
mod schema;
#[cfg(test)]
mod tests;
mod validation;

pub use loading::{read_mesh, scene_for_mesh};
pub(crate) use schema::three;
pub use schema::{
    ActorDef, CameraDef, ComputeDef, EnvironmentDef, LightDef, MaterialDef, MeshDef, OrbitDef,
    PostDef, ScaleDef, SceneDef, SettingsDef,
};
pub use validation::{
    setup, ActorSetup, SceneSetup, MAX_DEPTH_RATIO, MAX_DISTANCE, MAX_RADIANCE, MAX_WORLD,
    MIN_DISTANCE,
};

/// The default scene, embedded so `pbrcl render` needs no files.
pub const DEFAULT_SCENE: &str = include_str!("../../../assets/scenes/default.toml");
/// The material chart (metallic × roughness spheres).
pub const MATERIAL_GRID_SCENE: &str = include_str!("../../../assets/scenes/material_grid.toml");

/// Parses scene TOML; `origin` names it in messages.
pub fn parse(text: &str, origin: &str) -> anyhow::Result<SceneDef> {
    // The parser quotes the offending line: a 2.8 MB line is cut, escapes are shown escaped.
    toml::from_str(text).map_err(|e| {
        anyhow!(
            "{origin}: {}",
            crate::params::cut_lines(&e.to_string(), 200)
        )
    })
}

/// Reads and builds a scene file; relative paths inside resolve against its folder.
pub fn load_file(gl: &glow::Context, path: &Path) -> anyhow::Result<Scene> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the scene", path.display()))?;
    let def = parse(&text, &path.display().to_string())?;
    build(gl, &def, path.parent().unwrap_or(Path::new(".")))
        .with_context(|| path.display().to_string())
}

/// The embedded default scene.
pub fn default_scene(gl: &glow::Context) -> anyhow::Result<Scene> {
    build(
        gl,
        &parse(DEFAULT_SCENE, "embedded default scene")?,
        Path::new("."),
    )
}

/// The embedded material grid.
pub fn material_grid(gl: &glow::Context) -> anyhow::Result<Scene> {
    build(
        gl,
        &parse(MATERIAL_GRID_SCENE, "embedded material grid")?,
        Path::new("."),
    )
}

/// Builds a parsed scene; paths resolve against `base`.
pub fn build(gl: &glow::Context, def: &SceneDef, base: &Path) -> anyhow::Result<Scene> {
    loading::Loader::new(gl, base).build(def)
}
