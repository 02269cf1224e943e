//! Kernel benchmarks: time per Laplacian sub-step and per normals pass from CL profiling
//! events, and each kernel's effective bandwidth — the bytes it must move (from the mesh's
//! sizes) over its time — as a fraction of the device's copy bandwidth measured in the same run.
//!
//! What lives here: every `pbrcl bench` job (the §6.1 frame table in `frame`, kernels,
//! layout variants and the ladder, memory, whole commands in `e2e`) and their records.
//! It may import anything in the library; only the command line (`cli/bench*.rs`) imports it.

pub mod e2e;
pub mod frame;
pub mod frame_setup;
pub mod gltf_read;
pub mod memory;
pub mod record;
pub mod stability_grid;
pub mod user_frame;
pub mod variant_chain;
pub mod variants;

use std::path::PathBuf;

/// The most frames a command's `--frames` (or `--warmup`) may ask for: hours of frames at
/// 60 fps, and their per-frame samples stay a few MB (issue 24: `--frames 4294967295`
/// aborted on a 34 GB allocation).
pub const MAX_FRAMES: u64 = 1_000_000;

/// `--FLAG N` within 1 ..= [`MAX_FRAMES`], or the message with the fix.
pub fn check_frames(flag: &str, n: u64) -> anyhow::Result<()> {
    if n == 0 || n > MAX_FRAMES {
        anyhow::bail!("--{flag} {n}: give 1 to {MAX_FRAMES} frames\n  fix: e.g. --{flag} 100");
    }
    Ok(())
}

use ocl::core::{self, Event, MemFlags, ProfilingInfo};
use serde::Serialize;

use crate::compute::chain::MeshInput;
use crate::compute::{
    device, median, percentile, Chain, ChainConfig, ClContext, ComputeError, DeviceChoice,
    Precision, Strategy,
};
use crate::mesh::{generate, subdivide, Mesh, Topology};
use crate::params::{Method, NormalWeighting, Weights};

#[derive(Clone, Debug)]
pub struct KernelBenchOptions {
    /// Meshes to time; noisy spheres of ≈ 41k and 655k vertices when none are given.
    pub meshes: Vec<PathBuf>,
    pub device: DeviceChoice,
    pub precision: Precision,
    pub weights: Weights,
    /// Timed repetitions of each kernel (after one warm-up).
    pub repeat: usize,
    /// Work-group size.
    pub work_group: usize,
    /// Also time each mesh midpoint-subdivided 1..=N times (437k → 1.75M → 7M vertices),
    /// made in memory so big meshes need not be shipped.
    pub subdivide: u32,
    /// Print JSON records instead of the table.
    pub json: bool,
}

/// Bytes a kernel must move at the least: every array it reads or writes, each once.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct KernelBytes {
    pub laplacian: u64,
    pub face_normals: u64,
    pub vertex_normals: u64,
}

/// The byte floor of the chain for a mesh of `n` vertices, `nf` faces, `nnz` 1-ring entries
/// and `nvf` vertex→face entries: Laplacian = positions in + out, one CSR offset and the
/// neighbour ids (≈ 60 B/vertex at float4 and ~6 neighbours: 16 + 16 + 4 + 6·4); face
/// normals = positions in, 3 indices, a normal out per face; vertex normals = the
/// vertex→face CSR, face normals in, a normal out per vertex.
pub fn kernel_bytes(precision: Precision, n: u64, nf: u64, nnz: u64, nvf: u64) -> KernelBytes {
    let r4 = precision.real4_bytes() as u64;
    KernelBytes {
        laplacian: 2 * r4 * n + 4 * (n + 1) + 4 * nnz,
        face_normals: r4 * n + 12 * nf + r4 * nf,
        vertex_normals: 4 * (n + 1) + 4 * nvf + r4 * nf + r4 * n,
    }
}

