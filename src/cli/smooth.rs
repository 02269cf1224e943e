//! `pbrcl smooth`: smooth a mesh, write it with recomputed normals, print a summary.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;

use pbrcl::compute::DeviceInfoSummary;
use pbrcl::compute::{device, median, DeviceChoice, Precision};
use pbrcl::mesh::{self, Mesh, Topology};
use pbrcl::params::{
    num, Layout, Method, MethodKind, NormalWeighting, Param, SmoothingParams, Weights,
    DEFAULT_LAMBDA, DEFAULT_MU,
};
use pbrcl::smoothing::{self, SmoothJob, StageTimes};
use pbrcl::stability::{self, Prediction};
use serde::Serialize;

/// The smoothing parameters every command that smooths shares (smooth, render, view, bench).
#[derive(Args, Clone, Debug)]
pub struct SmoothParams {
    /// Taubin (λ then μ per iteration) or Gaussian (λ only: shrinks).
    #[arg(long, value_enum, default_value_t = MethodKind::Taubin)]
    pub method: MethodKind,
    /// λ, the shrinking step (0 < λ).
    #[arg(long, default_value_t = pbrcl::params::DEFAULT_LAMBDA, allow_hyphen_values = true)]
    pub lambda: f64,
    /// μ, the inflating step (μ < −λ).
    #[arg(long, default_value_t = pbrcl::params::DEFAULT_MU, allow_hyphen_values = true)]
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
    /// Run even when the transfer function predicts divergence or runaway inflation.
    /// Stability (uniform weights): proven by k_max ≤ 2 when f(2) = (1−2λ)(1−2μ) ≥ −1 (the
    /// defaults: no spectral work), else k_max is measured by Lanczos; refused when
    /// f(k_max) < −1, growth > ×1000, or too close to the line to prove. Distance weights:
    /// not checked (a step with λ ≤ 1 is a convex combination; μ steps extrapolate).
    #[arg(long)]
    pub force: bool,
    /// Device layout: ring (the 1-ring in fan order, vertices in RCM order, fused normals;
    /// the default, output still in the input's order) or csr (file order, two-pass normals;
    /// the default with --pin-boundary, which the ring layout cannot do).
    #[arg(long, value_enum)]
    pub layout: Option<Layout>,
}

/// `--lambda 0.5 --mu -0.53`: the defaults (`params::DEFAULT_LAMBDA`, `DEFAULT_MU`) as flags.
fn default_flags() -> String {
    format!("--lambda {} --mu {}", num(DEFAULT_LAMBDA), num(DEFAULT_MU))
}

/// The command line's "fix:" line for a library error that has one in terms of flags (the
/// library's messages name no flags); empty when there is none. `main` appends it.
pub fn fix_lines(e: &anyhow::Error) -> String {
    use pbrcl::compute::ComputeError;
    use pbrcl::platform::PlatformError;
    use pbrcl::render::core::target::TargetError;
    use pbrcl::render::RenderError;
    let compute = |c: &ComputeError| match c {
        ComputeError::TooLarge { .. } => {
            Some("use a smaller mesh, --precision f32, or another --device".to_string())
        }
        ComputeError::NoFp64(_) => {
            Some("use --precision f32, or --device cpu for the float64 reference".to_string())
        }
        ComputeError::SharedNeedsF32 => Some(
            "drop --precision f64 (float64 runs in `pbrcl smooth`, on plain CL buffers)"
                .to_string(),
        ),
        ComputeError::NoDevice(_) => Some(
            "pass another --device: auto, gpu, pocl, or cpu (the float64 reference)".to_string(),
        ),
        _ => None,
    };
    let platform = |p: &PlatformError| {
        match p {
        PlatformError::VersionTooLow { needed, .. } => Some(format!(
            "use a driver with GL {needed} (Mesa ≥ 20 llvmpipe has it), or pick another one with --gl"
        )),
        _ => None,
    }
    };
    let target = |t: &TargetError| match t {
        TargetError::Incomplete { .. } => {
            Some("render smaller (--width, --height) or with fewer --samples".to_string())
        }
        _ => None,
    };
    let fix = e.chain().find_map(|c| {
        c.downcast_ref::<ComputeError>()
            .and_then(compute)
            .or_else(|| c.downcast_ref::<PlatformError>().and_then(platform))
            .or_else(|| c.downcast_ref::<TargetError>().and_then(target))
            .or_else(|| match c.downcast_ref::<RenderError>()? {
                RenderError::Target(t) => target(t),
                _ => None,
            })
    });
    fix.map(|f| format!("\n  fix: {f}")).unwrap_or_default()
}

