//! OpenCL: device choice, program build, and the smoothing + normals chain (`kernels/*.cl`).

pub mod device;
pub mod smoother;
pub mod spectral;
pub mod user;
pub mod variants;

pub use device::{DeviceChoice, DeviceInfoSummary};
pub use smoother::{median, percentile, Precision, Smoother, Timings};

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
    /// A request the chain cannot do as asked (e.g. float64 on the GL buffers); says what to do.
    #[error("{0}")]
    Unsupported(String),
    #[error("OpenCL call failed: {0}")]
    Cl(#[from] ocl::core::Error),
}
