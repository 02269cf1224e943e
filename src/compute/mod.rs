//! OpenCL: device choice, program build, and the smoothing + normals chain (`kernels/*.cl`).
//!
//! * [`context`]: a context and a profiling queue ([`ClContext`]).
//! * [`program`]: the one program-build helper (sources, generated `-D` constants, the log).
//! * [`buffers`]: uploads and read-backs through bytemuck.
//! * [`profile`]: CL events by stage, turned into [`Timings`].
//! * [`chain`]: the device chain ([`Chain`]) with its layout as a strategy; the seam other
//!   clients (user kernels) build on is documented there.
//! * [`spectral`]: k_max by power iteration on the device.

#![warn(clippy::undocumented_unsafe_blocks)]

pub mod buffers;
pub mod chain;
pub mod context;
pub mod device;
pub mod profile;
pub mod program;
pub mod spectral;
pub mod user;

pub use chain::{Chain, ChainConfig, SetupTimes, SharedBuffers, Strategy};
pub use context::{ms_since, ClContext};
pub use device::{DeviceChoice, DeviceInfoSummary};
pub use params::Precision;
pub use profile::{median, percentile, Stage, Timings};

use crate::params;

/// What can go wrong on the compute side, each with what to do about it.
#[derive(Debug, thiserror::Error)]
pub enum ComputeError {
    #[error("no OpenCL platform ({0}).\n  fix: install an OpenCL driver: Debian/Ubuntu `apt-get install pocl-opencl-icd ocl-icd-libopencl1` for the CPU, or your GPU vendor's ICD; `clinfo -l` should list it")]
    NoPlatform(String),
    #[error("{0}")]
    NoDevice(String),
    #[error("kernel build failed on {device}:\n{log}\n  fix: this is a bug in kernels/*.cl or the device's compiler; please report it with this log")]
    Build { device: String, log: String },
    #[error("the mesh needs {needed} bytes of device memory ({what}) but {device} allows {available}.\n  fix: use a smaller mesh, --precision f32, or another --device")]
    TooLarge {
        device: String,
        what: String,
        needed: u64,
        available: u64,
    },
    #[error("float64 kernels need cl_khr_fp64, which {0} lacks.\n  fix: use --precision f32, or --device cpu for the float64 reference")]
    NoFp64(String),
    /// The GL buffers hold float32 (a chain on them cannot run float64).
    #[error("the GL vertex buffers hold float32: interop smoothing needs --precision f32 (float64 runs only on plain CL buffers, `pbrcl smooth`)")]
    SharedNeedsF32,
    /// A chain on shared buffers works in their order, not a reordering of its own.
    #[error("a chain on shared buffers works in their vertex order, not {0:?}: renumber the render vertices first (GpuMesh::renumber_welded) and pass Order::None")]
    SharedNeedsBufferOrder(crate::mesh::reorder::Order),
    /// Shared buffers that do not fit the mesh.
    #[error("shared buffers: {0}")]
    Shared(#[from] chain::SharedError),
    /// Pinned rows are a csr-layout feature (one fan-ordered ring serves both passes).
    #[error("the ring layout cannot pin boundaries (one fan-ordered ring serves the Laplacian and the normals)")]
    RingCannotPin,
    /// A call the chain's configuration does not allow (which call, and why).
    #[error("{call}: {why}")]
    NotAvailable {
        call: &'static str,
        why: &'static str,
    },
    #[error("OpenCL call failed: {0}")]
    Cl(#[from] ocl::core::Error),
}
