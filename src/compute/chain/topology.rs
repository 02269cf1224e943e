//! The connectivity a chain holds on the device, uploaded for its layout (and, on demand,
//! the plain CSR forms a client needs).

use ocl::core::Mem;

use super::ring::RingLayout;
use crate::compute::buffers::{filled_real4, upload_pairs, upload_u32, DeviceBuffer, Real4};
use crate::compute::context::ClContext;
use crate::compute::error::ComputeError;
use crate::mesh::Topology;
use crate::params::Layout;
use crate::params::Precision;

/// The ring layout's irregular vertices: their ids, fan rows and fan entries (b, c).
pub struct RingList {
    pub list: DeviceBuffer<u32>,
    pub offsets: DeviceBuffer<u32>,
    pub fan: DeviceBuffer<[u32; 2]>,
    pub count: usize,
    /// Entries of `fan` (faces around the irregular vertices).
    pub fan_entries: usize,
}

/// What accounts for each buffer a chain makes: its name and (the callee reads it) size.
pub(super) type Keep<'a> = dyn FnMut(&'static str, &Mem) + 'a;

/// `b`, accounted under `name`.
pub(super) fn kept<T>(keep: &mut Keep, name: &'static str, b: DeviceBuffer<T>) -> DeviceBuffer<T> {
    keep(name, &b);
    b
}

/// A CSR on the device: row starts and entries.
pub struct Rows {
    pub offsets: DeviceBuffer<u32>,
    pub entries: DeviceBuffer<u32>,
}

/// The two-pass normals' buffers (csr): faces, the vertex→face CSR, the per-face `real4`.
pub struct TwoPass {
    /// Faces, 3 `uint` each.
    pub triangles: DeviceBuffer<u32>,
    pub face_offsets: DeviceBuffer<u32>,
    pub faces: DeviceBuffer<u32>,
    pub face_normals: DeviceBuffer<Real4>,
}

/// What a chain's normals pass runs on, by layout: a launch matches it once.
pub enum NormalsTopology {
    /// csr: face normals to a buffer, then the gather over the vertex→face CSR.
    TwoPass(TwoPass),
    /// ring: one fused pass over the Laplacian's own rows, then the irregular vertices
    /// (`None` when there are none).
    Ring { rows: Rows, list: Option<RingList> },
    /// No normals pass of its own ([`super::Strategy::normals`] off).
    Absent,
}

/// The device buffers of a chain's connectivity, in its vertex order, laid out so that each
/// pass finds all it runs on in one place: the Laplacian's rows, the normals pass's
/// buffers, and what a client asked for on top ([`super::Chain::upload_topology`]).
pub struct DeviceTopology {
    /// The Laplacian's rows: csr, the 1-ring CSR (pinned rows empty when pinning); ring, the
    /// fan-ordered rows with their kinds in the top bits of the offsets. `None` on a chain
    /// without smoothing ([`super::Chain::on_shared_for_client`]).
    pub laplacian: Option<Rows>,
    /// Whether the Laplacian's rows are the plain, full 1-ring CSR.
    pub laplacian_is_csr: bool,
    pub normals: NormalsTopology,
    /// Uploaded on demand where the above do not hold them: the full 1-ring CSR, the faces
    /// and the vertex→face CSR.
    extra: Extra,
}

/// A client's on-demand uploads.
#[derive(Default)]
struct Extra {
    csr: Option<Rows>,
    triangles: Option<DeviceBuffer<u32>>,
    face_offsets: Option<DeviceBuffer<u32>>,
    faces: Option<DeviceBuffer<u32>>,
}

