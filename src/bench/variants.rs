//! `pbrcl bench variants`: every layout variant's speed and accuracy on one mesh — the points
//! of the speed-vs-accuracy chart — and `pbrcl bench ladder`'s cost-vs-size runs.

use std::path::PathBuf;

use serde::Serialize;

use super::record::{self, Provenance, Stat};
use super::variant_chain::{self as variants, NormalsLayout, Variant, VariantChain};
use crate::compute::{device, median, ClContext, DeviceChoice, Precision};
use crate::mesh::reorder::Order;
use crate::mesh::{generate, Mesh};
use crate::params::{Method, NormalWeighting, SmoothingParams, Weights};
use crate::smoothing::{self, SmoothJob};

/// The benchmarks' method: the defaults (Taubin λ 0.5, μ −0.53).
const TAUBIN: Method = Method::DEFAULT;

/// What `pbrcl bench variants` runs (the CLI's `VariantArgs` convert into it).
#[derive(Clone, Debug)]
pub struct VariantOptions {
    /// Mesh (path or `sphere:L`); default `sphere:8`, the 655k noisy sphere.
    pub mesh: Option<String>,
    pub subdivide: u32,
    pub device: DeviceChoice,
    /// Timed repetitions of each kernel (after one warm-up).
    pub repeat: usize,
    /// Iterations of the accuracy run against the float64 reference.
    pub iterations: usize,
    /// Frames of the analytic-sphere run (at each variant's iterations per frame).
    pub sphere_frames: usize,
    /// Only the layout × order grid (no precision / weights / work-group / normals points).
    pub quick: bool,
    /// Results folder: variants.json and variants.csv.
    pub out: Option<PathBuf>,
    pub json: bool,
}

/// A variant's kernel times against the copy bandwidth: the same columns in the variant
/// chart's records and the ladder's.
#[derive(Clone, Debug, Serialize)]
pub struct KernelCosts {
    pub copy_gbps: f64,
    /// One Laplacian sub-step.
    pub laplacian_ms: Stat,
    /// One iteration = λ + μ (2 × the sub-step median).
    pub iteration_ms: f64,
    pub normals_ms: Stat,
    /// iterations_per_frame × iteration + normals.
    pub frame_ms: f64,
    pub laplacian_fraction_of_copy: f64,
    pub normals_fraction_of_copy: f64,
}

impl KernelCosts {
    /// From the sub-step and normals times (ms) and the bytes each moves, at
    /// `iterations_per_frame`.
    fn new(
        copy_gbps: f64,
        (lap, nrm): (&[f64], &[f64]),
        (laplacian_bytes, normals_bytes): (u64, u64),
        iterations_per_frame: usize,
    ) -> KernelCosts {
        let (step, nm) = (median(lap), median(nrm));
        KernelCosts {
            copy_gbps,
            laplacian_ms: Stat::of(lap),
            iteration_ms: 2.0 * step,
            normals_ms: Stat::of(nrm),
            frame_ms: iterations_per_frame as f64 * 2.0 * step + nm,
            laplacian_fraction_of_copy: gbps(laplacian_bytes, step) / copy_gbps,
            normals_fraction_of_copy: gbps(normals_bytes, nm) / copy_gbps,
        }
    }
}

/// GB/s of `bytes` moved in `ms`.
fn gbps(bytes: u64, ms: f64) -> f64 {
    bytes as f64 / (ms * 1e-3) / 1e9
}

/// Which variant ran on which mesh where: the first columns of the variant chart's records
/// and the ladder's.
#[derive(Clone, Debug, Serialize)]
pub struct VariantPoint {
    #[serde(flatten)]
    pub provenance: Provenance,
    pub mesh: String,
    pub vertices: usize,
    pub faces: usize,
    pub label: String,
    pub variant: Variant,
}

impl VariantPoint {
    fn new(provenance: &Provenance, mesh: &Mesh, label: String, variant: Variant) -> VariantPoint {
        VariantPoint {
            provenance: provenance.clone(),
            mesh: mesh.source.clone(),
            vertices: mesh.positions.len(),
            faces: mesh.triangles.len(),
            label,
            variant,
        }
    }
}

/// One point of the chart.
#[derive(Clone, Debug, Serialize)]
pub struct VariantRecord {
    #[serde(flatten)]
    pub point: VariantPoint,
    pub iterations_per_frame: usize,
    #[serde(flatten)]
    pub costs: KernelCosts,
    pub frame_fraction_of_floor: f64,
    /// Max |p − p_ref| / diagonal after `iterations` iterations, against float64 (same weights).
    pub error_vs_reference: f64,
    /// Max normal angle (rad) against the float64 reference's normals.
    pub normal_error_rad: f64,
    /// RMS |p| − r over the diagonal after `sphere_frames` frames (noisy spheres only).
    pub error_vs_sphere: Option<f64>,
    pub device_bytes_per_vertex: f64,
    pub state_bytes_per_vertex: f64,
    pub irregular_vertices: usize,
}