/// Test seam: `PBRCL_FAKE_MAX_ALLOC_BYTES=N` makes the device report N bytes of
/// CL_DEVICE_MAX_MEM_ALLOC_SIZE, so the refusal of a too-large mesh can be tested on any device.
pub const FAKE_MAX_ALLOC_ENV: &str = "PBRCL_FAKE_MAX_ALLOC_BYTES";

/// The device `choice` names, with the test seam applied.
pub fn choose_device(choice: DeviceChoice) -> anyhow::Result<Option<DeviceInfoSummary>> {
    let fake = fake_max_alloc()?;
    Ok(choose_with(choice, fake)?)
}

/// [`choose_device`] with the seam's value read already (a start-up thread runs this).
pub(super) fn choose_with(
    choice: DeviceChoice,
    fake_max_alloc: Option<u64>,
) -> Result<Option<DeviceInfoSummary>, pbrcl::compute::ComputeError> {
    let mut device = device::choose(choice)?;
    if let (Some(d), Some(v)) = (device.as_mut(), fake_max_alloc) {
        d.max_alloc_bytes = v;
    }
    Ok(device)
}

/// The test seam's byte count, if set.
pub(super) fn fake_max_alloc() -> anyhow::Result<Option<u64>> {
    std::env::var(FAKE_MAX_ALLOC_ENV)
        .ok()
        .map(|v| {
            v.trim()
                .parse()
                .with_context(|| format!("{FAKE_MAX_ALLOC_ENV}={v} is not a byte count"))
        })
        .transpose()
}

/// k_max of `topology`'s uniform Laplacian by the fast method (Lanczos on the CPU,
/// `stability::LANCZOS_MAX_STEPS` steps): for reports; the check itself only measures when
/// its bound cannot decide, and stops as soon as it can.
pub fn k_max_for(topology: &Topology) -> stability::KMaxBounds {
    stability::lanczos_k_max(topology, stability::LANCZOS_MAX_STEPS, |_| false)
}

/// The stability fixes in the command line's words.
pub const CLI_KNOBS: stability::Knobs = stability::Knobs {
    lambda: "--lambda",
    mu: "--mu",
    force: "pass --force to run it anyway",
    forced: "warning (--force)",
};

impl SmoothParams {
    /// The transfer function's verdict for `iterations` on `mesh`: `check_stability` with the
    /// Laplacian the job will run (the pinned CSR when pinning), built only if the bound
    /// cannot decide. (`_device`: k_max is no longer measured on the device.)
    pub fn stability(
        &self,
        mesh: &Mesh,
        _device: Option<&DeviceInfoSummary>,
        iterations: usize,
    ) -> anyhow::Result<Option<Prediction>> {
        self.check_stability(Some(iterations), |method, n| {
            Some(stability::assess(method, n, None, || {
                smoothing::topology_for(mesh, self.pin_boundary).1
            }))
        })
    }

    /// The one stability check of every command that smooths (smooth, render --smooth, soak;
    /// the viewer runs the same `stability::check` per key): refuses divergence and runaway
    /// growth unless `--force` (then it warns), with the same message everywhere. `assess`
    /// gives the verdict (`stability::assess`, or a MeshSmoothing's cached `KMax`); `None`
    /// for distance weights, whose nonlinear Laplacian the transfer function does not
    /// describe (warned, see `stability::distance_weights_note`).
    pub fn check_stability(
        &self,
        iterations: Option<usize>,
        assess: impl FnOnce(Method, Option<usize>) -> Option<stability::Assessment>,
    ) -> anyhow::Result<Option<Prediction>> {
        let method = self.method();
        if self.weights != Weights::Uniform {
            if let Some(w) = stability::distance_weights_note(method) {
                log::warn!("{w}");
            }
            return Ok(None);
        }
        let t0 = std::time::Instant::now();
        let Some(a) = assess(method, iterations) else {
            return Ok(None);
        };
        log::info!(
            "stability: {} ({}) in {:.3} ms",
            if a.result.is_ok() { "runs" } else { "refused" },
            a.bounds,
            t0.elapsed().as_secs_f64() * 1e3
        );
        match a.result {
            Ok(p) => Ok(Some(p)),
            Err(e) if self.force => {
                // Under --force already: the fix does not offer it again.
                let knobs = stability::Knobs {
                    force: "",
                    ..CLI_KNOBS
                };
                eprintln!("{}: {}", CLI_KNOBS.forced, e.explain(&knobs));
                Ok(Some(stability::predict(
                    method,
                    a.bounds.upper,
                    iterations.unwrap_or(1),
                )))
            }
            Err(e) => Err(anyhow::anyhow!(e.explain(&CLI_KNOBS))),
        }
    }
}

