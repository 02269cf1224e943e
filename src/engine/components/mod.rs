//! The engine's components: Camera (§5.2), MeshRenderer (§5.3), Light, OrbitController,
//! MeshSmoothing (§5.6), MeshSource, UserCompute (user kernels on a mesh) and VertexAo
//! (per-vertex ambient occlusion traced on the smoothing's buffers).
//!
//! Each is a [`super::Component`] on an actor; the scene, the scene loader, the viewer, the
//! benchmarks and the command line attach and query them. They may import anything below
//! the engine (renderer, interop, compute, meshes).

pub mod camera;
pub mod light;
pub mod mesh_renderer;
pub mod mesh_smoothing;
pub mod mesh_source;
pub mod orbit;
pub mod user_compute;
pub mod vertex_ao;

pub use camera::Camera;
pub use light::Light;
pub use mesh_renderer::MeshRenderer;
pub use mesh_smoothing::{ClientFrame, FrameTimings, MeshSmoothing, SmoothingSettings};
pub use mesh_source::MeshSource;
pub use orbit::OrbitController;
pub use user_compute::{ComputeRequest, ReloadError, Reloaded, UserCompute};
pub use vertex_ao::VertexAo;
