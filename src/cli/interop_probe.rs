//! `pbrcl interop-probe` (hidden): the GPU-machine check of an interop backend.
//!
//! 1. Runs `--frames` frames of MeshSmoothing through `--interop` (default external-memory)
//!    and through host-copy, reads each GL position/normal VBO back, and compares both bit for
//!    bit with the kernels alone on plain CL buffers (same device, same calls, the layout the
//!    component runs: `--layout`, ring by default, against a `VariantSmoother` of the same
//!    variant; csr against a `Smoother`).
//! 2. Times the bare bracket: `acquire` (glFinish + acquire) → `release` (release + wait),
//!    nothing between, `--cycles` times, and prints the median and p95.
//! 3. `--compare-png A B` only compares two PNGs (max |Δ| per channel, differing pixels).
//!
//! Prints one JSON object; exits non-zero when any comparison fails.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;
use glow::HasContext;

use pbrcl::compute::smoother::ClContext;
use pbrcl::compute::variants::VariantSmoother;
use pbrcl::compute::{median, percentile, DeviceChoice, Precision, Smoother};
use pbrcl::engine::components::{MeshSmoothing, SmoothingSettings};
use pbrcl::interop::{self, InteropChoice};
use pbrcl::mesh::{Mesh, Topology};
use pbrcl::params::{NormalWeighting, Weights};
use pbrcl::platform::{GlBackend, GlContext, HeadlessContext};
use pbrcl::render::GpuMesh;
use pbrcl::smoothing::{self, Layout};

#[derive(Args, Debug)]
pub struct InteropProbeArgs {
    /// Mesh to smooth (OBJ/PLY).
    pub input: Option<PathBuf>,
    /// Backend to check against host-copy and the kernels alone.
    #[arg(long, value_enum, default_value_t = InteropChoice::ExternalMemory)]
    pub interop: InteropChoice,
    #[arg(long, value_enum, default_value_t = DeviceChoice::Gpu)]
    pub device: DeviceChoice,
    #[arg(long, value_enum, default_value_t = GlBackend::Egl)]
    pub gl: GlBackend,
    /// Device layout of the component (and of the kernels alone it is compared with).
    #[arg(long, value_enum, default_value_t = pbrcl::smoothing::LIVE_DEFAULT)]
    pub layout: Layout,
    /// Smoothing frames for the bit-exact comparison.
    #[arg(long, default_value_t = 20)]
    pub frames: usize,
    /// Bare acquire/release cycles for the overhead figure.
    #[arg(long, default_value_t = 500)]
    pub cycles: usize,
    /// Compare two PNGs and exit.
    #[arg(long, num_args = 2, value_names = ["A", "B"])]
    pub compare_png: Option<Vec<PathBuf>>,
}

