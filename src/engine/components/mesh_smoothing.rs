//! The MeshSmoothing component (thesis §5.6): every frame, Taubin (or Gaussian) smoothing and
//! normal recomputation in OpenCL, written straight into the actor's GPU mesh buffers, which
//! the MeshRenderer then draws as they are (no copy in the shared backends).
//!
//! # API (stable: the viewer builds on it)
//! * [`MeshSmoothing::new`]`(gl_ctx, &mut gpu_mesh, &mesh, settings, interop, device)` — from
//!   the welded [`Mesh`] the GpuMesh was uploaded from; [`MeshSmoothing::from_gpu_mesh`] —
//!   the same, reading the welded positions and triangles back from GL (for scene meshes).
//!   Both pick the interop backend ([`crate::interop::create`]) and leave the buffers in the
//!   original state with kernel-computed normals. Call them before the GpuMesh goes into an
//!   `Rc` (external-memory may swap its VBOs).
//! * Per frame, [`Component::update`] (or [`MeshSmoothing::step`] directly): acquire →
//!   (λ → μ) × `iterations_per_frame` → normals → publish → release.
//!   One [`Frame`] of its [`SharedChain`] (`interop::frame`); a client whose stages follow
//!   on the same chain (UserCompute) opens it with [`MeshSmoothing::client_frame`].
//! * One [`Chain`] ([`Chain::on_shared`]) in either device layout
//!   ([`SmoothingParams::layout`], [`MeshSmoothing::layout`]): [`Layout::Ring`] (the chart's
//!   pick: fan-ordered 1-ring in RCM order, one fused normals pass): the component first
//!   renumbers the GpuMesh's welded vertices in RCM order ([`GpuMesh::renumber_welded`]; same
//!   image, `welded_order` records it), so the ring's state is the GL buffers themselves.
//!   [`Layout::Csr`], the thesis' layout, in the file's order. In both the GL buffers are the
//!   ping buffer and the normals, and publish is a copy back after an odd number of sub-steps
//!   plus the UV-seam gather. Pinning runs `Csr`. The default is the ring.
//!   Nothing runs while `enabled` is false, except a pending reset.
//! * [`MeshSmoothing::reset`] restores the original positions at the next update;
//!   [`MeshSmoothing::set_method`] (validated with [`Method::validate`]),
//!   [`MeshSmoothing::set_iterations_per_frame`], [`MeshSmoothing::set_enabled`],
//!   [`MeshSmoothing::set_weights`], [`MeshSmoothing::settings`].
//! * [`MeshSmoothing::last_timings`]: CL-event milliseconds of the last frame's kernels and
//!   the host time of acquire/release; [`MeshSmoothing::backend`], [`MeshSmoothing::refused`]
//!   (why faster backends were not used), [`MeshSmoothing::device`], `frames()`,
//!   [`MeshSmoothing::destroy`] (frees what the backend made in GL).

use std::time::Instant;

use anyhow::{anyhow, Context as _};
use serde::Serialize;

use crate::compute::chain::MeshInput;
use crate::compute::{
    ms_since, Chain, ChainConfig, ClContext, DeviceChoice, Precision, SharedBuffers, Strategy,
};
use crate::engine::{Component, UpdateContext};
use crate::interop::{self, BracketTimes, Frame, InteropChoice, InteropKind, SharedChain};
use crate::mesh::reorder::{Order, Reordered};
use crate::mesh::{Mesh, Topology};
use crate::params::{Layout, Method, SmoothingParams, Weights};
use crate::platform::GlContext;
use crate::render::GpuMesh;
use crate::smoothing::{self, StageTimes};

/// What the component does each frame: the smoothing parameters (fixed when it is made:
/// layout, pinning, precision, normal weighting; live: method and weights) and what only a
/// live component has.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SmoothingSettings {
    #[serde(flatten)]
    pub params: SmoothingParams,
    /// Taubin iterations (λ and μ) or Gaussian steps per frame.
    pub iterations_per_frame: usize,
    pub enabled: bool,
}

