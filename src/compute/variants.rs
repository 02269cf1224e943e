//! Layout variants of the smoothing + normals chain, each selectable, for the benchmarks and
//! the speed-vs-accuracy chart (issue 7). Same arithmetic as [`super::Smoother`] — the same
//! Laplacian, the same face-normal weights and degeneracy rules — with different data layouts:
//!
//! * [`NormalsLayout::TwoPass`]: the baseline (`normals.cl`): a face-normal pass writes a
//!   `real4` per face, a vertex pass gathers them over the vertex→face CSR.
//! * [`NormalsLayout::Fan`]: one pass per vertex, each incident face's cross product computed
//!   on the fly from positions, faces given as a per-vertex CSR of the two other corners.
//! * [`NormalsLayout::Ring`]: one pass per vertex over the Laplacian's 1-ring stored in fan
//!   order, so the normals read only positions and the CSR the Laplacian already reads;
//!   non-manifold vertices fall back to a small fan list (a second, short launch).
//!
//! Orthogonal to the layout: a vertex order ([`Order`]: none, reverse Cuthill–McKee, Morton)
//! applied before upload and undone on read-back, and the work-group size.
//!
//! Built from `kernels/common.cl` + `laplacian.cl` + `normals.cl` + `variants.cl` into a
//! program of its own; [`super::Smoother`] is untouched.

use std::ffi::CString;
use std::time::Instant;

use ocl::core::{
    self, ArgVal, CommandQueue, Event, Kernel, Mem, MemInfo, MemInfoResult, ProfilingInfo, Program,
};
use rayon::prelude::*;
use serde::Serialize;

use super::smoother::{
    check_shared, ms_since, read_real4, upload_real4, upload_u32, ClContext, SetupTimes, Shared,
    SharedBuffers, KERNEL_SOURCES,
};
use super::{ComputeError, Precision};
use crate::mesh::reorder::{self, Order, Permutation};
use crate::mesh::{bounds, norm, reference, sub, Topology};
use crate::params::{Method, NormalWeighting, Weights};

/// How vertex normals are computed (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum NormalsLayout {
    /// Face normals to a buffer, then a vertex gather (the baseline).
    #[default]
    TwoPass,
    /// One fused pass over a per-vertex face-corner CSR.
    Fan,
    /// One fused pass over the Laplacian's 1-ring in fan order.
    Ring,
}

/// One point of the variant space.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Variant {
    pub precision: Precision,
    pub weights: Weights,
    pub normals: NormalWeighting,
    pub layout: NormalsLayout,
    pub order: Order,
    pub work_group: usize,
}

impl Default for Variant {
    fn default() -> Self {
        Variant {
            precision: Precision::F32,
            weights: Weights::Uniform,
            normals: NormalWeighting::Area,
            layout: NormalsLayout::TwoPass,
            order: Order::None,
            work_group: 64,
        }
    }
}

impl Variant {
    /// A short label: "f32 uniform area two-pass none wg64".
    pub fn label(&self) -> String {
        format!(
            "{} {} {} {} {} wg{}",
            enum_name(&self.precision),
            enum_name(&self.weights),
            enum_name(&self.normals),
            enum_name(&self.layout),
            enum_name(&self.order),
            self.work_group
        )
    }
}

fn enum_name<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// Bytes each kernel must move at the least (every array it reads or writes, once).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct VariantBytes {
    /// One Laplacian sub-step.
    pub laplacian: u64,
    /// One normals recomputation (all its launches).
    pub normals: u64,
}

/// The byte floor of a layout for `n` vertices, `nf` faces, `nnz` 1-ring entries, `nvf`
/// vertex→face entries; for `Ring`, `irregular` vertices with `irregular_faces` fan entries
/// take the fallback list.
#[allow(clippy::too_many_arguments)]
pub fn variant_bytes(
    precision: Precision,
    layout: NormalsLayout,
    n: u64,
    nf: u64,
    nnz: u64,
    nvf: u64,
    irregular: u64,
    irregular_faces: u64,
) -> VariantBytes {
    let r4 = precision.real4_bytes() as u64;
    let csr = 4 * (n + 1) + 4 * nnz;
    let laplacian = 2 * r4 * n + csr;
    let normals = match layout {
        // face pass: positions, 3 indices, a normal per face; vertex pass: vf CSR, face
        // normals, a normal per vertex (the baseline's model, bench::kernel_bytes).
        NormalsLayout::TwoPass => {
            (r4 * n + 12 * nf + r4 * nf) + (4 * (n + 1) + 4 * nvf + r4 * nf + r4 * n)
        }
        NormalsLayout::Fan => 4 * (n + 1) + 8 * nvf + 2 * r4 * n,
        NormalsLayout::Ring => {
            let list = if irregular > 0 {
                4 * irregular + 4 * (irregular + 1) + 8 * irregular_faces + 2 * r4 * irregular
            } else {
                0
            };
            csr + 2 * r4 * n + list
        }
    };
    VariantBytes { laplacian, normals }
}

/// The ring layout of a mesh: the 1-ring of each vertex in fan order where the vertex is
/// manifold, with its kind in the top two bits of its row start.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RingLayout {
    /// `n + 1` row starts; bits 30–31 of entry `i` are vertex `i`'s kind (0 closed, 1 open,
    /// 2 irregular); entry `n` has kind 0.
    pub offsets: Vec<u32>,
    pub ring: Vec<u32>,
    /// Irregular vertices, their fan rows and fan entries (b, c) for faces (i, b, c).
    pub list: Vec<u32>,
    pub list_offsets: Vec<u32>,
    pub list_fan: Vec<[u32; 2]>,
}

pub const RING_KIND_SHIFT: u32 = 30;
pub const RING_OFFSET_MASK: u32 = (1 << RING_KIND_SHIFT) - 1;
pub const KIND_CLOSED: u32 = 0;
pub const KIND_OPEN: u32 = 1;
pub const KIND_IRREGULAR: u32 = 2;

