//! `pbrcl bench`: benchmarks (not tests). With no subcommand: the §6.1 frame table
//! (`bench frame`); `--ladder` runs the mesh ladder instead.
//!
//! The arguments are clap structs here; each converts into the library's plain options.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use pbrcl::bench::frame::{self, IndexOrder};
use pbrcl::bench::{e2e, memory, KernelBenchOptions};
use pbrcl::compute::{DeviceChoice, Precision};
use pbrcl::interop::InteropChoice;
use pbrcl::params::Weights;
use pbrcl::platform::GlBackend;
use pbrcl::render::passes::shadow::AoMode;
use pbrcl::smoothing::Layout;

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub command: Option<BenchCommand>,
    /// The mesh ladder (5k … 7M dragons, noisy spheres): cost vs size.
    #[arg(long)]
    pub ladder: bool,
    #[command(flatten)]
    pub frame: FrameArgs,
}

#[derive(Subcommand)]
pub enum BenchCommand {
    /// The thesis' §6.1 table: kernels with and without rendering, fps, interop overhead.
    Frame(FrameArgs),
    /// Kernels alone: ms per Laplacian sub-step and per normals pass, effective bandwidth.
    Kernels(KernelBenchArgs),
    /// Every layout variant's speed and accuracy (the chart's points).
    Variants(super::bench_variants::VariantArgs),
    /// The mesh ladder: cost vs size.
    Ladder(super::bench_variants::LadderArgs),
    /// Host peak RSS while loading + preparing, device bytes per vertex of each layout.
    Memory(MemoryArgs),
    /// Whole commands as child processes, A B A B …: median wall time and each stage.
    E2e(E2eArgs),
    /// A .glb's read + weld against a memcpy of its BIN chunk, and the load's peak RSS.
    Read(ReadArgs),
}

pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    match args.command {
        Some(BenchCommand::Frame(a)) => frame::run(&a.into()),
        Some(BenchCommand::Kernels(a)) => pbrcl::bench::kernels(&a.into()),
        Some(BenchCommand::Variants(a)) => pbrcl::bench::variants::run(&a.into()),
        Some(BenchCommand::Ladder(a)) => pbrcl::bench::variants::ladder(&a.into()),
        Some(BenchCommand::Memory(a)) => memory::run(&a.into()),
        Some(BenchCommand::E2e(a)) => e2e::run(&a.into()),
        Some(BenchCommand::Read(a)) => pbrcl::bench::gltf_read::run(&a.into()),
        None if args.ladder => {
            pbrcl::bench::variants::ladder(&pbrcl::bench::variants::LadderOptions {
                device: args.frame.device,
                repeat: 20,
                max_subdivide: 2,
                spheres: vec![6, 8, 9],
                out: args.frame.out.clone(),
                json: args.frame.json,
            })
        }
        None => frame::run(&args.frame.into()),
    }
}

