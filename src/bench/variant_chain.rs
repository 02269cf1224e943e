//! The layout variants of the benchmarks and the speed-vs-accuracy chart (issue 7): the live
//! chain ([`Chain`]) in either layout, any vertex order (none, RCM, Morton) and work-group
//! size, plus the bench-only fan normals, which run through the chain's seam (an external
//! kernel on its queue, `kernels/fan.cl`). Same arithmetic everywhere — the same Laplacian,
//! the same face-normal weights and degeneracy rules — with different data layouts:
//!
//! * [`NormalsLayout::TwoPass`]: the csr chain (face normals to a buffer, then a gather).
//! * [`NormalsLayout::Fan`]: the csr chain's Laplacian, and one normals pass per vertex,
//!   each incident face's cross product computed on the fly, faces given as a per-vertex CSR
//!   of the two other corners.
//! * [`NormalsLayout::Ring`]: the ring chain (fan-ordered 1-ring, fused normals).
//!
//! The order is applied here, before the chain sees the mesh, and undone on read-back.

use std::time::Instant;

use ocl::core::Program;
use serde::Serialize;

use crate::compute::bind::NamedKernel;
use crate::compute::buffers::{mem_size, upload_pairs, upload_u32, DeviceBuffer};
use crate::compute::chain::args::{NormalsOut, RowNormals};
use crate::compute::chain::{other_corners, MeshInput};
use crate::compute::{
    ms_since, program, Chain, ChainConfig, ClContext, ComputeError, Precision, Strategy,
};
use crate::mesh::reorder::{Order, Permutation, Reordered};
use crate::mesh::{Mesh, Topology};
use crate::params::{Layout, Method, NormalWeighting, Weights};

/// How vertex normals are computed (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize)]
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

impl Variant {
    /// The chain that runs it (the order is applied outside the chain).
    pub fn config(&self) -> ChainConfig {
        let layout = match self.layout {
            NormalsLayout::TwoPass | NormalsLayout::Fan => Layout::Csr,
            NormalsLayout::Ring => Layout::Ring,
        };
        ChainConfig {
            precision: self.precision,
            weights: self.weights,
            normal_weighting: self.normals,
            strategy: Strategy {
                layout,
                order: Order::None,
                work_group: self.work_group,
                normals: self.layout != NormalsLayout::Fan,
            },
        }
    }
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

/// The fan layout's normals: its program and buffers on the chain's context.
struct Fan {
    _program: Program,
    kernel: NamedKernel,
    face_offsets: DeviceBuffer<u32>,
    fan: DeviceBuffer<[u32; 2]>,
}

/// Name of the fan normals in the chain's profile.
const FAN_STAGE: &str = "fan normals";

/// A mesh on the device in one variant's layout and order.
pub struct VariantChain {
    pub variant: Variant,
    pub chain: Chain,
    fan: Option<Fan>,
    /// Device order → file order.
    perm: Permutation,
    pub bytes: VariantBytes,
}

impl VariantChain {
    /// Uploads a mesh (positions in the file frame) in `variant`'s layout and vertex order;
    /// the topology's time counts as layout work.
    pub fn new(
        ctx: &ClContext,
        mesh: &Mesh,
        variant: Variant,
    ) -> Result<VariantChain, ComputeError> {
        let t = Instant::now();
        let topology = Topology::build(mesh.positions.len(), &mesh.triangles);
        let topology_ms = ms_since(t);
        let mut s = Self::with_topology(ctx, mesh, &topology, variant)?;
        s.chain.setup.layout_ms += topology_ms;
        Ok(s)
    }

    /// As [`VariantChain::new`] with the mesh's topology (in the file's order) built.
    pub fn with_topology(
        ctx: &ClContext,
        mesh: &Mesh,
        topology: &Topology,
        variant: Variant,
    ) -> Result<VariantChain, ComputeError> {
        let t = Instant::now();
        let Reordered {
            perm,
            positions,
            triangles,
            topology: topo,
        } = Reordered::new(variant.order, &mesh.positions, &mesh.triangles, topology);
        let order_ms = ms_since(t);
        let mut chain = Chain::new(
            ctx,
            MeshInput {
                positions: &positions,
                centre: mesh.centre(),
                triangles: &triangles,
                topology: &topo,
                pinned: None,
            },
            variant.config(),
        )?;
        chain.setup.layout_ms += order_ms;
        let fan = if variant.layout == NormalsLayout::Fan {
            let t = Instant::now();
            let pairs = fan_pairs(&topo, &triangles);
            chain.setup.layout_ms += ms_since(t);
            let t = Instant::now();
            use program::{COMMON, FAN, LAPLACIAN, NORMALS, RING, SEAMS};
            let p = program::build(
                ctx,
                &[COMMON, LAPLACIAN, NORMALS, SEAMS, RING, FAN],
                variant.precision,
            )?;
            chain.setup.program_build_ms += ms_since(t);
            let t = Instant::now();
            let fan = Fan {
                kernel: NamedKernel::with_args(
                    &p,
                    "vertex_normals_fan",
                    &RowNormals::<[u32; 2]>::NAMES,
                )?,
                face_offsets: upload_u32(&ctx.context, &topo.face_offsets)?,
                fan: upload_pairs(&ctx.context, &pairs)?,
                _program: p,
            };
            chain.setup.upload_ms += ms_since(t);
            Some(fan)
        } else {
            None
        };
        let (irregular, irregular_faces) = chain
            .topology()
            .ring_list()
            .map_or((0, 0), |l| (l.count, l.fan_entries));
        let bytes = variant_bytes(
            variant.precision,
            variant.layout,
            mesh.positions.len() as u64,
            mesh.triangles.len() as u64,
            topo.neighbours.len() as u64,
            topo.faces.len() as u64,
            irregular as u64,
            irregular_faces as u64,
        );
        Ok(VariantChain {
            variant,
            chain,
            fan,
            perm,
            bytes,
        })
    }