/// For each vertex and each face around it (in vertex→face CSR order), the two other corners
/// in the face's winding: face (i, b, c) gives (b, c). A face that names `i` twice uses its
/// first corner `i`.
pub fn fan_pairs(topology: &Topology, triangles: &[[u32; 3]]) -> Vec<[u32; 2]> {
    let n = topology.vertex_count();
    let mut out = Vec::with_capacity(topology.faces.len());
    for i in 0..n {
        for &f in topology.faces_of(i) {
            out.push(other_corners(triangles[f as usize], i as u32));
        }
    }
    out
}

fn other_corners(t: [u32; 3], i: u32) -> [u32; 2] {
    let k = t.iter().position(|&x| x == i).unwrap_or(0);
    [t[(k + 1) % 3], t[(k + 2) % 3]]
}

impl RingLayout {
    /// Orders each vertex's 1-ring into its fan where it is one consistently wound fan
    /// (closed, or open at a boundary); other vertices keep the plain ring and go to the list.
    ///
    /// Chunks of vertices run on all cores, each into its own pieces, joined in vertex order:
    /// the layout does not depend on the schedule.
    pub fn build(topology: &Topology, triangles: &[[u32; 3]]) -> RingLayout {
        let n = topology.vertex_count();
        assert!(
            topology.neighbours.len() < RING_OFFSET_MASK as usize,
            "too many 1-ring entries for the ring layout"
        );
        /// One chunk's share: ring offsets relative to the chunk, its ring, its list.
        #[derive(Default)]
        struct Piece {
            offsets: Vec<u32>,
            ring: Vec<u32>,
            list: Vec<u32>,
            list_lengths: Vec<u32>,
            list_fan: Vec<[u32; 2]>,
        }
        const CHUNK: usize = 1 << 12;
        let pieces: Vec<Piece> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut p = Piece::default();
                let mut scratch = FanScratch::default();
                let mut pairs: Vec<[u32; 2]> = Vec::new();
                for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    pairs.clear();
                    pairs.extend(
                        topology
                            .faces_of(i)
                            .iter()
                            .map(|&f| other_corners(triangles[f as usize], i as u32)),
                    );
                    let start = p.ring.len() as u32;
                    let ring = topology.neighbours_of(i);
                    let kind = match fan_chain(i as u32, &pairs, ring.len(), &mut scratch) {
                        Some(kind) => {
                            p.ring.extend_from_slice(&scratch.chain);
                            kind
                        }
                        None => {
                            p.ring.extend_from_slice(ring);
                            p.list.push(i as u32);
                            p.list_fan.extend_from_slice(&pairs);
                            p.list_lengths.push(pairs.len() as u32);
                            KIND_IRREGULAR
                        }
                    };
                    p.offsets.push(start | kind << RING_KIND_SHIFT);
                }
                p
            })
            .collect();
        let mut out = RingLayout {
            offsets: Vec::with_capacity(n + 1),
            ring: Vec::with_capacity(topology.neighbours.len()),
            list_offsets: vec![0],
            ..Default::default()
        };
        for p in pieces {
            let base = out.ring.len() as u32;
            out.offsets.extend(p.offsets.iter().map(|&o| {
                let (kind, off) = (o >> RING_KIND_SHIFT, o & RING_OFFSET_MASK);
                (base + off) | kind << RING_KIND_SHIFT
            }));
            out.ring.extend_from_slice(&p.ring);
            out.list.extend_from_slice(&p.list);
            for len in p.list_lengths {
                let last = *out.list_offsets.last().expect("starts with 0");
                out.list_offsets.push(last + len);
            }
            out.list_fan.extend_from_slice(&p.list_fan);
        }
        out.offsets.push(out.ring.len() as u32);
        out
    }

    pub fn irregular(&self) -> usize {
        self.list.len()
    }
}

/// Reused buffers of [`fan_chain`] (one set per worker, not one per vertex).
#[derive(Default)]
struct FanScratch {
    /// The pairs sorted by their first corner: `next(b)` is a binary search.
    by_b: Vec<[u32; 2]>,
    cs: Vec<u32>,
    seen: Vec<u32>,
    /// The result.
    chain: Vec<u32>,
}

/// The fan of vertex `i` as a chain of neighbours (in `scratch.chain`), if its faces form
/// exactly one fan that visits each of its `ring_len` neighbours once: `Some(KIND_CLOSED)`
/// with `d` vertices for `d` faces around, `Some(KIND_OPEN)` with `d + 1` for a boundary fan.
/// O(d log d) for `d` faces around (sorts and binary searches), so one vertex of valence
/// 10⁶ costs milliseconds, not the O(d²) of a linear search per step.
fn fan_chain(i: u32, pairs: &[[u32; 2]], ring_len: usize, scratch: &mut FanScratch) -> Option<u32> {
    let FanScratch {
        by_b,
        cs,
        seen,
        chain,
    } = scratch;
    chain.clear();
    let d = pairs.len();
    if d == 0 {
        return (ring_len == 0).then_some(KIND_CLOSED);
    }
    if pairs.iter().any(|&[b, c]| b == i || c == i || b == c) {
        return None;
    }
    // Each b and each c at most once (one consistently wound fan).
    by_b.clear();
    by_b.extend_from_slice(pairs);
    by_b.sort_unstable_by_key(|p| p[0]);
    cs.clear();
    cs.extend(pairs.iter().map(|p| p[1]));
    cs.sort_unstable();
    if by_b.windows(2).any(|w| w[0][0] == w[1][0]) || cs.windows(2).any(|w| w[0] == w[1]) {
        return None;
    }
    let mut starts = by_b
        .iter()
        .map(|p| p[0])
        .filter(|b| cs.binary_search(b).is_err());
    let (kind, first) = match (starts.next(), starts.next()) {
        (None, _) => (KIND_CLOSED, pairs[0][0]),
        (Some(s), None) => (KIND_OPEN, s),
        _ => return None,
    };
    let next = |b: u32| {
        by_b.binary_search_by_key(&b, |p| p[0])
            .ok()
            .map(|k| by_b[k][1])
    };
    chain.push(first);
    let mut v = first;
    for _ in 0..d {
        v = next(v)?;
        chain.push(v);
    }
    if kind == KIND_CLOSED {
        // Back at the start after d faces; the chain lists each vertex once.
        if chain.pop() != Some(first) {
            return None;
        }
    }
    seen.clear();
    seen.extend_from_slice(chain);
    seen.sort_unstable();
    if seen.windows(2).any(|w| w[0] == w[1]) || seen.len() != ring_len {
        return None;
    }
    Some(kind)
}