/// `pbrcl bench frame` (and plain `pbrcl bench`).
#[derive(Args, Clone, Debug)]
pub struct FrameArgs {
    /// Mesh to time (.obj, .ply, .ply.gz); `sphere:L` is a noisy sphere of icosphere level L
    /// (10·4^L + 2 vertices), `torus:RxS` a noisy torus of R×S vertices (`torus:2400x1500`:
    /// 3.6M, the thesis' size). Default: the 437k dragon if fetched, else `sphere:7` (164k).
    pub mesh: Option<String>,
    /// Midpoint-subdivide the mesh this many times in memory first (437k → 1.75M → 7M).
    #[arg(long, default_value_t = 0)]
    pub subdivide: u32,
    /// Timed frames per phase.
    #[arg(long, default_value_t = 300)]
    pub frames: usize,
    /// Untimed frames before each phase.
    #[arg(long, default_value_t = 30)]
    pub warmup: usize,
    #[arg(long, default_value_t = 1920)]
    pub width: u32,
    #[arg(long, default_value_t = 1080)]
    pub height: u32,
    /// MSAA samples of the framebuffer (1 = off, as a plain window).
    #[arg(long, default_value_t = 1)]
    pub samples: u32,
    /// Taubin iterations (λ + μ) per frame.
    #[arg(long, default_value_t = 1)]
    pub iterations_per_frame: usize,
    #[arg(long, value_enum, default_value_t = Weights::Uniform)]
    pub weights: Weights,
    /// Device layout of both phases: ring (fan-ordered 1-ring, fused normals, the GL buffers
    /// renumbered in RCM order) or csr (the thesis' layout, file order, two-pass normals).
    #[arg(long, value_enum, default_value_t = Layout::default())]
    pub layout: Layout,
    #[arg(long, value_enum, default_value_t = DeviceChoice::Auto)]
    pub device: DeviceChoice,
    /// Interop backend for the with-rendering phase.
    #[arg(long, value_enum, default_value_t = InteropChoice::Auto)]
    pub interop: InteropChoice,
    #[arg(long, value_enum, default_value_t = GlBackend::Auto)]
    pub gl: GlBackend,
    /// Kernels alone only (no GL).
    #[arg(long)]
    pub no_render: bool,
    /// Shuffle the mesh's vertices and faces first (a file nobody sorted).
    #[arg(long)]
    pub shuffle: bool,
    /// Triangle order of the draw: `cache` (meshoptimizer's vertex-cache order, the default
    /// everywhere) or `file` (the file's face order), to measure the difference.
    #[arg(long, value_enum, default_value_t = IndexOrder::Cache)]
    pub index_order: IndexOrder,
    /// Screen-space AO in the timed frames (the default scene's `[settings] ao`): `ssao` times
    /// its passes as their own row beside the shadow pass.
    #[arg(long, value_enum, default_value_t = AoMode::None)]
    pub ao: AoMode,
    /// Results folder: frame.json and frame.csv go there.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the JSON record instead of the table.
    #[arg(long)]
    pub json: bool,
    /// User kernels (OpenCL C, docs/USER_KERNELS.md) timed in a fourth phase, on the mesh's
    /// GL buffers while rendering, without smoothing.
    #[arg(long, value_name = "FILE.cl")]
    pub kernel: Vec<PathBuf>,
    /// A parameter of the --kernel kernels, NAME=VALUE.
    #[arg(long = "param", value_name = "NAME=VALUE")]
    pub kernel_params: Vec<String>,
    /// Seconds a frame of the --kernel kernels may run before the run is given up on
    /// (default 10 × max_ms + 1 s).
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub kernel_timeout: Option<f64>,
}

impl From<FrameArgs> for frame::FrameOptions {
    fn from(a: FrameArgs) -> Self {
        frame::FrameOptions {
            mesh: a.mesh,
            subdivide: a.subdivide,
            frames: a.frames,
            warmup: a.warmup,
            width: a.width,
            height: a.height,
            samples: a.samples,
            iterations_per_frame: a.iterations_per_frame,
            weights: a.weights,
            layout: a.layout,
            device: a.device,
            interop: a.interop,
            gl: a.gl,
            no_render: a.no_render,
            shuffle: a.shuffle,
            index_order: a.index_order,
            ao: a.ao,
            out: a.out,
            json: a.json,
            kernel: a.kernel,
            kernel_params: a.kernel_params,
            kernel_timeout: a.kernel_timeout,
        }
    }
}