/// One mesh's result.
#[derive(Clone, Debug, Serialize)]
pub struct KernelRecord {
    pub mesh: String,
    pub vertices: usize,
    pub faces: usize,
    pub device: String,
    pub precision: Precision,
    pub weights: Weights,
    pub work_group: usize,
    pub copy_gbps: f64,
    pub laplacian_ms: f64,
    pub laplacian_p95_ms: f64,
    pub normals_ms: f64,
    pub laplacian_gbps: f64,
    pub normals_gbps: f64,
    pub laplacian_fraction_of_copy: f64,
    pub normals_fraction_of_copy: f64,
    pub bytes: KernelBytes,
}

/// Device copy bandwidth in GB/s (read + write counted), median of `repeat` copies.
pub fn copy_bandwidth(ctx: &ClContext, bytes: usize, repeat: usize) -> Result<f64, ComputeError> {
    let words = bytes / 4;
    let flags = MemFlags::new().read_write();
    // SAFETY: no host pointer is passed (`None`), so the buffers own their storage; `words`
    // u32s of `ctx.context`, used only on its queue while `a` and `b` live.
    let (a, b) = unsafe {
        (
            core::create_buffer::<_, u32>(&ctx.context, flags, words, None)?,
            core::create_buffer::<_, u32>(&ctx.context, flags, words, None)?,
        )
    };
    core::enqueue_fill_buffer(
        &ctx.queue,
        &a,
        1u32,
        0,
        words,
        None::<Event>,
        None::<&mut Event>,
        None,
    )?;
    let mut ms = Vec::new();
    for i in 0..repeat + 1 {
        let mut ev = Event::null();
        core::enqueue_copy_buffer::<u32, _, _, _>(
            &ctx.queue,
            &a,
            &b,
            0,
            0,
            words,
            None::<Event>,
            Some(&mut ev),
        )?;
        core::finish(&ctx.queue)?;
        let t0 = core::get_event_profiling_info(&ev, ProfilingInfo::Start)?.time()?;
        let t1 = core::get_event_profiling_info(&ev, ProfilingInfo::End)?.time()?;
        if i > 0 {
            ms.push((t1 - t0) as f64 * 1e-6);
        }
    }
    Ok(2.0 * (words * 4) as f64 / (median(&ms) * 1e-3) / 1e9)
}

/// Times the kernels on one mesh.
pub fn time_mesh(
    ctx: &ClContext,
    mesh: &Mesh,
    args: &KernelBenchOptions,
    copy_gbps: f64,
) -> Result<KernelRecord, ComputeError> {
    let topo = Topology::build(mesh.positions.len(), &mesh.triangles);
    let mut s = Chain::new(
        ctx,
        MeshInput {
            positions: &mesh.positions,
            centre: mesh.centre(),
            triangles: &mesh.triangles,
            topology: &topo,
            pinned: None,
        },
        ChainConfig {
            precision: args.precision,
            weights: args.weights,
            normal_weighting: NormalWeighting::Area,
            strategy: Strategy {
                work_group: args.work_group,
                ..Strategy::of(crate::params::Layout::Csr)
            },
        },
    )?;
    let method = Method::DEFAULT;
    s.iterate(method, 1)?;
    s.recompute_normals()?;
    s.finish()?;
    s.clear_timings();
    for _ in 0..args.repeat {
        s.iterate(method, 1)?;
        s.recompute_normals()?;
        s.finish()?;
    }
    let t = s.timings();
    let normals = t.normals_ms();
    let bytes = kernel_bytes(
        args.precision,
        mesh.positions.len() as u64,
        mesh.triangles.len() as u64,
        topo.neighbours.len() as u64,
        topo.faces.len() as u64,
    );
    let lap = median(&t.laplacian_ms);
    let nrm = median(&normals);
    let gbps = |b: u64, ms: f64| b as f64 / (ms * 1e-3) / 1e9;
    Ok(KernelRecord {
        mesh: mesh.source.clone(),
        vertices: mesh.positions.len(),
        faces: mesh.triangles.len(),
        device: ctx.device.label(),
        precision: args.precision,
        weights: args.weights,
        work_group: args.work_group,
        copy_gbps,
        laplacian_ms: lap,
        laplacian_p95_ms: percentile(&t.laplacian_ms, 0.95),
        normals_ms: nrm,
        laplacian_gbps: gbps(bytes.laplacian, lap),
        normals_gbps: gbps(bytes.face_normals + bytes.vertex_normals, nrm),
        laplacian_fraction_of_copy: gbps(bytes.laplacian, lap) / copy_gbps,
        normals_fraction_of_copy: gbps(bytes.face_normals + bytes.vertex_normals, nrm) / copy_gbps,
        bytes,
    })
}