impl SmoothingSettings {
    /// The layout that runs: `params.layout`, or `Csr` when pinning (the ring cannot pin).
    pub fn device_layout(&self) -> Layout {
        self.params.device_layout()
    }
}

impl Default for SmoothingSettings {
    fn default() -> Self {
        SmoothingSettings {
            params: SmoothingParams::DEFAULT,
            iterations_per_frame: 1,
            enabled: true,
        }
    }
}

/// Milliseconds of the last frame: kernels from CL profiling events, acquire/release as host
/// wall time (they include `glFinish`, the waits, and host-copy's read + `glBufferSubData`).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FrameTimings {
    pub sub_steps: usize,
    /// All Laplacian sub-steps.
    pub laplacian_ms: f64,
    /// Face normals + vertex normals.
    pub normals_ms: f64,
    /// The copy back into the GL buffer after an odd number of sub-steps + the UV-seam gather.
    pub publish_ms: f64,
    /// Host time from enqueueing the chain to its completion.
    pub chain_ms: f64,
    pub acquire_ms: f64,
    pub release_ms: f64,
    /// The whole frame on the host, acquire to release.
    pub wall_ms: f64,
}

impl FrameTimings {
    /// Kernel time of the chain (Laplacian + normals + publish).
    pub fn kernels_ms(&self) -> f64 {
        self.laplacian_ms + self.normals_ms + self.publish_ms
    }
    /// What interop adds to the chain.
    pub fn overhead_ms(&self) -> f64 {
        self.acquire_ms + self.release_ms
    }

    /// These kernel timings with the host times of the bracket they ran in.
    fn with_bracket(self, t: BracketTimes) -> FrameTimings {
        FrameTimings {
            chain_ms: t.stages_ms,
            acquire_ms: t.acquire_ms,
            release_ms: t.release_ms,
            wall_ms: t.wall_ms,
            ..self
        }
    }
}

/// Smoothing of one GpuMesh; see the module docs.
pub struct MeshSmoothing {
    settings: SmoothingSettings,
    /// The backend and the chain on its buffers: every frame is one [`Frame`] of it.
    shared: SharedChain,
    refused: Vec<String>,
    last: FrameTimings,
    reset_pending: bool,
    frames: u64,
    /// Top frequency of the smoothing Laplacian (uniform weights only), for the stability
    /// check: Gershgorin's bounds until a method needs Lanczos (`stability::KMax`).
    k_max: Option<crate::stability::KMax>,
    /// Host wall time of setting it up, by stage (topology … upload, the k_max check).
    stages: StageTimes,
}

impl MeshSmoothing {
    /// Smoothing for `gpu_mesh`, uploaded from `mesh`. Validates `settings.method`.
    pub fn new(
        gl_ctx: &dyn GlContext,
        gpu_mesh: &mut GpuMesh,
        mesh: &Mesh,
        settings: SmoothingSettings,
        interop: InteropChoice,
        device: DeviceChoice,
    ) -> anyhow::Result<MeshSmoothing> {
        if mesh.positions.len() != gpu_mesh.welded_count {
            return Err(anyhow!(
                "{}: {} positions but the GPU mesh has {} welded vertices",
                mesh.source,
                mesh.positions.len(),
                gpu_mesh.welded_count
            ));
        }
        let centre = gpu_mesh.centre.to_array();
        Self::build(
            gl_ctx,
            gpu_mesh,
            &mesh.positions,
            centre,
            &mesh.triangles,
            settings,
            interop,
            device,
        )
    }

    /// As `new`, from what the GpuMesh's buffers hold (welded positions, relative to the
    /// centre, and the index buffer mapped to welded positions): for meshes loaded by a scene.
    pub fn from_gpu_mesh(
        gl_ctx: &dyn GlContext,
        gpu_mesh: &mut GpuMesh,
        settings: SmoothingSettings,
        interop: InteropChoice,
        device: DeviceChoice,
    ) -> anyhow::Result<MeshSmoothing> {
        let (positions, triangles) = read_welded(gl_ctx.gl(), gpu_mesh)?;
        Self::build(
            gl_ctx, gpu_mesh, &positions, [0.0; 3], &triangles, settings, interop, device,
        )
    }

