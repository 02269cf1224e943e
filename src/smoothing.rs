//! Smoothing a whole mesh on the chosen backend: an OpenCL device, or the float64 reference.
//! The one entry point the CLI, the benchmarks and the tests share.

use std::time::Instant;

use serde::Serialize;

use crate::compute::{
    smoother::ClContext, ComputeError, DeviceInfoSummary, Precision, Smoother, Timings,
};
use crate::mesh::{add, reference, sub, Mesh, Topology};
use crate::params::{Method, NormalWeighting, Weights};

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
}

impl Default for SmoothJob {
    fn default() -> Self {
        SmoothJob {
            method: Method::Taubin {
                lambda: 0.5,
                mu: -0.53,
            },
            iterations: 10,
            weights: Weights::Uniform,
            normal_weighting: NormalWeighting::Area,
            precision: Precision::F32,
            pin_boundary: false,
        }
    }
}

/// The result: positions in the file frame, unit normals, and how long it took.
#[derive(Clone, Debug)]
pub struct SmoothOutput {
    pub positions: Vec<[f64; 3]>,
    pub normals: Vec<[f64; 3]>,
    /// "reference (float64 CPU)" or the CL device's label.
    pub device: String,
    pub timings: Timings,
    /// Wall time of the smoothing iterations (the reference has no CL events).
    pub wall_ms: f64,
}

/// Topology for a job: the mesh's CSR, with open-boundary rows emptied when pinning.
pub fn topology_for(mesh: &Mesh, pin_boundary: bool) -> (Topology, Topology) {
    let full = Topology::build(mesh.positions.len(), &mesh.triangles);
    let smoothing = if pin_boundary {
        full.with_pinned(&full.boundary_vertices(&mesh.triangles))
    } else {
        full.clone()
    };
    (full, smoothing)
}

/// Runs `job` on `device` (`None`: the float64 reference).
pub fn run(
    mesh: &Mesh,
    job: &SmoothJob,
    device: Option<&DeviceInfoSummary>,
) -> Result<SmoothOutput, ComputeError> {
    let (full, smoothing_topology) = topology_for(mesh, job.pin_boundary);
    let Some(device) = device else {
        // Relative to the centre, like the device: far from the origin even float64 would
        // otherwise lose digits the kernels keep.
        let c = mesh.centre();
        let t0 = Instant::now();
        let mut p: Vec<[f64; 3]> = mesh.positions.iter().map(|&q| sub(q, c)).collect();
        reference::smooth(
            &smoothing_topology,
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
            &full,
            job.normal_weighting,
            reference::min_cross(mesh.diagonal()),
            &mut normals,
        );
        let p: Vec<[f64; 3]> = p.into_iter().map(|q| add(q, c)).collect();
        return Ok(SmoothOutput {
            positions: p,
            normals,
            device: "reference (float64 CPU)".into(),
            timings: Timings::default(),
            wall_ms,
        });
    };
    let ctx = ClContext::new(device)?;
    // The Laplacian reads the (possibly pinned) smoothing CSR, normals the full one.
    let mut s = Smoother::with_topologies(
        &ctx,
        &mesh.positions,
        mesh.centre(),
        &smoothing_topology,
        &full,
        &mesh.triangles,
        job.precision,
        job.weights,
        job.normal_weighting,
    )?;
    let t0 = Instant::now();
    s.iterate(job.method, job.iterations)?;
    s.recompute_normals()?;
    s.finish()?;
    let wall_ms = t0.elapsed().as_secs_f64() * 1e3;
    Ok(SmoothOutput {
        positions: s.read_positions()?,
        normals: s.read_normals()?,
        device: device.label(),
        timings: s.timings.clone(),
        wall_ms,
    })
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
