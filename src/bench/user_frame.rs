//! `bench frame --kernel FILE.cl`: a fourth phase after the §6.1 three, the user kernels on
//! the mesh's GL buffers while rendering (the UserCompute component, no smoothing), each
//! frame its kernels' CL-event time, the host's checks (snapshot, NaN scan, field pack,
//! seams), GL render time and the whole frame; then a fifth, the same kernels after Taubin
//! on one chain ([`UserCompute::with_smoothing`]: λ → μ → normals → the kernels), each stage
//! timed. The Taubin phases do not change.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::rc::Rc;

use anyhow::anyhow;
use serde::Serialize;

use super::frame_setup::{offscreen, scene_with, FrameOptions, TimedFrame, Timer};
use super::record::Stat;
use crate::compute::user::{parse_param, Clock, UserKernelSpec, DEFAULT_MAX_MS};
use crate::engine::components::{ComputeRequest, SmoothingSettings, UserCompute};
use crate::engine::{FrameInfo, FrameLoop};
use crate::mesh::Mesh;
use crate::params::{Method, SmoothingParams};
use crate::platform::{GlContext, HeadlessContext};
use crate::render::{GpuMesh, PbrPass, RenderTarget};

/// The user-kernel phase of a frame record.
#[derive(Clone, Debug, Serialize)]
pub struct UserFrameRecord {
    pub kernels: Vec<PathBuf>,
    pub entries: Vec<String>,
    pub backend: String,
    /// All user kernels of a frame (CL events).
    pub kernels_ms: Stat,
    /// The host's checks of a frame (CL events): snapshot, scan, pack, seams.
    pub checks_ms: Stat,
    pub gl_render_ms: Stat,
    /// Host wall time of a whole frame (to glFinish).
    pub frame_ms: Stat,
    /// Device bytes the kernels' buffers take beyond the shared ones, per vertex (their
    /// stages' and their chain's).
    pub device_bytes_per_vertex: f64,
    /// The same kernels after Taubin on one chain.
    pub with_smoothing: Option<SmoothedUserFrame>,
}

/// The kernels after smoothing on one chain, per frame (CL events, except `frame_ms`).
#[derive(Clone, Debug, Serialize)]
pub struct SmoothedUserFrame {
    /// The Laplacian sub-steps (λ, μ) × `--iterations-per-frame`.
    pub laplacian_ms: Stat,
    /// The chain's normals passes (after the smoothing; and after a kernel asking for them).
    pub normals_ms: Stat,
    /// The user kernels.
    pub kernels_ms: Stat,
    /// Snapshot, NaN scan, field pack, seams (normals not included).
    pub checks_ms: Stat,
    pub gl_render_ms: Stat,
    pub frame_ms: Stat,
    /// Device bytes beyond the shared buffers, per vertex: the smoothing chain's and the
    /// stages'.
    pub device_bytes_per_vertex: f64,
}

/// The specs `--kernel`/`--param`/`--kernel-timeout` give.
pub fn specs(
    kernels: &[PathBuf],
    params: &[String],
    timeout_s: Option<f64>,
) -> anyhow::Result<Vec<UserKernelSpec>> {
    let timeout_s = timeout_s
        .map(|t| {
            crate::compute::user::timeout_s(t)
                .map_err(|e| anyhow!("--kernel-timeout {e}\n  fix: e.g. --kernel-timeout 5"))
        })
        .transpose()?;
    let mut p = BTreeMap::new();
    for a in params {
        let (k, v) = parse_param(a).map_err(|e| anyhow!(e))?;
        p.insert(k, v);
    }
    Ok(kernels
        .iter()
        .map(|k| UserKernelSpec {
            path: k.clone(),
            entry: None,
            params: p.clone(),
            normals_after: false,
            max_ms: DEFAULT_MAX_MS,
            timeout_s,
        })
        .collect())
}

/// What one phase measured, per timed frame.
#[derive(Default)]
struct Samples {
    laplacian: Vec<f64>,
    normals: Vec<f64>,
    kernels: Vec<f64>,
    checks: Vec<f64>,
    gl: Vec<f64>,
    wall: Vec<f64>,
    entries: Vec<String>,
    backend: String,
    bytes_per_vertex: f64,
}

