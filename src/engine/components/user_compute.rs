//! The UserCompute component (issue 12): a mesh's user kernels ([`UserStages`]) every frame
//! on its GL position/normal buffers, through the same interop backends as MeshSmoothing
//! (acquire → kernels → checks → release), the field shown by the renderer, the files
//! watched for hot reload (the viewer).
//!
//! A kernel that writes NaN/Inf or runs past its `max_ms` is stopped and the last good state
//! stays; a rebuild that fails keeps the previous program. Both are errors the caller reads
//! with [`UserCompute::take_errors`] (the viewer prints them; `render` fails with them after
//! writing the image of the last good state).

use std::path::{Path, PathBuf};
use std::sync::mpsc;

use std::rc::Rc;

use anyhow::{anyhow, bail, Context as _};

use crate::compute::chain::MeshInput;
use crate::compute::user::{
    Clock, FieldRange, FrameReport, StageMesh, UserKernelError, UserKernelSpec, UserStages,
};
use crate::compute::DeviceChoice;
use crate::compute::{Chain, ChainConfig, ClContext, SharedBuffers};
use crate::engine::components::MeshRenderer;
use crate::engine::{Actor, Component, UpdateContext};
use crate::interop::{self, Interop, InteropChoice, InteropKind};
use crate::mesh::Topology;
use crate::platform::GlContext;
use crate::render::legend::{FieldDisplay, FieldSlot};
use crate::render::GpuMesh;

/// The `[[actor.compute]]` tables of a scene actor, waiting for a GL context with CL
/// ([`UserCompute::new`]): the scene loader has no CL, the CLI attaches them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ComputeRequest {
    pub specs: Vec<UserKernelSpec>,
    pub field_range: FieldRange,
}

impl Component for ComputeRequest {}

/// The user kernels of one GpuMesh; see the module docs.
pub struct UserCompute {
    interop: Box<dyn Interop>,
    /// The device chain the kernels are stages of (its queue, profile, normals, publish).
    chain: Chain,
    stages: UserStages,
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
        if request.specs.is_empty() {
            return Err(anyhow!("no user kernel to attach"));
        }
        let state = gpu_mesh
            .read_welded_state(gl_ctx.gl())
            .map_err(|e| anyhow!("reading the mesh for its kernels: {e}"))?;
        let (interop, refused) = interop::create(choice, gl_ctx, device, gpu_mesh)?;
        // A chain on the backend's buffers in their own (the file's) order, so vertex ids
        // in params (a seed) are the file's: csr layout, its normals pass, its publish.
        let positions: Vec<[f64; 3]> = state
            .positions
            .iter()
            .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64])
            .collect();
        let topology = Topology::build(positions.len(), &state.triangles);
        let chain = Chain::on_shared(
            interop.cl(),
            MeshInput {
                positions: &positions,
                centre: [0.0; 3],
                triangles: &state.triangles,
                topology: &topology,
                pinned: None,
            },
            ChainConfig::csr_f32(),
            SharedBuffers {
                positions: interop.cl_positions(),
                normals: interop.cl_normals(),
                position_of: &gpu_mesh.position_of,
            },
        )?;
        let mesh = StageMesh {
            positions: &state.positions,
            normals: &state.normals,
            triangles: &state.triangles,
            topology: &topology,
        };
        let stages = UserStages::new(&chain, &mesh, &request.specs)?;
        Ok(UserCompute {
            interop,
            chain,
            stages,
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
        let t0 = std::time::Instant::now();
        let clock = Clock {
            frame: self.frames,
            ..clock
        };
        let acquired = self.interop.acquire(gl)?;
        if let Some(e) = &acquired {
            self.chain.wait_for(e);
        }
        let ran = self.stages.run_frame(&mut self.chain, clock);
        // Release even when the frame failed, so GL gets its buffers back.
        let released = self.interop.release(gl, self.chain.last_event());
        let report = ran?;
        released?;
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
            match self.stages.rebuild(self.chain.cl(), k) {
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
        self.interop.kind()
    }

    pub fn refused(&self) -> &[String] {
        &self.refused
    }

    pub fn cl(&self) -> &ClContext {
        self.chain.cl()
    }

    /// The chain the kernels run on (its timings name each launch).
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    pub fn device(&self) -> String {
        self.cl().device.label()
    }

    pub fn destroy(&mut self, gl: &glow::Context) {
        self.field.set(None);
        self.interop.destroy(gl);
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
        if self.paused {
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

/// Replaces every actor's [`ComputeRequest`] (plus `extra`, the --kernel ones, on every
/// mesh actor) by a running [`UserCompute`]. Returns how many were attached.
pub fn attach(
    gl_ctx: &dyn GlContext,
    actor: &mut Actor,
    extra: Option<&ComputeRequest>,
    interop: InteropChoice,
    device: DeviceChoice,
) -> anyhow::Result<usize> {
    let mut n = 0;
    let name = actor.name.clone();
    let scene_request = actor
        .components
        .iter()
        .position(|c| c.as_any().is::<ComputeRequest>())
        .map(|k| actor.components.remove(k))
        .and_then(|c| c.as_any().downcast_ref::<ComputeRequest>().cloned());
    let has_mesh = actor.component::<MeshRenderer>().is_some();
    let request = match (scene_request, extra.filter(|_| has_mesh)) {
        (None, None) => None,
        (Some(r), None) => Some(r),
        (None, Some(e)) => Some(e.clone()),
        (Some(mut r), Some(e)) => {
            r.specs.extend(e.specs.iter().cloned());
            if e.field_range != FieldRange::Auto {
                r.field_range = e.field_range;
            }
            Some(r)
        }
    };
    if let Some(request) = request {
        if actor
            .components
            .iter()
            .any(|c| c.as_any().is::<crate::engine::components::MeshSmoothing>())
        {
            bail!("actor \"{name}\": smoothing and user kernels on one mesh are not supported yet\n  fix: drop --smooth, or the kernels");
        }
        let mr = actor
            .component_mut::<MeshRenderer>()
            .ok_or_else(|| anyhow!("actor \"{name}\": user kernels need a mesh"))?;
        let gpu_mesh = Rc::get_mut(&mut mr.mesh).ok_or_else(|| {
            anyhow!("actor \"{name}\" shares its mesh with other actors: its kernels would run on theirs too\n  fix: give the actor its own mesh file")
        })?;
        let c = UserCompute::new(gl_ctx, gpu_mesh, &request, interop, device)
            .with_context(|| format!("user kernels of actor \"{name}\""))?;
        log::info!(
            "actor \"{name}\": kernels {} on {} through {}",
            c.stages().entries().join(", "),
            c.device(),
            c.backend()
        );
        actor.components.push(Box::new(c));
        n += 1;
    }
    for child in &mut actor.children {
        n += attach(gl_ctx, child, extra, interop, device)?;
    }
    Ok(n)
}

/// Every UserCompute under `actor`, depth first.
pub fn for_each(actor: &mut Actor, f: &mut dyn FnMut(&str, &mut UserCompute)) {
    let name = actor.name.clone();
    if let Some(c) = actor.component_mut::<UserCompute>() {
        f(&name, c);
    }
    for child in &mut actor.children {
        for_each(child, f);
    }
}

/// The field displays of the meshes that show one, depth first (for the legends).
pub fn fields(actor: &Actor) -> Vec<crate::render::legend::FieldDisplay> {
    let mut out = Vec::new();
    if let Some(mr) = actor.component::<MeshRenderer>() {
        out.extend(crate::render::legend::peek(&mr.mesh.field));
    }
    for c in &actor.children {
        out.extend(fields(c));
    }
    out
}
