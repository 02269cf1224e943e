//! The user kernels with no GL at all (`pbrcl compute`): one csr chain on plain CL buffers
//! in the file's vertex order (as `smooth` is to the Taubin chain), optionally smoothed
//! before the kernels each frame, then read back in the input's order and frame. The same
//! stages as on the GL buffers ([`UserStages`]): the same launches on the same state, and
//! the faces in the order the renderer draws them ([`render_order`]; the vertex→face sums
//! run in that order), so the same fields as `render --kernel`, bit for bit.

use std::time::Instant;

use serde::Serialize;

use super::{Clock, UserKernelError, UserKernelSpec, UserStages};
use crate::compute::chain::{first_bad_weight, ChainProgram, HostLayout, MeshInput};
use crate::compute::{buffers, ms_since, Chain, ChainConfig, ClContext, ComputeError};
use crate::mesh::{Mesh, Topology};
use crate::params::{Layout, Precision, SmoothingParams};
use crate::smoothing::StageTimes;

/// Taubin (or Gaussian) before the kernels: `frames` frames of one iteration each (the
/// first `frames` of the run, as `render --smooth N`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlainSmoothing {
    pub params: SmoothingParams,
    pub frames: usize,
}

/// What to run.
#[derive(Clone, Debug)]
pub struct PlainJob<'a> {
    pub specs: &'a [UserKernelSpec],
    pub smoothing: Option<PlainSmoothing>,
    /// Frames of the kernels (at least the smoothing's).
    pub frames: usize,
    /// Per-vertex smooth_weight to start from (file order), e.g. a mask.
    pub weights: Option<&'a [f32]>,
}

/// min / mean / max / sum over the finite values, and how many are not finite.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FieldStats {
    pub min: f64,
    pub mean: f64,
    pub max: f64,
    pub sum: f64,
    pub nan_count: usize,
}

impl FieldStats {
    pub fn of(values: &[f32]) -> FieldStats {
        let (mut min, mut max, mut sum, mut finite) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0);
        for &v in values {
            if v.is_finite() {
                let v = v as f64;
                min = min.min(v);
                max = max.max(v);
                sum += v;
                finite += 1;
            }
        }
        if finite == 0 {
            (min, max) = (f64::NAN, f64::NAN);
        }
        FieldStats {
            min,
            mean: if finite > 0 {
                sum / finite as f64
            } else {
                f64::NAN
            },
            max,
            sum,
            nan_count: values.len() - finite,
        }
    }
}

impl std::fmt::Display for FieldStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "min {:.6e}, mean {:.6e}, max {:.6e}, sum {:.6e}",
            self.min, self.mean, self.max, self.sum
        )?;
        if self.nan_count > 0 {
            write!(f, ", {} not finite", self.nan_count)?;
        }
        Ok(())
    }
}

/// What a run leaves: the mesh after the last frame in the input's order and frame, the
/// field and the weights where some kernel names them, and the time of every stage.
#[derive(Clone, Debug)]
pub struct PlainOutput {
    pub positions: Vec<[f64; 3]>,
    pub normals: Vec<[f64; 3]>,
    pub field: Option<Vec<f32>>,
    pub smooth_weight: Option<Vec<f32>>,
    /// The kernels' entries, in order.
    pub entries: Vec<String>,
    /// Topology … read-back (read, stability and write are the caller's).
    pub stages: StageTimes,
    /// CL-event ms of the user kernels over all frames (the host's checks are not in it).
    pub kernel_ms: f64,
    /// CL-event ms of the Laplacian sub-steps over all frames.
    pub laplacian_ms: f64,
    /// CL-event ms of the frames' own launches around the kernels, all frames: the
    /// snapshot, NaN/range scans, weight checks and normals that guard them.
    pub support_ms: f64,
    /// The messages of the kernels stopped (NaN, bad weight, too slow); the output is the
    /// last good state.
    pub failures: Vec<String>,
}

/// Runs `job` on `mesh` on the device of `ctx`: [`PlainRun::new`], every frame, then
/// [`PlainRun::finish`] (`pbrcl compute` drives the frames through the engine's frame loop).
pub fn run(ctx: &ClContext, mesh: &Mesh, job: &PlainJob) -> Result<PlainOutput, UserKernelError> {
    let mut run = PlainRun::new(ctx, mesh, job)?;
    for frame in 0..run.frames() {
        run.frame(frame as u32)?;
    }
    run.finish()
}

/// A plain run between its set-up and its read-back: the chain, the stages, what the frames
/// so far added up to.
pub struct PlainRun {
    chain: Chain,
    user: UserStages,
    method: crate::params::Method,
    smooth_frames: usize,
    frames: usize,
    stages: StageTimes,
    kernel_ms: f64,
    laplacian_ms: f64,
    support_ms: f64,
    failures: Vec<String>,
}

