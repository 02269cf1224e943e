//! Smoothing a whole mesh on the chosen backend: an OpenCL device, or the float64 reference.
//! The one entry point the CLI, the benchmarks and the tests share.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::compute::chain::{HostLayout, MeshInput};
use crate::compute::warmup::{Prepared, Warmup};
use crate::compute::{
    ms_since, Chain, ChainConfig, ClContext, ComputeError, DeviceInfoSummary, Timings,
};
use crate::mesh::{add, reference, sub, Mesh, Topology};
pub use crate::params::Layout;
use crate::params::{Method, SmoothingParams};
use crate::progress;

/// One smoothing run: the parameters and how many iterations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmoothJob {
    pub params: SmoothingParams,
    pub iterations: usize,
}

impl Default for SmoothJob {
    fn default() -> Self {
        SmoothJob {
            params: SmoothingParams::DEFAULT,
            iterations: 10,
        }
    }
}

impl SmoothJob {
    /// `iterations` of `params`.
    pub fn new(params: SmoothingParams, iterations: usize) -> SmoothJob {
        SmoothJob { params, iterations }
    }

    /// The layout a device run of this job uses.
    pub fn device_layout(&self) -> Layout {
        self.params.device_layout()
    }
}

/// Host wall milliseconds of each stage of a whole command, start to end (`smooth --json`
/// carries them; `render --smooth` and `view` log them). Stages a command does not run stay 0.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StageTimes {
    /// Reading and welding the input file.
    pub read_ms: f64,
    /// The 1-ring and vertex→face CSRs (and the pinned rows).
    pub topology_ms: f64,
    /// The λ/μ stability check.
    pub stability_ms: f64,
    /// Reordering (RCM) and the ring layout.
    pub layout_ms: f64,
    /// The CL context and queue (with a start-up thread: the wait for it, see
    /// `device_thread_ms`).
    pub context_ms: f64,
    /// Building the kernels' program.
    pub program_build_ms: f64,
    /// Creating and filling the device buffers.
    pub upload_ms: f64,
    /// Enqueue to finish of the iterations and the normals (wall, not CL events).
    pub kernels_ms: f64,
    /// Reading positions and normals back, in the input's order.
    pub read_back_ms: f64,
    /// Writing the output file.
    pub write_ms: f64,
    /// The whole command (includes what the stages above do not name).
    pub total_ms: f64,
    /// The start-up thread's own time (device choice, context, program), overlapped with
    /// read, topology and layout: not a stage of the sum (0 without that thread).
    pub device_thread_ms: f64,
}

impl StageTimes {
    /// One line: `read 120 ms, topology 30 ms, …, total 900 ms` (stages that did not run are
    /// left out).
    pub fn line(&self) -> String {
        let mut parts: Vec<String> = self
            .named()
            .into_iter()
            .filter(|(_, v)| *v > 0.0)
            .map(|(k, v)| format!("{k} {}", fmt_ms(v)))
            .collect();
        parts.push(format!("total {}", fmt_ms(self.total_ms)));
        let mut line = parts.join(", ");
        if self.device_thread_ms > 0.0 {
            line.push_str(&format!(
                " (device, context and program {} on a thread, overlapped)",
                fmt_ms(self.device_thread_ms)
            ));
        }
        line
    }

    /// Every field, in declaration order (for per-field statistics over runs).
    pub fn fields_mut(&mut self) -> [&mut f64; 12] {
        [
            &mut self.read_ms,
            &mut self.topology_ms,
            &mut self.stability_ms,
            &mut self.layout_ms,
            &mut self.context_ms,
            &mut self.program_build_ms,
            &mut self.upload_ms,
            &mut self.kernels_ms,
            &mut self.read_back_ms,
            &mut self.write_ms,
            &mut self.total_ms,
            &mut self.device_thread_ms,
        ]
    }

