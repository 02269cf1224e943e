//! `pbrcl soak`: a long run (10⁵ Taubin iterations by default) on one mesh, printing resident
//! memory (/proc/self/statm) at the start, every `--report` iterations and at the end, and
//! checking every position and normal for NaN/Inf. A benchmark-style command, not a unit test.
//!
//! It reports no "CL bytes" over time: OpenCL has no query for what a device has allocated, and
//! the smoother's own figure is computed once when it is built, so printing it each report would
//! show a constant, not a measurement. On PoCL the CL buffers are host memory and so inside RSS;
//! the buffers' total is printed once, labelled as what was allocated at build.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;

use pbrcl::compute::ClContext;
use pbrcl::mesh::{self, Mesh};
use pbrcl::smoothing::{self, Layout};

use super::smooth::{choose_device, SmoothParams};

#[derive(Args)]
pub struct SoakArgs {
    /// Input mesh; when omitted, the 437k Stanford dragon at assets/big/dragon_437k.obj under the
    /// current directory (`scripts/fetch-assets.sh --obj` puts it there).
    pub input: Option<PathBuf>,
    #[arg(
        long,
        short = 'n',
        default_value_t = 100_000,
        allow_negative_numbers = true
    )]
    pub iterations: usize,
    /// Print memory and a NaN check every this many iterations.
    #[arg(long, default_value_t = 10_000, allow_negative_numbers = true)]
    pub report: usize,
    #[command(flatten)]
    pub params: SmoothParams,
}

/// Resident set size in bytes: /proc/self/statm's second field × the page size (the page
/// size from VmRSS in /proc/self/status, which is in kB, else 4096).
pub fn resident_bytes() -> Option<u64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    let status = std::fs::read_to_string("/proc/self/status").ok();
    let rss_kb: Option<u64> = status.as_deref().and_then(|s| {
        s.lines()
            .find(|l| l.starts_with("VmRSS:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse().ok())
    });
    let page = match rss_kb {
        Some(kb) if pages > 0 => {
            let p = kb * 1024 / pages;
            [4096u64, 16384, 65536]
                .into_iter()
                .min_by_key(|c| c.abs_diff(p))
                .unwrap_or(4096)
        }
        _ => 4096,
    };
    Some(pages * page)
}

/// The soak's mesh when none is given, relative to the current directory (not to the tree the
/// binary was built in, which a carried or installed binary does not have).
const DEFAULT_MESH: &str = "assets/big/dragon_437k.obj";

fn mib(b: u64) -> f64 {
    b as f64 / (1u64 << 20) as f64
}

pub fn run(args: SoakArgs) -> anyhow::Result<()> {
    if args.iterations == 0 || args.report == 0 {
        bail!("--iterations and --report must be at least 1\n  fix: e.g. -n 100000 --report 10000");
    }
    let job = args.params.job(args.iterations)?;
    let mesh = match &args.input {
        Some(path) => Mesh::load(path)?,
        None => {
            let path = PathBuf::from(DEFAULT_MESH);
            if !path.is_file() {
                bail!(
                    "no mesh given, and the default {DEFAULT_MESH} is not under the current directory ({})\n  \
                     fix: run scripts/fetch-assets.sh in the checkout and soak from there, or give a mesh path",
                    std::env::current_dir()
                        .map(|d| d.display().to_string())
                        .unwrap_or_else(|_| "unknown".into())
                );
            }
            Mesh::load(&path).with_context(|| DEFAULT_MESH.to_string())?
        }
    };
    let Some(device) = choose_device(args.params.device)? else {
        bail!("the soak runs on an OpenCL device\n  fix: pass --device pocl or --device gpu");
    };
    let prediction = args
        .params
        .stability(&mesh, Some(&device), job.iterations)?;
    let ctx = ClContext::new(&device)?;
    let mut s = smoothing::chain_for_job(&ctx, &mesh, &job)?;
    let layout = s.layout();
    println!(
        "soak        {} ({} v, {} f) on {}",
        mesh.source,
        mesh.positions.len(),
        mesh.triangles.len(),
        device.label()
    );
    println!(
        "method      {} × {} iterations, {:?}, {} layout",
        job.params.method,
        job.iterations,
        job.params.precision,
        match layout {
            Layout::Ring => "ring",
            Layout::Csr => "csr",
        }
    );
    if let Some(p) = prediction {
        println!(
            "predicted   k_max {:.4}, low-frequency growth ×{:.4}, k_max gain ×{:.3e}",
            p.k_max, p.low_frequency_growth, p.gain_at_k_max
        );
    }
    println!(
        "CL buffers  {:.1} MiB allocated when the smoother was built (not re-measured)",
        mib(s.device_bytes())
    );
    let rss0 = resident_bytes().unwrap_or(0);
    println!(
        "{:>10} {:>12} {:>10} {:>12} {:>10}",
        "iteration", "RSS MiB", "non-finite", "bbox diag", "ms/iter"
    );
    println!(
        "{:>10} {:>12.1} {:>10} {:>12.6} {:>10}",
        0,
        mib(rss0),
        0,
        mesh.diagonal(),
        "-"
    );
    let diag0 = mesh.diagonal();
    let (mut done, mut bad_total) = (0usize, 0usize);
    let mut last_rss = rss0;
    let t0 = Instant::now();
    while done < job.iterations {
        let chunk = args.report.min(job.iterations - done);
        let t = Instant::now();
        s.iterate(job.params.method, chunk)?;
        s.recompute_normals()?;
        let p = s.read_positions()?;
        let n = s.read_normals()?;
        done += chunk;
        let bad = p
            .iter()
            .chain(&n)
            .flatten()
            .filter(|x| !x.is_finite())
            .count();
        bad_total += bad;
        last_rss = resident_bytes().unwrap_or(0);
        println!(
            "{:>10} {:>12.1} {:>10} {:>12.6} {:>10.3}",
            done,
            mib(last_rss),
            bad,
            mesh::norm(mesh::sub(mesh::bounds(&p).1, mesh::bounds(&p).0)),
            t.elapsed().as_secs_f64() * 1e3 / chunk as f64
        );
        s.clear_timings();
    }
    let secs = t0.elapsed().as_secs_f64();
    println!(
        "done        {done} iterations in {secs:.1} s; RSS {:.1} → {:.1} MiB ({:+.1} MiB), non-finite values {bad_total}, bbox diagonal {diag0:.6} at start",
        mib(rss0),
        mib(last_rss),
        mib(last_rss) - mib(rss0)
    );
    if bad_total > 0 {
        bail!("{bad_total} non-finite values appeared\n  fix: the run diverged or overflowed; see the predicted growth above");
    }
    Ok(())
}
