//! The renderer (thesis chapter 4 and §5.2–5.3). Every frame goes through
//! [`passes::pbr::PbrPass::render`] into a caller-given [`RenderTarget`] (a window's default
//! framebuffer or an offscreen FBO), so the viewer, `pbrcl render` and the golden-image tests
//! share one code path.
//!
//! Three folders, each importing only those before it (three-d's `core` and `renderer`):
//!
//! - [`core`]: thin glow wrappers (programs from `glsl/`, textures, targets, `GpuMesh`);
//! - [`material`]: what a surface is made of (the thesis' material and glTF's), as uniforms;
//! - [`passes`]: the PBR pass and the passes it runs (IBL, shadows, post, alpha order).
//!
//! The files at this level are shared by all three and import none of them: the constants
//! the shaders get as `#define`s ([`defines`]), the camera's matrices, the Rust mirrors of the
//! GLSL's BRDF and tone curve (for tests), and the field legend. Nothing in `render` imports
//! the engine, the platform or the front ends.
//!
//! Unsafe GL: glow's calls are `unsafe` because the driver trusts its caller. Every call here
//! relies on the same two facts, which the public API keeps: the `glow::Context` passed in is
//! current on this thread (the platform module makes it so and never shares it across
//! threads), and every object name belongs to that context (each type creates its own and
//! deletes only those). GL ignores deleting a name twice and reports, rather than faults on, a
//! wrong enum. The `SAFETY` notes say what a block needs beyond that: sizes of the memory a
//! call reads or writes, and the objects that must be bound.

pub mod brdf;
pub mod camera;
pub mod core;
pub mod defines;
pub mod legend;
pub mod material;
pub mod passes;
pub mod tonemap;

pub use self::core::{ColorFormat, Framebuffer, RenderTarget};
pub use self::core::{ColorSpace, Texture, TextureError};
pub use self::core::{GpuMesh, VertexBuffers};
pub use self::core::{Shader, ShaderError};
pub use camera::Projection;
pub use material::Material;
pub use passes::ibl::{Environment, EnvironmentSettings, EquirectImage};
pub use passes::pbr::{DiffuseModel, MetallicBlend};
pub use passes::pbr::{
    DrawItem, FrameLights, FrameOptions, LightKind, PbrPass, PointOfView, RenderSettings,
};
pub use passes::post::PostSettings;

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
    Target(self::core::target::TargetError),
}
