//! The `pbrcl` command line: one subcommand per job.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cli;

#[derive(Parser)]
#[command(
    name = "pbrcl",
    version,
    about = "OpenCL mesh smoothing on a physically based OpenGL renderer"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Smooth a mesh (Taubin or Gaussian) and write it with recomputed normals.
    Smooth(cli::smooth::SmoothArgs),
    /// List OpenCL platforms and devices with the extensions that matter here.
    Info(cli::info::InfoArgs),
    /// Benchmarks: the §6.1 frame table (default), kernels, variants, ladder, memory.
    Bench(cli::bench::BenchArgs),
    /// Charts from benchmark records: speed vs accuracy (per device) and the ladder.
    Chart(cli::chart::ChartArgs),
    /// Mesh utilities: convert, midpoint-subdivide, generate test surfaces.
    Mesh(cli::meshtool::MeshArgs),
    /// Render a scene (TOML), a mesh, or the embedded default scene headless into a PNG.
    Render(cli::render::RenderArgs),
    /// k_max and the transfer function's prediction; `--grid`: predicted vs measured chart.
    Stability(cli::stability::StabilityArgs),
    /// A long run (10⁵ iterations) printing resident memory, CL allocations and a NaN check.
    Soak(cli::soak::SoakArgs),
    /// Show a scene or mesh in a window with live smoothing (mouse orbit, keys; see --help).
    View(cli::view::ViewArgs),
    /// GPU-machine check of an interop backend: bit-exactness and acquire/release overhead.
    #[command(hide = true)]
    InteropProbe(cli::interop_probe::InteropProbeArgs),
}

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Smooth(a) => cli::smooth::run(a),
        Command::Info(a) => cli::info::run(a),
        Command::Bench(a) => cli::bench::run(a),
        Command::Chart(a) => cli::chart::run(a),
        Command::Mesh(a) => cli::meshtool::run(a),
        Command::Render(a) => cli::render::run(a),
        Command::Stability(a) => cli::stability::run(a),
        Command::Soak(a) => cli::soak::run(a),
        Command::View(a) => cli::view::run(a),
        Command::InteropProbe(a) => cli::interop_probe::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