    /// As `from_gpu_mesh`, in the GpuMesh's own vertex order whatever `settings.params.layout`
    /// says: the csr layout, no RCM renumbering. For a client whose kernels index the buffers
    /// (user kernels: a `seed` vertex is the file's), and whose ABI's 1-ring CSR is then the
    /// Laplacian's own rows (no second copy on the device).
    pub fn in_buffer_order(
        gl_ctx: &dyn GlContext,
        gpu_mesh: &mut GpuMesh,
        mut settings: SmoothingSettings,
        interop: InteropChoice,
        device: DeviceChoice,
    ) -> anyhow::Result<MeshSmoothing> {
        if settings.params.layout != Layout::Csr {
            log::info!(
                "smoothing with user kernels runs the csr layout in the mesh's order (not {:?})",
                settings.params.layout
            );
            settings.params.layout = Layout::Csr;
        }
        Self::from_gpu_mesh(gl_ctx, gpu_mesh, settings, interop, device)
    }

    /// `positions` are welded, `centre` what to subtract to get the GpuMesh's frame.
    #[allow(clippy::too_many_arguments)]
    fn build(
        gl_ctx: &dyn GlContext,
        gpu_mesh: &mut GpuMesh,
        positions: &[[f64; 3]],
        centre: [f64; 3],
        triangles: &[[u32; 3]],
        settings: SmoothingSettings,
        interop_choice: InteropChoice,
        device: DeviceChoice,
    ) -> anyhow::Result<MeshSmoothing> {
        settings.params.method.validate()?;
        let start = Instant::now();
        let mut stages = StageTimes::default();
        // The ring keeps its vertices in RCM order: renumber the GL buffers the same way, so
        // its state can live in them (no per-frame gather), before a backend takes them.
        // `full` stays in the mesh's order: csr runs in it, and the ring's only other use of
        // it, k_max, does not depend on the order.
        let t = Instant::now();
        let full = Topology::build(positions.len(), triangles);
        stages.topology_ms = ms_since(t);
        let t = Instant::now();
        let renumbered = (settings.device_layout() == Layout::Ring)
            .then(|| Reordered::new(Order::Rcm, positions, triangles, &full));
        if let Some(r) = &renumbered {
            let rcm_ms = ms_since(t);
            let t1 = Instant::now();
            gpu_mesh
                .renumber_welded(gl_ctx.gl(), &r.perm)
                .map_err(|e| anyhow!("renumbering the GPU mesh in RCM order: {e}"))?;
            log::debug!(
                "layout: RCM, mesh and topology permuted {rcm_ms:.1} ms, GL buffers renumbered \
                 {:.1} ms",
                ms_since(t1)
            );
        }
        let (positions, triangles, ring_topology) = match &renumbered {
            Some(r) => (&r.positions[..], &r.triangles[..], Some(&*r.topology)),
            None => (positions, triangles, None),
        };
        stages.layout_ms = ms_since(t);
        let t = Instant::now();
        let (interop, refused) = interop::create(interop_choice, gl_ctx, device, gpu_mesh)?;
        stages.context_ms = ms_since(t);
        let t = Instant::now();
        let pinned = settings
            .params
            .pin_boundary
            .then(|| full.with_pinned(&full.boundary_vertices(triangles)));
        stages.topology_ms += ms_since(t);
        let shared = SharedBuffers {
            positions: interop.cl_positions(),
            normals: interop.cl_normals(),
            position_of: &gpu_mesh.position_of,
        };
        let smoother = Chain::on_shared(
            interop.cl(),
            MeshInput {
                positions,
                centre,
                triangles,
                // The ring's topology is the renumbered one; csr runs in the mesh's order.
                topology: ring_topology.unwrap_or(&full),
                pinned: pinned.as_ref(),
            },
            ChainConfig {
                precision: Precision::F32,
                // Already in the buffers' order (renumbered above for the ring).
                strategy: Strategy {
                    order: Order::None,
                    ..Strategy::of(settings.device_layout())
                },
                ..ChainConfig::of(&settings.params)
            },
            shared,
        )?;
        let setup = smoother.setup;
        stages.layout_ms += setup.layout_ms;
        stages.program_build_ms = setup.program_build_ms;
        stages.upload_ms = setup.upload_ms;
        // The transfer function needs k_max of the Laplacian that runs; distance weights are
        // nonlinear and get no prediction. Nothing is measured here (see `stability`).
        let t = Instant::now();
        let k_max = match settings.params.weights {
            // The topology that smooths (pinned rows included), moved, not copied: on a 7M
            // mesh a copy is 400 MB and a third of a second.
            Weights::Uniform => Some(crate::stability::KMax::new(pinned.unwrap_or(full))),
            _ => None,
        };
        stages.stability_ms = ms_since(t);
        // The component's whole set-up (what the stages above do not name included).
        stages.total_ms = ms_since(start);
        let mut s = MeshSmoothing {
            settings,
            shared: SharedChain::new(interop, smoother)?,
            refused,
            last: FrameTimings::default(),
            reset_pending: true,
            frames: 0,
            k_max,
            stages,
        };
        s.run_frame(gl_ctx.gl(), 0)?;
        Ok(s)
    }

