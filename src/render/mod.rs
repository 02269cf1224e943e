//! The renderer (thesis chapter 4 and §5.2–5.3): thin glow wrappers and the PBR pass.
//!
//! Every frame goes through [`pbr::PbrPass::render`] into a caller-given
//! [`target::RenderTarget`] (a window's default framebuffer or an offscreen FBO), so the
//! viewer, `pbrcl render` and the golden-image tests share one code path.
//!
//! Unsafe GL: glow's calls are `unsafe` because the driver trusts its caller. Every call here
//! relies on the same two facts, which the public API keeps: the `glow::Context` passed in is
//! current on this thread (the platform module makes it so and never shares it across
//! threads), and every object name belongs to that context (each type creates its own and
//! deletes only those). GL ignores deleting a name twice and reports, rather than faults on, a
//! wrong enum. The `SAFETY` notes say what a block needs beyond that: sizes of the memory a
//! call reads or writes, and the objects that must be bound.

pub mod alpha_order;
pub mod brdf;
pub mod camera;
pub mod defines;
pub mod draw_order;
pub mod glsl;
pub mod gltf_images;
pub mod gltf_material;
pub mod gpu_extra;
pub mod gpu_mesh;
pub mod ibl;
pub mod legend;
pub mod material;
pub mod pbr;
pub mod post;
pub mod shader;
pub mod shadow;
pub mod surface;
pub mod target;
pub mod texture;
pub mod tonemap;

pub use camera::Projection;
pub use gpu_mesh::{GpuMesh, VertexBuffers};
pub use ibl::{Environment, EnvironmentSettings, EquirectImage};
pub use material::Material;
pub use pbr::{DiffuseModel, MetallicBlend};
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
    /// A framebuffer the driver would not complete (not a `source`: the message is all of it).
    #[error("GL: {0}")]
    Target(target::TargetError),
}