/// `pbrcl bench kernels`.
pub fn kernels(args: &KernelBenchOptions) -> anyhow::Result<()> {
    let Some(dev) = device::choose(args.device)? else {
        anyhow::bail!(
            "the kernel benchmark needs an OpenCL device\n  fix: use --device auto, gpu or pocl"
        );
    };
    let ctx = ClContext::new(&dev)?;
    let copy_gbps = copy_bandwidth(&ctx, 256 << 20, 10)?;
    let meshes: Vec<Mesh> = if args.meshes.is_empty() {
        vec![
            generate::noisy_sphere(6, 1.0, 0.01, 1),
            generate::noisy_sphere(8, 1.0, 0.01, 1),
        ]
    } else {
        // `sphere:L` and `torus:RINGSxSIDES` as the other benches take them.
        args.meshes
            .iter()
            .map(|p| frame::load_mesh(Some(&p.to_string_lossy()), 0))
            .collect::<anyhow::Result<_>>()?
    };
    let mut records = Vec::new();
    for m in &meshes {
        records.push(time_mesh(&ctx, m, args, copy_gbps)?);
        let mut fine = m.clone();
        for level in 1..=args.subdivide.min(3) {
            let (p, t) = subdivide::midpoint(&fine.positions, &fine.triangles);
            fine.positions = p;
            fine.triangles = t;
            fine.triangle_texcoords = None;
            fine.source = format!("{} ÷{level}", m.source);
            records.push(time_mesh(&ctx, &fine, args, copy_gbps)?);
        }
    }
    if args.json {
        return record::print_json(&records);
    }
    println!(
        "device: {}   copy bandwidth {:.1} GB/s (read + write, 256 MiB, median of 10)",
        dev.label(),
        copy_gbps
    );
    println!(
        "{:<44} {:>9} {:>12} {:>10} {:>8} {:>12} {:>10} {:>8}",
        "mesh", "vertices", "laplace ms", "GB/s", "% copy", "normals ms", "GB/s", "% copy"
    );
    for r in &records {
        println!(
            "{:<44} {:>9} {:>12.4} {:>10.1} {:>7.1}% {:>12.4} {:>10.1} {:>7.1}%",
            truncate(&r.mesh, 44),
            r.vertices,
            r.laplacian_ms,
            r.laplacian_gbps,
            100.0 * r.laplacian_fraction_of_copy,
            r.normals_ms,
            r.normals_gbps,
            100.0 * r.normals_fraction_of_copy
        );
    }
    Ok(())
}

fn truncate(s: &str, n: usize) -> String {
    let c: Vec<char> = s.chars().collect();
    if c.len() <= n {
        s.to_string()
    } else {
        format!("…{}", c[c.len() - (n - 1)..].iter().collect::<String>())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn byte_counts_match_the_design_floor() {
        // 1M vertices, 2M faces, 6 neighbours each, 6 faces each.
        let b = kernel_bytes(Precision::F32, 1_000_000, 2_000_000, 6_000_000, 6_000_000);
        assert_eq!(b.laplacian, 32_000_000 + 4_000_004 + 24_000_000); // ≈ 60 B/vertex
        assert_eq!(b.face_normals, 16_000_000 + 24_000_000 + 32_000_000);
        assert_eq!(
            b.vertex_normals,
            4_000_004 + 24_000_000 + 32_000_000 + 16_000_000
        );
        let d = kernel_bytes(Precision::F64, 1, 0, 0, 0);
        assert_eq!(d.laplacian, 64 + 8);
    }
}
