//! The trial process' side (`pbrcl __trial-frame`): reads a [`Header`] on stdin and builds the
//! kernels (while its parent reads the mesh), then the mesh of the [`Setup`], on which it
//! makes a plain csr chain of the same device with guarded buffers (while its parent sets
//! up), then reads the [`FrameJob`] and runs that one frame
//! stage by stage, and says on stdout: `built`, `stage K` before each kernel, `fail "…"`
//! (JSON string) when a kernel is refused (a write in a canary, a build that fails here),
//! then `result` and the [`State`] after the frame.

use std::io::Write as _;

use super::wire::{FrameJob, Header, Setup, State};
use crate::compute::chain::{ChainProgram, HostLayout, MeshInput};
use crate::compute::user::{StageMesh, UserStages};
use crate::compute::{buffers, device, guard, Chain, ChainConfig, ClContext};
use crate::mesh::Topology;

/// Runs the job on stdin; errors go to stdout as `fail` lines (the parent reads nothing
/// else), so this returns `Ok` unless stdout itself fails.
pub fn serve() -> anyhow::Result<()> {
    // A trial whose parent was killed (SIGKILL, a crash) must not spin on alone. Not
    // PR_SET_PDEATHSIG: it fires when the parent's *thread* that spawned this process ends,
    // and the parent spawns trials from a start-up thread. A watcher asks for the parent
    // instead (getppid changes to a reaper's when it dies) and ends this process then.
    // SAFETY: getppid has no preconditions.
    let parent = unsafe { libc::getppid() };
    if parent == 1 {
        return Ok(());
    }
    std::thread::spawn(move || loop {
        std::thread::sleep(std::time::Duration::from_millis(50));
        // SAFETY: getppid has no preconditions.
        if unsafe { libc::getppid() } != parent {
            // SAFETY: _exit ends the process without running destructors, which a kernel
            // still running on other threads could not survive.
            unsafe { libc::_exit(1) };
        }
    });
    guard::enable();
    let mut out = std::io::stdout().lock();
    match frame(&mut out) {
        Ok((state, job)) => {
            writeln!(out, "result")?;
            state.write(&mut out, job.base())?;
        }
        Err(e) => writeln!(out, "fail {}", serde_json::to_string(&format!("{e:#}"))?)?,
    }
    out.flush()?;
    Ok(())
}

/// The frame's result and the frame it ran (the result is sent against its state).
fn frame(out: &mut impl std::io::Write) -> anyhow::Result<(State, FrameJob)> {
    let mut stdin = std::io::stdin().lock();
    // The kernels come first, while the parent reads the mesh: device, context, the
    // chain's program and the kernels are built before the mesh arrives.
    let header = Header::read(&mut stdin)?;
    let label = &header.device;
    let dev = device::list()?
        .into_iter()
        .find(|d| &d.label() == label)
        .ok_or_else(|| anyhow::anyhow!("the trial process finds no device {label}"))?;
    let cl = ClContext::new(&dev)?;
    let config = ChainConfig::csr_f32();
    let program = ChainProgram::build(&cl, &config)?;
    let built = UserStages::prebuild(&cl, &header.specs, &header.texts)?;
    // Then the mesh, in the parent's face order.
    let setup = Setup::read_mesh(header, &mut stdin)?;
    let n = setup.rest_positions.len();
    let topology = Topology::build(n, &setup.triangles);
    let xyz: Vec<[f64; 3]> = setup
        .rest_positions
        .iter()
        .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64])
        .collect();
    let input = MeshInput {
        positions: &xyz,
        centre: [0.0; 3],
        triangles: &setup.triangles,
        topology: &topology,
        pinned: None,
    };
    let layout = HostLayout::build(&input, config.strategy);
    let mut chain = Chain::from_parts(&cl, input, config, program, layout)?;
    let mut stages = UserStages::with_prebuilt(
        &chain,
        &StageMesh {
            positions: &setup.rest_positions,
            normals: &[],
            triangles: &setup.triangles,
            topology: &topology,
        },
        built,
    )?;
    // Then the frame: the state before it, as the parent's device holds it.
    let job = FrameJob::read(&mut stdin, &setup.rest_positions)?;
    if job.state.positions.len() != n || job.rest_normals.len() != n {
        anyhow::bail!(
            "the trial's frame has {} vertices, its set-up {n}",
            job.state.positions.len()
        );
    }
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
    stages.trial_child(job.state.field.clone(), job.rest_normals.clone());
    // As the parent's plain runs: normals.w is left alone, so normals a kernel does not
    // write come back equal to the frame's and are not sent.
    stages.without_packing();
    writeln!(out, "built")?;
    out.flush()?;
    stages.run_frame(&mut chain, job.header.clock)?;
    chain.finish()?;
    let read4 = |m| -> anyhow::Result<Vec<[f32; 4]>> {
        Ok(bytemuck::cast_slice(&buffers::read::<f32>(&q, m, 4 * n)?).to_vec())
    };
    let state = State {
        positions: read4(chain.current_positions())?,
        normals: read4(chain.normals_buffer())?,
        field: stages.read_field(&chain)?,
        weights: match chain.smooth_weight_buffer() {
            Some(b) => Some(buffers::read::<f32>(&q, b, n)?),
            None => None,
        },
    };
    Ok((state, job))
}

/// Said before stage `k` launches, so a crash is put on the right kernel.
pub fn before_stage(k: usize) {
    let mut o = std::io::stdout().lock();
    let _ = writeln!(o, "stage {k}");
    let _ = o.flush();
}
