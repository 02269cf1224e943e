//! The passes of a frame, each drawing with the core's programs and targets: the PBR pass
//! ([`pbr`], every frame's entry point, [`pbr::PbrPass::render`]), image-based lighting
//! ([`ibl`]: the prefiltered cube, the DFG table, the skybox), the shadow maps and the ground
//! ([`shadow`]), screen-space ambient occlusion ([`ssao`]), the optional post-processing ([`post`]: bloom, white balance) and the draw
//! order and blend state of glTF's alpha modes ([`alpha_order`]).
//!
//! May import `render::core`, `render::material`, the root's `defines`, `camera`, `tonemap`
//! and `legend`, meshes and values. Nothing in `render::core` or `render::material` imports
//! from here; the engine, the viewer and the command line do.

pub mod alpha_order;
pub mod ibl;
pub mod pbr;
pub mod post;
pub mod shadow;
pub mod ssao;
