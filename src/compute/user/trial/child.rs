//! The trial process' side (`pbrcl __trial-frame`): reads a [`Job`] on stdin, builds the
//! kernels on a plain csr chain of the same device with guarded buffers, runs one frame
//! stage by stage, and says on stdout: `built`, `stage K` before each kernel, `fail "…"`
//! (JSON string) when a kernel is refused (a write in a canary, a build that fails here),
//! then `result` and the [`State`] after the frame.

use std::io::Write as _;

use super::wire::{Job, State};
use crate::compute::chain::MeshInput;
use crate::compute::user::{StageMesh, UserStages};
use crate::compute::{buffers, device, guard, Chain, ChainConfig, ClContext};
use crate::mesh::Topology;

/// Runs the job on stdin; errors go to stdout as `fail` lines (the parent reads nothing
/// else), so this returns `Ok` unless stdout itself fails.
pub fn serve() -> anyhow::Result<()> {
    // SAFETY: prctl(PR_SET_PDEATHSIG) only sets this process' parent-death signal: a
    // trial whose parent was killed (SIGKILL, a crash) must not spin on alone.
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
    }
    // SAFETY: getppid has no preconditions.
    if unsafe { libc::getppid() } == 1 {
        return Ok(());
    }
    guard::enable();
    let mut out = std::io::stdout().lock();
    match frame(&mut out) {
        Ok(state) => {
            writeln!(out, "result")?;
            state.write(&mut out)?;
        }
        Err(e) => writeln!(out, "fail {}", serde_json::to_string(&format!("{e:#}"))?)?,
    }
    out.flush()?;
    Ok(())
}

fn frame(out: &mut impl std::io::Write) -> anyhow::Result<State> {
    let job = Job::read(&mut std::io::stdin().lock())?;
    let n = job.state.positions.len();
    let label = &job.header.device;
    let dev = device::list()?
        .into_iter()
        .find(|d| &d.label() == label)
        .ok_or_else(|| anyhow::anyhow!("the trial process finds no device {label}"))?;
    let cl = ClContext::new(&dev)?;
    let topology = Topology::build(n, &job.triangles);
    let xyz: Vec<[f64; 3]> = job
        .state
        .positions
        .iter()
        .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64])
        .collect();
    let mut chain = Chain::new(
        &cl,
        MeshInput {
            positions: &xyz,
            centre: [0.0; 3],
            triangles: &job.triangles,
            topology: &topology,
            pinned: None,
        },
        ChainConfig::csr_f32(),
    )?;
    let q = chain.cl().queue.clone();
    let flat = |v: &[[f32; 4]]| bytemuck::cast_slice::<[f32; 4], f32>(v).to_vec();
    buffers::write(
        &q,
        chain.current_positions(),
        &flat(&job.state.positions),
        None,
    )?;
    buffers::write(&q, chain.normals_buffer(), &flat(&job.state.normals), None)?;
    if let Some(w) = &job.state.weights {
        let b = chain.enable_smooth_weight()?.clone();
        buffers::write(&q, &b, w, None)?;
    }
    let mut stages = UserStages::with_texts(
        &chain,
        &StageMesh {
            positions: &job.rest_positions,
            normals: &job.rest_normals,
            triangles: &job.triangles,
            topology: &topology,
        },
        &job.header.specs,
        &job.header.texts,
    )?;
    stages.trial_child(job.state.field.clone());
    writeln!(out, "built")?;
    out.flush()?;
    stages.run_frame(&mut chain, job.header.clock)?;
    chain.finish()?;
    let read4 = |m| -> anyhow::Result<Vec<[f32; 4]>> {
        Ok(bytemuck::cast_slice(&buffers::read::<f32>(&q, m, 4 * n)?).to_vec())
    };
    Ok(State {
        positions: read4(chain.current_positions())?,
        normals: read4(chain.normals_buffer())?,
        field: stages.read_field(&chain)?,
        weights: match chain.smooth_weight_buffer() {
            Some(b) => Some(buffers::read::<f32>(&q, b, n)?),
            None => None,
        },
    })
}

/// Said before stage `k` launches, so a crash is put on the right kernel.
pub fn before_stage(k: usize) {
    let mut o = std::io::stdout().lock();
    let _ = writeln!(o, "stage {k}");
    let _ = o.flush();
}