/// Runs the phases: kernels alone, then after Taubin (`args.iterations_per_frame`, the
/// same weights) on one chain; each `args.warmup` untimed frames, then `args.frames` timed.
pub fn run(args: &FrameOptions, mesh: &Mesh) -> anyhow::Result<UserFrameRecord> {
    let alone = phase(args, mesh, None)?;
    let smoothing = SmoothingSettings {
        params: SmoothingParams {
            method: Method::DEFAULT,
            weights: args.weights,
            ..Default::default()
        },
        iterations_per_frame: args.iterations_per_frame,
        enabled: true,
    };
    let after = phase(args, mesh, Some(smoothing))?;
    Ok(UserFrameRecord {
        kernels: args.kernel.clone(),
        entries: alone.entries.clone(),
        backend: alone.backend.clone(),
        kernels_ms: Stat::of(&alone.kernels),
        checks_ms: Stat::of(&alone.checks),
        gl_render_ms: Stat::of(&alone.gl),
        frame_ms: Stat::of(&alone.wall),
        device_bytes_per_vertex: alone.bytes_per_vertex,
        with_smoothing: Some(SmoothedUserFrame {
            laplacian_ms: Stat::of(&after.laplacian),
            normals_ms: Stat::of(&after.normals),
            kernels_ms: Stat::of(&after.kernels),
            checks_ms: Stat::of(&after.checks),
            gl_render_ms: Stat::of(&after.gl),
            frame_ms: Stat::of(&after.wall),
            device_bytes_per_vertex: after.bytes_per_vertex,
        }),
    })
}

fn phase(
    args: &FrameOptions,
    mesh: &Mesh,
    smoothing: Option<SmoothingSettings>,
) -> anyhow::Result<Samples> {
    let request = ComputeRequest {
        specs: specs(&args.kernel, &args.kernel_params, args.kernel_timeout)?,
        ..Default::default()
    };
    let ctx = HeadlessContext::new(args.gl)?;
    let gl = ctx.gl();
    let pass = PbrPass::new(gl)?;
    let mut gpu = GpuMesh::upload(gl, mesh).map_err(anyhow::Error::msg)?;
    let mut c = match smoothing {
        Some(s) => {
            UserCompute::with_smoothing(&ctx, &mut gpu, &request, s, args.interop, args.device)?
        }
        None => UserCompute::new(&ctx, &mut gpu, &request, args.interop, args.device)?,
    };
    let mut scene = scene_with(gl, Rc::new(gpu))?;
    let fb = offscreen(gl, args)?;
    let target = RenderTarget::Offscreen(&fb);
    let timer = Timer::new(gl)?;
    let mut s = Samples::default();
    let step = |f: &FrameInfo| match c.step(gl, Clock::fixed(f.index)) {
        Ok(r) => match r.failures.first() {
            Some(fail) => anyhow::bail!("{}", fail.message),
            None => Ok(r.clone()),
        },
        // Its queue never drains: out now, without the drops that would wait on it.
        Err(e) if crate::compute::user::is_hung(&e) => crate::exit::abandon(&e),
        Err(e) => Err(e),
    };
    let mut frame = TimedFrame::new(gl, &mut scene, &pass, &target, &timer, step);
    let n = args.warmup + args.frames;
    FrameLoop::headless().run(&mut frame, n, |fr, f, times| {
        let Some(r) = fr.last.as_ref().filter(|_| f as usize >= args.warmup) else {
            return Ok(());
        };
        s.wall.push(times.wall_ms);
        s.gl.push(fr.timer.ms(gl));
        s.kernels.push(r.kernels_total_ms());
        s.laplacian.push(r.laplacian_ms);
        s.normals.push(r.normals_ms);
        // Alone, as before: the checks with any normals pass a kernel asked for; after
        // Taubin the normals are a row of their own.
        s.checks.push(match smoothing {
            Some(_) => r.support_ms - r.normals_ms,
            None => r.support_ms,
        });
        Ok(())
    })?;
    s.entries = c.stages().entries();
    s.backend = c.backend().to_string();
    s.bytes_per_vertex = (c.stages().device_bytes() + c.chain().device_bytes()) as f64
        / mesh.positions.len().max(1) as f64;
    timer.destroy(gl);
    fb.destroy(gl);
    c.destroy(gl);
    scene.destroy(gl);
    pass.destroy(gl);
    Ok(s)
}
