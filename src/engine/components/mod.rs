//! The engine's components: Camera (§5.2), MeshRenderer (§5.3), Light, OrbitController.

pub mod camera;
pub mod light;
pub mod mesh_renderer;
pub mod orbit;

pub use camera::Camera;
pub use light::Light;
pub use mesh_renderer::MeshRenderer;
pub use orbit::OrbitController;
