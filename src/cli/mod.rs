//! The command line: one module per subcommand; each turns its arguments into library calls
//! and prints. Everything of clap lives here except `derive(clap::ValueEnum)` on the
//! library's enums, behind the library's `clap` feature (which this binary turns on), so a
//! value's name and help are the enum's own.

pub mod bench;
pub mod bench_variants;
pub mod chart;
pub mod compute;
pub mod info;
pub mod interop_probe;
pub mod meshtool;
pub mod render;
pub mod render_ao;
pub mod render_stages;
pub mod smooth;
pub mod soak;
pub mod stability;
pub mod user_kernel;
#[cfg(test)]
mod values;
pub mod view;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "pbrcl",
    version,
    about = "OpenCL mesh smoothing on a physically based OpenGL renderer"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Smooth a mesh (Taubin or Gaussian) and write it with recomputed normals.
    Smooth(smooth::SmoothArgs),
    /// Run user kernels on a mesh without GL (plain OpenCL) and write their fields as PLY.
    Compute(compute::ComputeArgs),
    /// List OpenCL platforms and devices with the extensions that matter here.
    Info(info::InfoArgs),
    /// Benchmarks: the §6.1 frame table (default), kernels, variants, ladder, memory.
    Bench(bench::BenchArgs),
    /// Charts from benchmark records: speed vs accuracy (per device) and the ladder.
    Chart(chart::ChartArgs),
    /// Mesh utilities: convert, midpoint-subdivide, generate test surfaces.
    Mesh(meshtool::MeshArgs),
    /// Render a scene (TOML), a mesh, or the embedded default scene headless into a PNG.
    Render(render::RenderArgs),
    /// k_max and the transfer function's prediction; `--grid`: predicted vs measured chart.
    Stability(stability::StabilityArgs),
    /// A long run (10⁵ iterations) printing resident memory, CL allocations and a NaN check.
    Soak(soak::SoakArgs),
    /// Show a scene or mesh in a window with live smoothing (mouse orbit, keys; see --help).
    #[command(after_help = format!("Keys: {}", pbrcl::viewer::input::HELP))]
    View(view::ViewArgs),
    /// GPU-machine check of an interop backend: bit-exactness and acquire/release overhead.
    #[command(hide = true)]
    InteropProbe(interop_probe::InteropProbeArgs),
    /// The trial process of a user kernel's first frame (stdin → stdout, see
    /// `compute::user::trial`); the program runs it, not the user.
    #[command(name = "__trial-frame", hide = true)]
    TrialFrame,
}

/// Parses the process' arguments (exiting with clap's message on bad ones) and runs the command.
pub fn run() -> anyhow::Result<()> {
    let command = Cli::parse().command;
    if !matches!(command, Command::TrialFrame) {
        // A new user kernel's first frame on a CPU device runs in `pbrcl __trial-frame`.
        if let Ok(exe) = std::env::current_exe() {
            pbrcl::compute::user::trial::enable(exe);
        }
    }
    match command {
        Command::TrialFrame => pbrcl::compute::user::trial::serve(),
        Command::Smooth(a) => smooth::run(a),
        Command::Compute(a) => compute::run(a),
        Command::Info(a) => info::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Chart(a) => chart::run(a),
        Command::Mesh(a) => meshtool::run(a),
        Command::Render(a) => render::run(a),
        Command::Stability(a) => stability::run(a),
        Command::Soak(a) => soak::run(a),
        Command::View(a) => view::run(a),
        Command::InteropProbe(a) => interop_probe::run(a),
    }
}
