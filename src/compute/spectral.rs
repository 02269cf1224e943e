//! k_max of the actual mesh on the CL device: power iteration on K = I − W (uniform weights)
//! in the D-weighted inner product (`kernels/spectral.cl`). The float64 CPU reference is
//! `stability::spectrum::power_iteration`; `tests/stability.rs` holds both to each other.
//!
//! Its own small program (kernels/common.cl + kernels/spectral.cl), so it needs nothing from
//! the smoothing chain but the device context.

use ocl::core::{self, Event, Mem, MemFlags, Program};

use super::bind::{Arg, NamedKernel};
use super::buffers::{self, upload_u32};
use super::context::ClContext;
use super::error::ComputeError;
use super::program;
use crate::mesh::Topology;
use crate::params::Precision;
use crate::stability::spectrum;

/// Work-group size of both kernels (a power of two; the reduction trees need it).
const GROUP: usize = 64;

/// The device's power-iteration result.
#[derive(Clone, Debug)]
pub struct DeviceSpectrum {
    /// The last Rayleigh quotient: a lower bound of k_max that converges to it.
    pub k_max: f64,
    /// Every iteration's estimate.
    pub history: Vec<f64>,
    /// The last iterate, D-normalised (≈ the top eigenvector).
    pub vector: Vec<f64>,
    pub precision: Precision,
}

struct SpectralKernels {
    _program: Program,
    step: NamedKernel,
    reduce: NamedKernel,
}

fn build(ctx: &ClContext, precision: Precision) -> Result<SpectralKernels, ComputeError> {
    let program = program::build(ctx, &[program::COMMON, program::SPECTRAL], precision)?;
    Ok(SpectralKernels {
        step: NamedKernel::with_args(&program, "power_step", &PowerStep::NAMES)?,
        reduce: NamedKernel::with_args(&program, "power_reduce", &PowerReduce::NAMES)?,
        _program: program,
    })
}

/// A real buffer of `len` (≥ 1) elements initialised from float64 values (zeros beyond).
fn upload_real(
    ctx: &ClContext,
    precision: Precision,
    data: &[f64],
    len: usize,
) -> Result<Mem, ComputeError> {
    let flags = MemFlags::new().read_write();
    let len = len.max(1);
    match precision {
        Precision::F32 => {
            let mut v: Vec<f32> = data.iter().map(|&x| x as f32).collect();
            v.resize(len, 0.0);
            buffers::upload(&ctx.context, flags, &v)
        }
        Precision::F64 => {
            let mut v = data.to_vec();
            v.resize(len, 0.0);
            buffers::upload(&ctx.context, flags, &v)
        }
    }
}

fn read_real(
    ctx: &ClContext,
    precision: Precision,
    mem: &Mem,
    len: usize,
) -> Result<Vec<f64>, ComputeError> {
    Ok(match precision {
        Precision::F32 => buffers::read::<f32>(&ctx.queue, mem, len)?
            .into_iter()
            .map(f64::from)
            .collect(),
        Precision::F64 => buffers::read::<f64>(&ctx.queue, mem, len)?,
    })
}

/// `len` `real`s of `__local` scratch.
fn local_real(precision: Precision, len: usize) -> Arg<'static> {
    Arg::Local(len * precision.real4_bytes() / 4)
}

/// `power_step` (spectral.cl): y = K x over the CSR, per-group partial sums of the quotient.
struct PowerStep<'a> {
    x: &'a Mem,
    y: &'a Mem,
    offsets: &'a Mem,
    neighbours: &'a Mem,
    scale: &'a Mem,
    partials: &'a Mem,
    /// `real`s of local scratch.
    scratch: usize,
    n: u32,
}

impl PowerStep<'_> {
    const NAMES: [&'static str; 8] = [
        "x",
        "y",
        "offsets",
        "neighbours",
        "scale",
        "partials",
        "scratch",
        "n",
    ];

    fn set(&self, k: &NamedKernel, p: Precision) -> Result<(), ComputeError> {
        k.set("x", self.x)?;
        k.set("y", self.y)?;
        k.set("offsets", self.offsets)?;
        k.set("neighbours", self.neighbours)?;
        k.set("scale", self.scale)?;
        k.set("partials", self.partials)?;
        k.set("scratch", local_real(p, self.scratch))?;
        k.set("n", self.n)
    }
}

