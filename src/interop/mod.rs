//! CL ↔ GL interop (thesis §5.6): the OpenCL chain writes the very buffers OpenGL draws.
//!
//! Four backends sit behind one trait, [`Interop`] (docs/ARCHITECTURE.md shows where it sits):
//! * [`InteropKind::GlSharing`] — the thesis' path: `cl_khr_gl_sharing`, `clCreateFromGLBuffer`
//!   on the VBOs, `clEnqueueAcquire/ReleaseGLObjects` ([`gl_sharing`]).
//! * [`InteropKind::ExternalMemory`] — Vulkan-exported memory imported by GL and CL
//!   (`external_memory`, written by another engineer against this trait).
//! * [`InteropKind::Mapped`] — persistently mapped GL buffers wrapped by
//!   `CL_MEM_USE_HOST_PTR` on a CPU CL device: zero-copy on PoCL + llvmpipe ([`mapped`]).
//! * [`InteropKind::HostCopy`] — plain CL buffers, read back into the GL VBOs on release
//!   ([`host_copy`]); works everywhere (PoCL + llvmpipe in CI).
//!
//! # The contract every backend keeps
//! * A backend owns its CL context and in-order profiling queue ([`Interop::cl`]): gl-sharing
//!   needs a context made with GL properties, external-memory one on the GL device's UUID.
//!   The smoothing chain is enqueued on that queue.
//! * [`Interop::cl_positions`] and [`Interop::cl_normals`] are `vec4` float32 buffers of
//!   [`VertexBuffers::vertex_count`] render vertices, in [`GpuMesh`]'s layout: the first
//!   `welded_count` are the welded positions (relative to the mesh centre), UV-seam copies
//!   after. They ARE the GL VBOs (shared backends) or stand in for them (host-copy).
//! * Each frame: [`Interop::acquire`] → the chain, waiting on the returned event →
//!   [`Interop::release`] with the chain's last event. Between the two, CL owns the buffers
//!   and GL must not touch them; once `release` returns, GL commands issued afterwards see
//!   every CL write (the backend did whatever sync it needs: `clFinish`, an event wait, a
//!   copy). Outside the bracket CL must not touch them. Callers keep it through
//!   [`SharedChain::frame`] ([`frame`]): the chain is enqueued on only inside a [`Frame`].
//! * `release` may replace nothing in GL state other than the bound `ARRAY_BUFFER`, which it
//!   leaves unbound.
//! * [`Interop::destroy`] frees GL objects the backend created (external-memory's imported
//!   buffers); the CL objects drop with the backend.
//!
//! What may import it: the engine (MeshSmoothing and UserCompute own a backend), the
//! benchmarks, the viewer and the command line. It imports compute (the CL context), the
//! renderer's vertex buffers, the platform's GL context and meshes.

pub mod backend;
pub mod external_memory;
pub mod frame;
pub mod gl_sharing;
pub mod host_copy;
pub mod mapped;
pub mod vulkan;

use std::fmt;

use ocl::core::Event;

use crate::compute::{ClContext, ComputeError, DeviceChoice};
use crate::platform::GlContext;
use crate::render::core::gpu_mesh::{GpuMesh, VertexBuffers};

pub use backend::{Backend, BackendCore};
pub use frame::{BracketTimes, Frame, SharedChain};
pub use gl_sharing::GlSharing;
pub use host_copy::HostCopy;

/// The backend in use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum InteropKind {
    GlSharing,
    ExternalMemory,
    Mapped,
    HostCopy,
}

impl InteropKind {
    /// The order `auto` tries them in: zero-copy first (the GPU ones, then mapped, which
    /// refuses GPU CL devices), host-copy last.
    pub const AUTO_ORDER: [InteropKind; 4] = [
        InteropKind::GlSharing,
        InteropKind::ExternalMemory,
        InteropKind::Mapped,
        InteropKind::HostCopy,
    ];

    /// Whether CL writes the GL buffers themselves (no copy through the host).
    pub fn is_zero_copy(self) -> bool {
        !matches!(self, InteropKind::HostCopy)
    }
}

impl fmt::Display for InteropKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            InteropKind::GlSharing => "gl-sharing",
            InteropKind::ExternalMemory => "external-memory",
            InteropKind::Mapped => "mapped",
            InteropKind::HostCopy => "host-copy",
        })
    }
}

/// What `--interop` asks for.
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum InteropChoice {
    /// gl-sharing, then external-memory, then mapped, then host-copy: the first that works.
    #[default]
    Auto,
    /// `cl_khr_gl_sharing` (the thesis' path).
    GlSharing,
    /// Vulkan-exported memory imported by GL and CL.
    ExternalMemory,
    /// Persistently mapped GL buffers used in place by a CPU OpenCL device (PoCL).
    Mapped,
    /// Plain CL buffers copied into the GL buffers through the host.
    HostCopy,
}

