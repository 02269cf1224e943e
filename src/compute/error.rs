//! What can go wrong on the compute side, as data; each message says what to do.

/// What can go wrong on the compute side, each with what to do about it.
#[derive(Debug, thiserror::Error)]
pub enum ComputeError {
    #[error("no OpenCL platform ({0}).\n  fix: install an OpenCL driver: Debian/Ubuntu `apt-get install pocl-opencl-icd ocl-icd-libopencl1` for the CPU, or your GPU vendor's ICD; `clinfo -l` should list it")]
    NoPlatform(String),
    #[error("{0}")]
    NoDevice(String),
    #[error("kernel build failed on {device}:\n{log}\n  fix: this is a bug in kernels/*.cl or the device's compiler; please report it with this log")]
    Build { device: String, log: String },
    /// The CLI adds the fix (a smaller mesh, float32, another device).
    #[error(
        "the mesh needs {needed} bytes of device memory ({what}) but {device} allows {available}"
    )]
    TooLarge {
        device: String,
        what: String,
        needed: u64,
        available: u64,
    },
    /// The CLI adds the fix (float32, or the float64 CPU reference).
    #[error("float64 kernels need cl_khr_fp64, which {0} lacks")]
    NoFp64(String),
    /// The GL buffers hold float32 (a chain on them cannot run float64).
    #[error("the GL vertex buffers hold float32: a chain on them runs in float32 (float64 runs only on plain CL buffers)")]
    SharedNeedsF32,
    /// A chain on shared buffers works in their order, not a reordering of its own.
    #[error("a chain on shared buffers works in their vertex order, not {0:?}: renumber the render vertices first (GpuMesh::renumber_welded) and pass Order::None")]
    SharedNeedsBufferOrder(crate::mesh::reorder::Order),
    /// Shared buffers that do not fit the mesh.
    #[error("shared buffers: {0}")]
    Shared(#[from] SharedError),
    /// Pinned rows are a csr-layout feature (one fan-ordered ring serves both passes).
    #[error("the ring layout cannot pin boundaries (one fan-ordered ring serves the Laplacian and the normals)")]
    RingCannotPin,
    /// A per-vertex smoothing weight that is NaN or outside [0, 1].
    #[error("smooth_weight of vertex {vertex} is {value}, not in [0, 1] (0 pins the vertex, 1 smooths it fully)")]
    SmoothWeight { vertex: usize, value: f32 },
    /// A call the chain's configuration does not allow (which call, and why).
    #[error("{call}: {why}")]
    NotAvailable {
        call: &'static str,
        why: &'static str,
    },
    /// The host's binding of a built-in kernel and its `.cl` signature disagree.
    #[error("kernel {kernel}: {problem} (it declares: {declared})\n  fix: this is a bug: make the host's binding (compute/chain/args.rs and its peers) and kernels/*.cl name the same arguments")]
    Binding {
        kernel: String,
        problem: String,
        declared: String,
    },
    #[error("OpenCL call failed: {0}")]
    Cl(#[from] ocl::core::Error),
}

/// Why shared buffers cannot take a mesh.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SharedError {
    #[error("{render} render vertices for {welded} welded positions")]
    TooFewVertices { render: usize, welded: usize },
    #[error("render vertex {0} is not welded position {0}")]
    NotWeldedFirst(usize),
    #[error("a seam copy names position {seam_source} of {welded}")]
    SeamOutOfRange { seam_source: u32, welded: usize },
    #[error("the {what} buffer has {bytes} bytes, {vertices} vertices need {needed}")]
    BufferTooSmall {
        what: &'static str,
        bytes: usize,
        vertices: usize,
        needed: usize,
    },
}
