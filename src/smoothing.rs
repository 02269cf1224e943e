//! Smoothing a whole mesh on the chosen backend: an OpenCL device, or the float64 reference.
//! The one entry point the CLI, the benchmarks and the tests share.

use std::time::Instant;

use serde::Serialize;

use crate::compute::smoother::{ms_since, SetupTimes};
use crate::compute::variants::{NormalsLayout, Variant, VariantSmoother};
use crate::compute::{
    smoother::ClContext, ComputeError, DeviceInfoSummary, Precision, Smoother, Timings,
};
use crate::mesh::reorder::Order;
use crate::mesh::{add, reference, sub, Mesh, Topology};
use crate::params::{Method, NormalWeighting, Weights};
use crate::progress;
use ocl::core::Event;

/// The device layout a smoothing run uses (docs/RESULTS.md §2–3 chose the default).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Layout {
    /// The thesis' layout: the 1-ring CSR in the file's vertex order, two-pass normals (face,
    /// then vertex). The only layout that can pin boundaries.
    Csr,
    /// The default everywhere: the 1-ring in fan order, vertices in reverse Cuthill–McKee
    /// order, one fused normals pass; 2.5–3× faster a frame on meshes beyond the caches, 44
    /// instead of 128 device bytes a vertex, the same error against the float64 reference
    /// (docs/RESULTS.md §3). Output keeps the input's order (live, the GL buffers are
    /// renumbered in RCM order instead). Cannot pin boundaries: pinned jobs run csr.
    #[default]
    Ring,
}

/// Work-group size of the ring layout: the cheapest invisible variant of the chart.
pub const RING_WORK_GROUP: usize = 64;

/// The variant [`Layout::Ring`] runs: fan-ordered 1-ring, RCM order, work group
/// [`RING_WORK_GROUP`] (`pbrcl smooth` and the MeshSmoothing component share it).
pub fn ring_variant(
    precision: Precision,
    weights: Weights,
    normal_weighting: NormalWeighting,
) -> Variant {
    Variant {
        precision,
        weights,
        normals: normal_weighting,
        layout: NormalsLayout::Ring,
        order: Order::Rcm,
        work_group: RING_WORK_GROUP,
    }
}

impl Layout {
    /// The layout that runs when `requested` is asked for (`None`: the default) with
    /// `pin_boundary`: pinning needs [`Layout::Csr`], so an explicit ring is refused and the
    /// default falls back to it.
    pub fn resolve(requested: Option<Layout>, pin_boundary: bool) -> Result<Layout, String> {
        match (requested, pin_boundary) {
            (Some(Layout::Ring), true) => Err("--layout ring cannot pin boundaries (one fan-ordered ring serves the Laplacian and the normals)\n  fix: drop --layout ring (pinned runs use the csr layout) or give --layout csr".into()),
            (Some(layout), _) => Ok(layout),
            (None, true) => Ok(Layout::Csr),
            (None, false) => Ok(Layout::default()),
        }
    }
}

/// Everything a smoothing run is asked to do.
#[derive(Clone, Debug)]
pub struct SmoothJob {
    pub method: Method,
    pub iterations: usize,
    pub weights: Weights,
    pub normal_weighting: NormalWeighting,
    pub precision: Precision,
    /// Keep open-boundary vertices in place.
    pub pin_boundary: bool,
    /// Device layout (the reference ignores it; pinning runs [`Layout::Csr`]).
    pub layout: Layout,
}

impl Default for SmoothJob {
    fn default() -> Self {
        SmoothJob {
            method: Method::DEFAULT,
            iterations: 10,
            weights: Weights::Uniform,
            normal_weighting: NormalWeighting::Area,
            precision: Precision::F32,
            pin_boundary: false,
            layout: Layout::Ring,
        }
    }
}

impl SmoothJob {
    /// The layout a device run of this job uses.
    pub fn device_layout(&self) -> Layout {
        if self.pin_boundary {
            Layout::Csr
        } else {
            self.layout
        }
    }
}

