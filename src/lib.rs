//! pbrcl: Taubin mesh smoothing and normal recomputation in OpenCL, shown live on a
//! physically based OpenGL renderer — a port of a 2018 thesis engine.
//!
//! The data path runs one way (see `README.md`):
//! mesh file → [`mesh::Mesh`] (welded) → [`mesh::Topology`] (CSR) → [`compute`] (CL kernels)
//! → interop (the GL vertex buffers) → render (PBR) → a frame.

pub mod bench;
pub mod chart;
pub mod compute;
pub mod engine;
pub mod exit;
pub mod input;
pub mod interop;
pub mod mesh;
pub mod output;
pub mod params;
pub mod platform;
pub mod progress;
pub mod render;
pub mod smoothing;
pub mod stability;
pub mod viewer;