impl PlainRun {
    /// Sets `job` up on `mesh` on the device of `ctx`: draw order, topology, the chain, the
    /// rest state's normals, the kernels' programs.
    pub fn new(ctx: &ClContext, mesh: &Mesh, job: &PlainJob) -> Result<PlainRun, UserKernelError> {
        Self::with_program(ctx, mesh, job, None)
    }

    /// [`PlainRun::new`] with the chain's program built already, for [`chain_config`] on
    /// `ctx` (by a start-up thread while the mesh was read, [`crate::compute::warmup`]).
    pub fn with_program(
        ctx: &ClContext,
        mesh: &Mesh,
        job: &PlainJob,
        program: Option<ChainProgram>,
    ) -> Result<PlainRun, UserKernelError> {
        Self::with_prepared(ctx, mesh, job, program, None)
    }

    /// [`PlainRun::with_program`] with the user kernels built already too (`kernels`: by
    /// [`UserStages::prebuild`] on `ctx`, from the texts it holds, on a start-up thread).
    pub fn with_prepared(
        ctx: &ClContext,
        mesh: &Mesh,
        job: &PlainJob,
        program: Option<ChainProgram>,
        kernels: Option<BuiltKernels>,
    ) -> Result<PlainRun, UserKernelError> {
        let mut stages = StageTimes::default();
        let n = mesh.positions.len();
        let params = job.smoothing.map(|s| s.params).unwrap_or_default();
        if params.precision != Precision::F32 {
            return Err(ComputeError::SharedNeedsF32.into());
        }
        let config = chain_config(job.smoothing);
        let centre = mesh.centre();
        // The ABI's positions carry w = 1 (the GL buffers' homogeneous coordinate).
        let rest: Vec<[f32; 4]> = mesh
            .positions
            .iter()
            .map(|p| {
                [
                    (p[0] - centre[0]) as f32,
                    (p[1] - centre[1]) as f32,
                    (p[2] - centre[2]) as f32,
                    1.0,
                ]
            })
            .collect();
        let t = Instant::now();
        let triangles = render_order(mesh, &rest);
        stages.layout_ms = ms_since(t);
        // The kernels' texts once: the stages build them, and a trial of their first frame
        // (CPU devices) starts on them now, so its start-up and builds overlap the set-up
        // below instead of adding to the first frame.
        let (texts, built, trial) = match kernels {
            Some(k) => (k.texts, Some(k.built), k.trial),
            None => (kernel_texts(job.specs)?, None, None),
        };
        let pending = match trial {
            Some(mut p) => {
                p.send_mesh(&rest, &triangles);
                Some(p)
            }
            None if !ctx.device.is_gpu() => {
                super::trial::Pending::start_setup(&super::trial::wire::Setup {
                    header: trial_header(ctx, job.specs, &texts),
                    rest_positions: rest.clone(),
                    triangles: triangles.clone(),
                })
            }
            None => None,
        };
        let t = Instant::now();
        let full = Topology::build(n, &triangles);
        let pinned = crate::smoothing::pinned_for(&full, mesh, params.pin_boundary);
        stages.topology_ms = ms_since(t);
        let input = MeshInput {
            positions: &mesh.positions,
            centre,
            triangles: &triangles,
            topology: &full,
            pinned: pinned.as_ref(),
        };
        let mut chain = match program {
            None => Chain::new(ctx, input, config)?,
            Some(program) => {
                let t = Instant::now();
                let layout = HostLayout::build(&input, config.strategy);
                stages.layout_ms += ms_since(t);
                Chain::from_parts(ctx, input, config, program, layout)?
            }
        };
        stages.layout_ms += chain.setup.layout_ms;
        stages.upload_ms = chain.setup.upload_ms;
        stages.program_build_ms = chain.setup.program_build_ms;
        let t = Instant::now();
        buffers::write(
            &chain.cl().queue,
            chain.current_positions(),
            bytemuck::cast_slice::<[f32; 4], f32>(&rest),
            None,
        )?;
        chain.recompute_normals()?;
        let (_, rest_normals) = chain.read_raw_f32()?;
        let rest_normals: Vec<[f32; 4]> = bytemuck::cast_slice(&rest_normals).to_vec();
        if let Some(w) = job.weights {
            if let Some((vertex, value)) = first_bad_weight(w) {
                return Err(ComputeError::SmoothWeight { vertex, value }.into());
            }
            chain.set_smooth_weights(w)?;
        }
        stages.upload_ms += ms_since(t);
        let t = Instant::now();
        let stage_mesh = super::StageMesh {
            positions: &rest,
            normals: &rest_normals,
            triangles: &triangles,
            topology: &full,
        };
        let mut user = match built {
            Some(b) => UserStages::with_prebuilt(&chain, &stage_mesh, b)?,
            None => UserStages::with_texts(&chain, &stage_mesh, job.specs, &texts)?,
        };
        user.adopt_trial(pending);
        user.without_packing();
        stages.program_build_ms += ms_since(t);
        let smooth_frames = job.smoothing.map_or(0, |s| s.frames);
        let method = params.method;
        Ok(PlainRun {
            chain,
            user,
            method,
            smooth_frames,
            frames: job.frames.max(smooth_frames),
            stages,
            kernel_ms: 0.0,
            laplacian_ms: 0.0,
            support_ms: 0.0,
            failures: Vec::new(),
        })
    }