/// `power_reduce` (spectral.cl): the quotient and the next scale from the partial sums.
struct PowerReduce<'a> {
    partials: &'a Mem,
    groups: u32,
    scale: &'a Mem,
    history: &'a Mem,
    iter: u32,
    /// `real`s of local scratch.
    scratch: usize,
}

impl PowerReduce<'_> {
    const NAMES: [&'static str; 6] = ["partials", "groups", "scale", "history", "iter", "scratch"];

    fn set(&self, k: &NamedKernel, p: Precision) -> Result<(), ComputeError> {
        k.set("partials", self.partials)?;
        k.set("groups", self.groups)?;
        k.set("scale", self.scale)?;
        k.set("history", self.history)?;
        k.set("iter", self.iter)?;
        k.set("scratch", local_real(p, self.scratch))
    }
}

/// k_max of `topology` by `iterations` power-iteration steps on the device, from the same
/// start vector as the CPU reference.
pub fn k_max(
    ctx: &ClContext,
    topology: &Topology,
    precision: Precision,
    iterations: usize,
) -> Result<DeviceSpectrum, ComputeError> {
    let n = topology.vertex_count();
    let degrees = spectrum::degrees(topology);
    let start: Vec<f64> = (0..n).map(spectrum::power_start).collect();
    let norm: f64 = start
        .iter()
        .zip(&degrees)
        .map(|(x, d)| d * x * x)
        .sum::<f64>()
        .sqrt();
    if n == 0 || norm == 0.0 || iterations == 0 {
        return Ok(DeviceSpectrum {
            k_max: 0.0,
            history: vec![0.0; iterations],
            vector: vec![0.0; n],
            precision,
        });
    }
    let real = precision.real4_bytes() as u64 / 4;
    let largest = (real * n as u64).max(4 * topology.neighbours.len() as u64);
    ctx.device.check_fits(largest, None)?;
    let k = build(ctx, precision)?;
    let groups = n.div_ceil(GROUP);
    let x = [
        upload_real(ctx, precision, &start, n)?,
        upload_real(ctx, precision, &[], n)?,
    ];
    let scale = upload_real(ctx, precision, &[1.0 / norm], 1)?;
    let partials = upload_real(ctx, precision, &[], 2 * groups)?;
    let history = upload_real(ctx, precision, &[], iterations)?;
    let offsets = upload_u32(&ctx.context, &topology.neighbour_offsets)?;
    let neighbours = upload_u32(&ctx.context, &topology.neighbours)?;
    let mut current = 0;
    for it in 0..iterations {
        PowerStep {
            x: &x[current],
            y: &x[1 - current],
            offsets: &offsets,
            neighbours: &neighbours,
            scale: &scale,
            partials: &partials,
            scratch: 2 * GROUP,
            n: n as u32,
        }
        .set(&k.step, precision)?;
        PowerReduce {
            partials: &partials,
            groups: groups as u32,
            scale: &scale,
            history: &history,
            iter: it as u32,
            scratch: 2 * GROUP,
        }
        .set(&k.reduce, precision)?;
        // SAFETY: both kernels' arguments are set above to live buffers of this context sized
        // for `groups` work-groups of GROUP items (and their local scratch), and the kernels
        // check their index against `n` / `groups` before touching memory.
        unsafe {
            core::enqueue_kernel(
                &ctx.queue,
                k.step.kernel(),
                1,
                None,
                &[groups * GROUP, 1, 1],
                Some([GROUP, 1, 1]),
                None::<Event>,
                None::<&mut Event>,
            )?;
            core::enqueue_kernel(
                &ctx.queue,
                k.reduce.kernel(),
                1,
                None,
                &[GROUP, 1, 1],
                Some([GROUP, 1, 1]),
                None::<Event>,
                None::<&mut Event>,
            )?;
        }
        current = 1 - current;
        if it % 256 == 255 {
            core::finish(&ctx.queue)?;
        }
    }
    core::finish(&ctx.queue)?;
    let history = read_real(ctx, precision, &history, iterations)?;
    let s = read_real(ctx, precision, &scale, 1)?[0];
    let vector: Vec<f64> = read_real(ctx, precision, &x[current], n)?
        .into_iter()
        .map(|v| v * s)
        .collect();
    Ok(DeviceSpectrum {
        k_max: history.last().copied().unwrap_or(0.0),
        history,
        vector,
        precision,
    })
}