impl DeviceTopology {
    /// Uploads what `layout` runs on (the Laplacian's rows when `smoothing`, the two-pass
    /// normals' buffers when `normals`); `keep` names and accounts each buffer.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn upload(
        ctx: &ClContext,
        keep: &mut Keep,
        precision: Precision,
        layout: Layout,
        smoothing: bool,
        normals: bool,
        topology: &Topology,
        pinned: Option<&Topology>,
        triangles: &[[u32; 3]],
        ring: Option<RingLayout>,
    ) -> Result<DeviceTopology, ComputeError> {
        let c = &ctx.context;
        let u32s = |keep: &mut Keep, name, v: &[u32]| upload_u32(c, v).map(|b| kept(keep, name, b));
        let mut ring_normals = None;
        let (laplacian, laplacian_is_csr) = match (layout, ring) {
            _ if !smoothing => (None, false),
            (Layout::Ring, Some(r)) => {
                let list = if r.irregular() > 0 {
                    Some(RingList {
                        list: u32s(keep, "irregular list", &r.list)?,
                        offsets: u32s(keep, "irregular offsets", &r.list_offsets)?,
                        fan: kept(keep, "irregular fans", upload_pairs(c, &r.list_fan)?),
                        count: r.irregular(),
                        fan_entries: r.list_fan.len(),
                    })
                } else {
                    None
                };
                let rows = Rows {
                    offsets: u32s(keep, "ring offsets", &r.offsets)?,
                    entries: u32s(keep, "ring", &r.ring)?,
                };
                // The fused normals pass runs over the same rows (handles, not copies).
                ring_normals = Some(NormalsTopology::Ring {
                    rows: Rows {
                        offsets: rows.offsets.clone(),
                        entries: rows.entries.clone(),
                    },
                    list,
                });
                (Some(rows), false)
            }
            _ => {
                let rows = pinned.unwrap_or(topology);
                let rows = Rows {
                    offsets: u32s(keep, "1-ring offsets", &rows.neighbour_offsets)?,
                    entries: u32s(keep, "1-ring", &rows.neighbours)?,
                };
                (Some(rows), pinned.is_none())
            }
        };
        let normals = match ring_normals {
            Some(r) => r,
            None if layout == Layout::Csr && normals => {
                let flat: &[u32] = bytemuck::cast_slice(triangles);
                NormalsTopology::TwoPass(TwoPass {
                    triangles: u32s(keep, "triangles", flat)?,
                    face_offsets: u32s(keep, "vertex→face offsets", &topology.face_offsets)?,
                    faces: u32s(keep, "vertex→face", &topology.faces)?,
                    face_normals: kept(
                        keep,
                        "face normals",
                        filled_real4(ctx, precision, triangles.len(), [0.0; 4])?,
                    ),
                })
            }
            None => NormalsTopology::Absent,
        };
        Ok(DeviceTopology {
            laplacian,
            laplacian_is_csr,
            normals,
            extra: Extra::default(),
        })
    }

    /// The two-pass normals' buffers, when the chain has them.
    fn two_pass(&self) -> Option<&TwoPass> {
        match &self.normals {
            NormalsTopology::TwoPass(t) => Some(t),
            _ => None,
        }
    }

    /// The ring layout's irregular vertices, when there are some.
    pub fn ring_list(&self) -> Option<&RingList> {
        match &self.normals {
            NormalsTopology::Ring { list, .. } => list.as_ref(),
            _ => None,
        }
    }

    /// Faces, 3 `uint` each, where uploaded.
    pub fn triangles(&self) -> Option<&DeviceBuffer<u32>> {
        self.two_pass()
            .map(|t| &t.triangles)
            .or(self.extra.triangles.as_ref())
    }

    /// The vertex→face CSR's row starts, where uploaded.
    pub fn face_offsets(&self) -> Option<&DeviceBuffer<u32>> {
        self.two_pass()
            .map(|t| &t.face_offsets)
            .or(self.extra.face_offsets.as_ref())
    }

    /// The vertex→face CSR's entries, where uploaded.
    pub fn faces(&self) -> Option<&DeviceBuffer<u32>> {
        self.two_pass()
            .map(|t| &t.faces)
            .or(self.extra.faces.as_ref())
    }

    /// The full 1-ring CSR (offsets, neighbours), whichever buffers hold it.
    pub fn csr(&self) -> Option<(&DeviceBuffer<u32>, &DeviceBuffer<u32>)> {
        match (&self.laplacian, self.laplacian_is_csr) {
            (Some(r), true) => Some((&r.offsets, &r.entries)),
            _ => self.extra.csr.as_ref().map(|r| (&r.offsets, &r.entries)),
        }
    }

    /// Uploads whichever of the full 1-ring CSR, the vertex→face CSR and the faces is not on
    /// the device yet.
    pub(super) fn upload_csr(
        &mut self,
        ctx: &ClContext,
        keep: &mut Keep,
        full: &Topology,
        triangles: &[[u32; 3]],
    ) -> Result<(), ComputeError> {
        let c = &ctx.context;
        if self.csr().is_none() {
            self.extra.csr = Some(Rows {
                offsets: kept(
                    keep,
                    "1-ring offsets",
                    upload_u32(c, &full.neighbour_offsets)?,
                ),
                entries: kept(keep, "1-ring", upload_u32(c, &full.neighbours)?),
            });
        }
        if self.triangles().is_none() {
            let flat: &[u32] = bytemuck::cast_slice(triangles);
            self.extra.triangles = Some(kept(keep, "triangles", upload_u32(c, flat)?));
        }
        if self.face_offsets().is_none() {
            self.extra.face_offsets = Some(kept(
                keep,
                "vertex→face offsets",
                upload_u32(c, &full.face_offsets)?,
            ));
        }
        if self.faces().is_none() {
            self.extra.faces = Some(kept(keep, "vertex→face", upload_u32(c, &full.faces)?));
        }
        Ok(())
    }
}
