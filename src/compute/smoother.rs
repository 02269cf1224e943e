//! The smoothing chain on an OpenCL device: λ → μ Laplacian sub-steps over the 1-ring CSR
//! (ping-pong buffers), then face normals and vertex normals (a gather), chained by events
//! and profiled with CL events — thesis §5.6, minus the GL acquire/release that the interop
//! layer wraps around it.
//!
//! Positions live on the device as `real4` relative to the mesh's centre (float32 keeps its
//! digits for scans far from the origin; the model matrix carries the centre back).
//!
//! [`Smoother::on_shared`] runs the same chain on memory it does not own: the interop
//! backend's CL views of the GL position and normal VBOs (render vertices, welded first).
//! [`Smoother::publish`] then leaves the latest positions in that buffer (a copy after an odd
//! number of sub-steps) and fills the UV-seam copies (`kernels/seams.cl`).

use std::ffi::CString;

use ocl::core::{
    self, ArgVal, CommandQueue, Context, ContextProperties, Event, Kernel, Mem, MemFlags,
    ProfilingInfo, Program,
};
use serde::Serialize;

use super::{ComputeError, DeviceInfoSummary};
use crate::mesh::{bounds, norm, reference, sub, Topology};
use crate::params::{Method, NormalWeighting, Weights};

/// Floating-point width of the device state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    #[default]
    F32,
    F64,
}

impl Precision {
    /// Bytes of one `real4`.
    pub fn real4_bytes(self) -> usize {
        match self {
            Precision::F32 => 16,
            Precision::F64 => 32,
        }
    }
}

/// The kernel sources, embedded at build time from `kernels/`.
pub const KERNEL_SOURCES: [(&str, &str); 4] = [
    ("kernels/common.cl", include_str!("../../kernels/common.cl")),
    (
        "kernels/laplacian.cl",
        include_str!("../../kernels/laplacian.cl"),
    ),
    (
        "kernels/normals.cl",
        include_str!("../../kernels/normals.cl"),
    ),
    ("kernels/seams.cl", include_str!("../../kernels/seams.cl")),
];

/// Host wall time of setting a smoother up, by stage (ms): the stage table of `pbrcl smooth`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct SetupTimes {
    /// `clCreateProgramWithSource` + `clBuildProgram` + the kernels.
    pub program_build_ms: f64,
    /// Host layout work inside the smoother: reordering, the ring, the device arrays.
    pub layout_ms: f64,
    /// Creating and filling the device buffers.
    pub upload_ms: f64,
}