    /// Frames the run takes: the kernels' or the smoothing's, whichever is more.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// One frame: an iteration of the smoothing (during its frames), then the kernels at
    /// the fixed clock of `frame`.
    pub fn frame(&mut self, frame: u32) -> Result<(), UserKernelError> {
        let t = Instant::now();
        if (frame as usize) < self.smooth_frames {
            self.chain.iterate(self.method, 1)?;
            self.chain.recompute_normals()?;
        }
        let r = self.user.run_frame(&mut self.chain, Clock::fixed(frame))?;
        self.kernel_ms += r.kernels_total_ms();
        self.laplacian_ms += r.laplacian_ms;
        self.support_ms += r.support_ms;
        self.failures
            .extend(r.failures.into_iter().map(|f| f.message));
        self.stages.kernels_ms += ms_since(t);
        Ok(())
    }

    /// Reads the mesh, the field and the weights back.
    pub fn finish(self) -> Result<PlainOutput, UserKernelError> {
        let PlainRun {
            mut chain,
            user,
            mut stages,
            kernel_ms,
            laplacian_ms,
            support_ms,
            failures,
            ..
        } = self;
        let t = Instant::now();
        let positions = chain.read_positions()?;
        let normals = chain.read_normals()?;
        let field = user.read_field(&chain)?;
        let smooth_weight = chain.read_smooth_weights()?;
        stages.read_back_ms = ms_since(t);
        Ok(PlainOutput {
            positions,
            normals,
            field,
            smooth_weight,
            entries: user.entries(),
            stages,
            kernel_ms,
            laplacian_ms,
            support_ms,
            failures,
        })
    }
}

/// The user kernels built before the run (on a start-up thread), with the texts they were
/// built from (a trial of their first frame gets the same).
pub struct BuiltKernels {
    pub texts: Vec<String>,
    pub built: super::Prebuilt,
    /// A trial of their first frame started on them ([`trial_header`]), waiting for the mesh.
    pub trial: Option<super::trial::Pending>,
}

/// What a trial of `specs`' first frame on `ctx`'s device is started with (CPU devices;
/// [`super::trial::Pending::start`]).
pub fn trial_header(
    ctx: &ClContext,
    specs: &[UserKernelSpec],
    texts: &[String],
) -> super::trial::wire::Header {
    super::trial::wire::Header {
        device: ctx.device.label(),
        specs: specs.to_vec(),
        texts: texts.to_vec(),
    }
}

/// Each kernel's text, read once ([`super::source::kernel_text`]: a stream gives its bytes
/// once, and every later build gets them).
pub fn kernel_texts(specs: &[UserKernelSpec]) -> Result<Vec<String>, UserKernelError> {
    specs
        .iter()
        .map(|s| super::source::kernel_text(&s.path).map(|t| t.to_string()))
        .collect()
}

/// The chain a plain run smooths and runs its kernels on: the csr layout in the file's
/// order (vertex ids in params are the file's), the smoothing's parameters or the defaults.
pub fn chain_config(smoothing: Option<PlainSmoothing>) -> ChainConfig {
    let params = smoothing.map(|s| s.params).unwrap_or_default();
    ChainConfig {
        strategy: crate::compute::Strategy::of(Layout::Csr),
        ..ChainConfig::of(&SmoothingParams {
            layout: Layout::Csr,
            ..params
        })
    }
}

/// The triangles over welded vertices in the order `GpuMesh::upload` draws them (render
/// vertices, spatial then cache order, mapped back to welded positions): the order the
/// renderer's chain sees them in, so the vertex→face sums round alike. Face ids in the ABI
/// (`faces`, `vf_faces`) are this order's, on both paths; the output keeps the file's.
pub fn render_order(mesh: &Mesh, rest: &[[f32; 4]]) -> Vec<[u32; 3]> {
    use crate::render::core::gpu_mesh::{cache_order, spatial_order};
    let rv = crate::mesh::RenderVertices::build(mesh);
    let positions: Vec<[f32; 4]> = rv.position_of.iter().map(|&p| rest[p as usize]).collect();
    let mut indices = rv.indices.clone();
    spatial_order(&mut indices, &positions);
    cache_order(&mut indices, rv.len());
    indices
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]].map(|r| rv.position_of[r as usize]))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::FieldStats;

    #[test]
    fn stats_skip_and_count_non_finite_values() {
        let s = FieldStats::of(&[1.0, f32::NAN, 3.0, f32::INFINITY]);
        assert_eq!(
            (s.min, s.mean, s.max, s.sum, s.nan_count),
            (1.0, 2.0, 3.0, 4.0, 2)
        );
        assert!(FieldStats::of(&[f32::NAN]).mean.is_nan());
    }
}