/// Host wall milliseconds of each stage of a whole command, start to end (`smooth --json`
/// carries them; `render --smooth` and `view` log them). Stages a command does not run stay 0.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct StageTimes {
    /// Reading and welding the input file.
    pub read_ms: f64,
    /// The 1-ring and vertex→face CSRs (and the pinned rows).
    pub topology_ms: f64,
    /// The λ/μ stability check.
    pub stability_ms: f64,
    /// Reordering (RCM) and the ring layout.
    pub layout_ms: f64,
    /// The CL context and queue.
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
        parts.join(", ")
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
    let pinned = pinned_for(full, mesh, job.pin_boundary);
    let smoothing_topology = pinned.as_ref().unwrap_or(full);
    stages.topology_ms = ms_since(t);
    let Some(device) = device else {
        // Relative to the centre, like the device: far from the origin even float64 would
        // otherwise lose digits the kernels keep.
        let c = mesh.centre();
        let t0 = Instant::now();
        let mut p: Vec<[f64; 3]> = mesh.positions.iter().map(|&q| sub(q, c)).collect();
        reference::smooth(
            smoothing_topology,
            job.weights,
            job.method,
            job.iterations,
            &mut p,
        );
        let wall_ms = t0.elapsed().as_secs_f64() * 1e3;
        // Normals in the centred frame too, with the device's degeneracy threshold.
        let mut normals = vec![[0.0, 0.0, 1.0]; p.len()];
        reference::vertex_normals_into(
            &p,
            &mesh.triangles,
            full,
            job.normal_weighting,
            reference::min_cross(mesh.diagonal()),
            &mut normals,
        );
        let p: Vec<[f64; 3]> = p.into_iter().map(|q| add(q, c)).collect();
        stages.kernels_ms = ms_since(t0);
        return Ok(SmoothOutput {
            positions: p,
            normals,
            device: "reference (float64 CPU)".into(),
            layout: None,
            timings: Timings::default(),
            wall_ms,
            stages,
        });
    };
    let t = Instant::now();
    let ctx = ClContext::new(device)?;
    stages.context_ms = ms_since(t);
    let mut s = progress::stage("preparing the device", || {
        DeviceSmoother::with_topologies(&ctx, mesh, job, full, smoothing_topology)
    })?;
    let setup = s.setup();
    stages.layout_ms = setup.layout_ms;
    stages.program_build_ms = setup.program_build_ms;
    stages.upload_ms = setup.upload_ms;
    let t0 = Instant::now();
    iterate_with_progress(&mut s, job.method, job.iterations)?;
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
        timings: s.timings(),
        wall_ms,
        stages,
    })
}

