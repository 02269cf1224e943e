//! The UserCompute component (issue 12): a mesh's user kernels ([`UserStages`]) every frame
//! on its GL position/normal buffers, through the same interop backends as MeshSmoothing
//! (acquire → kernels → checks → release), the field shown by the renderer, the files
//! watched for hot reload (the viewer).
//!
//! With smoothing ([`UserCompute::with_smoothing`]) the kernels are stages of the
//! [`MeshSmoothing`]'s own chain (csr, the buffers' order): one bracket a frame, acquire →
//! Taubin (λ → μ) × iterations → normals → the kernels (→ normals where asked) → checks →
//! field → seams → release, on one queue and one profile. Without, the chain is made for
//! the kernels alone ([`Chain::on_shared_for_client`]): no smoothing buffers.
//!
//! A kernel that writes NaN/Inf or runs past its `max_ms` is stopped and the last good state
//! stays; a rebuild that fails keeps the previous program. Both are errors the caller reads
//! with [`UserCompute::take_errors`] (the viewer prints them; `render` fails with them after
//! writing the image of the last good state).
//!
//! A frame still running at its timeout ([`crate::compute::user::hang_budget_ms`]) is
//! given up on: its buffers are never released nor its queue waited on (CPU OpenCL cannot
//! abort a running work-item), its CL objects are leaked rather than dropped (their release
//! would wait), and the caller ends the process ([`crate::exit::abandon`]), drawing first,
//! where an image is due, the copy of the last good buffers [`UserCompute::keep_last_good`]
//! keeps.

use std::mem::ManuallyDrop;
use std::path::{Path, PathBuf};
use std::sync::mpsc;

use glow::HasContext;

use anyhow::{anyhow, bail};

use crate::compute::chain::MeshInput;
use crate::compute::user::{
    Clock, FieldRange, FrameReport, StageMesh, UserKernelError, UserKernelSpec, UserStages,
};
use crate::compute::DeviceChoice;
use crate::compute::{Chain, ChainConfig, ClContext, SharedBuffers};
use crate::engine::components::{ClientFrame, FrameTimings, MeshSmoothing, SmoothingSettings};
use crate::engine::{Component, UpdateContext};
use crate::interop::{self, Frame, InteropChoice, InteropKind, SharedChain};
use crate::mesh::Topology;
use crate::platform::GlContext;
use crate::render::core::gpu_extra::gl_copy;
use crate::render::legend::{FieldDisplay, FieldSlot};
use crate::render::GpuMesh;

mod attach;
pub use attach::{
    apply_timeout, attach, attach_with, field_stats, fields, for_each, show_last_good,
    wants_kernels,
};

/// The `[[actor.compute]]` tables of a scene actor, waiting for a GL context with CL
/// ([`UserCompute::new`]): the scene loader has no CL, the CLI attaches them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ComputeRequest {
    pub specs: Vec<UserKernelSpec>,
    pub field_range: FieldRange,
}

impl Component for ComputeRequest {}

/// Who owns the backend and the chain the kernels are stages of.
enum Host {
    /// The kernels alone: their own backend and a client chain (no smoothing buffers).
    Kernels(Box<SharedChain>),
    /// Smoothing first: the MeshSmoothing's backend and chain.
    Smoothing(Box<MeshSmoothing>),
}

impl Host {
    /// The backend and the chain the kernels run on, to read.
    fn shared(&self) -> &SharedChain {
        match self {
            Host::Kernels(k) => k,
            Host::Smoothing(m) => m.shared(),
        }
    }

    fn chain(&self) -> &Chain {
        self.shared().chain()
    }
}

/// A frame's open bracket, the kernels' own or the smoothing's they continue.
enum Open<'a> {
    Kernels(Frame<'a>),
    Smoothing(ClientFrame<'a>),
}

impl Open<'_> {
    fn chain(&mut self) -> &mut Chain {
        match self {
            Open::Kernels(f) => f.chain(),
            Open::Smoothing(f) => f.chain(),
        }
    }

    /// Ends the bracket; with smoothing, its timings become the frame's chain stages.
    fn release(self, report: &FrameReport) -> anyhow::Result<()> {
        match self {
            Open::Kernels(f) => f.release().map(drop),
            Open::Smoothing(f) => f
                .release(FrameTimings {
                    sub_steps: report.sub_steps,
                    laplacian_ms: report.laplacian_ms,
                    normals_ms: report.normals_ms,
                    ..Default::default()
                })
                .map(drop),
        }
    }

    fn abandon(self) {
        match self {
            Open::Kernels(f) => f.abandon(),
            Open::Smoothing(f) => f.abandon(),
        }
    }
}