/// Milliseconds since `t`.
pub fn ms_since(t: std::time::Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// A context and an in-order, profiling command queue on one device.
pub struct ClContext {
    pub device: DeviceInfoSummary,
    pub context: Context,
    pub queue: CommandQueue,
}

impl ClContext {
    /// A plain context on `device` (the interop layer makes its own with GL properties).
    pub fn new(device: &DeviceInfoSummary) -> Result<ClContext, ComputeError> {
        let props = ContextProperties::new().platform(device.platform_id);
        let context = core::create_context(Some(&props), &[device.device_id], None, None)?;
        Self::with_context(device, context)
    }

    /// Wraps an existing context (e.g. one created with `CL_GL_CONTEXT_KHR`).
    pub fn with_context(
        device: &DeviceInfoSummary,
        context: Context,
    ) -> Result<ClContext, ComputeError> {
        let queue = core::create_command_queue(
            &context,
            device.device_id,
            Some(core::QUEUE_PROFILING_ENABLE),
        )?;
        Ok(ClContext {
            device: device.clone(),
            context,
            queue,
        })
    }
}

/// The compiled kernels for one precision.
pub struct Kernels {
    pub program: Program,
    pub laplacian_uniform: Kernel,
    pub laplacian_distance: Kernel,
    pub face_normals: Kernel,
    pub vertex_normals: Kernel,
    pub gather_seams: Kernel,
}

impl Kernels {
    /// Builds `kernels/*.cl`; a failure returns the device compiler's log.
    pub fn build(ctx: &ClContext, precision: Precision) -> Result<Kernels, ComputeError> {
        if precision == Precision::F64 && !ctx.device.fp64 {
            return Err(ComputeError::NoFp64(ctx.device.name.clone()));
        }
        let mut src = String::new();
        if precision == Precision::F64 {
            src.push_str("#define PBRCL_FP64 1\n");
        }
        for (name, text) in KERNEL_SOURCES {
            src.push_str(&format!("// ---- {name}\n{text}\n"));
        }
        Self::build_source(ctx, &src)
    }

    /// Builds kernels from source text (tests use this to prove build logs reach the user).
    pub fn build_source(ctx: &ClContext, src: &str) -> Result<Kernels, ComputeError> {
        let device = ctx.device.device_id;
        let program = core::create_program_with_source(
            &ctx.context,
            &[CString::new(src).expect("kernel source has no NUL")],
        )?;
        let opts = CString::new("-cl-std=CL1.2").expect("static");
        if let Err(e) = core::build_program(&program, Some(&[device]), &opts, None, None) {
            let log =
                core::get_program_build_info(&program, device, core::ProgramBuildInfo::BuildLog)
                    .map(|l| l.to_string())
                    .unwrap_or_else(|_| e.to_string());
            return Err(ComputeError::Build {
                device: ctx.device.label(),
                log,
            });
        }
        Ok(Kernels {
            laplacian_uniform: core::create_kernel(&program, "laplacian_uniform")?,
            laplacian_distance: core::create_kernel(&program, "laplacian_distance")?,
            face_normals: core::create_kernel(&program, "face_normals")?,
            vertex_normals: core::create_kernel(&program, "vertex_normals")?,
            gather_seams: core::create_kernel(&program, "gather_seams")?,
            program,
        })
    }
}

/// What a kernel launch was, for the profile.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    Laplacian,
    FaceNormals,
    VertexNormals,
    /// Copying the result back into the shared buffer after an odd number of sub-steps.
    CopyBack,
    /// The UV-seam gather.
    Seams,
}

/// Kernel durations from CL profiling events, in milliseconds, one entry per launch.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Timings {
    pub laplacian_ms: Vec<f64>,
    pub face_normals_ms: Vec<f64>,
    pub vertex_normals_ms: Vec<f64>,
    /// Copies back into a shared positions buffer ([`Smoother::publish`]).
    pub copy_back_ms: Vec<f64>,
    /// UV-seam gathers ([`Smoother::publish`]).
    pub seams_ms: Vec<f64>,
}

impl Timings {
    pub fn clear(&mut self) {
        *self = Timings::default();
    }
}

/// Median of a sample (NaN when empty); the statistic every report uses.
pub fn median(xs: &[f64]) -> f64 {
    percentile(xs, 0.5)
}

/// Nearest-rank percentile `q` in [0, 1] (NaN when empty).
pub fn percentile(xs: &[f64], q: f64) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let rank = (q * v.len() as f64).ceil() as usize;
    v[rank.clamp(1, v.len()) - 1]
}

/// The device state of one mesh and the chain that smooths it.
pub struct Smoother {
    pub precision: Precision,
    pub weights: Weights,
    pub normal_weighting: NormalWeighting,
    /// Work-group size; global sizes are rounded up to a multiple of it.
    pub work_group: usize,
    kernels: Kernels,
    queue: CommandQueue,
    n: usize,
    nf: usize,
    centre: [f64; 3],
    positions: [Mem; 2],
    current: usize,
    neighbour_offsets: Mem,
    neighbours: Mem,
    triangles: Mem,
    face_offsets: Mem,
    faces: Mem,
    face_normals: Mem,
    normals: Mem,
    device_bytes: u64,
    /// Faces below this |cross| are degenerate (see `reference::DEGENERATE_CROSS`).
    min_cross: f64,
    last_event: Option<Event>,
    pending: Vec<(Stage, Event)>,
    pub timings: Timings,
    /// Set when `positions[0]` and `normals` belong to an interop backend.
    shared: Option<Shared>,
    /// Host wall time of building it (program, upload).
    pub setup: SetupTimes,
}

/// What a smoother on shared buffers needs beyond the plain one (both layouts use it).
pub(crate) struct Shared {
    /// Render vertices in the shared buffers (≥ `n`).
    pub render_count: usize,
    /// The welded position of each seam copy (render vertex `n + e`).
    pub seam_sources: Mem,
    /// The welded positions at creation, `vec4` f32 relative to the centre, for `reset`.
    pub initial: Vec<f32>,
}

