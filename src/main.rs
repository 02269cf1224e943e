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
    /// Benchmarks: kernel timings and effective bandwidth.
    Bench(cli::bench::BenchArgs),
    /// Mesh utilities: convert, midpoint-subdivide, generate test surfaces.
    Mesh(cli::meshtool::MeshArgs),
    /// Render a scene (TOML), a mesh, or the embedded default scene headless into a PNG.
    Render(cli::render::RenderArgs),
}

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Smooth(a) => cli::smooth::run(a),
        Command::Info(a) => cli::info::run(a),
        Command::Bench(a) => cli::bench::run(a),
        Command::Mesh(a) => cli::meshtool::run(a),
        Command::Render(a) => cli::render::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