/// The user kernels of one GpuMesh; see the module docs.
pub struct UserCompute {
    /// The backend and the device chain the kernels are stages of (its queue, profile,
    /// normals, publish). Leaked, not dropped, once `hung`.
    host: ManuallyDrop<Host>,
    stages: ManuallyDrop<UserStages>,
    /// A frame was given up on: nothing may touch the queue or the buffers again.
    hung: bool,
    /// The GL position/normal VBOs the kernels write, and (with `keep_last_good`) a copy of
    /// them from before the running frame.
    vbos: crate::render::VertexBuffers,
    last_good: Option<[glow::Buffer; 2]>,
    refused: Vec<String>,
    field: FieldSlot,
    range: FieldRange,
    frames: u32,
    last: FrameReport,
    /// Host wall ms of the last frame (acquire → release).
    last_wall_ms: f64,
    errors: Vec<String>,
    watcher: Option<(notify::RecommendedWatcher, mpsc::Receiver<PathBuf>)>,
    /// While paused, `update` runs nothing (headless runs step it themselves).
    paused: bool,
}

impl UserCompute {
    /// Builds the kernels of `request` for `gpu_mesh` (every build or signature error is
    /// returned before anything runs) on the interop backend `choice` picks. Call before the
    /// GpuMesh goes into an `Rc` that others hold (external-memory may swap its VBOs).
    pub fn new(
        gl_ctx: &dyn GlContext,
        gpu_mesh: &mut GpuMesh,
        request: &ComputeRequest,
        choice: InteropChoice,
        device: DeviceChoice,
    ) -> anyhow::Result<UserCompute> {
        Self::build(gl_ctx, gpu_mesh, request, None, choice, device)
    }

    /// As `new`, with `smoothing` before the kernels every frame, on one chain: the
    /// kernels see the smoothed positions and their normals ([`MeshSmoothing::in_buffer_order`]:
    /// csr, the buffers' order, so vertex ids in params stay the file's). Validates the method.
    pub fn with_smoothing(
        gl_ctx: &dyn GlContext,
        gpu_mesh: &mut GpuMesh,
        request: &ComputeRequest,
        smoothing: SmoothingSettings,
        choice: InteropChoice,
        device: DeviceChoice,
    ) -> anyhow::Result<UserCompute> {
        Self::build(gl_ctx, gpu_mesh, request, Some(smoothing), choice, device)
    }

