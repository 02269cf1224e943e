//! `pbrcl bench variants` and `pbrcl bench ladder`: the clap side of
//! `pbrcl::bench::variants` (the library takes plain options).

use std::path::PathBuf;

use clap::Args;
use pbrcl::bench::variants::{LadderOptions, VariantOptions};
use pbrcl::compute::DeviceChoice;

#[derive(Args, Clone, Debug)]
pub struct VariantArgs {
    /// Mesh (path or `sphere:L`); default `sphere:8`, the 655k noisy sphere.
    pub mesh: Option<String>,
    #[arg(long, default_value_t = 0)]
    pub subdivide: u32,
    #[arg(long, value_enum, default_value_t = DeviceChoice::Auto)]
    pub device: DeviceChoice,
    /// Timed repetitions of each kernel (after one warm-up).
    #[arg(long, default_value_t = 30)]
    pub repeat: usize,
    /// Iterations of the accuracy run against the float64 reference.
    #[arg(long, default_value_t = 100)]
    pub iterations: usize,
    /// Frames of the analytic-sphere run (at each variant's iterations per frame).
    #[arg(long, default_value_t = 60)]
    pub sphere_frames: usize,
    /// Only the layout × order grid (no precision / weights / work-group / normals points).
    #[arg(long)]
    pub quick: bool,
    /// Results folder: variants.json and variants.csv.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

impl From<VariantArgs> for VariantOptions {
    fn from(a: VariantArgs) -> Self {
        VariantOptions {
            mesh: a.mesh,
            subdivide: a.subdivide,
            device: a.device,
            repeat: a.repeat,
            iterations: a.iterations,
            sphere_frames: a.sphere_frames,
            quick: a.quick,
            out: a.out,
            json: a.json,
        }
    }
}

#[derive(Args, Clone, Debug)]
pub struct LadderArgs {
    #[arg(long, value_enum, default_value_t = DeviceChoice::Auto)]
    pub device: DeviceChoice,
    #[arg(long, default_value_t = 20)]
    pub repeat: usize,
    /// Largest rung: 0 = up to 437k, 1 = + 1.75M, 2 = + 7M (midpoint-subdivided in memory).
    #[arg(long, default_value_t = 2)]
    pub max_subdivide: u32,
    /// Noisy spheres of these icosphere levels too.
    #[arg(long, value_delimiter = ',', default_value = "6,8,9")]
    pub spheres: Vec<u32>,
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

impl From<LadderArgs> for LadderOptions {
    fn from(a: LadderArgs) -> Self {
        LadderOptions {
            device: a.device,
            repeat: a.repeat,
            max_subdivide: a.max_subdivide,
            spheres: a.spheres,
            out: a.out,
            json: a.json,
        }
    }
}
