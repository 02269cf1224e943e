//! `bench frame --kernel FILE.cl`: a fourth phase after the §6.1 three, the user kernels on
//! the mesh's GL buffers while rendering (the UserCompute component, no smoothing), each
//! frame its kernels' CL-event time, the host's checks (snapshot, NaN scan, field pack,
//! seams), GL render time and the whole frame. The Taubin phases do not change.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::rc::Rc;
use std::time::Instant;

use anyhow::anyhow;
use glow::HasContext;
use serde::Serialize;

use super::frame_setup::{offscreen, scene_with, FrameOptions, Timer};
use super::record::Stat;
use crate::compute::user::{parse_param, Clock, UserKernelSpec, DEFAULT_MAX_MS};
use crate::engine::components::{ComputeRequest, UserCompute};
use crate::mesh::Mesh;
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
    /// Device bytes the kernels' buffers take beyond the shared ones, per vertex.
    pub device_bytes_per_vertex: f64,
}

/// The specs `--kernel`/`--param` give.
pub fn specs(kernels: &[PathBuf], params: &[String]) -> anyhow::Result<Vec<UserKernelSpec>> {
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
        })
        .collect())
}

/// Runs the phase: `args.warmup` untimed frames, then `args.frames` timed ones.
pub fn run(args: &FrameOptions, mesh: &Mesh) -> anyhow::Result<UserFrameRecord> {
    let request = ComputeRequest {
        specs: specs(&args.kernel, &args.kernel_params)?,
        ..Default::default()
    };
    let ctx = HeadlessContext::new(args.gl)?;
    let gl = ctx.gl();
    let pass = PbrPass::new(gl)?;
    let mut gpu = GpuMesh::upload(gl, mesh).map_err(anyhow::Error::msg)?;
    let mut c = UserCompute::new(&ctx, &mut gpu, &request, args.interop, args.device)?;
    let mut scene = scene_with(gl, Rc::new(gpu))?;
    let fb = offscreen(gl, args)?;
    let target = RenderTarget::Offscreen(&fb);
    let timer = Timer::new(gl)?;
    let (mut kernels, mut checks, mut gl_ms, mut wall) = (vec![], vec![], vec![], vec![]);
    for f in 0..args.warmup + args.frames {
        let t0 = Instant::now();
        let r = c.step(gl, Clock::fixed(f as u32))?.clone();
        if let Some(fail) = r.failures.first() {
            anyhow::bail!("{}", fail.message);
        }
        scene.update(gl, 1.0 / 60.0)?;
        timer.begin(gl);
        scene.render(gl, &pass, &target)?;
        target.finish(gl);
        timer.end(gl);
        // SAFETY: a plain GL call on the current context.
        unsafe { gl.finish() };
        if f >= args.warmup {
            wall.push(t0.elapsed().as_secs_f64() * 1e3);
            gl_ms.push(timer.ms(gl));
            kernels.push(r.kernels_total_ms());
            checks.push(r.support_ms);
        }
    }
    let record = UserFrameRecord {
        kernels: args.kernel.clone(),
        entries: c.stages().entries(),
        backend: c.backend().to_string(),
        kernels_ms: Stat::of(&kernels),
        checks_ms: Stat::of(&checks),
        gl_render_ms: Stat::of(&gl_ms),
        frame_ms: Stat::of(&wall),
        device_bytes_per_vertex: c.stages().device_bytes() as f64
            / mesh.positions.len().max(1) as f64,
    };
    timer.destroy(gl);
    fb.destroy(gl);
    c.destroy(gl);
    scene.destroy(gl);
    pass.destroy(gl);
    Ok(record)
}