    fn build(
        gl_ctx: &dyn GlContext,
        gpu_mesh: &mut GpuMesh,
        request: &ComputeRequest,
        smoothing: Option<SmoothingSettings>,
        choice: InteropChoice,
        device: DeviceChoice,
    ) -> anyhow::Result<UserCompute> {
        if request.specs.is_empty() {
            return Err(anyhow!("no user kernel to attach"));
        }
        // The state the kernels start from (`rest_` buffers), before a backend takes it.
        let state = gpu_mesh
            .read_welded_state(gl_ctx.gl())
            .map_err(|e| anyhow!("reading the mesh for its kernels: {e}"))?;
        let topology = Topology::build(state.positions.len(), &state.triangles);
        let (host, refused) = match smoothing {
            Some(settings) => {
                let m = MeshSmoothing::in_buffer_order(gl_ctx, gpu_mesh, settings, choice, device)?;
                let refused = m.refused().to_vec();
                (Host::Smoothing(Box::new(m)), refused)
            }
            None => {
                let (interop, refused) = interop::create(choice, gl_ctx, device, gpu_mesh)?;
                // A chain on the backend's buffers in their own (the file's) order, so vertex
                // ids in params (a seed) are the file's; only the buffers the kernels use.
                let positions: Vec<[f64; 3]> = state
                    .positions
                    .iter()
                    .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64])
                    .collect();
                let mut config = ChainConfig::csr_f32();
                config.strategy.normals = request.specs.iter().any(|s| s.normals_after);
                let chain = Chain::on_shared_for_client(
                    interop.cl(),
                    MeshInput {
                        positions: &positions,
                        centre: [0.0; 3],
                        triangles: &state.triangles,
                        topology: &topology,
                        pinned: None,
                    },
                    config,
                    SharedBuffers {
                        positions: interop.cl_positions(),
                        normals: interop.cl_normals(),
                        position_of: &gpu_mesh.position_of,
                    },
                )?;
                let shared = SharedChain::new(interop, chain)?;
                (Host::Kernels(Box::new(shared)), refused)
            }
        };
        let mesh = StageMesh {
            positions: &state.positions,
            normals: &state.normals,
            triangles: &state.triangles,
            topology: &topology,
        };
        let stages = UserStages::new(host.chain(), &mesh, &request.specs)?;
        Ok(UserCompute {
            host: ManuallyDrop::new(host),
            stages: ManuallyDrop::new(stages),
            hung: false,
            vbos: gpu_mesh.vertex_buffers(),
            last_good: None,
            refused,
            field: gpu_mesh.field.clone(),
            range: request.field_range,
            frames: 0,
            last: FrameReport::default(),
            last_wall_ms: 0.0,
            errors: Vec::new(),
            watcher: None,
            paused: false,
        })
    }

    /// Runs one frame at `clock` (its `frame` is replaced by the component's own count).
    pub fn step(&mut self, gl: &glow::Context, clock: Clock) -> anyhow::Result<&FrameReport> {
        if self.hung {
            bail!("the user kernels were given up on (a frame did not finish): nothing more runs");
        }
        let t0 = std::time::Instant::now();
        let clock = Clock {
            frame: self.frames,
            ..clock
        };
        if let Some(copy) = self.last_good {
            copy_vertex_buffers(
                gl,
                [self.vbos.position, self.vbos.normal],
                copy,
                self.vbos.bytes,
            );
        }
        let stages = &mut *self.stages;
        // One bracket: acquire → (the smoothing →) the kernels → release. A frame given up
        // on is abandoned: no release, no wait, no drop (module docs).
        let mut frame = match &mut *self.host {
            Host::Kernels(shared) => Open::Kernels(shared.frame(gl)?),
            // Taubin → normals, then the kernels on the same chain.
            Host::Smoothing(m) => Open::Smoothing(m.client_frame(gl)?),
        };
        let report = match stages.run_frame(frame.chain(), clock) {
            Err(e @ UserKernelError::Hung { .. }) => {
                frame.abandon();
                self.hung = true;
                return Err(e.into());
            }
            ran => {
                let report = ran?;
                frame.release(&report)?;
                report
            }
        };
        self.last_wall_ms = t0.elapsed().as_secs_f64() * 1e3;

        self.frames += 1;
        for f in &report.failures {
            self.errors.push(f.message.clone());
        }
        if self.stages.has_field() {
            let (lo, hi) = match (self.range, report.field_range) {
                (FieldRange::Fixed(lo, hi), _) => (lo, hi),
                (FieldRange::Auto, Some([lo, hi])) => (lo, hi),
                (FieldRange::Auto, None) => (0.0, 1.0),
            };
            self.field.set(Some(FieldDisplay {
                lo,
                hi,
                label: self.stages.entries().join(" → "),
            }));
        }
        self.last = report;
        Ok(&self.last)
    }

    /// Starts watching the kernel files: a save rebuilds that kernel at the next update.
    pub fn watch(&mut self) -> anyhow::Result<()> {
        use notify::Watcher as _;
        let (tx, rx) = mpsc::channel();
        let mut w = notify::recommended_watcher(move |res: notify::Result<notify::Event>| {
            if let Ok(ev) = res {
                if matches!(
                    ev.kind,
                    notify::EventKind::Modify(_) | notify::EventKind::Create(_)
                ) {
                    for p in ev.paths {
                        let _ = tx.send(p);
                    }
                }
            }
        })?;
        // The folders, not the files: editors save by renaming a new file over the old one.
        let mut dirs: Vec<PathBuf> = Vec::new();
        for s in self.stages.specs() {
            let dir = s
                .path
                .parent()
                .filter(|d| !d.as_os_str().is_empty())
                .unwrap_or(Path::new("."))
                .to_path_buf();
            if !dirs.contains(&dir) {
                w.watch(&dir, notify::RecursiveMode::NonRecursive)
                    .map_err(|e| anyhow!("{}: cannot watch for changes: {e}", dir.display()))?;
                dirs.push(dir);
            }
        }
        self.watcher = Some((w, rx));
        Ok(())
    }

    /// Rebuilds the kernels whose files changed since the last call. Returns one outcome per
    /// rebuild ("FILE: reloaded", or the error with the compiler's log); on an error the
    /// previous program keeps running.
    pub fn poll_reload(&mut self) -> Vec<Result<Reloaded, ReloadError>> {
        let Some((_, rx)) = &self.watcher else {
            return Vec::new();
        };
        let mut changed: Vec<PathBuf> = Vec::new();
        while let Ok(p) = rx.try_recv() {
            if !changed.contains(&p) {
                changed.push(p);
            }
        }
        let mut stages: Vec<usize> = Vec::new();
        for p in &changed {
            for k in self.stages.stages_of(p) {
                if !stages.contains(&k) {
                    stages.push(k);
                }
            }
        }
        self.reload(&stages)
    }

    /// Rebuilds stages `which` now (what a save triggers).
    pub fn reload(&mut self, which: &[usize]) -> Vec<Result<Reloaded, ReloadError>> {
        let mut out = Vec::new();
        for &k in which {
            let path = self.stages.specs()[k].path.display().to_string();
            match self.stages.rebuild(self.host.chain().cl(), k) {
                Ok(()) => {
                    let done = Reloaded { path };
                    log::info!("{done}");
                    out.push(Ok(done));
                }
                Err(error) => {
                    let e = ReloadError { error };
                    self.errors.push(e.to_string());
                    out.push(Err(e));
                }
            }
        }
        out
    }

    /// Stops (or restarts) running at each `update`; `step` still runs.
    pub fn set_paused(&mut self, paused: bool) {
        self.paused = paused;
    }

    /// Errors since the last call (stopped kernels, failed rebuilds), oldest first.
    pub fn take_errors(&mut self) -> Vec<String> {
        std::mem::take(&mut self.errors)
    }

    /// The stages, for inspection (which are stopped, their entries).
    pub fn stages(&self) -> &UserStages {
        &self.stages
    }

    pub fn last_report(&self) -> &FrameReport {
        &self.last
    }

    /// Host wall ms of the last frame, acquire to release.
    pub fn last_wall_ms(&self) -> f64 {
        self.last_wall_ms
    }

    pub fn frames(&self) -> u32 {
        self.frames
    }

    pub fn backend(&self) -> InteropKind {
        self.host.shared().kind()
    }

    pub fn refused(&self) -> &[String] {
        &self.refused
    }

    pub fn cl(&self) -> &ClContext {
        self.host.chain().cl()
    }

    /// The chain the kernels run on (its timings name each launch).
    pub fn chain(&self) -> &Chain {
        self.host.chain()
    }

    /// The smoothing that runs before the kernels ([`UserCompute::with_smoothing`]): its
    /// settings, reset, stability check and timings.
    pub fn smoothing(&self) -> Option<&MeshSmoothing> {
        match &*self.host {
            Host::Smoothing(m) => Some(m),
            Host::Kernels { .. } => None,
        }
    }

    pub fn smoothing_mut(&mut self) -> Option<&mut MeshSmoothing> {
        match &mut *self.host {
            Host::Smoothing(m) => Some(m),
            Host::Kernels { .. } => None,
        }
    }

    pub fn device(&self) -> String {
        self.cl().device.label()
    }

    /// Keeps (or stops keeping) a GL copy of the position/normal buffers from before each
    /// frame, for [`UserCompute::last_good`]: what `render` draws when a frame hangs.
    pub fn keep_last_good(&mut self, gl: &glow::Context, keep: bool) -> anyhow::Result<()> {
        match (keep, self.last_good) {
            (true, None) => {
                let make = || -> anyhow::Result<glow::Buffer> {
                    // SAFETY: plain GL calls on the current context; the size is the VBOs'.
                    unsafe {
                        let b = gl
                            .create_buffer()
                            .map_err(|e| anyhow!("a GL buffer: {e}"))?;
                        gl.bind_buffer(glow::COPY_WRITE_BUFFER, Some(b));
                        gl.buffer_data_size(
                            glow::COPY_WRITE_BUFFER,
                            self.vbos.bytes as i32,
                            glow::STATIC_DRAW,
                        );
                        gl.bind_buffer(glow::COPY_WRITE_BUFFER, None);
                        Ok(b)
                    }
                };
                self.last_good = Some([make()?, make()?]);
            }
            (false, Some(bufs)) => {
                for b in bufs {
                    // SAFETY: buffers this component made on the current context.
                    unsafe { gl.delete_buffer(b) };
                }
                self.last_good = None;
            }
            _ => {}
        }
        Ok(())
    }

    /// After a frame was given up on ([`UserCompute::is_hung`]), the copy of the position
    /// and normal buffers from before it ([`UserCompute::keep_last_good`]), to draw instead.
    pub fn last_good(&self) -> Option<[glow::Buffer; 2]> {
        self.last_good.filter(|_| self.hung)
    }

    /// Whether a frame was given up on: the process must end without waiting on its queue.
    pub fn is_hung(&self) -> bool {
        self.hung
    }

    pub fn destroy(&mut self, gl: &glow::Context) {
        self.field.set(None);
        if self.hung {
            // The queue never drains: releasing or finishing would wait forever.
            return;
        }
        let _ = self.keep_last_good(gl, false);
        match &mut *self.host {
            Host::Kernels(k) => k.destroy(gl),
            Host::Smoothing(m) => m.destroy(gl),
        }
    }
}

