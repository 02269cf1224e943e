//! The renderer's core: thin wrappers over GL objects that know nothing of physically based
//! shading. A [`Shader`] is a linked program built from `glsl/` files ([`glsl`] embeds them and
//! resolves their `#include`s and `#define`s), a [`Texture`] an image on the GPU, a
//! [`RenderTarget`] where a frame goes (a window or an offscreen [`Framebuffer`]), a
//! [`GpuMesh`] a mesh's vertex buffers (the ones the compute side writes), and a [`GlState`]
//! the depth, culling and blending a draw needs, applied in one place.
//!
//! May import `render::defines` (the constants every shader gets), `render::legend` (the field
//! slot a `GpuMesh` carries), [`crate::render::RenderError`], meshes and values. Never
//! `render::passes` or `render::material`: they are built on this, not the other way round.

pub mod draw_order;
pub mod glsl;
pub mod gpu_extra;
pub mod gpu_mesh;
pub mod shader;
pub mod state;
pub mod target;
pub mod texture;

pub use gpu_mesh::{GpuMesh, VertexBuffers};
pub use shader::{Shader, ShaderError};
pub use state::{draw_full_screen, Blend, GlState};
pub use target::{ColorFormat, Framebuffer, RenderTarget};
pub use texture::{ColorSpace, Texture, TextureError};
