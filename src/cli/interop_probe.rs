//! `pbrcl interop-probe` (hidden): the GPU-machine check of an interop backend.
//!
//! 1. Runs `--frames` frames of MeshSmoothing through `--interop` (default external-memory)
//!    and through host-copy, reads each GL position/normal VBO back, and compares both bit for
//!    bit with the kernels alone on plain CL buffers (same device, same calls, the layout the
//!    component runs: `--layout`, ring by default, against a plain `Chain` of the same
//!    layout).
//!    The kernels alone run after every GL phase.
//! 2. Times the bare bracket: `acquire` (glFinish + acquire) → `release` (release + wait),
//!    nothing between, `--cycles` times, and prints the median and p95.
//! 3. Tears everything down piece by piece and checks after each that GL still works (a CL
//!    context or the last Vulkan instance going away must not take the EGL display with it).
//! 4. `--compare-png A B` only compares two PNGs (max |Δ| per channel, differing pixels).
//!
//! Prints one JSON object; exits non-zero when any comparison fails.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;
use glow::HasContext;

use pbrcl::compute::ClContext;
use pbrcl::compute::{median, percentile, DeviceChoice};
use pbrcl::engine::components::{MeshSmoothing, SmoothingSettings};
use pbrcl::interop::{self, InteropChoice};
use pbrcl::mesh::Mesh;
use pbrcl::platform::{GlBackend, GlContext, HeadlessContext};
use pbrcl::render::GpuMesh;
use pbrcl::smoothing::Layout;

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
    #[arg(long, value_enum, default_value_t = Layout::default())]
    pub layout: Layout,
    /// Smoothing frames for the bit-exact comparison.
    #[arg(long, default_value_t = 20, allow_negative_numbers = true)]
    pub frames: usize,
    /// Bare acquire/release cycles for the overhead figure.
    #[arg(long, default_value_t = 500, allow_negative_numbers = true)]
    pub cycles: usize,
    /// Compare two PNGs and exit.
    #[arg(long, num_args = 2, value_names = ["A", "B"])]
    pub compare_png: Option<Vec<PathBuf>>,
}

/// Differing words between the buffers (`got`, render vertices in the GpuMesh's slots) and
/// the kernels alone (`want`, in the mesh's order): each slot against the vertex it shows
/// (through a ring renumbering and UV-seam copies).
fn mismatches(gpu: &GpuMesh, got: &[u32], want: &[u32]) -> usize {
    (0..gpu.vertex_count)
        .map(|r| {
            let w = gpu.mesh_vertex(r);
            (0..4)
                .filter(|&k| got[4 * r + k] != want[4 * w + k])
                .count()
        })
        .sum()
}

/// One backend's GL buffers after the frames, and its median timings.
struct Measured {
    name: String,
    pos: Vec<u32>,
    nrm: Vec<u32>,
    kernels_ms: f64,
    overhead_ms: f64,
}

