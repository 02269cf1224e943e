//! `pbrcl bench frame` (the default of `pbrcl bench`): the thesis' §6.1 table on one mesh.
//!
//! Three phases on the same mesh, each a warm-up then `--frames` timed frames:
//! 1. kernels alone: λ → μ (× iterations per frame) → face → vertex normals on a plain CL
//!    context, CL profiling events;
//! 2. rendering alone (smoothing off): the default scene with this mesh, PBR at
//!    `--width`×`--height` into an offscreen framebuffer, `GL_TIME_ELAPSED` per frame and the
//!    host wall time of a whole frame (to `glFinish`), giving fps;
//! 3. smoothing on while rendering: the [`MeshSmoothing`] component (the interop engineer's)
//!    steps the chain into the GL buffers each frame, then the same render; kernel times from
//!    its CL events, interop overhead (acquire + release) from its host timings.

use std::rc::Rc;

use anyhow::Context as _;
use serde::Serialize;

use super::frame_setup::{offscreen, scene_with, TimedFrame, Timer};
pub use super::frame_setup::{FrameOptions, IndexOrder};
use super::record::{self, Provenance, Stat};
use super::variant_chain::{NormalsLayout, Variant, VariantChain};
use crate::compute::{device, ClContext, Precision};
use crate::engine::components::{MeshSmoothing, SmoothingSettings};
use crate::engine::{FrameInfo, FrameLoop};
use crate::mesh::RenderVertices;
use crate::mesh::{generate, subdivide, Mesh, Topology};
use crate::params::{Layout, SmoothingParams};
use crate::params::{Method, NormalWeighting, Weights};
use crate::platform::{GlContext, HeadlessContext};
use crate::render::core::gpu_mesh::OrderStats;
use crate::render::{GpuMesh, PbrPass, RenderTarget};

/// One §6.1 table.
#[derive(Clone, Debug, Serialize)]
pub struct FrameRecord {
    #[serde(flatten)]
    pub provenance: Provenance,
    pub mesh: String,
    pub vertices: usize,
    pub faces: usize,
    pub width: u32,
    pub height: u32,
    pub samples: u32,
    pub frames: usize,
    pub warmup: usize,
    pub iterations_per_frame: usize,
    pub weights: Weights,
    /// The device layout both phases ran.
    pub layout: Layout,
    /// Whether the mesh was shuffled first (`--shuffle`).
    pub shuffled: bool,
    /// The triangle order drawn, and its ACMR/ATVR/overfetch (meshoptimizer's analyzers).
    pub index_order: IndexOrder,
    pub draw_order: Option<OrderStats>,
    /// Device copy bandwidth measured in this run (GB/s, read + write).
    pub copy_gbps: f64,
    /// All Laplacian sub-steps of a frame, kernels alone.
    pub smoothing_alone_ms: Stat,
    /// The same while rendering (MeshSmoothing's CL events).
    pub smoothing_with_render_ms: Option<Stat>,
    /// Median with rendering over median alone (the thesis: 2.15 / 1.6 = 1.34).
    pub render_slowdown: Option<f64>,
    pub normals_alone_ms: Stat,
    pub normals_with_render_ms: Option<Stat>,
    /// Publishing into the GL buffers while rendering: the copy back after odd sub-step
    /// counts + the UV-seam gather (0 for Taubin on a seamless mesh).
    pub publish_with_render_ms: Option<Stat>,
    /// Laplacian + normals (+ publish) per frame while rendering; kernels alone if no render.
    pub compute_per_frame_ms: Stat,
    /// GL_TIME_ELAPSED of the render, smoothing off / on.
    pub gl_render_off_ms: Option<Stat>,
    pub gl_render_on_ms: Option<Stat>,
    /// Host wall time of a whole frame (to glFinish), smoothing off / on.
    pub frame_off_ms: Option<Stat>,
    pub frame_on_ms: Option<Stat>,
    /// The shadow pass of each frame with smoothing on (host, glFinish before and after it,
    /// so its own GPU time): the default scene's key light casts. `None` with no casting
    /// light.
    pub shadow_pass_ms: Option<Stat>,
    /// Screen-space AO (`--ao ssao`): its prepass, estimator and blur, timed the same way.
    /// `None` without it.
    pub ao_pass_ms: Option<Stat>,
    pub fps_off: Option<f64>,
    pub fps_on: Option<f64>,
    /// acquire + release per frame (host time; host-copy's read + upload is in it).
    pub interop_overhead_ms: Option<Stat>,
    /// Laplacian sub-step as a fraction of the copy bandwidth (byte floor / time).
    pub laplacian_fraction_of_copy: f64,
    pub normals_fraction_of_copy: f64,
    /// Device bytes of the smoothing + normals state beyond positions and normals, per vertex.
    pub device_state_bytes_per_vertex: f64,
    /// `--kernel`: the user kernels' phase.
    pub user_kernels: Option<super::user_frame::UserFrameRecord>,
}