/// `pbrcl bench kernels`.
#[derive(Args, Clone, Debug)]
pub struct KernelBenchArgs {
    /// Meshes to time (paths, `sphere:L` or `torus:RINGSxSIDES`); noisy spheres of ≈ 41k
    /// and 655k vertices when none are given.
    pub meshes: Vec<PathBuf>,
    #[arg(long, value_enum, default_value_t = DeviceChoice::Auto)]
    pub device: DeviceChoice,
    #[arg(long, value_enum, default_value_t = Precision::F32)]
    pub precision: Precision,
    #[arg(long, value_enum, default_value_t = Weights::Uniform)]
    pub weights: Weights,
    /// Timed repetitions of each kernel (after one warm-up).
    #[arg(long, default_value_t = 30)]
    pub repeat: usize,
    /// Work-group size.
    #[arg(long, default_value_t = 64)]
    pub work_group: usize,
    /// Also time each mesh midpoint-subdivided 1..=N times (437k → 1.75M → 7M vertices),
    /// made in memory so big meshes need not be shipped.
    #[arg(long, default_value_t = 0)]
    pub subdivide: u32,
    /// Print JSON records instead of the table.
    #[arg(long)]
    pub json: bool,
}

impl From<KernelBenchArgs> for KernelBenchOptions {
    fn from(a: KernelBenchArgs) -> Self {
        KernelBenchOptions {
            meshes: a.meshes,
            device: a.device,
            precision: a.precision,
            weights: a.weights,
            repeat: a.repeat,
            work_group: a.work_group,
            subdivide: a.subdivide,
            json: a.json,
        }
    }
}

/// `pbrcl bench memory`.
#[derive(Args, Clone, Debug)]
pub struct MemoryArgs {
    /// Mesh (path or `sphere:L`); default the 437k dragon subdivided twice (7M vertices).
    pub mesh: Option<String>,
    /// Midpoint subdivisions (default 2 for the default mesh, else 0).
    #[arg(long)]
    pub subdivide: Option<u32>,
    #[arg(long, value_enum, default_value_t = DeviceChoice::Auto)]
    pub device: DeviceChoice,
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

impl From<MemoryArgs> for memory::MemoryOptions {
    fn from(a: MemoryArgs) -> Self {
        memory::MemoryOptions {
            mesh: a.mesh,
            subdivide: a.subdivide,
            device: a.device,
            out: a.out,
            json: a.json,
        }
    }
}

/// `pbrcl bench e2e`.
#[derive(Args, Clone, Debug)]
pub struct E2eArgs {
    /// A command to time (repeatable): pbrcl's own arguments (`smooth IN -n 100 -o OUT`), or
    /// a program path and its arguments. Split on whitespace; no shell.
    #[arg(long = "cmd", required = true)]
    pub commands: Vec<String>,
    /// Timed runs of each command (after one untimed warm-up run each).
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// Untimed runs first (file cache, PoCL's kernel cache).
    #[arg(long, default_value_t = 1)]
    pub warmup: usize,
    /// Write the records (e2e.json / e2e.csv) into this folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the records as JSON.
    #[arg(long)]
    pub json: bool,
}

impl From<E2eArgs> for e2e::E2eOptions {
    fn from(a: E2eArgs) -> Self {
        e2e::E2eOptions {
            commands: a.commands,
            runs: a.runs,
            warmup: a.warmup,
            out: a.out,
            json: a.json,
        }
    }
}

/// `pbrcl bench read`.
#[derive(Args, Clone, Debug)]
pub struct ReadArgs {
    /// The .glb to read (e.g. the 1.75M-vertex dragon: docs/results/pocl/gltf-read/README.md).
    pub glb: PathBuf,
    /// The same mesh as PLY: its `Mesh::load` is timed beside the .glb's.
    #[arg(long)]
    pub ply: Option<PathBuf>,
    /// Timed repetitions of each step (after one warm-up).
    #[arg(long, default_value_t = 5)]
    pub repeat: usize,
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

impl From<ReadArgs> for pbrcl::bench::gltf_read::ReadOptions {
    fn from(a: ReadArgs) -> Self {
        pbrcl::bench::gltf_read::ReadOptions {
            glb: a.glb,
            ply: a.ply,
            repeat: a.repeat,
            out: a.out,
            json: a.json,
        }
    }
}