/// The variant grid.
pub fn grid(quick: bool, fp64: bool) -> Vec<(Variant, Vec<usize>)> {
    let base = Variant::default();
    let mut v: Vec<(Variant, Vec<usize>)> = Vec::new();
    for layout in [
        NormalsLayout::TwoPass,
        NormalsLayout::Fan,
        NormalsLayout::Ring,
    ] {
        for order in [Order::None, Order::Rcm, Order::Morton] {
            v.push((
                Variant {
                    layout,
                    order,
                    ..base
                },
                vec![1],
            ));
        }
    }
    if quick {
        return v;
    }
    let best = Variant {
        layout: NormalsLayout::Ring,
        order: Order::Rcm,
        ..base
    };
    // Iterations per frame: same kernels, more of them.
    v.iter_mut()
        .find(|(x, _)| *x == best)
        .expect("in the grid")
        .1 = vec![1, 2, 4, 8];
    for wg in [32, 128, 256] {
        v.push((
            Variant {
                work_group: wg,
                ..best
            },
            vec![1],
        ));
    }
    for nw in [NormalWeighting::Uniform, NormalWeighting::Angle] {
        v.push((
            Variant {
                normals: nw,
                ..best
            },
            vec![1],
        ));
    }
    for b in [base, best] {
        v.push((
            Variant {
                weights: Weights::Distance,
                ..b
            },
            vec![1],
        ));
        if fp64 {
            v.push((
                Variant {
                    precision: Precision::F64,
                    ..b
                },
                vec![1],
            ));
        }
    }
    v
}

/// Times one variant: (sub-step samples, normals samples, smoother stats).
pub fn time_variant(
    ctx: &ClContext,
    mesh: &Mesh,
    variant: Variant,
    repeat: usize,
) -> anyhow::Result<(Vec<f64>, Vec<f64>, VariantChain)> {
    let mut s = VariantChain::new(ctx, mesh, variant)?;
    s.iterate(TAUBIN, 1)?;
    s.recompute_normals()?;
    s.finish()?;
    s.clear_timings();
    for _ in 0..repeat {
        s.iterate(TAUBIN, 1)?;
        s.recompute_normals()?;
        s.finish()?;
    }
    Ok((s.laplacian_ms(), s.normals_ms(), s))
}

/// The noisy sphere's radius if `mesh` is one (source starts with "noisy sphere").
fn sphere_radius(mesh: &Mesh) -> Option<f64> {
    mesh.source.contains("sphere").then_some(1.0)
}

fn max_angle(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| {
            let d = (p[0] * q[0] + p[1] * q[1] + p[2] * q[2]).clamp(-1.0, 1.0);
            let c = crate::mesh::cross(*p, *q);
            crate::mesh::norm(c).atan2(d)
        })
        .fold(0.0, f64::max)
}

fn max_dev(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| crate::mesh::norm(crate::mesh::sub(*p, *q)))
        .fold(0.0, f64::max)
}