impl Shared {
    /// For `positions` (welded, in the buffers' order) stored relative to `centre` in buffers
    /// of `position_of.len()` render vertices (checked by [`check_shared`]).
    pub fn new(
        ctx: &ClContext,
        positions: &[[f64; 3]],
        centre: [f64; 3],
        position_of: &[u32],
    ) -> Result<Shared, ComputeError> {
        let initial = positions
            .iter()
            .flat_map(|p| {
                [
                    (p[0] - centre[0]) as f32,
                    (p[1] - centre[1]) as f32,
                    (p[2] - centre[2]) as f32,
                    0.0,
                ]
            })
            .collect();
        Ok(Shared {
            render_count: position_of.len(),
            seam_sources: upload_u32(&ctx.context, &position_of[positions.len()..])?,
            initial,
        })
    }

    /// Writes the initial positions into the shared `positions` and "up" into `normals`
    /// (blocking, after `wait`): the start of a reset.
    pub fn restore(
        &self,
        queue: &CommandQueue,
        positions: &Mem,
        normals: &Mem,
        n: usize,
        wait: Option<&Event>,
    ) -> Result<(), ComputeError> {
        if n == 0 {
            return Ok(());
        }
        let up: Vec<f32> = [0.0f32, 0.0, 1.0, 0.0].repeat(n);
        // SAFETY: blocking writes from live slices of 4 words a vertex, within the buffers'
        // sizes (`check_shared`: at least `n` render vertices).
        unsafe {
            core::enqueue_write_buffer(
                queue,
                positions,
                true,
                0,
                &self.initial,
                wait,
                None::<&mut Event>,
            )?;
            core::enqueue_write_buffer(
                queue,
                normals,
                true,
                0,
                &up,
                None::<Event>,
                None::<&mut Event>,
            )?;
        }
        Ok(())
    }

    /// Enqueues the copy of `n` positions from the pong buffer back into the shared one
    /// (after an odd number of sub-steps), after `wait`; returns its event.
    pub fn copy_back(
        queue: &CommandQueue,
        pong: &Mem,
        shared: &Mem,
        n: usize,
        wait: Option<&Event>,
    ) -> Result<Event, ComputeError> {
        let mut event = Event::null();
        core::enqueue_copy_buffer::<f32, _, _, _>(
            queue,
            pong,
            shared,
            0,
            0,
            4 * n,
            wait,
            Some(&mut event),
        )?;
        Ok(event)
    }

    /// Seam copies beyond the `n` welded vertices; when there are any, sets `gather_seams`'
    /// arguments (`kernels/seams.cl`) over the shared `positions` and `normals`.
    pub fn set_seam_args(
        &self,
        k: &Kernel,
        positions: &Mem,
        normals: &Mem,
        n: usize,
    ) -> Result<usize, ComputeError> {
        let seams = self.render_count - n;
        if seams > 0 {
            core::set_kernel_arg(k, 0, ArgVal::mem(positions))?;
            core::set_kernel_arg(k, 1, ArgVal::mem(normals))?;
            core::set_kernel_arg(k, 2, ArgVal::mem(&self.seam_sources))?;
            core::set_kernel_arg(k, 3, ArgVal::scalar(&(n as u32)))?;
            core::set_kernel_arg(k, 4, ArgVal::scalar(&(seams as u32)))?;
        }
        Ok(seams)
    }
}

/// The interop backend's buffers a smoother works in (see [`Smoother::on_shared`]).
pub struct SharedBuffers<'a> {
    /// `vec4` f32 positions of `position_of.len()` render vertices.
    pub positions: &'a Mem,
    /// `vec4` f32 normals, same count.
    pub normals: &'a Mem,
    /// For each render vertex, the welded position it shows (`position_of[i] == i` for the
    /// welded ones, which come first).
    pub position_of: &'a [u32],
}

