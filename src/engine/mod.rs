//! The engine (thesis §5.1): a tree of [`Actor`]s carrying [`Component`]s, run by a [`Scene`].
//!
//! A component's `start` runs once before its first `update`; `update` runs every frame
//! before rendering. The components that make a picture (Camera, MeshRenderer, Light) are
//! read by [`Scene::render`]; others (OrbitController, and MeshSmoothing, which smooths its
//! mesh's GL vertex buffers in place through OpenCL) only act in `update`.
//!
//! Every front end runs frames through [`FrameLoop`] (`frame_loop`): update → compute →
//! render → present, or compute-only without GL.
//!
//! What lives here: actors, components, the scene and its files (`scene_file/`, glTF scenes
//! in `gltf_scene`, a scene's user kernels without GL in `scene_kernels`). It sits above the
//! renderer, interop, compute and meshes and may import them; the viewer, the benchmarks and
//! the command line import it.

pub mod actor;
pub mod component;
pub mod components;
pub mod frame_loop;
pub mod gltf_scene;
pub mod input_scene;
pub mod mesh_export;
pub mod scene;
pub mod scene_file;
pub mod scene_kernels;
pub mod transform;

pub use actor::{Actor, Transform};
pub use component::{Component, UpdateContext};
pub use components::{Camera, Light, MeshRenderer, OrbitController};
pub use frame_loop::{ComputeOnly, FrameInfo, FrameLoop, FrameStages, PhaseTimes};
pub use scene::Scene;
