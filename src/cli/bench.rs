//! `pbrcl bench`: benchmarks (not tests).

use clap::{Args, Subcommand};

#[derive(Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub command: BenchCommand,
}

#[derive(Subcommand)]
pub enum BenchCommand {
    /// Kernels alone: ms per Laplacian sub-step and per normals pass, effective bandwidth.
    Kernels(pbrcl::bench::KernelBenchArgs),
}

pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    match args.command {
        BenchCommand::Kernels(a) => pbrcl::bench::kernels(&a),
    }
}
