//! The device chain: one mesh on one OpenCL queue, smoothed by λ → μ Laplacian sub-steps
//! (ping-pong buffers), then face and vertex normals, chained by events and profiled by
//! stage — thesis §5.6, minus the GL acquire/release the interop layer wraps around it.
//! Positions live on the device as `real4` relative to the mesh's centre (float32 keeps its
//! digits far from the origin; the model matrix carries the centre back).
//!
//! The layout is a strategy ([`Strategy`]), not a type:
//! * [`Layout::Csr`], the thesis' layout: the Laplacian over the 1-ring CSR (optionally with
//!   pinned, empty rows for open-boundary vertices), two-pass normals (face normals to a
//!   buffer, then a gather over the vertex→face CSR; `kernels/normals.cl`).
//! * [`Layout::Ring`], the default: the 1-ring in fan order ([`RingLayout`]) in reverse
//!   Cuthill–McKee order, one fused normals pass over the same rows (`kernels/ring.cl`).
//! * [`Strategy::normals`] `= false`: no normals pass of its own, for a client that brings
//!   one (the benchmarks' fan layout).
//!
//! # The seam for other clients (user kernels, benchmarks)
//! A client runs its own kernels on the chain's state, on the chain's queue, inside the
//! same acquire/release bracket, profiled with the chain's stages:
//! * [`Chain::cl`]: the context and in-order queue ([`ClContext`]), to build programs with
//!   [`crate::compute::program::build`] (same `-D` constants) and create buffers.
//! * [`Chain::on_shared_for_client`]: a shared chain without smoothing's buffers (no pong,
//!   no Laplacian rows), for a client that runs only its own kernels.
//! * [`Chain::positions_buffers`] (current, other: the ping-pong pair) and
//!   [`Chain::advance`] (the other now holds the latest), [`Chain::normals_buffer`]: on a
//!   shared chain ([`Chain::on_shared`]) the current positions after [`Chain::publish`] and
//!   the normals are the GL VBOs themselves (render vertices, welded first).
//! * [`Chain::recompute_normals`]: callable on its own, after the client moved positions.
//! * [`Chain::enqueue_external`]: enqueues the client's kernel (arguments set by the
//!   client) after the chain's last command; its CL event becomes the next command's
//!   dependency and its duration lands in [`Timings::external_ms`] under its name.
//! * [`Chain::topology`]: the connectivity it holds ([`DeviceTopology`]: the Laplacian's
//!   rows, the ring rows, the vertex→face CSR, the faces) as device buffers where uploaded;
//!   [`Chain::upload_topology`] uploads the plain 1-ring and vertex→face CSRs and the faces
//!   on demand (only the parts not already on the device).
//! * [`Chain::wait_for`] / [`Chain::last_event`]: the interop acquire to wait on and the
//!   event the release waits on; [`Chain::finish`] moves the events into [`Chain::timings`].
//!
//! What may import it: [`crate::smoothing`], the engine's MeshSmoothing, user kernels (which
//! run as stages of a chain), the benchmarks and the command line.

pub mod args;
mod kernels;
mod layout;
mod readback;
mod ring;
mod run;
mod shared;
mod topology;
mod weights;

use std::time::Instant;

use ocl::core::{Event, Mem};
use serde::Serialize;

pub use super::error::SharedError;
pub use kernels::ChainProgram;
pub use layout::HostLayout;
pub use ring::{
    other_corners, RingLayout, KIND_CLOSED, KIND_IRREGULAR, KIND_OPEN, RING_KIND_SHIFT,
    RING_OFFSET_MASK,
};
pub(crate) use shared::Shared;
pub use shared::{check_shared, SharedBuffers};
use topology::kept;
pub use topology::{DeviceTopology, NormalsTopology, RingList, Rows, TwoPass};
pub use weights::first_bad_weight;

use super::buffers::{filled_real4, mem_size, DeviceBuffer, Real4, Real4Words};
use super::context::{ms_since, ClContext};
use super::error::ComputeError;
use super::profile::{Profile, Timings};
use crate::mesh::reorder::{Order, Permutation};
use crate::mesh::{bounds, norm, reference, sub, Topology};
pub use crate::params::Layout;
use crate::params::Precision;
use crate::params::{NormalWeighting, SmoothingParams, Weights};

/// Work-group size of both live layouts (the cheapest invisible choice of the chart).
pub const WORK_GROUP: usize = 64;