impl SmoothParams {
    /// The device layout that runs: `--layout`, else ring, else csr when pinning (an explicit
    /// ring with --pin-boundary is refused).
    pub fn layout(&self) -> anyhow::Result<Layout> {
        Layout::resolve(self.layout, self.pin_boundary).map_err(|_| {
            // The library's RingCannotPin, in the command line's words.
            anyhow::anyhow!(
                "--layout ring cannot pin boundaries (one fan-ordered ring serves the Laplacian and the normals)\n  fix: drop --layout ring (pinned runs use the csr layout) or give --layout csr"
            )
        })
    }

    /// The parameters as the library takes them (the method as given, not yet validated:
    /// [`SmoothParams::job`] validates it; the viewer's keys replace it).
    pub fn params(&self) -> anyhow::Result<SmoothingParams> {
        Ok(SmoothingParams {
            method: self.method(),
            weights: self.weights,
            normal_weighting: self.normals,
            precision: self.precision,
            layout: self.layout()?,
            pin_boundary: self.pin_boundary,
        })
    }

    pub fn method(&self) -> Method {
        self.method.with(self.lambda, self.mu)
    }

    pub fn job(&self, iterations: usize) -> anyhow::Result<SmoothJob> {
        let method = self.method();
        method.validate().map_err(|e| {
            let try_this = match e.suggestion() {
                Some((Param::Lambda, v)) => format!("; try --lambda {v}"),
                Some((Param::Mu, v)) => format!("; try --mu {v}"),
                None => String::new(),
            };
            let fix = match method {
                Method::Taubin { .. } => format!(
                    "give finite 0 < λ < −μ, e.g. the defaults {}",
                    default_flags()
                ),
                Method::Gaussian { .. } => format!(
                    "give a finite --lambda > 0, e.g. --lambda {}",
                    num(DEFAULT_LAMBDA)
                ),
            };
            anyhow::anyhow!("{e}{try_this}\n  fix: {fix}")
        })?;
        Ok(SmoothJob::new(self.params()?, iterations))
    }
}