    /// Host wall time of setting the component up, by stage (read, kernels, write stay 0).
    pub fn stages(&self) -> StageTimes {
        self.stages
    }

    /// Runs one frame now: a pending reset, then (if enabled) the chain. Returns its timings.
    pub fn step(&mut self, gl: &glow::Context) -> anyhow::Result<&FrameTimings> {
        let iterations = if self.settings.enabled {
            self.settings.iterations_per_frame
        } else {
            0
        };
        self.run_frame(gl, iterations)
    }

    fn run_frame(
        &mut self,
        gl: &glow::Context,
        iterations: usize,
    ) -> anyhow::Result<&FrameTimings> {
        if iterations == 0 && !self.reset_pending {
            return Ok(&self.last);
        }
        let steps = (self.settings.params.method, iterations);
        let mut frame = smoothing_frame(&mut self.shared, gl, &mut self.reset_pending, steps)?;
        if iterations > 0 {
            frame.chain().publish()?;
        }
        let t = frame.release()?;
        self.last = kernel_timings(self.shared.chain()).with_bracket(t);
        if iterations > 0 {
            self.frames += 1;
        }
        Ok(&self.last)
    }

    /// Opens a bracket on the shared buffers with no smoothing stages in it, for a component
    /// whose own kernels run on them (vertex AO); its release hands them back to GL.
    pub fn bracket<'a>(&'a mut self, gl: &'a glow::Context) -> anyhow::Result<Frame<'a>> {
        Ok(self.shared.frame(gl)?)
    }