/// How a chain lays its state out on the device.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Strategy {
    pub layout: Layout,
    /// The vertex order on the device, undone on read-back (ring: RCM; csr: none).
    pub order: Order,
    /// Work-group size; global sizes are rounded up to a multiple of it.
    pub work_group: usize,
    /// Whether the chain has a normals pass of its own (and allocates its buffers).
    pub normals: bool,
}

impl Strategy {
    /// The live strategy of `layout`: csr in the mesh's order, ring in RCM order.
    pub const fn of(layout: Layout) -> Strategy {
        Strategy {
            layout,
            order: match layout {
                Layout::Csr => Order::None,
                Layout::Ring => Order::Rcm,
            },
            work_group: WORK_GROUP,
            normals: true,
        }
    }
}

/// What a chain computes: precision, weights, normal weighting, and its layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct ChainConfig {
    pub precision: Precision,
    pub weights: Weights,
    pub normal_weighting: NormalWeighting,
    pub strategy: Strategy,
}

impl ChainConfig {
    /// The thesis' chain: float32, uniform weights, area-weighted normals, the csr layout in
    /// the file's vertex order (what user kernels and the float64 comparisons run on).
    pub fn csr_f32() -> ChainConfig {
        ChainConfig {
            precision: Precision::F32,
            weights: Weights::Uniform,
            normal_weighting: NormalWeighting::Area,
            strategy: Strategy::of(Layout::Csr),
        }
    }

    /// The chain of `params` in the layout that runs (pinning runs csr).
    pub fn of(params: &SmoothingParams) -> ChainConfig {
        ChainConfig {
            precision: params.precision,
            weights: params.weights,
            normal_weighting: params.normal_weighting,
            strategy: Strategy::of(params.device_layout()),
        }
    }
}

/// The mesh a chain is made from: welded positions in the file frame, its triangles, its
/// full topology and, for the csr layout, the Laplacian's pinned rows.
#[derive(Clone, Copy)]
pub struct MeshInput<'a> {
    pub positions: &'a [[f64; 3]],
    /// Stored relative to it on the device.
    pub centre: [f64; 3],
    pub triangles: &'a [[u32; 3]],
    /// The full 1-ring and vertex→face CSRs of `triangles`.
    pub topology: &'a Topology,
    /// The Laplacian's rows when pinning (open-boundary rows emptied); `None`: `topology`.
    pub pinned: Option<&'a Topology>,
}

/// Host wall time of setting a chain up, by stage (ms): the stage table of `pbrcl smooth`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct SetupTimes {
    /// `clCreateProgramWithSource` + `clBuildProgram` + the kernels.
    pub program_build_ms: f64,
    /// Host layout work inside the chain: reordering, the ring, the device arrays.
    pub layout_ms: f64,
    /// Creating and filling the device buffers.
    pub upload_ms: f64,
}

/// Bytes the csr state of a mesh takes (positions ×2, normals, face normals, CSRs, faces)
/// and its largest single buffer.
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

/// Raw float32 words of positions and normals (4 a vertex), as the GL buffers take them.
pub type RawF32 = (Vec<f32>, Vec<f32>);

/// The device state of one mesh and the chain that smooths it; see the module docs.
pub struct Chain {
    config: ChainConfig,
    kernels: ChainProgram,
    cl: ClContext,
    n: usize,
    nf: usize,
    centre: [f64; 3],
    /// The device order (identity unless the strategy reorders a plain chain).
    perm: Permutation,
    /// The ping buffer (on a shared chain, the GL positions).
    positions: DeviceBuffer<Real4>,
    /// The pong buffer of the Laplacian's Jacobi steps; `None` on a chain without smoothing
    /// ([`Chain::on_shared_for_client`]).
    pong: Option<DeviceBuffer<Real4>>,
    /// 0: `positions` holds the latest, 1: `pong` does.
    current: usize,
    normals: DeviceBuffer<Real4>,
    topo: DeviceTopology,
    /// (buffer, bytes as CL_MEM_SIZE reports it) of what the chain allocated.
    buffers: Vec<(&'static str, u64)>,
    /// Faces below this |cross| are degenerate (see `reference::DEGENERATE_CROSS`).
    min_cross: f64,
    profile: Profile,
    /// Set when `positions[0]` and `normals` belong to an interop backend.
    shared: Option<Shared>,
    /// Per-vertex step weights (`smooth_weight`), only once asked for ([`weights`]).
    smooth_weight: Option<weights::SmoothWeight>,
    /// Host wall time of building it (program, layout, upload).
    pub setup: SetupTimes,
}

impl Chain {
    /// Uploads a mesh into plain CL buffers of `ctx`, in `config`'s layout and order.
    pub fn new(
        ctx: &ClContext,
        mesh: MeshInput,
        config: ChainConfig,
    ) -> Result<Chain, ComputeError> {
        Self::make(ctx, mesh, config, true, None)
    }