    /// (name, ms) of every stage but the total, in pipeline order.
    pub fn named(&self) -> [(&'static str, f64); 10] {
        [
            ("read", self.read_ms),
            ("topology", self.topology_ms),
            ("stability", self.stability_ms),
            ("layout", self.layout_ms),
            ("context", self.context_ms),
            ("program", self.program_build_ms),
            ("upload", self.upload_ms),
            ("kernels", self.kernels_ms),
            ("read-back", self.read_back_ms),
            ("write", self.write_ms),
        ]
    }
}

/// Milliseconds with about three significant digits.
pub fn fmt_ms(v: f64) -> String {
    if v >= 100.0 {
        format!("{v:.0} ms")
    } else if v >= 10.0 {
        format!("{v:.1} ms")
    } else {
        format!("{v:.2} ms")
    }
}

/// The result: positions in the file frame, unit normals, and how long it took.
#[derive(Clone, Debug)]
pub struct SmoothOutput {
    pub positions: Vec<[f64; 3]>,
    pub normals: Vec<[f64; 3]>,
    /// "reference (float64 CPU)" or the CL device's label.
    pub device: String,
    /// The device layout that ran; `None` for the reference.
    pub layout: Option<Layout>,
    /// Kernel times from CL events. The ring layout has no face-normal pass: its fused
    /// normals launch is in `vertex_normals_ms` (with a 0 in `face_normals_ms` per call).
    pub timings: Timings,
    /// Wall time of the smoothing iterations (the reference has no CL events).
    pub wall_ms: f64,
    /// Wall time of the stages this run did (topology to read-back).
    pub stages: StageTimes,
}

/// Topology for a job: the mesh's CSR, with open-boundary rows emptied when pinning.
pub fn topology_for(mesh: &Mesh, pin_boundary: bool) -> (Topology, Topology) {
    let full = Topology::build(mesh.positions.len(), &mesh.triangles);
    let smoothing = pinned_for(&full, mesh, pin_boundary).unwrap_or_else(|| full.clone());
    (full, smoothing)
}

/// The smoothing CSR when pinning (open-boundary rows emptied); `None`: use `full` itself.
pub fn pinned_for(full: &Topology, mesh: &Mesh, pin_boundary: bool) -> Option<Topology> {
    pin_boundary.then(|| full.with_pinned(&full.boundary_vertices(&mesh.triangles)))
}

/// Runs `job` on `device` (`None`: the float64 reference).
pub fn run(
    mesh: &Mesh,
    job: &SmoothJob,
    device: Option<&DeviceInfoSummary>,
) -> Result<SmoothOutput, ComputeError> {
    run_with(mesh, job, device, None)
}

/// As [`run`], reusing the mesh's full topology when the caller has it (`None`: built here,
/// once) and a context when it has one.
pub fn run_with(
    mesh: &Mesh,
    job: &SmoothJob,
    device: Option<&DeviceInfoSummary>,
    topology: Option<&Topology>,
) -> Result<SmoothOutput, ComputeError> {
    run_masked(mesh, job, device, topology, None)
}

/// Where a run's device comes from: chosen already (`None`: the float64 reference), or
/// being made ready on a start-up thread ([`Warmup`]) while this run builds the topology and
/// the layout.
pub enum DeviceSource<'a> {
    Ready(Option<&'a DeviceInfoSummary>),
    Warming(Warmup<ComputeError>),
}

/// As [`run_with`], each vertex's steps scaled by `mask[i]` ∈ [0, 1] (`smooth --mask`, the
/// chain's `smooth_weight`; refused with the vertex when NaN or outside).
pub fn run_masked(
    mesh: &Mesh,
    job: &SmoothJob,
    device: Option<&DeviceInfoSummary>,
    topology: Option<&Topology>,
    mask: Option<&[f32]>,
) -> Result<SmoothOutput, ComputeError> {
    run_from(mesh, job, DeviceSource::Ready(device), topology, mask)
}

/// [`run_masked`] with the device from `source`: a warming device is joined only after the
/// topology and the layout are built, so its context and program cost only what they were
/// not hidden behind (the `context` stage is that wait; `device_thread_ms` the thread's own).
pub fn run_from(
    mesh: &Mesh,
    job: &SmoothJob,
    source: DeviceSource,
    topology: Option<&Topology>,
    mask: Option<&[f32]>,
) -> Result<SmoothOutput, ComputeError> {
    if let Some(m) = mask {
        if let Some((vertex, value)) = crate::compute::chain::first_bad_weight(m) {
            return Err(ComputeError::SmoothWeight { vertex, value });
        }
    }
    let mut stages = StageTimes::default();
    let t = Instant::now();
    let built;
    let full = match topology {
        Some(t) => t,
        None => {
            built = progress::stage("building the topology", || {
                Topology::build(mesh.positions.len(), &mesh.triangles)
            });
            &built
        }
    };
    let params = &job.params;
    let pinned = pinned_for(full, mesh, params.pin_boundary);
    let smoothing_topology = pinned.as_ref().unwrap_or(full);
    stages.topology_ms = ms_since(t);
    // No device: the float64 reference on the host, the same job.
    let reference = |stages| reference_run(mesh, job, full, smoothing_topology, mask, stages);
    if let DeviceSource::Ready(None) = source {
        return Ok(reference(stages));
    }
    let config = ChainConfig::of(params);
    let input = MeshInput {
        positions: &mesh.positions,
        centre: mesh.centre(),
        triangles: &mesh.triangles,
        topology: full,
        pinned: pinned.as_ref(),
    };
    let layout = progress::stage("laying the mesh out", || {
        HostLayout::build(&input, config.strategy)
    });
    let t = Instant::now();
    let prepared = match source {
        DeviceSource::Ready(Some(d)) => Prepared::now(d, &config)?,
        DeviceSource::Warming(w) => match w.join()? {
            Some(p) => p,
            None => return Ok(reference(stages)),
        },
        DeviceSource::Ready(None) => unreachable!("handled above"),
    };
    if prepared.on_thread {
        stages.context_ms = ms_since(t);
        stages.device_thread_ms = prepared.thread_ms();
    } else {
        // Made on this thread: its stages are its own.
        stages.context_ms = prepared.context_ms;
        stages.program_build_ms = prepared.program_build_ms;
    }
    let Prepared {
        device,
        ctx,
        program,
        ..
    } = prepared;
    let mut s = progress::stage("preparing the device", || {
        Chain::from_parts(&ctx, input, config, program, layout)
    })?;
    if let Some(m) = mask {
        s.set_smooth_weights(m)?;
    }
    stages.layout_ms = s.setup.layout_ms;
    stages.upload_ms = s.setup.upload_ms;
    let t0 = Instant::now();
    iterate_with_progress(&mut s, params.method, job.iterations)?;
    s.recompute_normals()?;
    s.finish()?;
    let wall_ms = t0.elapsed().as_secs_f64() * 1e3;
    stages.kernels_ms = wall_ms;
    let t = Instant::now();
    let positions = s.read_positions()?;
    let normals = s.read_normals()?;
    stages.read_back_ms = ms_since(t);
    Ok(SmoothOutput {
        positions,
        normals,
        device: device.label(),
        layout: Some(s.layout()),
        timings: s.timings().clone(),
        wall_ms,
        stages,
    })
}

/// The float64 CPU reference run of `job` (no device).
fn reference_run(
    mesh: &Mesh,
    job: &SmoothJob,
    full: &Topology,
    smoothing_topology: &Topology,
    mask: Option<&[f32]>,
    mut stages: StageTimes,
) -> SmoothOutput {
    let params = &job.params;
    // Relative to the centre, like the device: far from the origin even float64 would
    // otherwise lose digits the kernels keep.
    let c = mesh.centre();
    let t0 = Instant::now();
    let mut p: Vec<[f64; 3]> = mesh.positions.iter().map(|&q| sub(q, c)).collect();
    match mask {
        Some(w) => reference::smooth_weighted(
            smoothing_topology,
            params.weights,
            params.method,
            job.iterations,
            &mut p,
            w,
        ),
        None => reference::smooth(
            smoothing_topology,
            params.weights,
            params.method,
            job.iterations,
            &mut p,
        ),
    }
    let wall_ms = t0.elapsed().as_secs_f64() * 1e3;
    // Normals in the centred frame too, with the device's degeneracy threshold.
    let mut normals = vec![[0.0, 0.0, 1.0]; p.len()];
    reference::vertex_normals_into(
        &p,
        &mesh.triangles,
        full,
        params.normal_weighting,
        reference::min_cross(mesh.diagonal()),
        &mut normals,
    );
    let p: Vec<[f64; 3]> = p.into_iter().map(|q| add(q, c)).collect();
    stages.kernels_ms = ms_since(t0);
    SmoothOutput {
        positions: p,
        normals,
        device: "reference (float64 CPU)".into(),
        layout: None,
        timings: Timings::default(),
        wall_ms,
        stages,
    }
}

/// `n` iterations; on a terminal, in chunks of about a tenth of a second (each waited for)
/// under a progress bar. The chunks enqueue the same kernels in the same order, so the result
/// is the same bit for bit; without a terminal it is one enqueue.
pub fn iterate_with_progress(s: &mut Chain, method: Method, n: usize) -> Result<(), ComputeError> {
    let mut bar = progress::Bar::new(n as u64, "smoothing");
    if !bar.is_live() {
        return s.iterate(method, n);
    }
    let (mut done, mut chunk) = (0usize, 1usize);
    while done < n {
        let c = chunk.min(n - done);
        let t = Instant::now();
        s.iterate(method, c)?;
        s.finish()?;
        done += c;
        bar.set(done as u64);
        if ms_since(t) < 100.0 {
            chunk *= 2;
        }
    }
    bar.finish();
    Ok(())
}

/// The device chain of `job` on plain CL buffers of `ctx`, in `job.device_layout()`: the
/// Laplacian reads the (possibly pinned) smoothing CSR, normals the full one. The one
/// constructor `smooth`, the soak and the kernels-alone references share.
pub fn chain_for_job(ctx: &ClContext, mesh: &Mesh, job: &SmoothJob) -> Result<Chain, ComputeError> {
    let full = Topology::build(mesh.positions.len(), &mesh.triangles);
    let pinned = pinned_for(&full, mesh, job.params.pin_boundary);
    chain_with_topology(ctx, mesh, &job.params, &full, pinned.as_ref())
}

/// As [`chain_for_job`] with the mesh's topologies already built (`full`, and `pinned`
/// when pinning); nothing is built twice.
pub fn chain_with_topology(
    ctx: &ClContext,
    mesh: &Mesh,
    params: &SmoothingParams,
    full: &Topology,
    pinned: Option<&Topology>,
) -> Result<Chain, ComputeError> {
    Chain::new(
        ctx,
        MeshInput {
            positions: &mesh.positions,
            centre: mesh.centre(),
            triangles: &mesh.triangles,
            topology: full,
            pinned,
        },
        ChainConfig::of(params),
    )
}

/// Max position distance and max normal angle (radians) between two runs of one mesh.
pub fn deviation(a: &SmoothOutput, b: &SmoothOutput) -> (f64, f64) {
    let d = a
        .positions
        .iter()
        .zip(&b.positions)
        .map(|(p, q)| crate::mesh::norm(sub(*p, *q)))
        .fold(0.0, f64::max);
    let angle = a
        .normals
        .iter()
        .zip(&b.normals)
        .map(|(p, q)| {
            let c = crate::mesh::norm(crate::mesh::cross(*p, *q));
            c.atan2(crate::mesh::dot(*p, *q))
        })
        .fold(0.0, f64::max);
    (d, angle)
}