/// Runs the grid on `mesh`.
pub fn variant_records(args: &VariantOptions, mesh: &Mesh) -> anyhow::Result<Vec<VariantRecord>> {
    let Some(dev) = device::choose(args.device)? else {
        anyhow::bail!("the variant benchmark needs an OpenCL device");
    };
    let ctx = ClContext::new(&dev)?;
    let copy_gbps = super::copy_bandwidth(&ctx, 256 << 20, 10)?;
    let diag = mesh.diagonal();
    let mut refs: Vec<((Weights, NormalWeighting), smoothing::SmoothOutput)> = Vec::new();
    let mut out = Vec::new();
    let prov = Provenance::new(&dev, "kernels");
    let n = mesh.positions.len();
    for (variant, ipfs) in grid(args.quick, dev.fp64) {
        let key = (variant.weights, variant.normals);
        if !refs.iter().any(|(k, _)| *k == key) {
            let job = SmoothJob::new(
                SmoothingParams {
                    method: TAUBIN,
                    weights: variant.weights,
                    normal_weighting: variant.normals,
                    precision: Precision::F64,
                    ..Default::default()
                },
                args.iterations,
            );
            refs.push((key, smoothing::run(mesh, &job, None)?));
        }
        let r = &refs.iter().find(|(k, _)| *k == key).expect("computed").1;
        let acc = variants::run(&ctx, mesh, variant, TAUBIN, args.iterations)?;
        let err = max_dev(&acc.positions, &r.positions) / diag;
        let nerr = max_angle(&acc.normals, &r.normals);
        let (lap, nrm, s) = time_variant(&ctx, mesh, variant, args.repeat)?;
        let (step, nm) = (median(&lap), median(&nrm));
        let bytes = (s.bytes.laplacian, s.bytes.normals);
        for &ipf in &ipfs {
            let label = if ipf == 1 {
                variant.label()
            } else {
                format!("{} ×{ipf}/frame", variant.label())
            };
            let sphere = match sphere_radius(mesh) {
                Some(radius) => {
                    let o = variants::run(&ctx, mesh, variant, TAUBIN, ipf * args.sphere_frames)?;
                    Some(generate::rms_radial_error(&o.positions, radius) / diag)
                }
                None => None,
            };
            let frame = ipf as f64 * 2.0 * step + nm;
            let floor_bytes = (2 * ipf) as u64 * s.bytes.laplacian + s.bytes.normals;
            out.push(VariantRecord {
                point: VariantPoint::new(&prov, mesh, label, variant),
                iterations_per_frame: ipf,
                costs: KernelCosts::new(copy_gbps, (&lap, &nrm), bytes, ipf),
                frame_fraction_of_floor: gbps(floor_bytes, frame) / copy_gbps,
                error_vs_reference: err,
                normal_error_rad: nerr,
                error_vs_sphere: sphere,
                device_bytes_per_vertex: s.device_bytes() as f64 / n.max(1) as f64,
                state_bytes_per_vertex: s.state_bytes_per_vertex(),
                irregular_vertices: s.irregular(),
            });
            eprintln!(
                "  {:<48} step {:>8.3} ms  normals {:>8.3} ms  err {:.1e}  {:.1e} rad",
                out.last().expect("pushed").point.label,
                step,
                nm,
                err,
                nerr
            );
        }
    }
    Ok(out)
}

/// `pbrcl bench variants`.
pub fn run(args: &VariantOptions) -> anyhow::Result<()> {
    record::claim_results_dir(args.out.as_deref())?;
    let spec = args.mesh.clone().unwrap_or_else(|| "sphere:8".into());
    let mesh = super::frame::load_mesh(Some(&spec), args.subdivide)?;
    let records = variant_records(args, &mesh)?;
    record::publish(args.out.as_deref(), "variants", &records)?;
    if args.json {
        record::print_json(&records)?;
    } else {
        print!("{}", variant_table(&records));
    }
    Ok(())
}

pub fn variant_table(records: &[VariantRecord]) -> String {
    let mut s = String::new();
    if let Some(r) = records.first() {
        s += &format!(
            "variants on {} ({} v) — {} | copy {:.1} GB/s | commit {}\n",
            r.point.mesh,
            r.point.vertices,
            r.point.provenance.device,
            r.costs.copy_gbps,
            r.point.provenance.commit
        );
    }
    s += &format!(
        "{:<50} {:>9} {:>6} {:>9} {:>6} {:>9} {:>9} {:>9} {:>9} {:>7}\n",
        "variant",
        "step ms",
        "%copy",
        "nrm ms",
        "%copy",
        "frame ms",
        "err/diag",
        "nrm rad",
        "sphere",
        "B/v"
    );
    for r in records {
        s += &format!(
            "{:<50} {:>9.3} {:>5.0}% {:>9.3} {:>5.0}% {:>9.3} {:>9.1e} {:>9.1e} {:>9} {:>7.0}\n",
            r.point.label,
            r.costs.laplacian_ms.median,
            100.0 * r.costs.laplacian_fraction_of_copy,
            r.costs.normals_ms.median,
            100.0 * r.costs.normals_fraction_of_copy,
            r.costs.frame_ms,
            r.error_vs_reference,
            r.normal_error_rad,
            r.error_vs_sphere
                .map(|e| format!("{e:.2e}"))
                .unwrap_or_else(|| "—".into()),
            r.state_bytes_per_vertex
        );
    }
    s
}

/// What `pbrcl bench ladder` runs (the CLI's `LadderArgs` convert into it).
#[derive(Clone, Debug)]
pub struct LadderOptions {
    pub device: DeviceChoice,
    pub repeat: usize,
    /// Largest rung: 0 = up to 437k, 1 = + 1.75M, 2 = + 7M (midpoint-subdivided in memory).
    pub max_subdivide: u32,
    /// Noisy spheres of these icosphere levels too.
    pub spheres: Vec<u32>,
    pub out: Option<PathBuf>,
    pub json: bool,
}