/// "ok" when the context can be made current and a VAO created, else what failed.
fn gl_works(ctx: &HeadlessContext) -> String {
    if let Err(e) = ctx.make_current() {
        return format!("make_current: {e}");
    }
    let gl = ctx.gl();
    // SAFETY: a VAO of the current context, deleted at once.
    match unsafe { gl.create_vertex_array() } {
        Ok(v) => {
            // SAFETY: `v` was just made by this current context and is not used again.
            unsafe { gl.delete_vertex_array(v) };
            // SAFETY: glGetError takes no arguments and only reads the context's error flag.
            match unsafe { gl.get_error() } {
                glow::NO_ERROR => "ok".into(),
                e => format!("glGetError 0x{e:04x}"),
            }
        }
        Err(e) => format!("glCreateVertexArrays: {e}"),
    }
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
        params: pbrcl::params::SmoothingParams {
            layout: args.layout,
            ..Default::default()
        },
        ..SmoothingSettings::default()
    };

    let mut report = serde_json::Map::new();
    report.insert("mesh".into(), path.display().to_string().into());
    report.insert("vertices".into(), mesh.positions.len().into());
    report.insert("gl".into(), ctx.info().renderer.clone().into());
    report.insert("frames".into(), args.frames.into());
    report.insert(
        "layout".into(),
        serde_json::to_value(settings.device_layout())?,
    );
    let mut ok = true;
    // Everything stays alive until every measurement is taken: on NVIDIA, tearing down a
    // Vulkan instance or a CL context can uninitialise the process's EGL display (a known
    // driver behaviour, e.g. Smithay issue #1804), which would break every later GL call.
    // The teardown is checked last, step by step (`teardown` in the report).
    let mut measured: Vec<Measured> = Vec::new();
    let mut alive: Vec<(String, MeshSmoothing, GpuMesh)> = Vec::new();
    for choice in [args.interop, InteropChoice::HostCopy] {
        let mut gpu = GpuMesh::upload(gl, &mesh)
            .with_context(|| format!("uploading the mesh to GL for --interop {choice}"))?;
        let mut c = MeshSmoothing::new(&ctx, &mut gpu, &mesh, settings, choice, args.device)
            .with_context(|| format!("--interop {choice}"))?;
        let (mut kernels, mut overhead) = (Vec::new(), Vec::new());
        for _ in 0..args.frames {
            let t = c.step(gl)?;
            kernels.push(t.kernels_ms());
            overhead.push(t.overhead_ms());
        }
        let pos = gpu.read_vec4_words(gl, gpu.position_vbo);
        let nrm = gpu.read_vec4_words(gl, gpu.normal_vbo);
        let name = c.backend().to_string();
        measured.push(Measured {
            name: name.clone(),
            pos,
            nrm,
            kernels_ms: median(&kernels),
            overhead_ms: median(&overhead),
        });
        alive.push((name, c, gpu));
    }

    // The bare bracket, nothing between acquire and release.
    let mut gpu = GpuMesh::upload(gl, &mesh)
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

    // The kernels alone on plain CL buffers of the same device, after all GL work (so a
    // driver that disturbs EGL when a CL context comes and goes cannot spoil the GL phases).
    let dev = pbrcl::compute::device::choose(args.device)?
        .context("--device cpu has no OpenCL device")?;
    let cl = ClContext::new(&dev)?;
    let (rp, rn) = MeshSmoothing::kernels_alone(&cl, &mesh, &settings, args.frames)?;
    let ref_p: Vec<u32> = rp.iter().map(|x| x.to_bits()).collect();
    let ref_n: Vec<u32> = rn.iter().map(|x| x.to_bits()).collect();

    report.insert("cl".into(), dev.label().into());
    let mut results: Vec<(String, Vec<u32>, Vec<u32>)> = Vec::new();
    for (m, (_, _, gpu)) in measured.into_iter().zip(&alive) {
        let Measured {
            name,
            pos,
            nrm,
            kernels_ms,
            overhead_ms,
        } = m;
        let (bp, bn) = (mismatches(gpu, &pos, &ref_p), mismatches(gpu, &nrm, &ref_n));
        ok &= bp == 0 && bn == 0;
        report.insert(
            format!("{name}_vs_kernels_alone"),
            serde_json::json!({
                "position_words_differing": bp,
                "normal_words_differing": bn,
                "bit_exact": bp == 0 && bn == 0,
                "median_kernels_ms": kernels_ms,
                "median_component_overhead_ms": overhead_ms,
            }),
        );
        // Compared in the mesh's order (both components renumber alike, but need not).
        results.push((
            name,
            gpu.in_uploaded_order(&pos),
            gpu.in_uploaded_order(&nrm),
        ));
    }
    if let [(a, pa, na), (b, pb, nb)] = &results[..] {
        let same = pa == pb && na == nb;
        ok &= same;
        report.insert(format!("{a}_equals_{b}_gl_buffers"), same.into());
    }

    // Teardown, one piece at a time, checking after each that GL still works.
    let mut teardown = Vec::new();
    let mut gl_survived = true;
    let mut step = |what: &str| {
        let verdict = gl_works(&ctx);
        gl_survived &= verdict == "ok";
        teardown.push(serde_json::json!({ "after": what, "gl": verdict }));
    };
    step("all measurements and the kernels alone (nothing torn down yet)");
    drop(ClContext::new(&dev)?);
    step("creating and releasing another plain CL context");
    let vk = pbrcl::interop::vulkan::VulkanDevice::list()
        .map(|v| v.len())
        .map_err(|e| e.to_string());
    step(&format!(
        "creating and destroying a Vulkan instance ({vk:?} devices)"
    ));
    backend.destroy(gl);
    drop(backend);
    gpu.destroy(gl);
    step("destroying the bare-cycle backend");
    for (name, mut c, gpu) in alive {
        pbrcl::engine::Component::destroy(&mut c, gl);
        drop(c);
        gpu.destroy(gl);
        step(&format!("destroying the {name} component"));
    }
    drop(cl);
    step("releasing the kernels-alone CL context");
    report.insert("teardown".into(), serde_json::Value::Array(teardown));
    report.insert("gl_survives_teardown".into(), gl_survived.into());
    ok &= gl_survived;
    println!("{}", serde_json::Value::Object(report));
    if !ok {
        bail!("the GL buffers differ from the kernels alone or between backends");
    }
    Ok(())
}