/// Bytes the device state of a mesh takes (positions ×2, normals, face normals, CSRs, faces).
pub fn device_bytes(precision: Precision, n: usize, nf: usize, topology: &Topology) -> (u64, u64) {
    let r4 = precision.real4_bytes() as u64;
    let largest = [
        r4 * n as u64,
        r4 * nf as u64,
        12 * nf as u64,
        4 * topology.neighbours.len() as u64,
    ]
    .into_iter()
    .max()
    .unwrap_or(0);
    let total = 3 * r4 * n as u64 + r4 * nf as u64 + 12 * nf as u64 + topology.bytes() as u64;
    (total, largest)
}

/// Checks that `shared` fits `n` welded positions: at least `n` render vertices, the welded
/// ones first and in order, seam copies naming welded positions, buffers big enough.
pub fn check_shared(n: usize, shared: &SharedBuffers) -> Result<(), ComputeError> {
    let render_count = shared.position_of.len();
    let bad = |why: String| Err(ComputeError::Unsupported(format!("shared buffers: {why}")));
    if render_count < n {
        return bad(format!(
            "{render_count} render vertices for {n} welded positions"
        ));
    }
    if let Some(i) = (0..n).find(|&i| shared.position_of[i] as usize != i) {
        return bad(format!("render vertex {i} is not welded position {i}"));
    }
    let seams = &shared.position_of[n..];
    if let Some(s) = seams.iter().find(|&&s| s as usize >= n) {
        return bad(format!("a seam copy names position {s} of {n}"));
    }
    for (what, mem) in [("positions", shared.positions), ("normals", shared.normals)] {
        let size = match core::get_mem_object_info(mem, core::MemInfo::Size)? {
            core::MemInfoResult::Size(s) => s,
            _ => 0,
        };
        if size < render_count * 16 {
            return bad(format!(
                "the {what} buffer has {size} bytes, {render_count} vertices need {}",
                render_count * 16
            ));
        }
    }
    Ok(())
}