/// Loads `spec` (a path, `sphere:L` or `torus:RINGSxSIDES`), subdivided `levels` times.
pub fn load_mesh(spec: Option<&str>, levels: u32) -> anyhow::Result<Mesh> {
    let spec = spec.map(str::to_string).unwrap_or_else(|| {
        let big = std::path::Path::new("assets/big/dragon_vrip.ply.gz");
        if big.exists() {
            big.display().to_string()
        } else {
            "sphere:7".into()
        }
    });
    let mut m = if let Some(l) = spec.strip_prefix("sphere:") {
        let level: u32 = l
            .parse()
            .with_context(|| format!("`{spec}`: sphere:L needs an integer level"))?;
        anyhow::ensure!(level <= 10, "`{spec}`: level at most 10 (10.5M vertices)");
        generate::noisy_sphere(level, 1.0, 0.01, 1)
    } else if let Some(dims) = spec.strip_prefix("torus:") {
        // RINGSxSIDES: any vertex count, e.g. `torus:2400x1500` = the thesis' 3.6M.
        let parsed = dims
            .split_once('x')
            .and_then(|(a, b)| Some((a.parse::<u32>().ok()?, b.parse::<u32>().ok()?)));
        let Some((rings, sides)) = parsed else {
            anyhow::bail!("`{spec}`: torus:RINGSxSIDES needs two integers, e.g. torus:2400x1500");
        };
        anyhow::ensure!(
            (3..=20_000).contains(&rings) && (3..=20_000).contains(&sides),
            "`{spec}`: rings and sides must be 3 … 20000"
        );
        generate::torus(rings, sides, 1.0, 0.3, 0.01, 1)
    } else {
        Mesh::load(std::path::Path::new(&spec))?
    };
    let base = m.source.clone();
    for level in 1..=levels {
        let (p, t) = subdivide::midpoint(&m.positions, &m.triangles);
        m.positions = p;
        m.triangles = t;
        m.triangle_texcoords = None;
        m.vertex_properties.clear();
        m.source = format!("{base} ÷{level}");
    }
    Ok(m)
}

/// `mesh` with its vertices and its faces in a deterministic random order (a file nobody
/// sorted; xorshift, Fisher–Yates): the same surface with no locality left, for
/// `--shuffle` and the draw-order tests. UVs are dropped (their corners would need the same
/// care and the benchmark meshes have none), and so are the per-vertex properties.
pub fn shuffled(mesh: &Mesh, seed: u64) -> Mesh {
    let mut state = seed | 1;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let n = mesh.positions.len();
    let mut perm: Vec<u32> = (0..n as u32).collect();
    for i in (1..n).rev() {
        perm.swap(i, (next() % (i as u64 + 1)) as usize);
    }
    let mut positions = vec![[0.0; 3]; n];
    for (old, &new) in perm.iter().enumerate() {
        positions[new as usize] = mesh.positions[old];
    }
    let mut triangles: Vec<[u32; 3]> = mesh
        .triangles
        .iter()
        .map(|t| t.map(|v| perm[v as usize]))
        .collect();
    for i in (1..triangles.len()).rev() {
        triangles.swap(i, (next() % (i as u64 + 1)) as usize);
    }
    Mesh {
        source: format!("{} shuffled", mesh.source),
        positions,
        triangles,
        texcoords: Vec::new(),
        triangle_texcoords: None,
        material: mesh.material.clone(),
        vertex_properties: Vec::new(),
    }
}

