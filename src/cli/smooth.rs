//! `pbrcl smooth`: smooth a mesh, write it with recomputed normals, print a summary.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};

use pbrcl::compute::{device, median, DeviceChoice, Precision};
use pbrcl::mesh::{self, write, Mesh};
use pbrcl::params::{Method, NormalWeighting, Weights};
use pbrcl::smoothing::{self, SmoothJob, Summary};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MethodName {
    Taubin,
    Gaussian,
}

/// The smoothing parameters every command that smooths shares (smooth, render, view, bench).
#[derive(Args, Clone, Debug)]
pub struct SmoothParams {
    /// Taubin (λ then μ per iteration) or Gaussian (λ only: shrinks).
    #[arg(long, value_enum, default_value_t = MethodName::Taubin)]
    pub method: MethodName,
    /// λ, the shrinking step (0 < λ).
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub lambda: f64,
    /// μ, the inflating step (μ < −λ).
    #[arg(long, default_value_t = -0.53, allow_negative_numbers = true)]
    pub mu: f64,
    /// Laplacian weights: uniform 1/|N(i)| (thesis) or inverse edge length (Open3D).
    #[arg(long, value_enum, default_value_t = Weights::Uniform)]
    pub weights: Weights,
    /// Vertex normal weighting.
    #[arg(long, value_enum, default_value_t = NormalWeighting::Area)]
    pub normals: NormalWeighting,
    /// OpenCL device: auto (GPU, else PoCL), gpu, pocl, or cpu (the float64 reference).
    #[arg(long, value_enum, default_value_t = DeviceChoice::Auto)]
    pub device: DeviceChoice,
    /// Device precision (f64 needs cl_khr_fp64).
    #[arg(long, value_enum, default_value_t = Precision::F32)]
    pub precision: Precision,
    /// Keep vertices on open boundaries in place.
    #[arg(long)]
    pub pin_boundary: bool,
}

impl SmoothParams {
    pub fn method(&self) -> Method {
        match self.method {
            MethodName::Taubin => Method::Taubin {
                lambda: self.lambda,
                mu: self.mu,
            },
            MethodName::Gaussian => Method::Gaussian {
                lambda: self.lambda,
            },
        }
    }

    pub fn job(&self, iterations: usize) -> anyhow::Result<SmoothJob> {
        let method = self.method();
        method.validate()?;
        Ok(SmoothJob {
            method,
            iterations,
            weights: self.weights,
            normal_weighting: self.normals,
            precision: self.precision,
            pin_boundary: self.pin_boundary,
        })
    }
}