impl Smoother {
    /// Uploads a mesh. `positions` are in the file frame; they are stored relative to `centre`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        ctx: &ClContext,
        positions: &[[f64; 3]],
        centre: [f64; 3],
        topology: &Topology,
        triangles: &[[u32; 3]],
        precision: Precision,
        weights: Weights,
        normal_weighting: NormalWeighting,
    ) -> Result<Smoother, ComputeError> {
        Self::with_topologies(
            ctx,
            positions,
            centre,
            topology,
            topology,
            triangles,
            precision,
            weights,
            normal_weighting,
        )
    }

    /// As `new`, with separate CSRs for the Laplacian (`smoothing`: pinned vertices have empty
    /// rows) and for normals (`full`: every vertex sees all its faces).
    #[allow(clippy::too_many_arguments)]
    pub fn with_topologies(
        ctx: &ClContext,
        positions: &[[f64; 3]],
        centre: [f64; 3],
        smoothing: &Topology,
        full: &Topology,
        triangles: &[[u32; 3]],
        precision: Precision,
        weights: Weights,
        normal_weighting: NormalWeighting,
    ) -> Result<Smoother, ComputeError> {
        let topology = full;
        let (n, nf) = (positions.len(), triangles.len());
        let (total, largest) = device_bytes(precision, n, nf, topology);
        let dev = &ctx.device;
        if dev.max_alloc_bytes > 0 && largest > dev.max_alloc_bytes {
            return Err(ComputeError::TooLarge {
                device: dev.label(),
                what: "largest single buffer vs CL_DEVICE_MAX_MEM_ALLOC_SIZE".into(),
                needed: largest,
                available: dev.max_alloc_bytes,
            });
        }
        if dev.global_mem_bytes > 0 && total > dev.global_mem_bytes {
            return Err(ComputeError::TooLarge {
                device: dev.label(),
                what: "all buffers vs CL_DEVICE_GLOBAL_MEM_SIZE".into(),
                needed: total,
                available: dev.global_mem_bytes,
            });
        }
        let t = std::time::Instant::now();
        let kernels = Kernels::build(ctx, precision)?;
        let program_build_ms = ms_since(t);
        let t = std::time::Instant::now();
        let real4 = |data: &[[f64; 3]], origin: [f64; 3]| -> Result<Mem, ComputeError> {
            upload_real4(&ctx.context, precision, data, origin)
        };
        let pos = real4(positions, centre)?;
        let pos_b = real4(positions, centre)?;
        let normals = real4(&vec![[0.0, 0.0, 1.0]; n], [0.0; 3])?;
        let face_normals = real4(&vec![[0.0; 3]; nf], [0.0; 3])?;
        let flat: Vec<u32> = triangles.iter().flatten().copied().collect();
        let neighbour_offsets = upload_u32(&ctx.context, &smoothing.neighbour_offsets)?;
        let neighbours = upload_u32(&ctx.context, &smoothing.neighbours)?;
        let triangles = upload_u32(&ctx.context, &flat)?;
        let face_offsets = upload_u32(&ctx.context, &topology.face_offsets)?;
        let faces = upload_u32(&ctx.context, &topology.faces)?;
        let setup = SetupTimes {
            program_build_ms,
            layout_ms: 0.0,
            upload_ms: ms_since(t),
        };
        Ok(Smoother {
            precision,
            weights,
            normal_weighting,
            work_group: 64,
            queue: ctx.queue.clone(),
            n,
            nf,
            centre,
            positions: [pos, pos_b],
            current: 0,
            neighbour_offsets,
            neighbours,
            triangles,
            face_offsets,
            faces,
            face_normals,
            normals,
            device_bytes: total,
            min_cross: reference::min_cross(norm(sub(bounds(positions).1, bounds(positions).0))),
            kernels,
            last_event: None,
            pending: Vec::new(),
            timings: Timings::default(),
            shared: None,
            setup,
        })
    }

    /// A float32 smoother whose positions (ping buffer) and normals are `shared`'s buffers,
    /// sized for render vertices; the pong buffer and the topology are its own. The shared
    /// buffers are not written here: call [`Smoother::reset`] inside the backend's
    /// acquire/release before the first frame.
    #[allow(clippy::too_many_arguments)]
    pub fn on_shared(
        ctx: &ClContext,
        positions: &[[f64; 3]],
        centre: [f64; 3],
        smoothing: &Topology,
        full: &Topology,
        triangles: &[[u32; 3]],
        precision: Precision,
        weights: Weights,
        normal_weighting: NormalWeighting,
        shared: SharedBuffers,
    ) -> Result<Smoother, ComputeError> {
        if precision != Precision::F32 {
            return Err(ComputeError::Unsupported(
                "the GL vertex buffers hold float32: interop smoothing needs --precision f32 \
                 (float64 runs only on plain CL buffers, `pbrcl smooth`)"
                    .into(),
            ));
        }
        check_shared(positions.len(), &shared)?;
        let mut s = Self::with_topologies(
            ctx,
            positions,
            centre,
            smoothing,
            full,
            triangles,
            Precision::F32,
            weights,
            normal_weighting,
        )?;
        s.positions[0] = shared.positions.clone();
        s.normals = shared.normals.clone();
        s.shared = Some(Shared::new(ctx, positions, centre, shared.position_of)?);
        Ok(s)
    }

    /// Whether positions and normals live in an interop backend's buffers.
    pub fn is_shared(&self) -> bool {
        self.shared.is_some()
    }

    /// Makes the next launch wait on `event` (an interop acquire).
    pub fn wait_for(&mut self, event: &Event) {
        self.last_event = Some(event.clone());
    }

    /// Restores the original positions, recomputes normals from them and publishes: the
    /// state a fresh smoother has after one `recompute_normals`. Shared smoothers only (a
    /// plain one is simply made again); inside acquire/release.
    pub fn reset(&mut self) -> Result<(), ComputeError> {
        let Some(shared) = &self.shared else {
            return Err(ComputeError::Unsupported(
                "reset is for smoothers on shared buffers".into(),
            ));
        };
        shared.restore(
            &self.queue,
            &self.positions[0],
            &self.normals,
            self.n,
            self.last_event.as_ref(),
        )?;
        self.last_event = None;
        self.current = 0;
        self.recompute_normals()?;
        self.publish()
    }

    /// Leaves the latest positions in `positions[0]` (the shared buffer) — a device copy
    /// after an odd number of sub-steps — and, on shared buffers, copies each UV-seam vertex's
    /// position and normal from its welded position. Call after `recompute_normals`.
    pub fn publish(&mut self) -> Result<(), ComputeError> {
        if self.current == 1 {
            let event = Shared::copy_back(
                &self.queue,
                &self.positions[1],
                &self.positions[0],
                self.n,
                self.last_event.as_ref(),
            )?;
            self.record(Stage::CopyBack, event)?;
            self.current = 0;
        }
        let Some(shared) = &self.shared else {
            return Ok(());
        };
        let seams = shared.set_seam_args(
            &self.kernels.gather_seams,
            &self.positions[0],
            &self.normals,
            self.n,
        )?;
        if seams == 0 {
            return Ok(());
        }
        self.launch(Stage::Seams, KernelId::GatherSeams, seams)
    }

    pub fn vertex_count(&self) -> usize {
        self.n
    }
    pub fn face_count(&self) -> usize {
        self.nf
    }
    pub fn centre(&self) -> [f64; 3] {
        self.centre
    }
    /// Device bytes held for this mesh.
    pub fn device_bytes(&self) -> u64 {
        self.device_bytes
    }
    /// The buffer that holds the current positions (what a renderer should draw).
    pub fn current_positions(&self) -> &Mem {
        &self.positions[self.current]
    }
    pub fn normals_buffer(&self) -> &Mem {
        &self.normals
    }

    fn global(&self, items: usize) -> [usize; 3] {
        let wg = self.work_group.max(1);
        [items.div_ceil(wg).max(1) * wg, 1, 1]
    }

    /// Enqueues `kernel` over `items` after the previous launch, keeping its event.
    fn launch(&mut self, stage: Stage, which: KernelId, items: usize) -> Result<(), ComputeError> {
        let kernel = match which {
            KernelId::LaplacianUniform => &self.kernels.laplacian_uniform,
            KernelId::LaplacianDistance => &self.kernels.laplacian_distance,
            KernelId::FaceNormals => &self.kernels.face_normals,
            KernelId::VertexNormals => &self.kernels.vertex_normals,
            KernelId::GatherSeams => &self.kernels.gather_seams,
        };
        let global = self.global(items);
        let local = Some([self.work_group.max(1), 1, 1]);
        let mut event = Event::null();
        unsafe {
            core::enqueue_kernel(
                &self.queue,
                kernel,
                1,
                None,
                &global,
                local,
                self.last_event.as_ref(),
                Some(&mut event),
            )?;
        }
        self.record(stage, event)
    }

    /// Keeps `event` for the profile and as what the next command waits on.
    fn record(&mut self, stage: Stage, event: Event) -> Result<(), ComputeError> {
        self.pending.push((stage, event.clone()));
        self.last_event = Some(event);
        if self.pending.len() >= 1024 {
            self.finish()?;
        }
        Ok(())
    }

    /// Enqueues one Laplacian sub-step with scale `s` (ping-pong).
    pub fn laplacian_step(&mut self, s: f64) -> Result<(), ComputeError> {
        let (src, dst) = (self.current, 1 - self.current);
        let which = match self.weights {
            Weights::Uniform => KernelId::LaplacianUniform,
            Weights::Distance => KernelId::LaplacianDistance,
        };
        let k = match which {
            KernelId::LaplacianUniform => &self.kernels.laplacian_uniform,
            _ => &self.kernels.laplacian_distance,
        };
        core::set_kernel_arg(k, 0, ArgVal::mem(&self.positions[src]))?;
        core::set_kernel_arg(k, 1, ArgVal::mem(&self.positions[dst]))?;
        core::set_kernel_arg(k, 2, ArgVal::mem(&self.neighbour_offsets))?;
        core::set_kernel_arg(k, 3, ArgVal::mem(&self.neighbours))?;
        set_real(k, 4, self.precision, s)?;
        core::set_kernel_arg(k, 5, ArgVal::scalar(&(self.n as u32)))?;
        self.launch(Stage::Laplacian, which, self.n)?;
        self.current = dst;
        Ok(())
    }

    /// Enqueues `iterations` iterations of `method` (Taubin: λ then μ; Gaussian: λ).
    pub fn iterate(&mut self, method: Method, iterations: usize) -> Result<(), ComputeError> {
        let steps = method.sub_steps();
        for _ in 0..iterations {
            for &s in &steps {
                self.laplacian_step(s)?;
            }
        }
        Ok(())
    }

    /// Enqueues face normals then vertex normals from the current positions.
    pub fn recompute_normals(&mut self) -> Result<(), ComputeError> {
        let pos = &self.positions[self.current];
        let k = &self.kernels.face_normals;
        core::set_kernel_arg(k, 0, ArgVal::mem(pos))?;
        core::set_kernel_arg(k, 1, ArgVal::mem(&self.triangles))?;
        core::set_kernel_arg(k, 2, ArgVal::mem(&self.face_normals))?;
        core::set_kernel_arg(k, 3, ArgVal::scalar(&(self.nf as u32)))?;
        if self.nf > 0 {
            self.launch(Stage::FaceNormals, KernelId::FaceNormals, self.nf)?;
        }
        let pos = &self.positions[self.current];
        let k = &self.kernels.vertex_normals;
        core::set_kernel_arg(k, 0, ArgVal::mem(&self.face_normals))?;
        core::set_kernel_arg(k, 1, ArgVal::mem(&self.face_offsets))?;
        core::set_kernel_arg(k, 2, ArgVal::mem(&self.faces))?;
        core::set_kernel_arg(k, 3, ArgVal::mem(pos))?;
        core::set_kernel_arg(k, 4, ArgVal::mem(&self.triangles))?;
        core::set_kernel_arg(k, 5, ArgVal::mem(&self.normals))?;
        core::set_kernel_arg(k, 6, ArgVal::scalar(&(self.n as u32)))?;
        let mode: u32 = match self.normal_weighting {
            NormalWeighting::Area => 0,
            NormalWeighting::Uniform => 1,
            NormalWeighting::Angle => 2,
        };
        core::set_kernel_arg(k, 7, ArgVal::scalar(&mode))?;
        set_real(k, 8, self.precision, self.min_cross)?;
        self.launch(Stage::VertexNormals, KernelId::VertexNormals, self.n)
    }

    /// The event of the last launch, for the interop layer's release to wait on.
    pub fn last_event(&self) -> Option<&Event> {
        self.last_event.as_ref()
    }

    /// Waits for the queue and moves the finished launches' durations into `timings`.
    pub fn finish(&mut self) -> Result<(), ComputeError> {
        core::finish(&self.queue)?;
        for (stage, ev) in self.pending.drain(..) {
            let t0 = core::get_event_profiling_info(&ev, ProfilingInfo::Start)?.time()?;
            let t1 = core::get_event_profiling_info(&ev, ProfilingInfo::End)?.time()?;
            let ms = t1.saturating_sub(t0) as f64 * 1e-6;
            match stage {
                Stage::Laplacian => self.timings.laplacian_ms.push(ms),
                Stage::FaceNormals => self.timings.face_normals_ms.push(ms),
                Stage::VertexNormals => self.timings.vertex_normals_ms.push(ms),
                Stage::CopyBack => self.timings.copy_back_ms.push(ms),
                Stage::Seams => self.timings.seams_ms.push(ms),
            }
        }
        self.last_event = None;
        Ok(())
    }

    /// Current positions in the file frame (the centre added back in float64).
    pub fn read_positions(&mut self) -> Result<Vec<[f64; 3]>, ComputeError> {
        self.finish()?;
        let mem = self.positions[self.current].clone();
        let raw = read_real4(&self.queue, &mem, self.precision, self.n)?;
        let c = self.centre;
        Ok(raw
            .into_iter()
            .map(|p| [p[0] + c[0], p[1] + c[1], p[2] + c[2]])
            .collect())
    }

    /// Current unit vertex normals.
    pub fn read_normals(&mut self) -> Result<Vec<[f64; 3]>, ComputeError> {
        self.finish()?;
        let mem = self.normals.clone();
        read_real4(&self.queue, &mem, self.precision, self.n)
    }

    /// The raw float32 device words of positions and normals (4 per vertex), for bit-exact
    /// comparisons with what the GL buffers hold. Float32 state only.
    pub fn read_raw_f32(&mut self) -> Result<(Vec<f32>, Vec<f32>), ComputeError> {
        self.finish()?;
        let mut p = vec![0f32; 4 * self.n.max(1)];
        let mut q = vec![0f32; 4 * self.n.max(1)];
        unsafe {
            core::enqueue_read_buffer(
                &self.queue,
                &self.positions[self.current],
                true,
                0,
                &mut p,
                None::<Event>,
                None::<&mut Event>,
            )?;
            core::enqueue_read_buffer(
                &self.queue,
                &self.normals,
                true,
                0,
                &mut q,
                None::<Event>,
                None::<&mut Event>,
            )?;
        }
        p.truncate(4 * self.n);
        q.truncate(4 * self.n);
        Ok((p, q))
    }
}