    /// [`Chain::new`] from parts made apart: `program` (built on a start-up thread, see
    /// [`crate::compute::warmup`]) and `layout` (built on the host meanwhile, from `mesh`
    /// with `config.strategy`).
    pub fn from_parts(
        ctx: &ClContext,
        mesh: MeshInput,
        config: ChainConfig,
        program: ChainProgram,
        layout: HostLayout,
    ) -> Result<Chain, ComputeError> {
        program.check_for(&config)?;
        let mut setup = SetupTimes::default();
        Self::assemble(ctx, &mesh, config, true, None, program, layout, &mut setup)
    }

    /// `new`; without `smoothing`, no pong buffer and no Laplacian rows; with `vertex`, the
    /// positions and normals are those buffers (an interop backend's), not uploaded.
    fn make(
        ctx: &ClContext,
        mesh: MeshInput,
        config: ChainConfig,
        smoothing: bool,
        vertex: Option<[DeviceBuffer<Real4>; 2]>,
    ) -> Result<Chain, ComputeError> {
        Self::check_input(ctx, &mesh, &config, smoothing)?;
        let mut setup = SetupTimes::default();
        let t = Instant::now();
        let program = ChainProgram::build(ctx, &config)?;
        setup.program_build_ms = ms_since(t);
        let layout = HostLayout::build(&mesh, config.strategy);
        Self::assemble(
            ctx, &mesh, config, smoothing, vertex, program, layout, &mut setup,
        )
    }

    /// Refuses what the layout cannot take, and a mesh the device cannot hold.
    fn check_input(
        ctx: &ClContext,
        mesh: &MeshInput,
        config: &ChainConfig,
        smoothing: bool,
    ) -> Result<(), ComputeError> {
        if mesh.pinned.is_some() && config.strategy.layout == Layout::Ring {
            return Err(ComputeError::RingCannotPin);
        }
        if mesh.pinned.is_some() && config.strategy.order != Order::None {
            return Err(ComputeError::NotAvailable {
                call: "Chain::new",
                why: "pinned rows are in the mesh's order; a reordering chain cannot take them",
            });
        }
        let (n, nf) = (mesh.positions.len(), mesh.triangles.len());
        let (total, largest) = device_bytes(config.precision, n, nf, mesh.topology);
        // The csr state is the formula's total; the ring's and a client chain's are smaller
        // (checked at allocation).
        let total = (config.strategy.layout == Layout::Csr && smoothing).then_some(total);
        ctx.device.check_fits(largest, total)
    }