/// One rung and one variant.
#[derive(Clone, Debug, Serialize)]
pub struct LadderRecord {
    #[serde(flatten)]
    pub point: VariantPoint,
    /// At one iteration a frame.
    #[serde(flatten)]
    pub costs: KernelCosts,
    pub ns_per_vertex_iteration: f64,
    pub state_bytes_per_vertex: f64,
}

/// The ladder's meshes (those whose files are present) as (spec, subdivide levels).
pub fn ladder_meshes(max_subdivide: u32, spheres: &[u32]) -> Vec<(String, u32)> {
    let mut v: Vec<(String, u32)> = Vec::new();
    for f in [
        "assets/dragon_5k.obj",
        "assets/dragon_23k.obj",
        "assets/big/dragon_vrip_res2.ply.gz",
        "assets/big/dragon_vrip.ply.gz",
    ] {
        if std::path::Path::new(f).exists() {
            v.push((f.into(), 0));
        } else {
            eprintln!("ladder: {f} missing (scripts/fetch-assets.sh fetches it); skipped");
        }
    }
    if std::path::Path::new("assets/big/dragon_vrip.ply.gz").exists() {
        for l in 1..=max_subdivide.min(2) {
            v.push(("assets/big/dragon_vrip.ply.gz".into(), l));
        }
    }
    for &l in spheres {
        v.push((format!("sphere:{l}"), 0));
    }
    v
}

/// `pbrcl bench ladder` (also `pbrcl bench --ladder`).
pub fn ladder(args: &LadderOptions) -> anyhow::Result<()> {
    record::claim_results_dir(args.out.as_deref())?;
    let Some(dev) = device::choose(args.device)? else {
        anyhow::bail!("the ladder needs an OpenCL device");
    };
    let ctx = ClContext::new(&dev)?;
    let copy_gbps = super::copy_bandwidth(&ctx, 256 << 20, 10)?;
    let prov = Provenance::new(&dev, "kernels");
    let mut records = Vec::new();
    let variants = [
        Variant::default(),
        Variant {
            layout: NormalsLayout::Ring,
            order: Order::Rcm,
            ..Default::default()
        },
    ];
    for (spec, levels) in ladder_meshes(args.max_subdivide, &args.spheres) {
        let mesh = super::frame::load_mesh(Some(&spec), levels)?;
        // Per rung: on a shared machine the copy bandwidth drifts between rungs.
        let copy_gbps = super::copy_bandwidth(&ctx, 256 << 20, 10)?;
        let n = mesh.positions.len();
        let repeat = if n > 3_000_000 {
            args.repeat.min(10)
        } else {
            args.repeat
        };
        for v in variants {
            let (lap, nrm, s) = time_variant(&ctx, &mesh, v, repeat)?;
            let (step, nm) = (median(&lap), median(&nrm));
            let bytes = (s.bytes.laplacian, s.bytes.normals);
            let r = LadderRecord {
                point: VariantPoint::new(&prov, &mesh, v.label(), v),
                costs: KernelCosts::new(copy_gbps, (&lap, &nrm), bytes, 1),
                ns_per_vertex_iteration: 2.0 * step * 1e6 / n as f64,
                state_bytes_per_vertex: s.state_bytes_per_vertex(),
            };
            eprintln!(
                "  {:<40} {:>9} v  {:<36} iteration {:>9.3} ms  normals {:>9.3} ms",
                r.point.mesh, n, r.point.label, r.costs.iteration_ms, nm
            );
            records.push(r);
        }
    }
    record::publish(args.out.as_deref(), "ladder", &records)?;
    if args.json {
        return record::print_json(&records);
    }
    println!(
        "ladder — {} | copy {:.1} GB/s | commit {}",
        prov.device, copy_gbps, prov.commit
    );
    println!(
        "{:<40} {:>9} {:<12} {:>12} {:>6} {:>11} {:>6} {:>10} {:>8}",
        "mesh",
        "vertices",
        "layout",
        "iteration ms",
        "%copy",
        "normals ms",
        "%copy",
        "frame ms",
        "ns/v·it"
    );
    for r in &records {
        println!(
            "{:<40} {:>9} {:<12} {:>12.3} {:>5.0}% {:>11.3} {:>5.0}% {:>10.3} {:>8.2}",
            r.point.mesh,
            r.point.vertices,
            format!("{:?}/{:?}", r.point.variant.layout, r.point.variant.order),
            r.costs.iteration_ms,
            100.0 * r.costs.laplacian_fraction_of_copy,
            r.costs.normals_ms.median,
            100.0 * r.costs.normals_fraction_of_copy,
            r.costs.frame_ms,
            r.ns_per_vertex_iteration
        );
    }
    Ok(())
}
