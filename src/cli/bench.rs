//! `pbrcl bench`: benchmarks (not tests). With no subcommand: the §6.1 frame table
//! (`bench frame`); `--ladder` runs the mesh ladder instead.

use clap::{Args, Subcommand};

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub command: Option<BenchCommand>,
    /// The mesh ladder (5k … 7M dragons, noisy spheres): cost vs size.
    #[arg(long)]
    pub ladder: bool,
    #[command(flatten)]
    pub frame: pbrcl::bench::frame::FrameArgs,
}

#[derive(Subcommand)]
pub enum BenchCommand {
    /// The thesis' §6.1 table: kernels with and without rendering, fps, interop overhead.
    Frame(pbrcl::bench::frame::FrameArgs),
    /// Kernels alone: ms per Laplacian sub-step and per normals pass, effective bandwidth.
    Kernels(pbrcl::bench::KernelBenchArgs),
    /// Every layout variant's speed and accuracy (the chart's points).
    Variants(pbrcl::bench::variants::VariantArgs),
    /// The mesh ladder: cost vs size.
    Ladder(pbrcl::bench::variants::LadderArgs),
    /// Host peak RSS while loading + preparing, device bytes per vertex of each layout.
    Memory(pbrcl::bench::memory::MemoryArgs),
    /// Whole commands as child processes, A B A B …: median wall time and each stage.
    E2e(pbrcl::bench::e2e::E2eArgs),
}

pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    match args.command {
        Some(BenchCommand::Frame(a)) => pbrcl::bench::frame::run(&a),
        Some(BenchCommand::Kernels(a)) => pbrcl::bench::kernels(&a),
        Some(BenchCommand::Variants(a)) => pbrcl::bench::variants::run(&a),
        Some(BenchCommand::Ladder(a)) => pbrcl::bench::variants::ladder(&a),
        Some(BenchCommand::Memory(a)) => pbrcl::bench::memory::run(&a),
        Some(BenchCommand::E2e(a)) => pbrcl::bench::e2e::run(&a),
        None if args.ladder => {
            pbrcl::bench::variants::ladder(&pbrcl::bench::variants::LadderArgs {
                device: args.frame.device,
                repeat: 20,
                max_subdivide: 2,
                spheres: vec![6, 8, 9],
                out: args.frame.out.clone(),
                json: args.frame.json,
            })
        }
        None => pbrcl::bench::frame::run(&args.frame),
    }
}