    /// The device half: every buffer uploaded once, from the laid-out mesh. The positions
    /// are converted to `real4` once for both ping-pong buffers, and the initial normals are
    /// a device-side fill (no host array).
    #[allow(clippy::too_many_arguments)]
    fn assemble(
        ctx: &ClContext,
        mesh: &MeshInput,
        config: ChainConfig,
        smoothing: bool,
        vertex: Option<[DeviceBuffer<Real4>; 2]>,
        program: ChainProgram,
        layout: HostLayout,
        setup: &mut SetupTimes,
    ) -> Result<Chain, ComputeError> {
        if vertex.is_none() {
            // from_parts comes here without `make`'s check.
            Self::check_input(ctx, mesh, &config, smoothing)?;
        }
        let (n, nf) = (mesh.positions.len(), mesh.triangles.len());
        let (p, strategy) = (config.precision, config.strategy);
        setup.layout_ms = layout.layout_ms;
        let t = Instant::now();
        let mut buffers: Vec<(&'static str, u64)> = Vec::new();
        let mut keep = |name: &'static str, m: &Mem| buffers.push((name, mem_size(m)));
        let c = &ctx.context;
        let words = Real4Words::of(p, &layout.positions, mesh.centre);
        let pa = match &vertex {
            Some([positions, _]) => positions.clone(),
            None => kept(&mut keep, "positions", words.upload(c)?),
        };
        let pb = if smoothing {
            Some(kept(&mut keep, "positions (ping-pong)", words.upload(c)?))
        } else {
            None
        };
        drop(words);
        let normals = match vertex {
            Some([_, normals]) => normals,
            None => {
                let up = filled_real4(ctx, p, n, [0.0, 0.0, 1.0, 0.0])?;
                kept(&mut keep, "normals", up)
            }
        };
        let topo = DeviceTopology::upload(
            ctx,
            &mut keep,
            p,
            strategy.layout,
            smoothing,
            strategy.normals,
            &layout.topology,
            mesh.pinned,
            &layout.triangles,
            layout.ring,
        )?;
        setup.upload_ms = ms_since(t);
        let (lo, hi) = bounds(mesh.positions);
        Ok(Chain {
            config,
            kernels: program,
            cl: ctx.clone(),
            n,
            nf,
            centre: mesh.centre,
            perm: layout.perm,
            positions: pa,
            pong: pb,
            current: 0,
            normals,
            topo,
            buffers,
            min_cross: reference::min_cross(norm(sub(hi, lo))),
            profile: Profile::default(),
            shared: None,
            smooth_weight: None,
            setup: *setup,
        })
    }

    /// A float32 chain whose current positions (ping buffer) and normals *are* an interop
    /// backend's buffers (`shared`: render vertices, welded first and in order). The state
    /// must be in the buffers' order, so `config.strategy.order` must be [`Order::None`]: a
    /// caller that wants the ring's RCM order renumbers the render vertices first
    /// ([`crate::render::GpuMesh::renumber_welded`]). The pong buffer and the topology are
    /// its own. The shared buffers are not written here: call [`Chain::reset`] inside the
    /// backend's acquire/release before the first frame.
    pub fn on_shared(
        ctx: &ClContext,
        mesh: MeshInput,
        config: ChainConfig,
        shared: SharedBuffers,
    ) -> Result<Chain, ComputeError> {
        Self::make_shared(ctx, mesh, config, shared, true)
    }

    /// A shared chain for a client that brings its own kernels and no smoothing (the user
    /// kernels alone): no pong buffer and no Laplacian rows (a Laplacian step is refused),
    /// the two-pass normals' buffers only with `config.strategy.normals`; the CSRs and faces
    /// the client names come through [`Chain::upload_topology`]. What a frame does not use
    /// is not allocated (16 bytes a vertex of pong, the CSRs, faces and face normals).
    pub fn on_shared_for_client(
        ctx: &ClContext,
        mesh: MeshInput,
        config: ChainConfig,
        shared: SharedBuffers,
    ) -> Result<Chain, ComputeError> {
        if config.strategy.layout != Layout::Csr {
            return Err(ComputeError::NotAvailable {
                call: "on_shared_for_client",
                why: "a client chain runs the csr layout's normals pass",
            });
        }
        Self::make_shared(ctx, mesh, config, shared, false)
    }

    fn make_shared(
        ctx: &ClContext,
        mesh: MeshInput,
        config: ChainConfig,
        shared: SharedBuffers,
        smoothing: bool,
    ) -> Result<Chain, ComputeError> {
        if config.precision != Precision::F32 {
            return Err(ComputeError::SharedNeedsF32);
        }
        if config.strategy.order != Order::None {
            return Err(ComputeError::SharedNeedsBufferOrder(config.strategy.order));
        }
        check_shared(mesh.positions.len(), &shared)?;
        // The GL buffers are the chain's positions and normals: nothing of its own for them.
        // `vec4` float32: the real4 of a float32 chain (checked above).
        let vertex = [
            DeviceBuffer::wrap(shared.positions.clone()),
            DeviceBuffer::wrap(shared.normals.clone()),
        ];
        let mut s = Self::make(ctx, mesh, config, smoothing, Some(vertex))?;
        let out = Shared::new(ctx, mesh.positions, mesh.centre, shared.position_of)?;
        s.buffers.push(("seam sources", out.bytes()));
        s.shared = Some(out);
        Ok(s)
    }

    /// What it computes (precision, weights, normal weighting, strategy).
    pub fn config(&self) -> &ChainConfig {
        &self.config
    }

    /// The layout it runs.
    pub fn layout(&self) -> Layout {
        self.config.strategy.layout
    }

    /// Laplacian weights from the next sub-step on (the same rows serve both).
    pub fn set_weights(&mut self, weights: Weights) {
        self.config.weights = weights;
    }

    /// Work-group size from the next launch on (benchmarks sweep it).
    pub fn set_work_group(&mut self, work_group: usize) {
        self.config.strategy.work_group = work_group.max(1);
    }

    /// The context and queue it runs on (the seam: programs and buffers of a client).
    pub fn cl(&self) -> &ClContext {
        &self.cl
    }

    /// Whether positions and normals live in an interop backend's buffers.
    pub fn is_shared(&self) -> bool {
        self.shared.is_some()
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

    /// Faces below this |(b−a)×(c−a)| count as degenerate (the normals kernels' `min_cross`).
    pub fn min_cross(&self) -> f64 {
        self.min_cross
    }

    /// Vertices the ring layout could not put in fan order (0 for csr).
    pub fn irregular(&self) -> usize {
        self.topo.ring_list().map_or(0, |l| l.count)
    }

    /// Buffer `k` of the ping-pong pair (1 is only current on a chain with a pong buffer).
    fn buffer(&self, k: usize) -> &DeviceBuffer<Real4> {
        match (k, &self.pong) {
            (1, Some(p)) => p,
            _ => &self.positions,
        }
    }

    /// The buffer that holds the current positions.
    pub fn current_positions(&self) -> &DeviceBuffer<Real4> {
        self.buffer(self.current)
    }

    /// (current, other): the ping-pong pair; a client's Jacobi step reads the first and
    /// writes the second, then calls [`Chain::advance`]. `None` on a chain without a pong
    /// buffer ([`Chain::on_shared_for_client`]).
    pub fn positions_buffers(&self) -> Option<(&DeviceBuffer<Real4>, &DeviceBuffer<Real4>)> {
        self.pong.as_ref()?;
        Some((self.buffer(self.current), self.buffer(1 - self.current)))
    }

    /// The other buffer of the pair now holds the latest positions (nothing changes on a
    /// chain without a pong buffer).
    pub fn advance(&mut self) {
        if self.pong.is_some() {
            self.current = 1 - self.current;
        }
    }

    pub fn normals_buffer(&self) -> &DeviceBuffer<Real4> {
        &self.normals
    }

    /// The connectivity it holds on the device.
    pub fn topology(&self) -> &DeviceTopology {
        &self.topo
    }

    /// Uploads what is not yet on the device of the plain 1-ring CSR, the vertex→face CSR
    /// and the faces of `full` / `triangles` (the mesh in the chain's vertex order: a chain
    /// that reorders on its own refuses), and returns them.
    pub fn upload_topology(
        &mut self,
        full: &Topology,
        triangles: &[[u32; 3]],
    ) -> Result<&DeviceTopology, ComputeError> {
        if self.config.strategy.order != Order::None {
            return Err(ComputeError::NotAvailable {
                call: "upload_topology",
                why: "the chain keeps its own vertex order; make it in the buffers' order",
            });
        }
        if full.vertex_count() != self.n || triangles.len() != self.nf {
            return Err(ComputeError::NotAvailable {
                call: "upload_topology",
                why: "the topology is not of this chain's mesh",
            });
        }
        let cl = self.cl.clone();
        let mut added: Vec<(&'static str, u64)> = Vec::new();
        self.topo.upload_csr(
            &cl,
            &mut |name, m| added.push((name, mem_size(m))),
            full,
            triangles,
        )?;
        self.buffers.extend(added);
        Ok(&self.topo)
    }

    /// Every buffer it allocated with its size as the driver reports it (CL_MEM_SIZE); on
    /// shared buffers, the GL ones are not among them.
    pub fn buffers(&self) -> &[(&'static str, u64)] {
        &self.buffers
    }

    /// Device bytes it allocated.
    pub fn device_bytes(&self) -> u64 {
        self.buffers.iter().map(|b| b.1).sum()
    }

    /// Device bytes beyond the render attributes (the current positions and the normals,
    /// which an interop backend shares with GL), per vertex.
    pub fn state_bytes_per_vertex(&self) -> f64 {
        let render = self
            .buffers
            .iter()
            .filter(|b| b.0 == "positions" || b.0 == "normals")
            .map(|b| b.1)
            .sum::<u64>();
        (self.device_bytes() - render) as f64 / self.n.max(1) as f64
    }

    /// Makes the next launch wait on `event` (an interop acquire).
    pub fn wait_for(&mut self, event: &Event) {
        self.profile.wait_for(event);
    }

    /// The event of the last command, for the interop layer's release to wait on.
    pub fn last_event(&self) -> Option<&Event> {
        self.profile.last_event()
    }

    /// Kernel times of the finished commands.
    pub fn timings(&self) -> &Timings {
        &self.profile.timings
    }

    pub fn clear_timings(&mut self) {
        self.profile.timings.clear();
    }
}