impl InteropChoice {
    /// The backends this choice may use, in the order they are tried.
    pub fn candidates(self) -> &'static [InteropKind] {
        match self {
            InteropChoice::Auto => &InteropKind::AUTO_ORDER,
            InteropChoice::GlSharing => &[InteropKind::GlSharing],
            InteropChoice::ExternalMemory => &[InteropKind::ExternalMemory],
            InteropChoice::Mapped => &[InteropKind::Mapped],
            InteropChoice::HostCopy => &[InteropKind::HostCopy],
        }
    }
}

impl fmt::Display for InteropChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InteropChoice::Auto => f.write_str("auto"),
            InteropChoice::GlSharing => InteropKind::GlSharing.fmt(f),
            InteropChoice::ExternalMemory => InteropKind::ExternalMemory.fmt(f),
            InteropChoice::Mapped => InteropKind::Mapped.fmt(f),
            InteropChoice::HostCopy => InteropKind::HostCopy.fmt(f),
        }
    }
}

/// A hand-over of the buffers between GL and CL: the CL command's event (complete, for
/// profiling), `None` where the backend has no such command.
pub type HandOver = Result<Option<Event>, InteropError>;

/// What can go wrong in the interop layer.
#[derive(Debug, thiserror::Error)]
pub enum InteropError {
    /// This backend cannot work here; `reason` says why (a missing extension, a refusing
    /// driver). `auto` moves on to the next one; an explicit `--interop` reports it.
    #[error("the {kind} interop backend is not available: {reason}")]
    Unavailable { kind: InteropKind, reason: String },
    /// Every candidate refused (only when `auto` could not even use host-copy).
    #[error("no interop backend works here:\n  {}", .0.join("\n  "))]
    NoneAvailable(Vec<String>),
    #[error("OpenCL: {0}")]
    Compute(#[from] ComputeError),
    #[error("OpenCL call failed: {0}")]
    Cl(#[from] ocl::core::Error),
    #[error("OpenGL: {0}")]
    Gl(String),
    /// A caller broke the contract (wrong sizes, acquire twice): a bug, reported, not a panic.
    #[error("interop misuse: {0}")]
    Misuse(String),
}

impl InteropError {
    /// `reason`: a backend's typed refusal (or text), kept as its message.
    pub fn unavailable(kind: InteropKind, reason: impl ToString) -> InteropError {
        InteropError::Unavailable {
            kind,
            reason: reason.to_string(),
        }
    }
}

/// Why one backend would not work here ([`probe`]): its own typed refusal.
#[derive(Debug, thiserror::Error)]
pub enum Refusal {
    #[error(transparent)]
    GlSharing(#[from] gl_sharing::SharingRefusal),
    #[error(transparent)]
    ExternalMemory(#[from] external_memory::ExternalRefusal),
    #[error(transparent)]
    Mapped(#[from] mapped::MappedRefusal),
    #[error(transparent)]
    HostCopy(#[from] NoChainDevice),
}

/// Why there is no CL device to run the chain on (host-copy and mapped pick one themselves).
#[derive(Debug, thiserror::Error)]
pub enum NoChainDevice {
    #[error("no OpenCL device (--device cpu or no ICD): nothing to run the chain on")]
    None,
    #[error(transparent)]
    Compute(#[from] ComputeError),
}

/// The CL device `choice` picks for a backend that runs the chain on its own context.
fn pick_chain_device(
    choice: DeviceChoice,
) -> Result<crate::compute::DeviceInfoSummary, NoChainDevice> {
    crate::compute::device::choose(choice)?.ok_or(NoChainDevice::None)
}

/// One CL↔GL interop backend: CL memory objects for a mesh's position and normal VBOs,
/// and the acquire/release bracket around each frame's chain. See the module docs.
pub trait Interop {
    /// Which backend this is.
    fn kind(&self) -> InteropKind;
    /// The CL context and queue the chain must run on.
    fn cl(&self) -> &ClContext;
    /// The GL side: VBO names and sizes (external-memory's are the imported buffers).
    fn buffers(&self) -> VertexBuffers;
    /// `vec4` f32 positions of all render vertices (welded first), relative to the centre.
    fn cl_positions(&self) -> &ocl::core::Mem;
    /// `vec4` f32 unit normals of all render vertices (w = 0, or a user field, or vertex AO's
    /// occlusion: `compute::ao`).
    fn cl_normals(&self) -> &ocl::core::Mem;
    /// Hands the buffers to CL. The chain's first command must wait on the returned event
    /// (`None`: nothing to wait for).
    fn acquire(&mut self, gl: &glow::Context) -> HandOver;
    /// Hands the buffers back to GL once `after` (the chain's last command) completes; on
    /// return GL sees every CL write. Returns the release command's event, complete, for
    /// profiling (`None` when the backend has no such CL command).
    fn release(&mut self, gl: &glow::Context, after: Option<&Event>) -> HandOver;
    /// Frees GL objects the backend created; default: none.
    fn destroy(&mut self, _gl: &glow::Context) {}
}

/// Creates the backend `choice` asks for on `mesh`'s position and normal VBOs, using the CL
/// device `device` picks (gl-sharing asks GL which device instead). Returns the backend and,
/// for `auto`, why each one before it was refused (also logged). External-memory may replace
/// the mesh's VBOs ([`GpuMesh::set_vertex_buffers`]), hence `&mut`.
pub fn create(
    choice: InteropChoice,
    gl_ctx: &dyn GlContext,
    device: DeviceChoice,
    mesh: &mut GpuMesh,
) -> Result<(Box<dyn Interop>, Vec<String>), InteropError> {
    let mut refused = Vec::new();
    for &kind in choice.candidates() {
        match create_kind(kind, gl_ctx, device, mesh) {
            Ok(backend) => {
                log::info!(
                    "interop: using {kind}{}",
                    if refused.is_empty() {
                        String::new()
                    } else {
                        format!(" ({})", refused.join("; "))
                    }
                );
                return Ok((backend, refused));
            }
            // An explicit request reports its own refusal as it is.
            Err(e) if choice != InteropChoice::Auto => return Err(e),
            Err(e) => {
                let why = match e {
                    InteropError::Unavailable { kind, reason } => format!("{kind}: {reason}"),
                    other => format!("{kind}: {other}"),
                };
                log::info!("interop: {why}");
                refused.push(why);
            }
        }
    }
    Err(InteropError::NoneAvailable(refused))
}

/// Creates one backend.
pub fn create_kind(
    kind: InteropKind,
    gl_ctx: &dyn GlContext,
    device: DeviceChoice,
    mesh: &mut GpuMesh,
) -> Result<Box<dyn Interop>, InteropError> {
    Ok(match kind {
        InteropKind::GlSharing => Box::new(GlSharing::new(gl_ctx, device, mesh.vertex_buffers())?),
        InteropKind::ExternalMemory => try_external_memory(gl_ctx, device, mesh)?,
        InteropKind::Mapped => Box::new(mapped::attach(gl_ctx, device, mesh)?),
        InteropKind::HostCopy => Box::new(HostCopy::new(gl_ctx, device, mesh.vertex_buffers())?),
    })
}

/// Whether each backend would work with this GL context, without creating buffers:
/// `Ok(device label)` or `Err(reason)`, for `pbrcl info`.
pub fn probe(
    gl_ctx: &dyn GlContext,
    device: DeviceChoice,
) -> Vec<(InteropKind, Result<String, Refusal>)> {
    InteropKind::AUTO_ORDER
        .iter()
        .map(|&kind| {
            let r = match kind {
                InteropKind::GlSharing => gl_sharing::probe(gl_ctx, device).map_err(Refusal::from),
                InteropKind::ExternalMemory => {
                    external_memory::probe(gl_ctx, device).map_err(Refusal::from)
                }
                InteropKind::Mapped => mapped::probe(gl_ctx, device).map_err(Refusal::from),
                InteropKind::HostCopy => host_copy::probe(device).map_err(Refusal::from),
            };
            (kind, r)
        })
        .collect()
}

fn try_external_memory(
    gl_ctx: &dyn GlContext,
    device: DeviceChoice,
    mesh: &mut GpuMesh,
) -> Result<Box<dyn Interop>, InteropError> {
    Ok(Box::new(external_memory::attach(gl_ctx, device, mesh)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_match_the_cli() {
        for (kind, choice) in [
            (InteropKind::GlSharing, InteropChoice::GlSharing),
            (InteropKind::ExternalMemory, InteropChoice::ExternalMemory),
            (InteropKind::Mapped, InteropChoice::Mapped),
            (InteropKind::HostCopy, InteropChoice::HostCopy),
        ] {
            assert_eq!(choice.to_string(), kind.to_string());
            assert_eq!(choice.candidates(), &[kind]);
        }
        assert_eq!(
            InteropChoice::Auto.candidates(),
            &[
                InteropKind::GlSharing,
                InteropKind::ExternalMemory,
                InteropKind::Mapped,
                InteropKind::HostCopy
            ]
        );
        assert!(!InteropKind::HostCopy.is_zero_copy());
        assert!(InteropKind::Mapped.is_zero_copy());
        assert!(InteropKind::GlSharing.is_zero_copy());
    }
}