    /// Opens this frame's bracket for a client whose stages follow on the same chain
    /// (UserCompute): acquire, a pending reset, then, if enabled, the iterations and the
    /// normals, without the publish (the client's frame ends with it).
    pub fn client_frame<'a>(
        &'a mut self,
        gl: &'a glow::Context,
    ) -> anyhow::Result<ClientFrame<'a>> {
        let iterations = if self.settings.enabled {
            self.settings.iterations_per_frame
        } else {
            0
        };
        let steps = (self.settings.params.method, iterations);
        let frame = smoothing_frame(&mut self.shared, gl, &mut self.reset_pending, steps)?;
        if iterations > 0 {
            self.frames += 1;
        }
        Ok(ClientFrame {
            frame,
            last: &mut self.last,
        })
    }

    /// What the GL buffers of a component with `settings` hold after `frames` frames, computed
    /// by the kernels alone on plain CL buffers of `cl` (same layout, same calls: the
    /// component's reset computes normals once first), as raw float32 words in the mesh's
    /// order. The reference the bit-for-bit checks (tests, `interop-probe`) compare with.
    pub fn kernels_alone(
        cl: &ClContext,
        mesh: &Mesh,
        settings: &SmoothingSettings,
        frames: usize,
    ) -> anyhow::Result<(Vec<f32>, Vec<f32>)> {
        let job = smoothing::SmoothJob::new(
            SmoothingParams {
                precision: Precision::F32,
                ..settings.params
            },
            0,
        );
        let mut s = smoothing::chain_for_job(cl, mesh, &job)?;
        s.recompute_normals()?;
        for _ in 0..frames {
            s.iterate(settings.params.method, settings.iterations_per_frame)?;
            s.recompute_normals()?;
        }
        Ok(s.read_raw_f32()?)
    }

    /// Restores the original positions (and their normals) at the next update.
    pub fn reset(&mut self) {
        self.reset_pending = true;
        self.frames = 0;
    }

    /// Changes the method; an invalid λ/μ is refused with the reason and nothing changes.
    pub fn set_method(&mut self, method: Method) -> Result<(), crate::params::ParamError> {
        method.validate()?;
        self.settings.params.method = method;
        Ok(())
    }

    /// k_max of the running Laplacian (uniform weights): a safe upper end, by Lanczos on the
    /// first call (the viewer's keys can reach any λ/μ, so it measures once).
    pub fn k_max(&mut self) -> Option<f64> {
        self.k_max.as_mut().map(|k| k.refine().upper)
    }

    /// The stability check of `method` for `iterations` (`None`: open-ended) on the running
    /// Laplacian, bound first, Lanczos only if the bound cannot decide (`None` for distance
    /// weights). `SmoothParams::check_stability` turns it into the refusal or warning.
    pub fn stability(
        &mut self,
        method: Method,
        iterations: Option<usize>,
    ) -> Option<crate::stability::Assessment> {
        self.k_max.as_mut().map(|k| k.assess(method, iterations))
    }

    pub fn set_weights(&mut self, weights: Weights) {
        self.settings.params.weights = weights;
        self.shared.set_weights(weights);
    }

    pub fn set_iterations_per_frame(&mut self, n: usize) {
        self.settings.iterations_per_frame = n;
    }

    pub fn set_enabled(&mut self, enabled: bool) {
        self.settings.enabled = enabled;
    }

    pub fn settings(&self) -> &SmoothingSettings {
        &self.settings
    }

    /// The device layout that runs (`settings().device_layout()`).
    pub fn layout(&self) -> Layout {
        self.shared.chain().layout()
    }

    /// Device bytes of the smoothing state beyond the shared (GL) position and normal buffers:
    /// csr, its pong buffer, face normals and CSRs; ring, its pong buffer, the ring and the
    /// seam sources.
    pub fn state_bytes(&self) -> u64 {
        // Its ping buffer and normals are the shared ones: what it allocated is beyond them.
        self.shared.chain().device_bytes()
    }

    /// The backend and the chain, to read; a client enqueues only inside
    /// [`MeshSmoothing::client_frame`].
    pub fn shared(&self) -> &SharedChain {
        &self.shared
    }

    /// The device chain, to read (timings, buffers); a client enqueues on it only inside
    /// [`MeshSmoothing::client_frame`].
    pub fn chain(&self) -> &Chain {
        self.shared.chain()
    }

    /// Timings of the last frame that ran the chain.
    pub fn last_timings(&self) -> &FrameTimings {
        &self.last
    }

    pub fn backend(&self) -> InteropKind {
        self.shared.kind()
    }

    /// Why each backend tried before this one was refused (`--interop auto`).
    pub fn refused(&self) -> &[String] {
        &self.refused
    }

    /// The CL device's label.
    pub fn device(&self) -> String {
        self.cl().device.label()
    }

    pub fn cl(&self) -> &ClContext {
        self.shared.cl()
    }

    /// Frees GL objects the interop backend created (also what `Component::destroy` does).
    pub fn destroy(&mut self, gl: &glow::Context) {
        self.shared.destroy(gl);
    }

    /// Frames smoothed since creation or the last reset.
    pub fn frames(&self) -> u64 {
        self.frames
    }
}