fn read_vbo(gl: &glow::Context, vbo: glow::Buffer, vertices: usize) -> Vec<u32> {
    let mut bytes = vec![0u8; vertices * 16];
    // SAFETY: the buffer holds `vertices` vec4s (VertexBuffers::bytes).
    unsafe {
        gl.bind_buffer(glow::ARRAY_BUFFER, Some(vbo));
        gl.get_buffer_sub_data(glow::ARRAY_BUFFER, 0, &mut bytes);
        gl.bind_buffer(glow::ARRAY_BUFFER, None);
    }
    bytes
        .chunks_exact(4)
        .map(|b| u32::from_ne_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

/// Differing words of the welded part and of the seam copies (against their welded source).
fn mismatches(gpu: &GpuMesh, got: &[u32], want: &[u32]) -> usize {
    let welded = gpu.welded_count;
    let mut bad = (0..4 * welded).filter(|&i| got[i] != want[i]).count();
    for r in welded..gpu.vertex_count {
        let w = gpu.position_of[r] as usize;
        bad += (0..4)
            .filter(|&k| got[4 * r + k] != want[4 * w + k])
            .count();
    }
    bad
}

fn compare_png(a: &PathBuf, b: &PathBuf) -> anyhow::Result<bool> {
    let ia = image::open(a)
        .with_context(|| a.display().to_string())?
        .to_rgba8();
    let ib = image::open(b)
        .with_context(|| b.display().to_string())?
        .to_rgba8();
    if ia.dimensions() != ib.dimensions() {
        println!(
            "{{\"png_equal\":false,\"reason\":\"sizes {:?} vs {:?}\"}}",
            ia.dimensions(),
            ib.dimensions()
        );
        return Ok(false);
    }
    let (mut max, mut pixels) = (0u8, 0usize);
    for (p, q) in ia.pixels().zip(ib.pixels()) {
        let d =
            p.0.iter()
                .zip(q.0)
                .map(|(x, y)| x.abs_diff(y))
                .max()
                .unwrap_or(0);
        max = max.max(d);
        pixels += usize::from(d > 0);
    }
    let raw_equal = std::fs::read(a)? == std::fs::read(b)?;
    println!(
        "{{\"png_equal\":{},\"files_bytewise_equal\":{raw_equal},\"max_abs_delta\":{max},\"differing_pixels\":{pixels}}}",
        max == 0
    );
    Ok(max == 0)
}

pub fn run(args: InteropProbeArgs) -> anyhow::Result<()> {
    if let Some(p) = &args.compare_png {
        if !compare_png(&p[0], &p[1])? {
            bail!("the PNGs differ");
        }
        return Ok(());
    }
    let path = args
        .input
        .clone()
        .unwrap_or_else(|| PathBuf::from("assets/big/dragon_vrip.ply.gz"));
    let mesh = Mesh::load(&path).with_context(|| path.display().to_string())?;
    let ctx = HeadlessContext::new(args.gl)?;
    let gl = ctx.gl();
    let settings = SmoothingSettings {
        layout: args.layout,
        ..SmoothingSettings::default()
    };

    // The kernels alone on plain CL buffers of the same device.
    let dev = pbrcl::compute::device::choose(args.device)?
        .context("--device cpu has no OpenCL device")?;
    let cl = ClContext::new(&dev)?;
    let (rp, rn): (Vec<f32>, Vec<f32>) = match settings.device_layout() {
        Layout::Csr => {
            let topo = Topology::build(mesh.positions.len(), &mesh.triangles);
            let mut alone = Smoother::new(
                &cl,
                &mesh.positions,
                mesh.centre(),
                &topo,
                &mesh.triangles,
                Precision::F32,
                Weights::Uniform,
                NormalWeighting::Area,
            )?;
            alone.recompute_normals()?;
            for _ in 0..args.frames {
                alone.iterate(settings.method, settings.iterations_per_frame)?;
                alone.recompute_normals()?;
            }
            alone.read_raw_f32()?
        }
        Layout::Ring => {
            let mut alone = VariantSmoother::new(
                &cl,
                &mesh.positions,
                mesh.centre(),
                &mesh.triangles,
                smoothing::ring_variant(Precision::F32, Weights::Uniform, NormalWeighting::Area),
            )?;
            alone.recompute_normals()?;
            for _ in 0..args.frames {
                alone.iterate(settings.method, settings.iterations_per_frame)?;
                alone.recompute_normals()?;
            }
            let (p, n) = alone.read_raw_f32()?;
            (p.concat(), n.concat())
        }
    };
    let ref_p: Vec<u32> = rp.iter().map(|x| x.to_bits()).collect();
    let ref_n: Vec<u32> = rn.iter().map(|x| x.to_bits()).collect();

    let mut report = serde_json::Map::new();
    report.insert("mesh".into(), path.display().to_string().into());
    report.insert("vertices".into(), mesh.positions.len().into());
    report.insert("gl".into(), ctx.info().renderer.clone().into());
    report.insert("cl".into(), dev.label().into());
    report.insert("frames".into(), args.frames.into());
    report.insert(
        "layout".into(),
        serde_json::to_value(settings.device_layout())?,
    );
    let mut ok = true;
    let mut results: Vec<(String, Vec<u32>, Vec<u32>)> = Vec::new();
    for choice in [args.interop, InteropChoice::HostCopy] {
        // Creating or destroying CL and Vulkan contexts may leave no GL context current on
        // some drivers; make ours current again before each phase.
        ctx.make_current()?;
        let mut gpu = GpuMesh::upload(gl, &mesh)
            .map_err(anyhow::Error::msg)
            .with_context(|| format!("uploading the mesh to GL for --interop {choice}"))?;
        let mut c = MeshSmoothing::new(&ctx, &mut gpu, &mesh, settings, choice, args.device)
            .with_context(|| format!("--interop {choice}"))?;
        let (mut kernels, mut overhead) = (Vec::new(), Vec::new());
        for _ in 0..args.frames {
            let t = c.step(gl)?;
            kernels.push(t.kernels_ms());
            overhead.push(t.overhead_ms());
        }
        let pos = read_vbo(gl, gpu.position_vbo, gpu.vertex_count);
        let nrm = read_vbo(gl, gpu.normal_vbo, gpu.vertex_count);
        let (bp, bn) = (
            mismatches(&gpu, &pos, &ref_p),
            mismatches(&gpu, &nrm, &ref_n),
        );
        ok &= bp == 0 && bn == 0;
        let name = c.backend().to_string();
        report.insert(
            format!("{name}_vs_kernels_alone"),
            serde_json::json!({
                "position_words_differing": bp,
                "normal_words_differing": bn,
                "bit_exact": bp == 0 && bn == 0,
                "median_kernels_ms": median(&kernels),
                "median_component_overhead_ms": median(&overhead),
            }),
        );
        results.push((name, pos, nrm));
        pbrcl::engine::Component::destroy(&mut c, gl);
        gpu.destroy(gl);
    }
    if let [(a, pa, na), (b, pb, nb)] = &results[..] {
        let same = pa == pb && na == nb;
        ok &= same;
        report.insert(format!("{a}_equals_{b}_gl_buffers"), same.into());
    }

    // The bare bracket, nothing between acquire and release.
    ctx.make_current()?;
    let mut gpu = GpuMesh::upload(gl, &mesh)
        .map_err(anyhow::Error::msg)
        .context("uploading the mesh to GL for the bare acquire/release cycles")?;
    let (mut backend, _) = interop::create(args.interop, &ctx, args.device, &mut gpu)?;
    let mut cycle = Vec::with_capacity(args.cycles);
    for _ in 0..args.cycles {
        let t0 = Instant::now();
        backend.acquire(gl)?;
        backend.release(gl, None)?;
        cycle.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    report.insert(
        "bare_cycle".into(),
        serde_json::json!({
            "backend": backend.kind().to_string(),
            "what": "glFinish + acquire + release + wait (no kernel)",
            "cycles": args.cycles,
            "median_ms": median(&cycle),
            "p95_ms": percentile(&cycle, 0.95),
        }),
    );
    backend.destroy(gl);
    drop(backend);
    gpu.destroy(gl);
    println!("{}", serde_json::Value::Object(report));
    if !ok {
        bail!("the GL buffers differ from the kernels alone or between backends");
    }
    Ok(())
}