const TAUBIN: Method = Method::DEFAULT;

/// What the kernels-alone phase measured.
struct Alone {
    /// Per-frame Laplacian ms.
    laplacian_ms: Vec<f64>,
    /// Per-frame normals ms.
    normals_ms: Vec<f64>,
    /// Device bytes of the state beyond positions + normals, per vertex.
    state_bytes_per_vertex: f64,
    /// Byte floors of one Laplacian sub-step and of one normals recomputation.
    laplacian_bytes: u64,
    normals_bytes: u64,
}

/// Kernels alone on a plain context, in `args.layout`.
fn kernels_alone(
    ctx: &ClContext,
    mesh: &Mesh,
    topo: &Topology,
    args: &FrameOptions,
) -> anyhow::Result<Alone> {
    let variant = Variant {
        precision: Precision::F32,
        weights: args.weights,
        normals: NormalWeighting::Area,
        layout: match args.layout {
            Layout::Csr => NormalsLayout::TwoPass,
            Layout::Ring => NormalsLayout::Ring,
        },
        order: crate::compute::Strategy::of(args.layout).order,
        work_group: crate::compute::chain::WORK_GROUP,
    };
    let mut s = VariantChain::with_topology(ctx, mesh, topo, variant)?;
    let sum = |v: &[f64]| v.iter().sum::<f64>();
    let (mut lap, mut nrm) = (Vec::new(), Vec::new());
    for f in 0..args.warmup + args.frames {
        s.clear_timings();
        s.iterate(TAUBIN, args.iterations_per_frame)?;
        s.recompute_normals()?;
        s.finish()?;
        if f >= args.warmup {
            let t = s.chain.timings();
            debug_assert_eq!(t.laplacian_ms.len(), 2 * args.iterations_per_frame);
            lap.push(sum(&t.laplacian_ms));
            nrm.push(sum(&t.face_normals_ms) + sum(&t.vertex_normals_ms));
        }
    }
    Ok(Alone {
        laplacian_ms: lap,
        normals_ms: nrm,
        state_bytes_per_vertex: s.state_bytes_per_vertex(),
        laplacian_bytes: s.bytes.laplacian,
        normals_bytes: s.bytes.normals,
    })
}

/// Rendering phases' samples.
#[derive(Default)]
struct RenderSamples {
    gl_ms: Vec<f64>,
    wall_ms: Vec<f64>,
    laplacian_ms: Vec<f64>,
    normals_ms: Vec<f64>,
    publish_ms: Vec<f64>,
    compute_ms: Vec<f64>,
    overhead_ms: Vec<f64>,
    shadow_ms: Vec<f64>,
    ao_ms: Vec<f64>,
}

fn render_phases(
    args: &FrameOptions,
    mesh: &Mesh,
    prov: &mut Provenance,
) -> anyhow::Result<(RenderSamples, RenderSamples, OrderStats)> {
    let ctx = HeadlessContext::new(args.gl)?;
    prov.gl_renderer = format!("{} ({})", ctx.info().renderer, ctx.backend());
    let gl = ctx.gl();
    let pass = PbrPass::new(gl)?;
    let mut gpu = GpuMesh::upload(gl, mesh)?;
    let settings = SmoothingSettings {
        params: SmoothingParams {
            method: TAUBIN,
            weights: args.weights,
            layout: args.layout,
            ..Default::default()
        },
        iterations_per_frame: args.iterations_per_frame,
        enabled: false,
    };
    let mut smoothing =
        MeshSmoothing::new(&ctx, &mut gpu, mesh, settings, args.interop, args.device)
            .context("the MeshSmoothing component")?;
    prov.backend = smoothing.backend().to_string();
    if args.index_order == IndexOrder::File {
        gpu.set_uploaded_indices(gl, &RenderVertices::build(mesh).indices)?;
    }
    let draw_order = OrderStats::of(&gpu.read_indices(gl), gpu.vertex_count);
    let mut scene = scene_with(gl, Rc::new(gpu))?;
    scene.settings.shadow.ao.mode = args.ao;
    let fb = offscreen(gl, args)?;
    let target = RenderTarget::Offscreen(&fb);
    let timer = Timer::new(gl)?;
    pass.measure_phases.set(true);
    let mut run = |on: bool| -> anyhow::Result<RenderSamples> {
        smoothing.set_enabled(on);
        let mut s = RenderSamples::default();
        let step = |_: &FrameInfo| -> anyhow::Result<_> { Ok(smoothing.step(gl)?.clone()) };
        let mut frame = TimedFrame::new(gl, &mut scene, &pass, &target, &timer, step);
        let n = args.warmup + args.frames;
        FrameLoop::headless().run(&mut frame, n, |fr, f, times| {
            if (f as usize) < args.warmup {
                return Ok(());
            }
            s.gl_ms.push(fr.timer.ms(gl));
            s.wall_ms.push(times.wall_ms);
            s.shadow_ms.extend(fr.pass.last_shadow_ms());
            s.ao_ms.extend(fr.pass.last_ao_ms());
            if let (true, Some(t)) = (on, &fr.last) {
                s.laplacian_ms.push(t.laplacian_ms);
                s.normals_ms.push(t.normals_ms);
                s.publish_ms.push(t.publish_ms);
                s.compute_ms.push(t.kernels_ms());
                s.overhead_ms.push(t.overhead_ms());
            }
            Ok(())
        })?;
        Ok(s)
    };
    let off = run(false)?;
    let on = run(true)?;
    timer.destroy(gl);
    fb.destroy(gl);
    smoothing.destroy(gl);
    scene.destroy(gl);
    pass.destroy(gl);
    Ok((off, on, draw_order))
}