#[derive(Args)]
pub struct SmoothArgs {
    /// Input mesh (.obj, .ply, .ply.gz); the embedded Stanford bunny when omitted.
    pub input: Option<PathBuf>,
    /// Output OBJ (positions in the input's order and frame, recomputed `vn`).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Iterations (one Taubin iteration = one λ pass + one μ pass).
    #[arg(long, short = 'n', default_value_t = 10)]
    pub iterations: usize,
    #[command(flatten)]
    pub params: SmoothParams,
    /// Also run the float64 CPU reference and report the device's deviation from it.
    #[arg(long)]
    pub check: bool,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// The most iterations one command accepts (10⁷ Taubin iterations is hours even on a GPU).
pub const MAX_ITERATIONS: usize = 10_000_000;

pub fn run(args: SmoothArgs) -> anyhow::Result<()> {
    if args.iterations == 0 || args.iterations > MAX_ITERATIONS {
        bail!(
            "--iterations {} is out of range\n  fix: give 1 to {MAX_ITERATIONS} iterations",
            args.iterations
        );
    }
    let job = args.params.job(args.iterations)?;
    // Claim the output first: an unwritable path fails before any work.
    let output = args
        .output
        .as_deref()
        .map(write::AtomicOutput::create)
        .transpose()?;
    let mesh = match &args.input {
        Some(p) => Mesh::load(p)?,
        None => mesh::default_mesh(),
    };
    let device = device::choose(args.params.device)?;
    let before = mesh.bounds();
    let out = smoothing::run(&mesh, &job, device.as_ref())
        .with_context(|| format!("smoothing {}", mesh.source))?;
    let steps = job.method.sub_steps().len();
    let per_iteration: Vec<f64> = out
        .timings
        .laplacian_ms
        .chunks(steps)
        .map(|c| c.iter().sum())
        .collect();
    let ms_per_iteration = if per_iteration.is_empty() {
        out.wall_ms / job.iterations as f64
    } else {
        median(&per_iteration)
    };
    let normals_ms: Vec<f64> = out
        .timings
        .face_normals_ms
        .iter()
        .zip(&out.timings.vertex_normals_ms)
        .map(|(a, b)| a + b)
        .collect();
    let volume_before = mesh.volume();
    let volume_after = mesh::volume(&out.positions, &mesh.triangles);
    let after = mesh::bounds(&out.positions);
    let mut summary = Summary {
        input: mesh.source.clone(),
        output: args.output.as_ref().map(|p| p.display().to_string()),
        vertices: mesh.positions.len(),
        faces: mesh.triangles.len(),
        device: out.device.clone(),
        method: job.method.to_string(),
        weights: job.weights,
        precision: job.precision,
        iterations: job.iterations,
        ms_per_iteration,
        ms_per_normals: if normals_ms.is_empty() {
            f64::NAN
        } else {
            median(&normals_ms)
        },
        volume_before,
        volume_after,
        volume_change_percent: 100.0 * (volume_after - volume_before)
            / volume_before.abs().max(f64::MIN_POSITIVE),
        bbox_before: [before.0, before.1],
        bbox_after: [after.0, after.1],
        max_deviation_vs_reference: None,
        max_normal_angle_vs_reference: None,
    };
    if args.check {
        let reference = smoothing::run(&mesh, &job, None)?;
        let (d, a) = smoothing::deviation(&out, &reference);
        summary.max_deviation_vs_reference = Some(d / mesh.diagonal());
        summary.max_normal_angle_vs_reference = Some(a);
    }
    if let Some(o) = output {
        let header = format!(
            "smoothed by pbrcl {}: {} × {} on {}\nsource: {}",
            env!("CARGO_PKG_VERSION"),
            job.iterations,
            job.method,
            out.device,
            mesh.source
        );
        o.commit(|w| write::write_obj(w, &mesh, &out.positions, &out.normals, &header))?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_summary(&summary);
    }
    Ok(())
}

fn print_summary(s: &Summary) {
    let bb = |b: &[[f64; 3]; 2]| {
        format!(
            "[{:.6}, {:.6}, {:.6}] – [{:.6}, {:.6}, {:.6}]",
            b[0][0], b[0][1], b[0][2], b[1][0], b[1][1], b[1][2]
        )
    };
    println!("input       {}", s.input);
    if let Some(o) = &s.output {
        println!("output      {o}");
    }
    println!("mesh        {} vertices, {} faces", s.vertices, s.faces);
    println!("device      {}", s.device);
    println!(
        "method      {} × {} iterations, {:?} weights, {:?}",
        s.method, s.iterations, s.weights, s.precision
    );
    println!(
        "time        {:.4} ms per iteration, {:.4} ms per normals pass",
        s.ms_per_iteration, s.ms_per_normals
    );
    println!(
        "volume      {:.6e} → {:.6e} ({:+.4} %)",
        s.volume_before, s.volume_after, s.volume_change_percent
    );
    println!("bbox before {}", bb(&s.bbox_before));
    println!("bbox after  {}", bb(&s.bbox_after));
    if let (Some(d), Some(a)) = (
        s.max_deviation_vs_reference,
        s.max_normal_angle_vs_reference,
    ) {
        println!("vs float64  max deviation {d:.3e} × diagonal, max normal angle {a:.3e} rad");
    }
}