#[derive(Args)]
pub struct SmoothArgs {
    /// Input mesh (.obj, .ply, .ply.gz); the embedded Stanford bunny when omitted.
    pub input: Option<PathBuf>,
    /// Output mesh: .obj, .ply (binary) or .ply.gz by the extension (positions in the input's
    /// order and frame, recomputed normals).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Iterations (one Taubin iteration = one λ pass + one μ pass).
    #[arg(long, short = 'n', default_value_t = 10, allow_negative_numbers = true)]
    pub iterations: usize,
    #[command(flatten)]
    pub params: SmoothParams,
    /// Also run the float64 CPU reference and report the device's deviation from it.
    #[arg(long)]
    pub check: bool,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Per-vertex smoothing weights from a vertex property of the input PLY (float 0..1, or
    /// uchar 0..255 scaled by 1/255): each step moves vertex i by w_i·λ·Δp_i, so 0 pins it
    /// and 1 smooths it fully (docs/USER_KERNELS.md, "smooth --mask").
    #[arg(long, value_name = "PROPERTY")]
    pub mask: Option<String>,
}

/// `--mask NAME`: the input's vertex property `name` as weights in [0, 1] (uchar / 255);
/// a missing property, a value count that is not the vertex count, NaN or a value outside
/// [0, 1] is an error naming the vertex and the fix.
pub fn mask_weights(mesh: &Mesh, name: &str) -> anyhow::Result<Vec<f32>> {
    let Some(p) = mesh.vertex_property(name) else {
        let have: Vec<&str> = mesh
            .vertex_properties
            .iter()
            .map(|p| p.name.as_str())
            .collect();
        bail!(
            "{}: --mask {name}: the input has no vertex property \"{name}\" (it has: {})\n  fix: give one of its vertex properties, or add one (float 0..1, or uchar 0..255) to the PLY's vertex element",
            mesh.source,
            if have.is_empty() { "none".to_string() } else { have.join(", ") }
        );
    };
    if p.values.len() != mesh.positions.len() {
        bail!(
            "{}: --mask {name}: {} values for {} vertices\n  fix: give the property one value a vertex",
            mesh.source,
            p.values.len(),
            mesh.positions.len()
        );
    }
    let uchar = p.file_type == "uchar";
    let w: Vec<f32> = if uchar {
        p.values.iter().map(|&v| v / 255.0).collect()
    } else {
        p.values.clone()
    };
    if let Some((i, _)) = pbrcl::compute::chain::first_bad_weight(&w) {
        bail!(
            "{}: --mask {name}: vertex {i} has {name} = {}, not in [{}]\n  fix: give every vertex a weight from 0 (pinned) to 1 (smoothed fully); NaN is not a weight",
            mesh.source,
            p.values[i],
            if uchar { "0, 255" } else { "0, 1" }
        );
    }
    Ok(w)
}

/// The most iterations one command accepts (10⁷ Taubin iterations is hours even on a GPU).
pub const MAX_ITERATIONS: usize = 10_000_000;

pub fn run(args: SmoothArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    if args.json {
        pbrcl::progress::set_quiet(true);
    }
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
        .map(pbrcl::output::MeshOutput::create)
        .transpose()?;
    // The device, its context and the chain's program on a thread while the file is read
    // and laid out (pbrcl::compute::warmup); `--check` waits for it here instead.
    let (choice, fake) = (args.params.device, fake_max_alloc()?);
    let warmup = pbrcl::compute::warmup::Warmup::start(
        move || choose_with(choice, fake),
        pbrcl::compute::ChainConfig::of(&job.params),
    );
    let t = Instant::now();
    let mesh = match &args.input {
        Some(p) => pbrcl::progress::stage(&format!("reading {}", p.display()), || Mesh::load(p))?,
        None => mesh::default_mesh(),
    };
    let read_ms = ms_since(t);
    let mask = args
        .mask
        .as_deref()
        .map(|name| mask_weights(&mesh, name))
        .transpose()?;
    let t = Instant::now();
    let prediction = pbrcl::progress::stage("checking λ/μ", || {
        args.params.stability(&mesh, None, job.iterations)
    })
    .with_context(|| format!("checking λ/μ on {}", mesh.source))?;
    let stability_ms = ms_since(t);
    let before = mesh.bounds();
    let source = smoothing::DeviceSource::Warming(warmup);
    let out = smoothing::run_from(&mesh, &job, source, None, mask.as_deref())
        .with_context(|| format!("smoothing {}", mesh.source))?;
    let steps = job.params.method.sub_steps().len();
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
    let normals_ms = out.timings.normals_ms();
    let volume_before = mesh.volume();
    let volume_after = mesh::volume(&out.positions, &mesh.triangles);
    let after = mesh::bounds(&out.positions);
    let mut summary = Summary {
        input: mesh.source.clone(),
        output: args.output.as_ref().map(|p| p.display().to_string()),
        vertices: mesh.positions.len(),
        faces: mesh.triangles.len(),
        device: out.device.clone(),
        method: job.params.method.to_string(),
        weights: job.params.weights,
        precision: job.params.precision,
        layout: out.layout,
        iterations: job.iterations,
        ms_per_iteration,
        ms_per_normals: if normals_ms.is_empty() {
            f64::NAN
        } else {
            median(&normals_ms)
        },
        volume_before,
        volume_after,
        volume_change_percent: relative_percent(volume_before, volume_after, before),
        bbox_before: [before.0, before.1],
        bbox_after: [after.0, after.1],
        max_deviation_vs_reference: None,
        max_normal_angle_vs_reference: None,
        k_max: prediction.map(|p| p.k_max),
        k_pass_band: prediction.and_then(|p| p.k_pass_band),
        predicted_low_frequency_growth: prediction.map(|p| p.low_frequency_growth),
        predicted_gain_at_k_max: prediction.map(|p| p.gain_at_k_max),
        mask: args.mask.clone(),
        stability_note: mask
            .is_some()
            .then(|| super::compute::WEIGHTS_NOTE.to_string()),
        stages: StageTimes {
            read_ms,
            stability_ms,
            ..out.stages
        },
    };
    if args.check {
        let reference = smoothing::run_masked(&mesh, &job, None, None, mask.as_deref())?;
        let (d, a) = smoothing::deviation(&out, &reference);
        summary.max_deviation_vs_reference = Some(d / mesh.diagonal());
        summary.max_normal_angle_vs_reference = Some(a);
    }
    let bad = out
        .positions
        .iter()
        .chain(&out.normals)
        .flatten()
        .filter(|x| !x.is_finite())
        .count();
    if bad > 0 {
        bail!(
            "the run produced {bad} non-finite coordinates (it diverged{}); nothing was written\n  fix: use the defaults {}, fewer iterations, or drop --force",
            if args.params.force { " under --force" } else { "" },
            default_flags()
        );
    }
    if let (Some(o), Some(path)) = (output, &args.output) {
        let header = format!(
            "smoothed by pbrcl {}: {} × {} on {}\nsource: {}",
            env!("CARGO_PKG_VERSION"),
            job.iterations,
            job.params.method,
            out.device,
            mesh.source
        );
        let t = Instant::now();
        pbrcl::progress::stage(&format!("writing {}", path.display()), || {
            o.commit(&mesh, &out.positions, &out.normals, &header)
        })?;
        summary.stages.write_ms = ms_since(t);
    }
    summary.stages.total_ms = ms_since(start);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_summary(&summary);
    }
    Ok(())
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
    /// `--mask`: the vertex property that weighted the steps.
    pub mask: Option<String>,
    /// With weights on: why the stability check and predictions are conservative.
    pub stability_note: Option<String>,
    /// Wall ms of every stage of the command, read to write.
    pub stages: StageTimes,
}

