//! The renderer (thesis chapter 4 and §5.2–5.3): thin glow wrappers and the PBR pass.
//!
//! Every frame goes through [`pbr::PbrPass::render`] into a caller-given
//! [`target::RenderTarget`] (a window's default framebuffer or an offscreen FBO), so the
//! viewer, `pbrcl render` and the golden-image tests share one code path.

pub mod brdf;
pub mod camera;
pub mod glsl;
pub mod gpu_mesh;
pub mod ibl;
pub mod material;
pub mod pbr;
pub mod post;
pub mod shader;
pub mod target;
pub mod texture;
pub mod tonemap;

pub use camera::Projection;
pub use gpu_mesh::{GpuMesh, VertexBuffers};
pub use ibl::{Environment, EnvironmentSettings, EquirectImage};
pub use material::Material;
pub use pbr::{
    DrawItem, FrameLights, FrameOptions, LightKind, PbrPass, PointOfView, RenderSettings,
};
pub use post::PostSettings;
pub use shader::{Shader, ShaderError};
pub use target::{ColorFormat, Framebuffer, RenderTarget};
pub use texture::{ColorSpace, Texture, TextureError};

/// A GL call sequence failed in a way the driver reported (out of memory, incomplete FBO).
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(transparent)]
    Shader(#[from] ShaderError),
    #[error(transparent)]
    Texture(#[from] TextureError),
    #[error("GL: {0}")]
    Gl(String),
}