impl Component for MeshSmoothing {
    fn update(&mut self, ctx: &mut UpdateContext) -> anyhow::Result<()> {
        self.step(ctx.gl).context("MeshSmoothing")?;
        Ok(())
    }

    fn destroy(&mut self, gl: &glow::Context) {
        MeshSmoothing::destroy(self, gl);
    }
}

/// A frame of `shared` with this frame's smoothing enqueued: a pending reset (cleared),
/// then `iterations` steps of `method` and the normals; no publish (the caller's frame
/// decides where it ends).
fn smoothing_frame<'a>(
    shared: &'a mut SharedChain,
    gl: &'a glow::Context,
    reset_pending: &mut bool,
    (method, iterations): (Method, usize),
) -> anyhow::Result<Frame<'a>> {
    let mut frame = shared.frame(gl)?;
    let chain = frame.chain();
    if *reset_pending {
        chain.reset()?;
        *reset_pending = false;
    }
    if iterations > 0 {
        chain.iterate(method, iterations)?;
        chain.recompute_normals()?;
    }
    Ok(frame)
}

/// A smoothing frame a client continues ([`MeshSmoothing::client_frame`]): its stages go on
/// [`ClientFrame::chain`], and [`ClientFrame::release`] ends the bracket.
pub struct ClientFrame<'a> {
    frame: Frame<'a>,
    /// The component's last timings, written at the release.
    last: &'a mut FrameTimings,
}

impl ClientFrame<'_> {
    /// The chain, to enqueue the client's stages on after the smoothing's.
    pub fn chain(&mut self) -> &mut Chain {
        self.frame.chain()
    }

    /// Ends the bracket; the smoothing's last timings become `kernels` (the client read
    /// them from its profile: sub-steps, Laplacian, normals) with the bracket's host times.
    pub fn release(self, kernels: FrameTimings) -> anyhow::Result<BracketTimes> {
        let t = self.frame.release()?;
        *self.last = kernels.with_bracket(t);
        Ok(t)
    }

    /// A stage never finished: no release, no wait ([`Frame::abandon`]).
    pub fn abandon(self) {
        self.frame.abandon();
    }
}

/// The kernel part of a frame's timings, from the finished launches' CL events.
fn kernel_timings(chain: &Chain) -> FrameTimings {
    // A fold from +0.0: an empty sum (no launch of that kind) is 0, not -0.
    let sum = |v: &[f64]| v.iter().fold(0.0, |a, x| a + x);
    let t = chain.timings();
    FrameTimings {
        sub_steps: t.laplacian_ms.len(),
        laplacian_ms: sum(&t.laplacian_ms),
        normals_ms: sum(&t.face_normals_ms) + sum(&t.vertex_normals_ms),
        publish_ms: sum(&t.copy_back_ms) + sum(&t.seams_ms),
        ..Default::default()
    }
}

/// The welded positions (relative to the centre, as float64) and the triangles over them,
/// read back from the GpuMesh's position and index buffers.
type Welded = (Vec<[f64; 3]>, Vec<[u32; 3]>);

fn read_welded(gl: &glow::Context, m: &GpuMesh) -> anyhow::Result<Welded> {
    let (pos, triangles) = m.read_welded_geometry(gl)?;
    let positions: Vec<[f64; 3]> = pos
        .iter()
        .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64])
        .collect();
    if positions.iter().flatten().any(|x| !x.is_finite()) {
        return Err(anyhow!("the GPU mesh's positions are not all finite"));
    }
    Ok((positions, triangles))
}