/// `--frames` and `--warmup` within [`super::MAX_FRAMES`], before any work.
fn check_counts(args: &FrameOptions) -> anyhow::Result<()> {
    super::check_frames("frames", args.frames as u64)?;
    if args.warmup > 0 {
        super::check_frames("warmup", args.warmup as u64)?;
    }
    Ok(())
}

/// Runs the three phases on `mesh`.
pub fn frame_record(args: &FrameOptions, mesh: &Mesh) -> anyhow::Result<FrameRecord> {
    check_counts(args)?;
    let Some(dev) = device::choose(args.device)? else {
        anyhow::bail!(
            "the frame benchmark needs an OpenCL device\n  fix: use --device auto, gpu or pocl"
        );
    };
    let ctx = ClContext::new(&dev)?;
    let copy_gbps = super::copy_bandwidth(&ctx, 256 << 20, 10)?;
    let topo = Topology::build(mesh.positions.len(), &mesh.triangles);
    let alone = kernels_alone(&ctx, mesh, &topo, args)?;
    drop(ctx);
    let (lap, nrm) = (&alone.laplacian_ms, &alone.normals_ms);
    let n = mesh.positions.len();
    let per_step = crate::compute::median(lap) / (2 * args.iterations_per_frame) as f64;
    let gbps = |b: u64, ms: f64| b as f64 / (ms * 1e-3) / 1e9;
    let mut prov = Provenance::new(&dev, "kernels");
    let alone_compute: Vec<f64> = lap.iter().zip(nrm).map(|(a, b)| a + b).collect();
    let mut rec = FrameRecord {
        mesh: mesh.source.clone(),
        vertices: n,
        faces: mesh.triangles.len(),
        width: args.width,
        height: args.height,
        samples: args.samples,
        frames: args.frames,
        warmup: args.warmup,
        iterations_per_frame: args.iterations_per_frame,
        weights: args.weights,
        layout: args.layout,
        shuffled: args.shuffle,
        index_order: args.index_order,
        draw_order: None,
        copy_gbps,
        smoothing_alone_ms: Stat::of(lap),
        smoothing_with_render_ms: None,
        render_slowdown: None,
        normals_alone_ms: Stat::of(nrm),
        normals_with_render_ms: None,
        publish_with_render_ms: None,
        compute_per_frame_ms: Stat::of(&alone_compute),
        gl_render_off_ms: None,
        gl_render_on_ms: None,
        frame_off_ms: None,
        frame_on_ms: None,
        shadow_pass_ms: None,
        ao_pass_ms: None,
        fps_off: None,
        fps_on: None,
        interop_overhead_ms: None,
        laplacian_fraction_of_copy: gbps(alone.laplacian_bytes, per_step) / copy_gbps,
        normals_fraction_of_copy: gbps(alone.normals_bytes, crate::compute::median(nrm))
            / copy_gbps,
        device_state_bytes_per_vertex: alone.state_bytes_per_vertex,
        user_kernels: None,
        provenance: prov.clone(),
    };
    if !args.no_render {
        let (off, on, draw_order) = render_phases(args, mesh, &mut prov)?;
        rec.draw_order = Some(draw_order);
        let with = Stat::of(&on.laplacian_ms);
        rec.render_slowdown = Some(with.median / rec.smoothing_alone_ms.median);
        rec.smoothing_with_render_ms = Some(with);
        rec.normals_with_render_ms = Some(Stat::of(&on.normals_ms));
        rec.publish_with_render_ms = Some(Stat::of(&on.publish_ms));
        rec.compute_per_frame_ms = Stat::of(&on.compute_ms);
        rec.gl_render_off_ms = Some(Stat::of(&off.gl_ms));
        rec.gl_render_on_ms = Some(Stat::of(&on.gl_ms));
        let (fo, fon) = (Stat::of(&off.wall_ms), Stat::of(&on.wall_ms));
        rec.fps_off = Some(1e3 / fo.median);
        rec.fps_on = Some(1e3 / fon.median);
        rec.frame_off_ms = Some(fo);
        rec.frame_on_ms = Some(fon);
        rec.shadow_pass_ms = (!on.shadow_ms.is_empty()).then(|| Stat::of(&on.shadow_ms));
        rec.ao_pass_ms = (!on.ao_ms.is_empty()).then(|| Stat::of(&on.ao_ms));
        rec.interop_overhead_ms = Some(Stat::of(&on.overhead_ms));
        rec.provenance = prov;
    }
    if !args.kernel.is_empty() {
        anyhow::ensure!(
            !args.no_render,
            "--kernel runs on the GL buffers: drop --no-render"
        );
        rec.user_kernels = Some(super::user_frame::run(args, mesh)?);
    }
    Ok(rec)
}