/// The compiled variant kernels for one precision.
struct VariantKernels {
    _program: Program,
    laplacian_uniform: Kernel,
    laplacian_distance: Kernel,
    laplacian_uniform_ring: Kernel,
    laplacian_distance_ring: Kernel,
    face_normals: Kernel,
    vertex_normals: Kernel,
    vertex_normals_fan: Kernel,
    vertex_normals_ring: Kernel,
    vertex_normals_list: Kernel,
    gather_seams: Kernel,
}

/// The variants program's source for `precision`.
pub fn variant_source(precision: Precision) -> String {
    let mut src = String::new();
    if precision == Precision::F64 {
        src.push_str("#define PBRCL_FP64 1\n");
    }
    for (name, text) in KERNEL_SOURCES {
        src.push_str(&format!("// ---- {name}\n{text}\n"));
    }
    src.push_str("// ---- kernels/variants.cl\n");
    src.push_str(include_str!("../../kernels/variants.cl"));
    src
}

impl VariantKernels {
    fn build(ctx: &ClContext, precision: Precision) -> Result<VariantKernels, ComputeError> {
        if precision == Precision::F64 && !ctx.device.fp64 {
            return Err(ComputeError::NoFp64(ctx.device.name.clone()));
        }
        let device = ctx.device.device_id;
        let program = core::create_program_with_source(
            &ctx.context,
            &[CString::new(variant_source(precision)).expect("kernel source has no NUL")],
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
        let k = |name: &str| core::create_kernel(&program, name);
        Ok(VariantKernels {
            laplacian_uniform: k("laplacian_uniform")?,
            laplacian_distance: k("laplacian_distance")?,
            laplacian_uniform_ring: k("laplacian_uniform_ring")?,
            laplacian_distance_ring: k("laplacian_distance_ring")?,
            face_normals: k("face_normals")?,
            vertex_normals: k("vertex_normals")?,
            vertex_normals_fan: k("vertex_normals_fan")?,
            vertex_normals_ring: k("vertex_normals_ring")?,
            vertex_normals_list: k("vertex_normals_list")?,
            gather_seams: k("gather_seams")?,
            _program: program,
        })
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stage {
    Laplacian,
    /// A launch of normals recomputation number `.0`.
    Normals(u64),
    /// On shared (GL) buffers: the copy back after an odd number of sub-steps and the
    /// UV-seam gather.
    Publish,
}

/// The per-layout buffers of the normals.
enum NormalsState {
    TwoPass {
        triangles: Mem,
        face_offsets: Mem,
        faces: Mem,
        face_normals: Mem,
    },
    Fan {
        face_offsets: Mem,
        fan: Mem,
    },
    Ring {
        /// (irregular vertices, their rows, their fan entries, count); None when all are regular.
        list: Option<(Mem, Mem, Mem, usize)>,
    },
}

/// A mesh on the device in one variant's layout.
pub struct VariantSmoother {
    pub variant: Variant,
    kernels: VariantKernels,
    queue: CommandQueue,
    n: usize,
    nf: usize,
    centre: [f64; 3],
    perm: Permutation,
    positions: [Mem; 2],
    current: usize,
    offsets: Mem,
    neighbours: Mem,
    state: NormalsState,
    normals: Mem,
    /// (buffer, bytes as CL_MEM_SIZE reports it).
    buffers: Vec<(&'static str, u64)>,
    pub bytes: VariantBytes,
    /// Vertices the ring layout could not put in fan order (0 for other layouts).
    pub irregular: usize,
    min_cross: f64,
    last_event: Option<Event>,
    pending: Vec<(Stage, Event)>,
    normals_calls: u64,
    /// Per Laplacian sub-step, ms from CL events.
    pub laplacian_ms: Vec<f64>,
    /// Per normals recomputation (all its launches), ms from CL events.
    pub normals_ms: Vec<f64>,
    /// Per publish (copy back + seam gather on shared buffers), ms from CL events.
    pub publish_ms: Vec<f64>,
    shared: Option<Shared>,
    /// Host wall time of building it (program, layout, upload).
    pub setup: SetupTimes,
}

fn mem_size(m: &Mem) -> u64 {
    match core::get_mem_object_info(m, MemInfo::Size) {
        Ok(MemInfoResult::Size(s)) => s as u64,
        _ => 0,
    }
}

fn upload_pairs(ctx: &ClContext, pairs: &[[u32; 2]]) -> Result<Mem, ComputeError> {
    let flat: Vec<u32> = pairs.iter().flatten().copied().collect();
    if flat.is_empty() {
        return upload_u32(&ctx.context, &[0, 0]);
    }
    upload_u32(&ctx.context, &flat)
}

impl VariantSmoother {
    /// Uploads a mesh (positions in the file frame, stored relative to `centre`) in
    /// `variant`'s layout and vertex order.
    pub fn new(
        ctx: &ClContext,
        positions: &[[f64; 3]],
        centre: [f64; 3],
        triangles: &[[u32; 3]],
        variant: Variant,
    ) -> Result<VariantSmoother, ComputeError> {
        let t0 = Instant::now();
        let topology = Topology::build(positions.len(), triangles);
        let topology_ms = ms_since(t0);
        let mut s = Self::with_topology(ctx, positions, centre, triangles, &topology, variant)?;
        s.setup.layout_ms += topology_ms;
        Ok(s)
    }

    /// As [`VariantSmoother::new`], with the mesh's topology (in the given order) already
    /// built: the caller that also needs it (the stability check, csr) builds it once. A
    /// reordered variant permutes it instead of building it again.
    pub fn with_topology(
        ctx: &ClContext,
        positions: &[[f64; 3]],
        centre: [f64; 3],
        triangles: &[[u32; 3]],
        topology: &Topology,
        variant: Variant,
    ) -> Result<VariantSmoother, ComputeError> {
        let (n, nf) = (positions.len(), triangles.len());
        let mut setup = SetupTimes::default();
        let t = Instant::now();
        let kernels = VariantKernels::build(ctx, variant.precision)?;
        setup.program_build_ms = ms_since(t);
        let t = Instant::now();
        let reordered;
        let (perm, pos, tris, topo) = if variant.order == Order::None {
            (
                Permutation::identity(n),
                std::borrow::Cow::Borrowed(positions),
                std::borrow::Cow::Borrowed(triangles),
                topology,
            )
        } else {
            let perm = reorder::permutation(variant.order, positions, topology);
            let face_new_to_old = perm.triangle_order(triangles);
            let mut face_old_to_new = vec![0u32; nf];
            for (k, &f) in face_new_to_old.iter().enumerate() {
                face_old_to_new[f as usize] = k as u32;
            }
            let tris: Vec<[u32; 3]> = face_new_to_old
                .iter()
                .map(|&f| triangles[f as usize].map(|v| perm.old_to_new[v as usize]))
                .collect();
            reordered = topology.permuted(&perm.new_to_old, &perm.old_to_new, &face_old_to_new);
            let pos = perm.apply(positions);
            (
                perm,
                std::borrow::Cow::Owned(pos),
                std::borrow::Cow::Owned(tris),
                &reordered,
            )
        };
        // The device's single-allocation limit, as `Smoother` checks it (this check used to
        // happen, by accident, in the k_max power iteration that ran first).
        let (_, largest) = super::smoother::device_bytes(variant.precision, n, nf, topo);
        if ctx.device.max_alloc_bytes > 0 && largest > ctx.device.max_alloc_bytes {
            return Err(ComputeError::TooLarge {
                device: ctx.device.label(),
                what: "largest single buffer vs CL_DEVICE_MAX_MEM_ALLOC_SIZE".into(),
                needed: largest,
                available: ctx.device.max_alloc_bytes,
            });
        }
        let ring = (variant.layout == NormalsLayout::Ring).then(|| RingLayout::build(topo, &tris));
        setup.layout_ms = ms_since(t);
        let t = Instant::now();
        let mut buffers: Vec<(&'static str, u64)> = Vec::new();
        let mut keep = |name: &'static str, m: Mem| -> Mem {
            buffers.push((name, mem_size(&m)));
            m
        };
        let p = variant.precision;
        let pa = keep("positions", upload_real4(&ctx.context, p, &pos, centre)?);
        let pb = keep(
            "positions (ping-pong)",
            upload_real4(&ctx.context, p, &pos, centre)?,
        );
        let normals = keep(
            "normals",
            upload_real4(&ctx.context, p, &vec![[0.0, 0.0, 1.0]; n], [0.0; 3])?,
        );
        let mut irregular = 0usize;
        let mut irregular_faces = 0usize;
        let (offsets, neighbours, state) = match variant.layout {
            NormalsLayout::TwoPass | NormalsLayout::Fan => {
                let off = keep(
                    "1-ring offsets",
                    upload_u32(&ctx.context, &topo.neighbour_offsets)?,
                );
                let nb = keep("1-ring", upload_u32(&ctx.context, &topo.neighbours)?);
                let fo = keep(
                    "vertex→face offsets",
                    upload_u32(&ctx.context, &topo.face_offsets)?,
                );
                let state = if variant.layout == NormalsLayout::TwoPass {
                    let flat: Vec<u32> = tris.iter().flatten().copied().collect();
                    NormalsState::TwoPass {
                        triangles: keep("triangles", upload_u32(&ctx.context, &flat)?),
                        face_offsets: fo,
                        faces: keep("vertex→face", upload_u32(&ctx.context, &topo.faces)?),
                        face_normals: keep(
                            "face normals",
                            upload_real4(&ctx.context, p, &vec![[0.0; 3]; nf], [0.0; 3])?,
                        ),
                    }
                } else {
                    NormalsState::Fan {
                        face_offsets: fo,
                        fan: keep("fan corners", upload_pairs(ctx, &fan_pairs(topo, &tris))?),
                    }
                };
                (off, nb, state)
            }
            NormalsLayout::Ring => {
                let r = ring.expect("built above for the ring layout");
                irregular = r.irregular();
                irregular_faces = r.list_fan.len();
                let off = keep("ring offsets", upload_u32(&ctx.context, &r.offsets)?);
                let nb = keep("ring", upload_u32(&ctx.context, &r.ring)?);
                let list = if irregular > 0 {
                    Some((
                        keep("irregular list", upload_u32(&ctx.context, &r.list)?),
                        keep(
                            "irregular offsets",
                            upload_u32(&ctx.context, &r.list_offsets)?,
                        ),
                        keep("irregular fans", upload_pairs(ctx, &r.list_fan)?),
                        irregular,
                    ))
                } else {
                    None
                };
                (off, nb, NormalsState::Ring { list })
            }
        };
        let bytes = variant_bytes(
            p,
            variant.layout,
            n as u64,
            nf as u64,
            topo.neighbours.len() as u64,
            topo.faces.len() as u64,
            irregular as u64,
            irregular_faces as u64,
        );
        let (lo, hi) = bounds(positions);
        Ok(VariantSmoother {
            variant,
            kernels,
            queue: ctx.queue.clone(),
            n,
            nf,
            centre,
            perm,
            positions: [pa, pb],
            current: 0,
            offsets,
            neighbours,
            state,
            normals,
            buffers,
            bytes,
            irregular,
            min_cross: reference::min_cross(norm(sub(hi, lo))),
            last_event: None,
            pending: Vec::new(),
            normals_calls: 0,
            laplacian_ms: Vec::new(),
            normals_ms: Vec::new(),
            publish_ms: Vec::new(),
            shared: None,
            setup: SetupTimes {
                upload_ms: ms_since(t),
                ..setup
            },
        })
    }

    /// A float32 smoother whose current positions (ping buffer) and normals *are* an interop
    /// backend's buffers (`shared`: render vertices, welded first and in order), as
    /// [`crate::compute::Smoother::on_shared`]. The state must be in the buffers' order, so
    /// `variant.order` must be [`Order::None`]: a caller that wants the ring's RCM order
    /// renumbers the render vertices first ([`crate::render::GpuMesh::renumber_welded`]),
    /// and the kernels then run on exactly the state a plain smoother of the RCM variant
    /// holds. The pong buffer and the ring are its own. The shared buffers are not written
    /// here: call [`VariantSmoother::reset`] inside the backend's acquire/release first.
    pub fn on_shared(
        ctx: &ClContext,
        positions: &[[f64; 3]],
        centre: [f64; 3],
        triangles: &[[u32; 3]],
        variant: Variant,
        shared: SharedBuffers,
    ) -> Result<VariantSmoother, ComputeError> {
        let topology = Topology::build(positions.len(), triangles);
        Self::on_shared_with_topology(
            ctx, positions, centre, triangles, &topology, variant, shared,
        )
    }

    /// As [`VariantSmoother::on_shared`], with the topology of `triangles` already built.
    pub fn on_shared_with_topology(
        ctx: &ClContext,
        positions: &[[f64; 3]],
        centre: [f64; 3],
        triangles: &[[u32; 3]],
        topology: &Topology,
        variant: Variant,
        shared: SharedBuffers,
    ) -> Result<VariantSmoother, ComputeError> {
        if variant.precision != Precision::F32 {
            return Err(ComputeError::Unsupported(
                "the GL vertex buffers hold float32: interop smoothing needs --precision f32 \
                 (float64 runs only on plain CL buffers, `pbrcl smooth`)"
                    .into(),
            ));
        }
        if variant.order != Order::None {
            return Err(ComputeError::Unsupported(format!(
                "a smoother on shared buffers works in their vertex order, not {:?}: renumber \
                 the render vertices first (GpuMesh::renumber_welded) and pass Order::None",
                variant.order
            )));
        }
        check_shared(positions.len(), &shared)?;
        let mut s = Self::with_topology(ctx, positions, centre, triangles, topology, variant)?;
        // The GL buffers replace the smoother's own positions and normals (freed here).
        s.positions[0] = shared.positions.clone();
        s.normals = shared.normals.clone();
        s.buffers.retain(|b| b.0 != "positions" && b.0 != "normals");
        let out = Shared::new(ctx, positions, centre, shared.position_of)?;
        s.buffers
            .push(("seam sources", mem_size(&out.seam_sources)));
        s.shared = Some(out);
        Ok(s)
    }

    /// Whether this smoother publishes into an interop backend's buffers.
    pub fn is_shared(&self) -> bool {
        self.shared.is_some()
    }

    /// Makes the next launch wait on `event` (an interop acquire).
    pub fn wait_for(&mut self, event: &Event) {
        self.last_event = Some(event.clone());
    }

    /// Restores the original positions (and the initial normals), recomputes normals from them
    /// and publishes: the state a fresh smoother has after one `recompute_normals`. Shared
    /// smoothers only; inside acquire/release.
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

    /// Leaves the latest positions in the shared buffer (a device copy after an odd number of
    /// sub-steps) and copies each UV-seam vertex's position and normal from its welded
    /// position. Call after `recompute_normals`; a no-op on a plain smoother.
    pub fn publish(&mut self) -> Result<(), ComputeError> {
        let Some(shared) = &self.shared else {
            return Ok(());
        };
        let k = self.kernels.gather_seams.clone();
        let seams = shared.set_seam_args(&k, &self.positions[0], &self.normals, self.n)?;
        if self.current == 1 {
            let event = Shared::copy_back(
                &self.queue,
                &self.positions[1],
                &self.positions[0],
                self.n,
                self.last_event.as_ref(),
            )?;
            self.pending.push((Stage::Publish, event.clone()));
            self.last_event = Some(event);
            self.current = 0;
        }
        if seams == 0 {
            return Ok(());
        }
        self.launch(Stage::Publish, &k, seams)
    }

    pub fn vertex_count(&self) -> usize {
        self.n
    }
    pub fn face_count(&self) -> usize {
        self.nf
    }

    /// Every device buffer with its size as the driver reports it (CL_MEM_SIZE).
    pub fn buffers(&self) -> &[(&'static str, u64)] {
        &self.buffers
    }

    /// Device bytes held, as the driver reports them.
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

    fn launch(&mut self, stage: Stage, kernel: &Kernel, items: usize) -> Result<(), ComputeError> {
        let wg = self.variant.work_group.max(1);
        let global = [items.div_ceil(wg).max(1) * wg, 1, 1];
        let mut event = Event::null();
        unsafe {
            core::enqueue_kernel(
                &self.queue,
                kernel,
                1,
                None,
                &global,
                Some([wg, 1, 1]),
                self.last_event.as_ref(),
                Some(&mut event),
            )?;
        }
        self.pending.push((stage, event.clone()));
        self.last_event = Some(event);
        if self.pending.len() >= 1024 {
            self.finish()?;
        }
        Ok(())
    }

    /// One Laplacian sub-step with scale `s` (ping-pong).
    pub fn laplacian_step(&mut self, s: f64) -> Result<(), ComputeError> {
        let (src, dst) = (self.current, 1 - self.current);
        let ring = self.variant.layout == NormalsLayout::Ring;
        let k = match (self.variant.weights, ring) {
            (Weights::Uniform, false) => self.kernels.laplacian_uniform.clone(),
            (Weights::Distance, false) => self.kernels.laplacian_distance.clone(),
            (Weights::Uniform, true) => self.kernels.laplacian_uniform_ring.clone(),
            (Weights::Distance, true) => self.kernels.laplacian_distance_ring.clone(),
        };
        core::set_kernel_arg(&k, 0, ArgVal::mem(&self.positions[src]))?;
        core::set_kernel_arg(&k, 1, ArgVal::mem(&self.positions[dst]))?;
        core::set_kernel_arg(&k, 2, ArgVal::mem(&self.offsets))?;
        core::set_kernel_arg(&k, 3, ArgVal::mem(&self.neighbours))?;
        set_real(&k, 4, self.variant.precision, s)?;
        core::set_kernel_arg(&k, 5, ArgVal::scalar(&(self.n as u32)))?;
        self.launch(Stage::Laplacian, &k, self.n)?;
        self.current = dst;
        Ok(())
    }

    /// `iterations` iterations of `method`.
    pub fn iterate(&mut self, method: Method, iterations: usize) -> Result<(), ComputeError> {
        let steps = method.sub_steps();
        for _ in 0..iterations {
            for &s in &steps {
                self.laplacian_step(s)?;
            }
        }
        Ok(())
    }

    /// Vertex normals from the current positions, in the variant's layout.
    pub fn recompute_normals(&mut self) -> Result<(), ComputeError> {
        let call = self.normals_calls;
        self.normals_calls += 1;
        let stage = Stage::Normals(call);
        let mode: u32 = match self.variant.normals {
            NormalWeighting::Area => 0,
            NormalWeighting::Uniform => 1,
            NormalWeighting::Angle => 2,
        };
        let (p, n, nf) = (self.variant.precision, self.n as u32, self.nf as u32);
        let pos = self.positions[self.current].clone();
        let ks = &self.kernels;
        let mut launches: Vec<(Kernel, usize)> = Vec::new();
        match &self.state {
            NormalsState::TwoPass {
                triangles,
                face_offsets,
                faces,
                face_normals,
            } => {
                let k = ks.face_normals.clone();
                core::set_kernel_arg(&k, 0, ArgVal::mem(&pos))?;
                core::set_kernel_arg(&k, 1, ArgVal::mem(triangles))?;
                core::set_kernel_arg(&k, 2, ArgVal::mem(face_normals))?;
                core::set_kernel_arg(&k, 3, ArgVal::scalar(&nf))?;
                if nf > 0 {
                    launches.push((k, self.nf));
                }
                let k = ks.vertex_normals.clone();
                core::set_kernel_arg(&k, 0, ArgVal::mem(face_normals))?;
                core::set_kernel_arg(&k, 1, ArgVal::mem(face_offsets))?;
                core::set_kernel_arg(&k, 2, ArgVal::mem(faces))?;
                core::set_kernel_arg(&k, 3, ArgVal::mem(&pos))?;
                core::set_kernel_arg(&k, 4, ArgVal::mem(triangles))?;
                core::set_kernel_arg(&k, 5, ArgVal::mem(&self.normals))?;
                core::set_kernel_arg(&k, 6, ArgVal::scalar(&n))?;
                core::set_kernel_arg(&k, 7, ArgVal::scalar(&mode))?;
                set_real(&k, 8, p, self.min_cross)?;
                launches.push((k, self.n));
            }
            NormalsState::Fan { face_offsets, fan } => {
                let k = ks.vertex_normals_fan.clone();
                core::set_kernel_arg(&k, 0, ArgVal::mem(&pos))?;
                core::set_kernel_arg(&k, 1, ArgVal::mem(face_offsets))?;
                core::set_kernel_arg(&k, 2, ArgVal::mem(fan))?;
                core::set_kernel_arg(&k, 3, ArgVal::mem(&self.normals))?;
                core::set_kernel_arg(&k, 4, ArgVal::scalar(&n))?;
                core::set_kernel_arg(&k, 5, ArgVal::scalar(&mode))?;
                set_real(&k, 6, p, self.min_cross)?;
                launches.push((k, self.n));
            }
            NormalsState::Ring { list } => {
                let k = ks.vertex_normals_ring.clone();
                core::set_kernel_arg(&k, 0, ArgVal::mem(&pos))?;
                core::set_kernel_arg(&k, 1, ArgVal::mem(&self.offsets))?;
                core::set_kernel_arg(&k, 2, ArgVal::mem(&self.neighbours))?;
                core::set_kernel_arg(&k, 3, ArgVal::mem(&self.normals))?;
                core::set_kernel_arg(&k, 4, ArgVal::scalar(&n))?;
                core::set_kernel_arg(&k, 5, ArgVal::scalar(&mode))?;
                set_real(&k, 6, p, self.min_cross)?;
                launches.push((k, self.n));
                if let Some((l, lo, lf, count)) = list {
                    let k = ks.vertex_normals_list.clone();
                    core::set_kernel_arg(&k, 0, ArgVal::mem(&pos))?;
                    core::set_kernel_arg(&k, 1, ArgVal::mem(l))?;
                    core::set_kernel_arg(&k, 2, ArgVal::mem(lo))?;
                    core::set_kernel_arg(&k, 3, ArgVal::mem(lf))?;
                    core::set_kernel_arg(&k, 4, ArgVal::mem(&self.normals))?;
                    core::set_kernel_arg(&k, 5, ArgVal::scalar(&(*count as u32)))?;
                    core::set_kernel_arg(&k, 6, ArgVal::scalar(&mode))?;
                    set_real(&k, 7, p, self.min_cross)?;
                    launches.push((k, *count));
                }
            }
        }
        for (k, items) in launches {
            self.launch(stage, &k, items)?;
        }
        Ok(())
    }

    /// The event of the last launch.
    pub fn last_event(&self) -> Option<&Event> {
        self.last_event.as_ref()
    }

    /// Waits for the queue and moves the finished launches' durations into the timings.
    pub fn finish(&mut self) -> Result<(), ComputeError> {
        core::finish(&self.queue)?;
        let mut group: Option<(u64, f64)> = None;
        for (stage, ev) in self.pending.drain(..) {
            let t0 = core::get_event_profiling_info(&ev, ProfilingInfo::Start)?.time()?;
            let t1 = core::get_event_profiling_info(&ev, ProfilingInfo::End)?.time()?;
            let ms = t1.saturating_sub(t0) as f64 * 1e-6;
            match stage {
                Stage::Laplacian => self.laplacian_ms.push(ms),
                Stage::Publish => self.publish_ms.push(ms),
                Stage::Normals(c) => match &mut group {
                    Some((g, acc)) if *g == c => *acc += ms,
                    _ => {
                        if let Some((_, acc)) = group.take() {
                            self.normals_ms.push(acc);
                        }
                        group = Some((c, ms));
                    }
                },
            }
        }
        if let Some((_, acc)) = group {
            self.normals_ms.push(acc);
        }
        self.last_event = None;
        Ok(())
    }

    pub fn clear_timings(&mut self) {
        self.laplacian_ms.clear();
        self.normals_ms.clear();
        self.publish_ms.clear();
    }

    /// Current positions in the file's vertex order and frame.
    pub fn read_positions(&mut self) -> Result<Vec<[f64; 3]>, ComputeError> {
        self.finish()?;
        let raw = read_real4(
            &self.queue,
            &self.positions[self.current],
            self.variant.precision,
            self.n,
        )?;
        let c = self.centre;
        Ok(self
            .perm
            .undo(&raw)
            .into_iter()
            .map(|p| [p[0] + c[0], p[1] + c[1], p[2] + c[2]])
            .collect())
    }

    /// Current unit normals in the file's vertex order.
    pub fn read_normals(&mut self) -> Result<Vec<[f64; 3]>, ComputeError> {
        self.finish()?;
        let raw = read_real4(&self.queue, &self.normals, self.variant.precision, self.n)?;
        Ok(self.perm.undo(&raw))
    }

    /// Raw float32 words of positions and normals in the file's order (4 per vertex,
    /// relative to the centre), as a renderer's buffers take them.
    pub fn read_raw_f32(&mut self) -> Result<RawF32, ComputeError> {
        self.finish()?;
        let read = |m: &Mem, q: &CommandQueue| -> Result<Vec<[f32; 4]>, ComputeError> {
            let mut v = vec![[0f32; 4]; self.n.max(1)];
            if self.variant.precision == Precision::F32 {
                let flat: &mut [f32] = bytemuck_f32(&mut v);
                unsafe {
                    core::enqueue_read_buffer(
                        q,
                        m,
                        true,
                        0,
                        flat,
                        None::<Event>,
                        None::<&mut Event>,
                    )?;
                }
            } else {
                let d = read_real4(q, m, Precision::F64, self.n)?;
                for (o, p) in v.iter_mut().zip(d) {
                    *o = [p[0] as f32, p[1] as f32, p[2] as f32, 0.0];
                }
            }
            v.truncate(self.n);
            Ok(v)
        };
        let p = read(&self.positions[self.current], &self.queue)?;
        let n = read(&self.normals, &self.queue)?;
        if self.variant.order == Order::None {
            return Ok((p, n));
        }
        Ok((self.perm.undo(&p), self.perm.undo(&n)))
    }
}

/// Positions and normals as float32 `vec4`s.
pub type RawF32 = (Vec<[f32; 4]>, Vec<[f32; 4]>);

/// What [`run`] returns: positions and normals in the file's order and frame, the timings.
#[derive(Clone, Debug)]
pub struct VariantOutput {
    pub positions: Vec<[f64; 3]>,
    pub normals: Vec<[f64; 3]>,
    pub laplacian_ms: Vec<f64>,
    pub normals_ms: Vec<f64>,
    pub irregular: usize,
}

/// Smooths `mesh` with `iterations` of `method` and recomputes normals once, in `variant`.
pub fn run(
    ctx: &ClContext,
    mesh: &crate::mesh::Mesh,
    variant: Variant,
    method: Method,
    iterations: usize,
) -> Result<VariantOutput, ComputeError> {
    let mut s = VariantSmoother::new(
        ctx,
        &mesh.positions,
        mesh.centre(),
        &mesh.triangles,
        variant,
    )?;
    s.iterate(method, iterations)?;
    s.recompute_normals()?;
    s.finish()?;
    Ok(VariantOutput {
        positions: s.read_positions()?,
        normals: s.read_normals()?,
        laplacian_ms: s.laplacian_ms.clone(),
        normals_ms: s.normals_ms.clone(),
        irregular: s.irregular,
    })
}

fn bytemuck_f32(v: &mut [[f32; 4]]) -> &mut [f32] {
    // SAFETY: [f32; 4] is four contiguous f32s with no padding.
    unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr() as *mut f32, v.len() * 4) }
}

fn set_real(k: &Kernel, idx: u32, precision: Precision, v: f64) -> Result<(), ComputeError> {
    match precision {
        Precision::F32 => core::set_kernel_arg(k, idx, ArgVal::scalar(&(v as f32)))?,
        Precision::F64 => core::set_kernel_arg(k, idx, ArgVal::scalar(&v))?,
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::generate;

    #[test]
    fn ring_layout_orders_a_closed_mesh_into_fans() {
        let m = generate::icosphere(3, 1.0);
        let topo = Topology::build(m.positions.len(), &m.triangles);
        let r = RingLayout::build(&topo, &m.triangles);
        assert_eq!(r.irregular(), 0);
        assert_eq!(r.ring.len(), topo.neighbours.len());
        for i in 0..m.positions.len() {
            let b = (r.offsets[i] & RING_OFFSET_MASK) as usize;
            let e = (r.offsets[i + 1] & RING_OFFSET_MASK) as usize;
            assert_eq!(r.offsets[i] >> RING_KIND_SHIFT, KIND_CLOSED);
            let ring = &r.ring[b..e];
            let mut sorted = ring.to_vec();
            sorted.sort_unstable();
            assert_eq!(sorted, topo.neighbours_of(i));
            // Consecutive entries (wrapping) are faces of the mesh with i, wound as in the file.
            for k in 0..ring.len() {
                let (x, y) = (ring[k], ring[(k + 1) % ring.len()]);
                assert!(
                    m.triangles.iter().any(|t| {
                        (0..3)
                            .any(|c| t[c] == i as u32 && t[(c + 1) % 3] == x && t[(c + 2) % 3] == y)
                    }),
                    "vertex {i}: ({x}, {y}) is no face"
                );
            }
        }
    }

    #[test]
    fn ring_layout_marks_boundaries_open_and_non_manifold_irregular() {
        // A fan of 3 faces around vertex 0 (open), plus a second fan sharing vertex 0 only.
        let tris = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 5, 6]];
        let topo = Topology::build(7, &tris);
        let r = RingLayout::build(&topo, &tris);
        assert_eq!(r.offsets[0] >> RING_KIND_SHIFT, KIND_IRREGULAR);
        assert_eq!(r.list, vec![0]);
        assert_eq!(r.list_fan.len(), 4);
        // Vertex 2 sits on the boundary with faces (2,0,1) and (2,3,0): open fan 3,0,1.
        assert_eq!(r.offsets[2] >> RING_KIND_SHIFT, KIND_OPEN);
        let b = (r.offsets[2] & RING_OFFSET_MASK) as usize;
        let e = (r.offsets[3] & RING_OFFSET_MASK) as usize;
        assert_eq!(&r.ring[b..e], &[3, 0, 1]);
        // A degenerate face makes its vertices irregular rather than wrong.
        let tris = [[0, 0, 1], [0, 1, 2]];
        let topo = Topology::build(3, &tris);
        let r = RingLayout::build(&topo, &tris);
        assert!(r.list.contains(&0));
    }

    /// The ring of vertex `i` and its kind.
    fn ring_of(r: &RingLayout, i: usize) -> (u32, &[u32]) {
        let b = (r.offsets[i] & RING_OFFSET_MASK) as usize;
        let e = (r.offsets[i + 1] & RING_OFFSET_MASK) as usize;
        (r.offsets[i] >> RING_KIND_SHIFT, &r.ring[b..e])
    }

    #[test]
    fn a_200k_triangle_fan_vertex_is_ordered_in_fan_order() {
        // Issue 14 item 3: vertex 0 with 200,000 triangles around it (closed fan, a cone
        // without its base), listed in a shuffled face order so the chain must be found. The
        // old linear search per step took 14.7 s here; the time is the benchmark's, this
        // checks the order.
        let d = 200_000u32;
        let mut tris: Vec<[u32; 3]> = (0..d).map(|k| [0, 1 + k, 1 + (k + 1) % d]).collect();
        let mut rng = generate::Rng::new(3);
        for k in (1..tris.len()).rev() {
            tris.swap(k, (rng.next_u64() % (k as u64 + 1)) as usize);
        }
        let topo = Topology::build(d as usize + 1, &tris);
        let r = RingLayout::build(&topo, &tris);
        let (kind, ring) = ring_of(&r, 0);
        assert_eq!(kind, KIND_CLOSED);
        assert_eq!(ring.len(), d as usize);
        // Consecutive in the file's winding: each entry is followed by the next rim vertex.
        for w in 0..ring.len() {
            let (x, y) = (ring[w], ring[(w + 1) % ring.len()]);
            assert_eq!(y, 1 + x % d, "after {x} comes {y}");
        }
        // Rim vertices see 0 and two rim neighbours: an open fan each (the rim is a boundary).
        let (kind, ring) = ring_of(&r, 1);
        assert_eq!(kind, KIND_OPEN);
        assert_eq!(ring, &[2, 0, d]);
        assert_eq!(r.irregular(), 0);
    }

    #[test]
    fn a_100k_gon_fan_triangulated_gives_its_first_corner_one_open_fan() {
        // One 100,000-gon face, fan-triangulated from corner 0 as the OBJ reader does.
        let n = 100_000u32;
        let tris: Vec<[u32; 3]> = (1..n - 1).map(|k| [0, k, k + 1]).collect();
        let topo = Topology::build(n as usize, &tris);
        let r = RingLayout::build(&topo, &tris);
        let (kind, ring) = ring_of(&r, 0);
        assert_eq!(kind, KIND_OPEN);
        assert_eq!(ring, (1..n).collect::<Vec<_>>().as_slice());
        assert_eq!(r.irregular(), 0);
        // All of it is boundary but the fan's centre sees every corner.
        let b = topo.boundary_vertices(&tris);
        assert!(b.iter().all(|&x| x));
    }

    #[test]
    fn byte_floors_of_the_layouts() {
        // 1M vertices, 2M faces, 6 neighbours and 6 faces each, float32.
        let (n, nf, nnz, nvf) = (1_000_000, 2_000_000, 6_000_000, 6_000_000);
        let b = |l| variant_bytes(Precision::F32, l, n, nf, nnz, nvf, 0, 0);
        let two = b(NormalsLayout::TwoPass);
        assert_eq!(two.laplacian, 32_000_000 + 4_000_004 + 24_000_000);
        // Same as bench::kernel_bytes' face + vertex passes: 72 + 76 B/vertex.
        assert_eq!(two.normals, 72_000_000 + 76_000_004);
        assert_eq!(
            b(NormalsLayout::Fan).normals,
            4_000_004 + 48_000_000 + 32_000_000
        );
        assert_eq!(
            b(NormalsLayout::Ring).normals,
            4_000_004 + 24_000_000 + 32_000_000
        );
        let irr = variant_bytes(Precision::F32, NormalsLayout::Ring, n, nf, nnz, nvf, 10, 60);
        // The list's rows, fans, and its vertices' positions read and normals written again.
        assert_eq!(irr.normals, 60_000_004 + 40 + 44 + 480 + 320);
        assert_eq!(
            variant_bytes(Precision::F64, NormalsLayout::Fan, 1, 0, 0, 0, 0, 0).normals,
            8 + 64
        );
    }
}