/// Milliseconds since `t`.
fn ms_since(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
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
        "method      {} × {} iterations, {:?} weights, {:?}, {} layout",
        s.method,
        s.iterations,
        s.weights,
        s.precision,
        s.layout
            .map(|l| format!("{l:?}").to_lowercase())
            .unwrap_or_else(|| "reference".into())
    );
    println!(
        "time        {:.4} ms per iteration, {:.4} ms per normals pass",
        s.ms_per_iteration, s.ms_per_normals
    );
    if s.volume_change_percent.is_finite() {
        println!(
            "volume      {:.6e} → {:.6e} ({:+.4} %)",
            s.volume_before, s.volume_after, s.volume_change_percent
        );
    } else {
        // A zero base has no relative change (an open or flat mesh): the change itself.
        println!(
            "volume      {:.6e} → {:.6e} ({:+.3e}; the volume before is 0, so no relative change)",
            s.volume_before,
            s.volume_after,
            s.volume_after - s.volume_before
        );
    }
    println!("bbox before {}", bb(&s.bbox_before));
    println!("bbox after  {}", bb(&s.bbox_after));
    match (s.k_max, s.k_pass_band) {
        (Some(k), kpb) => println!(
            "stability   k_max ≤ {k:.4}, k_PB {}, predicted growth over {} iterations: low frequencies ×{:.4}, k_max ×{:.3e}",
            kpb.map(|v| pbrcl::params::fixed(v, 4))
                .unwrap_or_else(|| "none".into()),
            s.iterations,
            s.predicted_low_frequency_growth.unwrap_or(f64::NAN),
            s.predicted_gain_at_k_max.unwrap_or(f64::NAN),
        ),
        (None, _) => println!("stability   not predicted ({:?} weights are nonlinear)", s.weights),
    }
    if let (Some(m), Some(n)) = (&s.mask, &s.stability_note) {
        println!("mask        {m}: {n}");
    }
    if let (Some(d), Some(a)) = (
        s.max_deviation_vs_reference,
        s.max_normal_angle_vs_reference,
    ) {
        println!("vs float64  max deviation {d:.3e} × diagonal, max normal angle {a:.3e} rad");
    }
    println!("stages      {}", s.stages.line());
}

/// 100 × (after − before) / before, or NaN (JSON null) when `before` is zero next to the
/// mesh's size (`bounds`' diagonal cubed): a relative change of nothing is no number.
fn relative_percent(before: f64, after: f64, bounds: ([f64; 3], [f64; 3])) -> f64 {
    let d: f64 = (0..3)
        .map(|k| (bounds.1[k] - bounds.0[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    if before.abs() <= 1e-12 * d.powi(3) || before == 0.0 {
        f64::NAN
    } else {
        100.0 * (after - before) / before.abs()
    }
}

#[cfg(test)]
mod tests;
