//! `--kernel FILE.cl` (render, view, bench frame): user kernels from the command line.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{anyhow, bail};
use clap::Args;

use pbrcl::compute::user::{parse_param, FieldRange, UserKernelSpec, DEFAULT_MAX_MS};
pub use pbrcl::engine::components::user_compute::{
    apply_timeout, attach_with, fields, for_each, wants_kernels,
};
use pbrcl::engine::components::ComputeRequest;

#[derive(Args, Debug, Clone, Default)]
pub struct KernelArgs {
    /// A user kernel (OpenCL C, docs/USER_KERNELS.md) run every frame on every mesh; repeat
    /// it to run several in order. A scene's [[actor.compute]] tables run too.
    #[arg(long, value_name = "FILE.cl")]
    pub kernel: Vec<PathBuf>,
    /// The __kernel to run in each --kernel file (default: the file's only one).
    #[arg(long, value_name = "NAME")]
    pub entry: Option<String>,
    /// A parameter of the --kernel kernels, NAME=VALUE (a number, or x,y,z for a float4).
    #[arg(long = "param", value_name = "NAME=VALUE")]
    pub params: Vec<String>,
    /// Recompute vertex normals after each --kernel kernel.
    #[arg(long)]
    pub kernel_normals: bool,
    /// The colour map's range of --kernel's field: LO,HI or auto.
    #[arg(long, value_name = "LO,HI|auto", default_value = "auto")]
    pub field_range: String,
    /// Seconds a frame of user kernels may run before the run is given up on (the last good
    /// image written where one is due); default 10 × max_ms + 1 s.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub kernel_timeout: Option<f64>,
}

impl KernelArgs {
    /// The --kernel specs and their range, validated.
    pub fn request(&self) -> anyhow::Result<Option<ComputeRequest>> {
        if self.kernel.is_empty() {
            if self.entry.is_some() || !self.params.is_empty() || self.kernel_normals {
                bail!("--entry, --param and --kernel-normals need a --kernel FILE.cl");
            }
            if self.kernel_timeout.is_some() {
                // A scene's kernels take it too: checked here, applied by `user_compute::apply_timeout`.
                kernel_timeout(self.kernel_timeout)?;
            }
            return Ok(None);
        }
        let timeout_s = kernel_timeout(self.kernel_timeout)?;
        let mut params = BTreeMap::new();
        for p in &self.params {
            let (name, v) = parse_param(p).map_err(|e| anyhow!(e))?;
            params.insert(name, v);
        }
        let field_range = match self.field_range.as_str() {
            "auto" => FieldRange::Auto,
            s => {
                let v: Vec<f32> = s
                    .split(',')
                    .map(|x| x.trim().parse::<f32>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| anyhow!("--field-range {s}: expected LO,HI or auto\n  fix: e.g. --field-range 0,1"))?;
                match v[..] {
                    [lo, hi] if lo.is_finite() && hi.is_finite() && lo < hi => FieldRange::Fixed(lo, hi),
                    _ => bail!("--field-range {s}: expected two finite numbers LO < HI, or auto\n  fix: e.g. --field-range 0,1"),
                }
            }
        };
        Ok(Some(ComputeRequest {
            specs: self
                .kernel
                .iter()
                .map(|k| UserKernelSpec {
                    path: k.clone(),
                    entry: self.entry.clone(),
                    params: params.clone(),
                    normals_after: self.kernel_normals,
                    max_ms: DEFAULT_MAX_MS,
                    timeout_s,
                })
                .collect(),
            field_range,
        }))
    }
}

/// `--kernel-timeout` checked (see [`pbrcl::compute::user::timeout_s`]).
pub fn kernel_timeout(arg: Option<f64>) -> anyhow::Result<Option<f64>> {
    arg.map(|t| {
        pbrcl::compute::user::timeout_s(t)
            .map_err(|e| anyhow!("--kernel-timeout {e}\n  fix: e.g. --kernel-timeout 5"))
    })
    .transpose()
}