impl Drop for UserCompute {
    /// Drops the CL side, unless a frame was given up on: then it is leaked, since releasing
    /// a queue (or finishing it) waits for a kernel that never ends.
    fn drop(&mut self) {
        if !self.hung {
            // SAFETY: each is dropped once, here, and never used after.
            unsafe {
                ManuallyDrop::drop(&mut self.stages);
                ManuallyDrop::drop(&mut self.host);
            }
        }
    }
}

/// Copies the `bytes` of each `from` buffer into the matching `to` buffer (GL to GL).
fn copy_vertex_buffers(
    gl: &glow::Context,
    from: [glow::Buffer; 2],
    to: [glow::Buffer; 2],
    bytes: usize,
) {
    for (f, t) in from.into_iter().zip(to) {
        // Both at least `bytes` long (made from the VBOs' size); CL does not hold them
        // between frames.
        gl_copy(gl, f, t, bytes);
    }
}

/// A kernel rebuilt after its file changed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Reloaded {
    /// The kernel's file, as its spec names it.
    pub path: String,
}

impl std::fmt::Display for Reloaded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: reloaded", self.path)
    }
}

/// A rebuild that failed (its message carries the compiler's log); the previous program
/// keeps running.
#[derive(Debug, thiserror::Error)]
#[error("{error}\n  (the previous build keeps running)")]
pub struct ReloadError {
    /// Not a `source`: the message already holds it.
    pub error: UserKernelError,
}

impl Component for UserCompute {
    fn update(&mut self, ctx: &mut UpdateContext) -> anyhow::Result<()> {
        for r in self.poll_reload() {
            match r {
                Ok(m) => eprintln!("{m}"),
                Err(m) => eprintln!("error: {m}"),
            }
        }
        if self.paused || self.hung {
            return Ok(());
        }
        let clock = Clock {
            frame: 0,
            time: ctx.time as f32,
            dt: ctx.dt as f32,
        };
        for f in &self.step(ctx.gl, clock)?.failures {
            eprintln!("error: {}", f.message);
        }
        Ok(())
    }

    fn destroy(&mut self, gl: &glow::Context) {
        UserCompute::destroy(self, gl);
    }
}
