//! `pbrcl compute`: the user kernels with no GL context (plain OpenCL buffers, as `smooth`
//! is to the Taubin chain), then the mesh and its fields written as PLY vertex properties.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;
use serde::Serialize;

use pbrcl::compute::ms_since;
use pbrcl::compute::user::plain::{self, FieldStats, PlainJob, PlainSmoothing};
use pbrcl::compute::user::{is_hung, trial, UserStages};
use pbrcl::compute::warmup::Warmup;
use pbrcl::engine::{mesh_export, ComputeOnly, FrameInfo, FrameLoop};
use pbrcl::mesh::{self, Mesh};
use pbrcl::smoothing::StageTimes;

use super::smooth::{choose_with, fake_max_alloc, SmoothParams, MAX_ITERATIONS};
use super::user_kernel::KernelArgs;

#[derive(Args)]
pub struct ComputeArgs {
    /// Input mesh (.obj, .ply, .ply.gz), or a scene (.toml): the mesh of its actor with
    /// [[actor.compute]] kernels, which run (before any --kernel); the embedded Stanford
    /// bunny when omitted.
    pub input: Option<PathBuf>,
    /// Output: binary .ply (or .ply.gz): positions and normals after the last frame, in the
    /// input's vertex order and frame, the field as float vertex properties `quality` (what
    /// MeshLab and CloudCompare read) and `field`, and `smooth_weight` when a kernel wrote it.
    #[arg(short, long)]
    pub output: PathBuf,
    /// A user kernel (OpenCL C, docs/USER_KERNELS.md); repeat it to run several in order
    /// (required unless a scene names kernels).
    #[arg(long, value_name = "FILE.cl")]
    pub kernel: Vec<PathBuf>,
    /// The __kernel to run in each --kernel file (default: the file's only one).
    #[arg(long, value_name = "NAME")]
    pub entry: Option<String>,
    /// A parameter of the kernels, NAME=VALUE (a number, or x,y,z for a float4).
    #[arg(long = "param", value_name = "NAME=VALUE")]
    pub params: Vec<String>,
    /// Recompute vertex normals after each kernel.
    #[arg(long)]
    pub kernel_normals: bool,
    /// Smooth for N frames (one iteration each) before the kernels, on the same chain.
    #[arg(long, default_value_t = 0)]
    pub smooth: usize,
    /// Frames of the kernels (at least --smooth's).
    #[arg(long, default_value_t = 1)]
    pub frames: usize,
    /// Seconds a frame of the kernels may run before the run is given up on (nothing is
    /// written); default 10 × max_ms + 1 s.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub kernel_timeout: Option<f64>,
    #[command(flatten)]
    pub smoothing: SmoothParams,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// A scene file (by its extension, as `render` tells them).
fn is_scene(p: &std::path::Path) -> bool {
    p.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
}

/// `--json`: the stages as `smooth --json`, and each field's statistics.
#[derive(Serialize)]
struct Summary {
    input: String,
    output: String,
    vertices: usize,
    faces: usize,
    device: String,
    kernels: Vec<String>,
    frames: usize,
    smooth_frames: usize,
    /// CL-event ms of the user kernels, all frames.
    kernel_ms: f64,
    /// CL-event ms of the Laplacian sub-steps, all frames.
    laplacian_ms: f64,
    /// CL-event ms of the guards around the kernels (snapshot, NaN scans, normals), all frames.
    support_ms: f64,
    /// name → statistics (`field`, `smooth_weight`).
    fields: Vec<(String, FieldStats)>,
    /// With weights on: why the stability check is conservative.
    stability_note: Option<String>,
    failures: Vec<String>,
    stages: StageTimes,
}

/// The note every output carries when weights steered the smoothing.
pub const WEIGHTS_NOTE: &str = "per-vertex smoothing weights were on: the stability check and its predictions describe the unweighted Laplacian K; W·K's eigenvalues lie in [0, k_max(K)], so a run the check passes is stable and its refusals and predicted growth are conservative (docs/STABILITY.md)";

pub fn run(args: ComputeArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    if args.json {
        pbrcl::progress::set_quiet(true);
    }
    mesh_export::check_path(&args.output)?;
    for (flag, n) in [("--smooth", args.smooth), ("--frames", args.frames)] {
        if n > MAX_ITERATIONS {
            bail!("{flag} {n} is above the cap of {MAX_ITERATIONS} frames\n  fix: give {flag} 1 to {MAX_ITERATIONS} (for more, run compute again on its output)");
        }
    }
    if args.frames == 0 {
        bail!("--frames 0: give 1 or more frames of the kernels\n  fix: e.g. --frames 10");
    }
    let request = KernelArgs {
        kernel: args.kernel.clone(),
        entry: args.entry.clone(),
        params: args.params.clone(),
        kernel_normals: args.kernel_normals,
        field_range: "auto".into(),
        kernel_timeout: args.kernel_timeout,
    }
    .request()?;
    let t = Instant::now();
    let scene = match &args.input {
        Some(p) if is_scene(p) => Some(pbrcl::engine::scene_kernels::read(p, request.is_some())?),
        _ => None,
    };
    let specs: Vec<_> = scene
        .iter()
        .flat_map(|s| s.specs.iter().cloned())
        .chain(request.into_iter().flat_map(|r| r.specs))
        .collect();
    let scene_ms = ms_since(t);
    if specs.is_empty() {
        bail!("compute needs a kernel\n  fix: give --kernel FILE.cl, or a scene with [[actor.compute]] tables");
    }
    let smoothing = if args.smooth > 0 {
        let job = args.smoothing.job(args.smooth)?;
        if job.params.precision != pbrcl::compute::Precision::F32 {
            bail!("--precision f64: the user kernels' buffers hold float32\n  fix: drop --precision f64 (float64 smoothing alone runs in `pbrcl smooth`)");
        }
        if args.smoothing.layout == Some(pbrcl::params::Layout::Ring) {
            bail!("--layout ring: the kernels run on the csr layout in the file's vertex order\n  fix: drop --layout");
        }
        Some(PlainSmoothing {
            params: job.params,
            frames: args.smooth,
        })
    } else {
        None
    };
    let output = pbrcl::output::MeshOutput::create(&args.output)?;
    // The device, its context, the chain's program and the user kernels on a thread while
    // the mesh is read, as `smooth` does (pbrcl::compute::warmup).
    let texts = plain::kernel_texts(&specs)?;
    let (choice, fake) = (args.smoothing.device, fake_max_alloc()?);
    let (thread_specs, thread_texts) = (specs.clone(), texts.clone());
    let warmup = Warmup::start_then(
        move || choose_with(choice, fake),
        plain::chain_config(smoothing),
        move |ctx| {
            // A CPU device's trial process starts first, so its start-up and builds overlap
            // these and the read (pbrcl::compute::user::trial).
            let trial = (!ctx.device.is_gpu())
                .then(|| {
                    trial::Pending::start(&plain::trial_header(ctx, &thread_specs, &thread_texts))
                })
                .flatten();
            (
                UserStages::prebuild(ctx, &thread_specs, &thread_texts),
                trial,
            )
        },
    );
    let t = Instant::now();
    let mesh = match (scene, &args.input) {
        (Some(s), _) => s.mesh,
        (None, Some(p)) => {
            pbrcl::progress::stage(&format!("reading {}", p.display()), || Mesh::load(p))?
        }
        (None, None) => mesh::default_mesh(),
    };
    let read_ms = ms_since(t) + scene_ms;
    let t = Instant::now();
    let Some((prepared, built)) = warmup.join_then()? else {
        bail!("compute runs OpenCL kernels: --device cpu (the float64 reference) has none\n  fix: --device auto, gpu or pocl");
    };
    // What the thread did not hide behind the read.
    let context_ms = ms_since(t);
    let device_thread_ms = prepared.thread_ms();
    let (device, ctx) = (prepared.device, prepared.ctx);
    let t = Instant::now();
    if smoothing.is_some() {
        args.smoothing
            .stability(&mesh, Some(&device), args.smooth)
            .with_context(|| format!("checking λ/μ on {}", mesh.source))?;
    }
    let stability_ms = ms_since(t);
    let (built, trial) = built;
    let run = built
        .and_then(|built| {
            plain::PlainRun::with_prepared(
                &ctx,
                &mesh,
                &PlainJob {
                    specs: &specs,
                    smoothing,
                    frames: args.frames,
                    weights: None,
                },
                Some(prepared.program),
                Some(plain::BuiltKernels {
                    texts,
                    built,
                    trial,
                }),
            )
        })
        .map_err(anyhow::Error::from)
        .and_then(|mut run| {
            // The engine's loop in compute-only mode: no GL, the kernels at its fixed clock.
            let frames = run.frames();
            let mut stages = ComputeOnly(|f: &FrameInfo| Ok(run.frame(f.index)?));
            FrameLoop::compute_only().run(&mut stages, frames, |_, _, _| Ok(()))?;
            Ok(run.finish()?)
        });
    let out = match run {
        // A queue that cannot drain: no destructor may wait on it (pbrcl::exit).
        Err(e) if is_hung(&e) => pbrcl::exit::abandon(&e),
        other => other?,
    };
    let mut fields = Vec::new();
    if let Some(f) = &out.field {
        fields.push(("field".to_string(), FieldStats::of(f)));
    }
    if let Some(w) = &out.smooth_weight {
        fields.push(("smooth_weight".to_string(), FieldStats::of(w)));
    }
    let note =
        (out.smooth_weight.is_some() && smoothing.is_some()).then(|| WEIGHTS_NOTE.to_string());
    let header = format!(
        "computed by pbrcl {}: {} on {} ({} frames)\nsource: {}",
        env!("CARGO_PKG_VERSION"),
        out.entries.join(" -> "),
        device.label(),
        args.frames.max(args.smooth),
        mesh.source
    );
    let t = Instant::now();
    let props = mesh_export::field_properties(out.field.as_deref(), out.smooth_weight.as_deref());
    pbrcl::progress::stage(&format!("writing {}", args.output.display()), || {
        mesh_export::commit_with_fields(output, &mesh, &out.positions, &out.normals, props, &header)
    })?;
    let write_ms = ms_since(t);
    let summary = Summary {
        input: mesh.source.clone(),
        output: args.output.display().to_string(),
        vertices: mesh.positions.len(),
        faces: mesh.triangles.len(),
        device: device.label(),
        kernels: out.entries.clone(),
        frames: args.frames.max(args.smooth),
        smooth_frames: args.smooth,
        kernel_ms: out.kernel_ms,
        laplacian_ms: out.laplacian_ms,
        support_ms: out.support_ms,
        fields,
        stability_note: note,
        failures: out.failures.clone(),
        stages: StageTimes {
            read_ms,
            stability_ms,
            context_ms,
            device_thread_ms,
            write_ms,
            total_ms: ms_since(start),
            ..out.stages
        },
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        let fields: Vec<String> = summary
            .fields
            .iter()
            .map(|(n, s)| format!("{n} {s}"))
            .collect();
        println!(
            "compute: {} on {} ({} vertices) on {}: {} frames{}, kernels {:.3} ms; {}; wrote {}\nstages   {}",
            summary.kernels.join(" → "),
            summary.input,
            summary.vertices,
            summary.device,
            summary.frames,
            if args.smooth > 0 { format!(" ({} smoothed first)", args.smooth) } else { String::new() },
            summary.kernel_ms,
            if fields.is_empty() { "no field".to_string() } else { fields.join("; ") },
            summary.output,
            summary.stages.line()
        );
        if let Some(n) = &summary.stability_note {
            println!("note     {n}");
        }
    }
    if !summary.failures.is_empty() {
        bail!(
            "{}\n(the output holds the last good state)",
            summary.failures.join("\n")
        );
    }
    Ok(())
}