#[derive(Clone, Copy)]
enum KernelId {
    LaplacianUniform,
    LaplacianDistance,
    FaceNormals,
    VertexNormals,
    GatherSeams,
}

fn set_real(k: &Kernel, idx: u32, precision: Precision, v: f64) -> Result<(), ComputeError> {
    match precision {
        Precision::F32 => core::set_kernel_arg(k, idx, ArgVal::scalar(&(v as f32)))?,
        Precision::F64 => core::set_kernel_arg(k, idx, ArgVal::scalar(&v))?,
    }
    Ok(())
}

/// Creates a device buffer of `real4` from float64 points minus `origin` (w = 0).
/// Empty inputs get one element: OpenCL has no zero-sized buffers.
pub fn upload_real4(
    context: &Context,
    precision: Precision,
    data: &[[f64; 3]],
    origin: [f64; 3],
) -> Result<Mem, ComputeError> {
    let flags = MemFlags::new().read_write().copy_host_ptr();
    let rel = |p: &[f64; 3], k: usize| p[k] - origin[k];
    unsafe {
        Ok(match precision {
            Precision::F32 => {
                let mut v: Vec<f32> = Vec::with_capacity(4 * data.len().max(1));
                for p in data {
                    v.extend_from_slice(&[
                        rel(p, 0) as f32,
                        rel(p, 1) as f32,
                        rel(p, 2) as f32,
                        0.0,
                    ]);
                }
                if v.is_empty() {
                    v.resize(4, 0.0);
                }
                core::create_buffer(context, flags, v.len(), Some(&v))?
            }
            Precision::F64 => {
                let mut v: Vec<f64> = Vec::with_capacity(4 * data.len().max(1));
                for p in data {
                    v.extend_from_slice(&[rel(p, 0), rel(p, 1), rel(p, 2), 0.0]);
                }
                if v.is_empty() {
                    v.resize(4, 0.0);
                }
                core::create_buffer(context, flags, v.len(), Some(&v))?
            }
        })
    }
}

