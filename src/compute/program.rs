//! Building OpenCL programs: one helper (source files + generated `-D` defines + build log)
//! that the smoothing chain, the spectral power iteration and the benchmarks' extra kernels
//! share, and the one table of constants that Rust and `kernels/*.cl` both read.

use std::ffi::CString;

use ocl::core::{self, Kernel, Program};

use super::context::ClContext;
use super::error::ComputeError;
use crate::params::Precision;

/// One `kernels/*.cl` file, embedded at build time.
#[derive(Clone, Copy, Debug)]
pub struct Source {
    pub name: &'static str,
    pub text: &'static str,
}

macro_rules! kernel_source {
    ($file:literal) => {
        Source {
            name: concat!("kernels/", $file),
            text: include_str!(concat!("../../kernels/", $file)),
        }
    };
}

/// `real`/`real4` (float or double) and the `PBRCL_*` constants' users start here.
pub const COMMON: Source = kernel_source!("common.cl");
/// The Laplacian over the 1-ring CSR (eq. 2.1–2.2).
pub const LAPLACIAN: Source = kernel_source!("laplacian.cl");
/// Face normals and the vertex gather over the vertex→face CSR.
pub const NORMALS: Source = kernel_source!("normals.cl");
/// The UV-seam gather after a chain on shared buffers.
pub const SEAMS: Source = kernel_source!("seams.cl");
/// The ring layout: Laplacian over fan-ordered rows and the fused normals pass.
pub const RING: Source = kernel_source!("ring.cl");
/// The power iteration of `compute::spectral`.
pub const SPECTRAL: Source = kernel_source!("spectral.cl");
/// Bench-only layouts (`bench::variants`): the per-vertex face-corner fan.
pub const FAN: Source = kernel_source!("fan.cl");

/// Bit of a ring row start where the vertex's kind begins (`RingLayout`, `kernels/ring.cl`).
pub const RING_KIND_SHIFT: u32 = 30;
/// The row start without the kind bits.
pub const RING_OFFSET_MASK: u32 = (1 << RING_KIND_SHIFT) - 1;
/// A manifold vertex whose faces wrap around it.
pub const KIND_CLOSED: u32 = 0;
/// A boundary vertex: one open fan.
pub const KIND_OPEN: u32 = 1;
/// Non-manifold or degenerate: the plain ring, its faces from the irregular list.
pub const KIND_IRREGULAR: u32 = 2;

/// Constants shared by Rust and OpenCL C, passed to every build as `-D NAME=VALUE`: the
/// kernels never spell these numbers themselves (`kernels/*.cl` only use the names).
pub const DEFINES: [(&str, u32); 8] = [
    (
        "PBRCL_WEIGHT_AREA",
        crate::params::NormalWeighting::Area.code(),
    ),
    (
        "PBRCL_WEIGHT_UNIFORM",
        crate::params::NormalWeighting::Uniform.code(),
    ),
    (
        "PBRCL_WEIGHT_ANGLE",
        crate::params::NormalWeighting::Angle.code(),
    ),
    ("RING_KIND_SHIFT", RING_KIND_SHIFT),
    ("RING_OFFSET_MASK", RING_OFFSET_MASK),
    ("RING_KIND_CLOSED", KIND_CLOSED),
    ("RING_KIND_OPEN", KIND_OPEN),
    ("RING_KIND_IRREGULAR", KIND_IRREGULAR),
];

/// OpenCL C 1.2 and the kernels' argument info, which every kernel is bound by
/// ([`crate::compute::bind`]).
pub const BASE_OPTIONS: &str = "-cl-std=CL1.2 -cl-kernel-arg-info";

/// The build options: [`BASE_OPTIONS`], the shared constants, and `PBRCL_FP64` for float64.
pub fn build_options(precision: Precision) -> String {
    let mut opts = String::from(BASE_OPTIONS);
    if precision == Precision::F64 {
        opts.push_str(" -D PBRCL_FP64=1");
    }
    for (name, value) in DEFINES {
        opts.push_str(&format!(" -D {name}={value}u"));
    }
    opts
}

/// The sources joined into one program text, each after a `// ---- name` line (so a build
/// log's line numbers can be traced to the file).
pub fn join(sources: &[Source]) -> String {
    let mut src = String::new();
    for s in sources {
        src.push_str(&format!("// ---- {}\n{}\n", s.name, s.text));
    }
    src
}

/// Builds `sources` for `precision` on the context's device; a failure returns the device
/// compiler's log, and float64 on a device without `cl_khr_fp64` is refused first.
pub fn build(
    ctx: &ClContext,
    sources: &[Source],
    precision: Precision,
) -> Result<Program, ComputeError> {
    if precision == Precision::F64 && !ctx.device.fp64 {
        return Err(ComputeError::NoFp64(ctx.device.name.clone()));
    }
    build_text(ctx, &join(sources), &build_options(precision))
}

/// Builds program text with `options` (tests use it to prove build logs reach the user).
pub fn build_text(ctx: &ClContext, text: &str, options: &str) -> Result<Program, ComputeError> {
    let device = ctx.device.device_id;
    let source = CString::new(text).map_err(|_| ComputeError::Build {
        device: ctx.device.label(),
        log: "the kernel source contains a NUL byte".into(),
    })?;
    let program = core::create_program_with_source(&ctx.context, &[source])?;
    let opts = CString::new(options).map_err(|_| ComputeError::Build {
        device: ctx.device.label(),
        log: "the build options contain a NUL byte".into(),
    })?;
    if let Err(e) = core::build_program(&program, Some(&[device]), &opts, None, None) {
        let log = core::get_program_build_info(&program, device, core::ProgramBuildInfo::BuildLog)
            .map(|l| l.to_string())
            .unwrap_or_else(|_| e.to_string());
        return Err(ComputeError::Build {
            device: ctx.device.label(),
            log,
        });
    }
    Ok(program)
}

/// The kernel `name` of `program`.
pub fn kernel(program: &Program, name: &str) -> Result<Kernel, ComputeError> {
    Ok(core::create_kernel(program, name)?)
}