    /// `iterations` of `method`.
    pub fn iterate(&mut self, method: Method, iterations: usize) -> Result<(), ComputeError> {
        self.chain.iterate(method, iterations)
    }

    /// Vertex normals from the current positions, in the variant's layout.
    pub fn recompute_normals(&mut self) -> Result<(), ComputeError> {
        let Some(fan) = &self.fan else {
            return self.chain.recompute_normals();
        };
        // The fan kernel's parameters are those of the ring's fused pass (positions, a row
        // CSR, normals, n, weighting, min_cross).
        let c = &self.chain;
        let args = RowNormals {
            positions: c.current_positions(),
            offsets: &fan.face_offsets,
            rows: &fan.fan,
            n: c.vertex_count() as u32,
            out: NormalsOut {
                normals: c.normals_buffer(),
                weighting: self.variant.normals.code(),
                min_cross: c.min_cross(),
            },
        };
        args.set(&fan.kernel, self.variant.precision)?;
        let n = c.vertex_count();
        self.chain
            .enqueue_external(FAN_STAGE, &fan.kernel.kernel().clone(), n)
    }

    pub fn finish(&mut self) -> Result<(), ComputeError> {
        self.chain.finish()
    }

    pub fn clear_timings(&mut self) {
        self.chain.clear_timings();
    }

    /// Per Laplacian sub-step, ms from CL events.
    pub fn laplacian_ms(&self) -> Vec<f64> {
        self.chain.timings().laplacian_ms.clone()
    }

    /// Per normals recomputation (all its launches), ms from CL events.
    pub fn normals_ms(&self) -> Vec<f64> {
        match self.fan {
            Some(_) => self.chain.timings().external(FAN_STAGE),
            None => self.chain.timings().normals_ms(),
        }
    }

    /// Vertices the ring layout could not put in fan order (0 for other layouts).
    pub fn irregular(&self) -> usize {
        self.chain.irregular()
    }

    /// Every device buffer with its size as the driver reports it (CL_MEM_SIZE).
    pub fn buffers(&self) -> Vec<(&'static str, u64)> {
        let mut b = self.chain.buffers().to_vec();
        if let Some(f) = &self.fan {
            b.push(("vertex→face offsets", mem_size(&f.face_offsets)));
            b.push(("fan corners", mem_size(&f.fan)));
        }
        b
    }

    /// Device bytes held, as the driver reports them.
    pub fn device_bytes(&self) -> u64 {
        self.buffers().iter().map(|b| b.1).sum()
    }

    /// Device bytes beyond the render attributes (positions and normals), per vertex.
    pub fn state_bytes_per_vertex(&self) -> f64 {
        let b = self.buffers();
        let render: u64 = b
            .iter()
            .filter(|b| b.0 == "positions" || b.0 == "normals")
            .map(|b| b.1)
            .sum();
        (self.device_bytes() - render) as f64 / self.chain.vertex_count().max(1) as f64
    }

    /// Current positions in the file's vertex order and frame.
    pub fn read_positions(&mut self) -> Result<Vec<[f64; 3]>, ComputeError> {
        Ok(self.perm.undo(&self.chain.read_positions()?))
    }

    /// Current unit normals in the file's vertex order.
    pub fn read_normals(&mut self) -> Result<Vec<[f64; 3]>, ComputeError> {
        Ok(self.perm.undo(&self.chain.read_normals()?))
    }
}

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
    mesh: &Mesh,
    variant: Variant,
    method: Method,
    iterations: usize,
) -> Result<VariantOutput, ComputeError> {
    let mut s = VariantChain::new(ctx, mesh, variant)?;
    s.iterate(method, iterations)?;
    s.recompute_normals()?;
    s.finish()?;
    Ok(VariantOutput {
        positions: s.read_positions()?,
        normals: s.read_normals()?,
        laplacian_ms: s.laplacian_ms(),
        normals_ms: s.normals_ms(),
        irregular: s.irregular(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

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