/// Creates a read-only index buffer (one element when empty).
pub fn upload_u32(context: &Context, data: &[u32]) -> Result<Mem, ComputeError> {
    let flags = MemFlags::new().read_only().copy_host_ptr();
    let one = [0u32];
    let d = if data.is_empty() { &one[..] } else { data };
    unsafe { Ok(core::create_buffer(context, flags, d.len(), Some(d))?) }
}

/// Reads `n` `real4`s back as float64 triples.
pub fn read_real4(
    queue: &CommandQueue,
    mem: &Mem,
    precision: Precision,
    n: usize,
) -> Result<Vec<[f64; 3]>, ComputeError> {
    if n == 0 {
        return Ok(Vec::new());
    }
    unsafe {
        Ok(match precision {
            Precision::F32 => {
                let mut v = vec![0f32; 4 * n];
                core::enqueue_read_buffer(
                    queue,
                    mem,
                    true,
                    0,
                    &mut v,
                    None::<Event>,
                    None::<&mut Event>,
                )?;
                v.chunks_exact(4)
                    .map(|c| [c[0] as f64, c[1] as f64, c[2] as f64])
                    .collect()
            }
            Precision::F64 => {
                let mut v = vec![0f64; 4 * n];
                core::enqueue_read_buffer(
                    queue,
                    mem,
                    true,
                    0,
                    &mut v,
                    None::<Event>,
                    None::<&mut Event>,
                )?;
                v.chunks_exact(4).map(|c| [c[0], c[1], c[2]]).collect()
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_with_known_inputs() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.0);
        let xs: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&xs, 0.95), 95.0);
        assert_eq!(percentile(&xs, 1.0), 100.0);
        assert!(median(&[]).is_nan());
    }
}
