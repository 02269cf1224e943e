//! OpenCL: device choice, program build, and the smoothing + normals chain (`kernels/*.cl`).
//!
//! * [`context`]: a context and a profiling queue ([`ClContext`]).
//! * [`program`]: the one program-build helper (sources, generated `-D` constants, the log).
//! * [`buffers`]: uploads and read-backs through bytemuck ([`guard`]: canaries around them
//!   in a user kernel's trial process).
//! * [`bind`]: every kernel's arguments set by name, from its own argument info.
//! * [`profile`]: CL events by stage, turned into [`Timings`].
//! * [`chain`]: the device chain ([`Chain`]) with its layout as a strategy; the seam other
//!   clients (user kernels) build on is documented there.
//! * [`spectral`]: k_max by power iteration on the device.
//! * [`ao`]: per-vertex ambient occlusion (rays through a BVH refit on the device).
//! * [`warmup`]: the device, its context and the chain's program made on a start-up thread.
//!
//! What may import it: the smoothing run, the engine's components, interop, the benchmarks,
//! the viewer and the command line. It imports meshes, parameters, the stability predictions
//! and the smoothing run's stage times, and no GL (`compute` without GL borrows the
//! renderer's triangle orders only).

pub mod ao;
pub mod bind;
pub mod buffers;
pub mod chain;
pub mod context;
pub mod device;
pub mod error;
pub mod guard;
pub mod profile;
pub mod program;
pub mod spectral;
pub mod user;
pub mod warmup;

pub use crate::params::Precision;
pub use chain::{Chain, ChainConfig, SetupTimes, SharedBuffers, Strategy};
pub use context::{ms_since, ClContext};
pub use device::{DeviceChoice, DeviceInfoSummary};
pub use error::ComputeError;
pub use profile::{median, percentile, Stage, Timings};