/// `pbrcl bench frame`.
pub fn run(args: &FrameOptions) -> anyhow::Result<()> {
    check_counts(args)?;
    record::claim_results_dir(args.out.as_deref())?;
    let mut mesh = load_mesh(args.mesh.as_deref(), args.subdivide)?;
    if args.shuffle {
        mesh = shuffled(&mesh, 1);
    }
    let rec = frame_record(args, &mesh)?;
    record::publish(args.out.as_deref(), "frame", std::slice::from_ref(&rec))?;
    if args.json {
        record::print_json(&rec)?;
    } else {
        print!("{}", table(&rec));
    }
    Ok(())
}

/// The §6.1 table as text.
pub fn table(r: &FrameRecord) -> String {
    let mut s = String::new();
    let p = &r.provenance;
    s += &format!(
        "§6.1 table — {} ({} v / {} t), {}×{} ×{} MSAA, {} iteration(s) a frame, {} frames after {} warm-up, {} layout\n",
        r.mesh, r.vertices, r.faces, r.width, r.height, r.samples, r.iterations_per_frame, r.frames, r.warmup,
        match r.layout { Layout::Ring => "ring", Layout::Csr => "csr" }
    );
    s += &format!(
        "device: {} | driver {} | GL: {} | backend {} | commit {}\nhost: {} | copy bandwidth {:.1} GB/s\n",
        p.device,
        p.driver,
        if p.gl_renderer.is_empty() { "—" } else { &p.gl_renderer },
        p.backend,
        p.commit,
        p.host_cpu,
        r.copy_gbps
    );
    s += &format!("{:<44} {:>12} {:>12}\n", "", "median", "p95");
    let row = |name: &str, st: Option<&Stat>| -> String {
        match st {
            Some(st) => format!("{name:<44} {:>9.3} ms {:>9.3} ms\n", st.median, st.p95),
            None => format!("{name:<44} {:>12} {:>12}\n", "—", "—"),
        }
    };
    let kernels = [
        (
            "smoothing kernel (λ+μ)",
            &r.smoothing_alone_ms,
            &r.smoothing_with_render_ms,
        ),
        (
            "normals (face + vertex)",
            &r.normals_alone_ms,
            &r.normals_with_render_ms,
        ),
    ];
    for (what, alone, with) in kernels {
        s += &row(&format!("{what}, without rendering"), Some(alone));
        s += &row(&format!("{what}, with rendering"), with.as_ref());
    }
    let publish = r.publish_with_render_ms.as_ref();
    s += &row("publish into the GL buffers, with rendering", publish);
    s += &row("total compute per frame", Some(&r.compute_per_frame_ms));
    let interop = r.interop_overhead_ms.as_ref();
    s += &row("interop overhead per frame (acquire+release)", interop);
    let off_on = [
        (
            "GL render (GL_TIME_ELAPSED)",
            &r.gl_render_off_ms,
            &r.gl_render_on_ms,
        ),
        (
            "whole frame (host, to glFinish)",
            &r.frame_off_ms,
            &r.frame_on_ms,
        ),
    ];
    for (what, off, on) in off_on {
        s += &row(&format!("{what}, smoothing off"), off.as_ref());
        s += &row(&format!("{what}, smoothing on"), on.as_ref());
    }
    let shadow = r.shadow_pass_ms.as_ref();
    s += &row("shadow pass (host, glFinish to glFinish), on", shadow);
    if let Some(ao) = r.ao_pass_ms.as_ref() {
        s += &row("screen-space AO (host, glFinish to glFinish), on", Some(ao));
    }
    let f = |x: Option<f64>| x.map(|v| format!("{v:.1}")).unwrap_or_else(|| "—".into());
    s += &format!(
        "fps: smoothing off {} | on {}   kernel slowdown while rendering: {}\n",
        f(r.fps_off),
        f(r.fps_on),
        r.render_slowdown
            .map(|v| format!("{v:.2}×"))
            .unwrap_or_else(|| "—".into())
    );
    s += &format!(
        "bandwidth: Laplacian sub-step {:.0} % of copy, normals {:.0} % | device state {:.0} B/vertex beyond positions + normals\n",
        100.0 * r.laplacian_fraction_of_copy,
        100.0 * r.normals_fraction_of_copy,
        r.device_state_bytes_per_vertex
    );
    if let Some(u) = &r.user_kernels {
        s += &format!(
            "user kernels {} (interop {}):\n",
            u.entries.join(" → "),
            u.backend
        );
        s += &row("  kernels per frame, with rendering", Some(&u.kernels_ms));
        s += &row(
            "  checks (snapshot, NaN scan, field, seams)",
            Some(&u.checks_ms),
        );
        s += &row("  GL render (GL_TIME_ELAPSED)", Some(&u.gl_render_ms));
        s += &row("  whole frame (host, to glFinish)", Some(&u.frame_ms));
        if let Some(w) = &u.with_smoothing {
            s += "  after Taubin on the same chain (λ → μ → normals → kernels):\n";
            s += &row("    Laplacian sub-steps", Some(&w.laplacian_ms));
            s += &row("    normals", Some(&w.normals_ms));
            s += &row("    user kernels", Some(&w.kernels_ms));
            s += &row("    checks", Some(&w.checks_ms));
            s += &row("    whole frame (host, to glFinish)", Some(&w.frame_ms));
        }
    }
    if let Some(o) = &r.draw_order {
        s += &format!(
            "draw order: {}{} | ACMR {:.3} ATVR {:.3} | position fetch {:.2}× the buffer\n",
            match r.index_order {
                IndexOrder::Cache => "vertex-cache order",
                IndexOrder::File => "file's face order",
            },
            if r.shuffled { ", shuffled mesh" } else { "" },
            o.acmr,
            o.atvr,
            o.overfetch
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::load_mesh;

    #[test]
    fn torus_spec_gives_rings_times_sides_vertices_and_bad_specs_say_how() {
        let m = load_mesh(Some("torus:40x30"), 0).unwrap();
        assert_eq!(m.positions.len(), 1200);
        assert_eq!(m.triangles.len(), 2400);
        for bad in ["torus:40", "torus:ax30", "torus:2x30", "torus:40x30000"] {
            let e = load_mesh(Some(bad), 0).unwrap_err().to_string();
            assert!(e.contains(bad) && e.contains("torus:"), "{bad}: {e}");
        }
    }
}