/// `n` iterations; on a terminal, in chunks of about a tenth of a second (each waited for)
/// under a progress bar. The chunks enqueue the same kernels in the same order, so the result
/// is the same bit for bit; without a terminal it is one enqueue, as before.
pub fn iterate_with_progress(
    s: &mut DeviceSmoother,
    method: Method,
    n: usize,
) -> Result<(), ComputeError> {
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

/// The device chain of a job in its layout: the one dispatch point for `smooth`, the soak and
/// the live component (which builds it on shared buffers), so each caller is written once.
pub enum DeviceSmoother {
    Csr(Box<Smoother>),
    Ring(Box<VariantSmoother>),
}

impl DeviceSmoother {
    /// Plain CL buffers for `job` in `job.device_layout()`: the Laplacian reads the (possibly
    /// pinned) smoothing CSR, normals the full one.
    pub fn for_job(
        ctx: &ClContext,
        mesh: &Mesh,
        job: &SmoothJob,
    ) -> Result<DeviceSmoother, ComputeError> {
        let full = Topology::build(mesh.positions.len(), &mesh.triangles);
        let pinned = pinned_for(&full, mesh, job.pin_boundary);
        Self::with_topologies(ctx, mesh, job, &full, pinned.as_ref().unwrap_or(&full))
    }

    /// As [`DeviceSmoother::for_job`] with the mesh's topologies already built (`full`, and
    /// `smoothing`: `full` or its pinned copy); nothing is built twice.
    pub fn with_topologies(
        ctx: &ClContext,
        mesh: &Mesh,
        job: &SmoothJob,
        full: &Topology,
        smoothing: &Topology,
    ) -> Result<DeviceSmoother, ComputeError> {
        Ok(match job.device_layout() {
            Layout::Csr => DeviceSmoother::Csr(Box::new(Smoother::with_topologies(
                ctx,
                &mesh.positions,
                mesh.centre(),
                smoothing,
                full,
                &mesh.triangles,
                job.precision,
                job.weights,
                job.normal_weighting,
            )?)),
            Layout::Ring => DeviceSmoother::Ring(Box::new(VariantSmoother::with_topology(
                ctx,
                &mesh.positions,
                mesh.centre(),
                &mesh.triangles,
                full,
                ring_variant(job.precision, job.weights, job.normal_weighting),
            )?)),
        })
    }

    /// Host wall time of building it (program, layout, upload).
    pub fn setup(&self) -> SetupTimes {
        match self {
            DeviceSmoother::Csr(s) => s.setup,
            DeviceSmoother::Ring(s) => s.setup,
        }
    }

    pub fn layout(&self) -> Layout {
        match self {
            DeviceSmoother::Csr(_) => Layout::Csr,
            DeviceSmoother::Ring(_) => Layout::Ring,
        }
    }
    pub fn iterate(&mut self, method: Method, n: usize) -> Result<(), ComputeError> {
        match self {
            DeviceSmoother::Csr(s) => s.iterate(method, n),
            DeviceSmoother::Ring(s) => s.iterate(method, n),
        }
    }
    pub fn recompute_normals(&mut self) -> Result<(), ComputeError> {
        match self {
            DeviceSmoother::Csr(s) => s.recompute_normals(),
            DeviceSmoother::Ring(s) => s.recompute_normals(),
        }
    }
    pub fn finish(&mut self) -> Result<(), ComputeError> {
        match self {
            DeviceSmoother::Csr(s) => s.finish(),
            DeviceSmoother::Ring(s) => s.finish(),
        }
    }
    pub fn read_positions(&mut self) -> Result<Vec<[f64; 3]>, ComputeError> {
        match self {
            DeviceSmoother::Csr(s) => s.read_positions(),
            DeviceSmoother::Ring(s) => s.read_positions(),
        }
    }
    pub fn read_normals(&mut self) -> Result<Vec<[f64; 3]>, ComputeError> {
        match self {
            DeviceSmoother::Csr(s) => s.read_normals(),
            DeviceSmoother::Ring(s) => s.read_normals(),
        }
    }
    /// Raw float32 words of positions and normals in the mesh's order (4 a vertex, relative
    /// to the centre), as the GL buffers take them.
    pub fn read_raw_f32(&mut self) -> Result<(Vec<f32>, Vec<f32>), ComputeError> {
        match self {
            DeviceSmoother::Csr(s) => s.read_raw_f32(),
            DeviceSmoother::Ring(s) => s.read_raw_f32().map(|(p, n)| (p.concat(), n.concat())),
        }
    }
    pub fn device_bytes(&self) -> u64 {
        match self {
            DeviceSmoother::Csr(s) => s.device_bytes(),
            DeviceSmoother::Ring(s) => s.device_bytes(),
        }
    }
    pub fn clear_timings(&mut self) {
        match self {
            DeviceSmoother::Csr(s) => s.timings.clear(),
            DeviceSmoother::Ring(s) => s.clear_timings(),
        }
    }
    /// Makes the next launch wait on `event` (an interop acquire).
    pub fn wait_for(&mut self, event: &Event) {
        match self {
            DeviceSmoother::Csr(s) => s.wait_for(event),
            DeviceSmoother::Ring(s) => s.wait_for(event),
        }
    }
    pub fn last_event(&self) -> Option<&Event> {
        match self {
            DeviceSmoother::Csr(s) => s.last_event(),
            DeviceSmoother::Ring(s) => s.last_event(),
        }
    }
    /// Shared smoothers only: the original positions, normals recomputed and published.
    pub fn reset(&mut self) -> Result<(), ComputeError> {
        match self {
            DeviceSmoother::Csr(s) => s.reset(),
            DeviceSmoother::Ring(s) => s.reset(),
        }
    }
    /// Shared smoothers only: the results into the interop backend's GL buffers.
    pub fn publish(&mut self) -> Result<(), ComputeError> {
        match self {
            DeviceSmoother::Csr(s) => s.publish(),
            DeviceSmoother::Ring(s) => s.publish(),
        }
    }
    /// CL-event timings in the CSR layout's shape. The ring layout has no face-normal pass:
    /// its fused normals launch is in `vertex_normals_ms` (with a 0 in `face_normals_ms` per
    /// call), its publish gather in `seams_ms`.
    pub fn timings(&self) -> Timings {
        match self {
            DeviceSmoother::Csr(s) => s.timings.clone(),
            DeviceSmoother::Ring(s) => Timings {
                laplacian_ms: s.laplacian_ms.clone(),
                face_normals_ms: vec![0.0; s.normals_ms.len()],
                vertex_normals_ms: s.normals_ms.clone(),
                seams_ms: s.publish_ms.clone(),
                ..Default::default()
            },
        }
    }
}

/// A summary of a run, as `pbrcl smooth` prints it (and `--json` serialises it).
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub input: String,
    pub output: Option<String>,
    pub vertices: usize,
    pub faces: usize,
    pub device: String,
    pub method: String,
    pub weights: Weights,
    pub precision: Precision,
    /// The device layout that ran (none for the reference).
    pub layout: Option<Layout>,
    pub iterations: usize,
    /// Median time of one iteration (λ+μ, or λ) from CL events; wall time for the reference.
    pub ms_per_iteration: f64,
    pub ms_per_normals: f64,
    pub volume_before: f64,
    pub volume_after: f64,
    pub volume_change_percent: f64,
    pub bbox_before: [[f64; 3]; 2],
    pub bbox_after: [[f64; 3]; 2],
    /// With `--check`: max |p − p_ref| / diagonal against the float64 reference.
    pub max_deviation_vs_reference: Option<f64>,
    /// With `--check`: max angle (rad) between device and reference vertex normals.
    pub max_normal_angle_vs_reference: Option<f64>,
    /// Largest eigenvalue of K = I − W (power iteration; uniform weights only).
    pub k_max: Option<f64>,
    /// Taubin's pass band 1/λ + 1/μ (none for Gaussian or |μ| ≤ λ).
    pub k_pass_band: Option<f64>,
    /// max f on [0, k_PB] to the N: the predicted growth of the most amplified low frequency.
    pub predicted_low_frequency_growth: Option<f64>,
    /// f(k_max)^N: the predicted gain of the highest frequency.
    pub predicted_gain_at_k_max: Option<f64>,
    /// Wall ms of every stage of the command, read to write.
    pub stages: StageTimes,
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
