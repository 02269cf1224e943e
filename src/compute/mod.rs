//! OpenCL: device choice, program build, and the smoothing + normals chain (`kernels/*.cl`).
//!
//! * [`context`]: a context and a profiling queue ([`ClContext`]).
//! * [`program`]: the one program-build helper (sources, generated `-D` constants, the log).
//! * [`buffers`]: uploads and read-backs through bytemuck.
//! * [`profile`]: CL events by stage, turned into [`Timings`].
//! * [`chain`]: the device chain ([`Chain`]) with its layout as a strategy; the seam other
//!   clients (user kernels) build on is documented there.
//! * [`spectral`]: k_max by power iteration on the device.
//! * [`warmup`]: the device, its context and the chain's program made on a start-up thread.

pub mod buffers;
pub mod chain;
pub mod context;
pub mod device;
pub mod error;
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
