//! The connectivity a chain holds on the device, uploaded for its layout (and, on demand,
//! the plain CSR forms a client needs).

use ocl::core::Mem;

use super::ring::RingLayout;
use crate::compute::buffers::{filled_real4, upload_pairs, upload_u32};
use crate::compute::context::ClContext;
use crate::compute::error::ComputeError;
use crate::mesh::Topology;
use crate::params::Layout;
use crate::params::Precision;

/// The ring layout's irregular vertices: their ids, fan rows and fan entries (b, c).
pub struct RingList {
    pub list: Mem,
    pub offsets: Mem,
    pub fan: Mem,
    pub count: usize,
    /// Entries of `fan` (faces around the irregular vertices).
    pub fan_entries: usize,
}

/// The device buffers of a chain's connectivity, in its vertex order. `None`: not uploaded
/// (see [`super::Chain::upload_topology`]).
pub struct DeviceTopology {
    /// The Laplacian's rows: csr, the 1-ring CSR (pinned rows empty when pinning); ring, the
    /// fan-ordered rows with their kinds in the top bits of the offsets. `None` on a chain
    /// without smoothing ([`super::Chain::on_shared_for_client`]).
    pub laplacian_offsets: Option<Mem>,
    pub laplacian_neighbours: Option<Mem>,
    /// Whether the Laplacian's rows are the plain, full 1-ring CSR.
    pub laplacian_is_csr: bool,
    /// The ring layout's irregular vertices (`None` when there are none, or for csr).
    pub ring_list: Option<RingList>,
    /// The full 1-ring CSR, where it is not the Laplacian's (uploaded on demand).
    pub csr: Option<(Mem, Mem)>,
    /// Faces, 3 `uint` each.
    pub triangles: Option<Mem>,
    /// The vertex→face CSR.
    pub face_offsets: Option<Mem>,
    pub faces: Option<Mem>,
    /// The two-pass normals' per-face `real4`.
    pub face_normals: Option<Mem>,
}

impl DeviceTopology {
    /// Nothing uploaded: the starting point each layout fills in.
    const EMPTY: DeviceTopology = DeviceTopology {
        laplacian_offsets: None,
        laplacian_neighbours: None,
        laplacian_is_csr: false,
        ring_list: None,
        csr: None,
        triangles: None,
        face_offsets: None,
        faces: None,
        face_normals: None,
    };

    /// Uploads what `layout` runs on (the Laplacian's rows when `smoothing`, the two-pass
    /// normals' buffers when `normals`); `keep` names and accounts each buffer.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn upload(
        ctx: &ClContext,
        keep: &mut dyn FnMut(&'static str, Mem) -> Mem,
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
        let mut t = match (layout, ring) {
            _ if !smoothing => DeviceTopology::EMPTY,
            (Layout::Ring, Some(r)) => {
                let ring_list = if r.irregular() > 0 {
                    Some(RingList {
                        list: keep("irregular list", upload_u32(c, &r.list)?),
                        offsets: keep("irregular offsets", upload_u32(c, &r.list_offsets)?),
                        fan: keep("irregular fans", upload_pairs(c, &r.list_fan)?),
                        count: r.irregular(),
                        fan_entries: r.list_fan.len(),
                    })
                } else {
                    None
                };
                DeviceTopology {
                    laplacian_offsets: Some(keep("ring offsets", upload_u32(c, &r.offsets)?)),
                    laplacian_neighbours: Some(keep("ring", upload_u32(c, &r.ring)?)),
                    laplacian_is_csr: false,
                    ring_list,
                    ..DeviceTopology::EMPTY
                }
            }
            _ => {
                let rows = pinned.unwrap_or(topology);
                DeviceTopology {
                    laplacian_offsets: Some(keep(
                        "1-ring offsets",
                        upload_u32(c, &rows.neighbour_offsets)?,
                    )),
                    laplacian_neighbours: Some(keep("1-ring", upload_u32(c, &rows.neighbours)?)),
                    laplacian_is_csr: pinned.is_none(),
                    ..DeviceTopology::EMPTY
                }
            }
        };
        if layout == Layout::Csr && normals {
            let flat: &[u32] = bytemuck::cast_slice(triangles);
            t.triangles = Some(keep("triangles", upload_u32(c, flat)?));
            t.face_offsets = Some(keep(
                "vertex→face offsets",
                upload_u32(c, &topology.face_offsets)?,
            ));
            t.faces = Some(keep("vertex→face", upload_u32(c, &topology.faces)?));
            t.face_normals = Some(keep(
                "face normals",
                filled_real4(ctx, precision, triangles.len(), [0.0; 4])?,
            ));
        }
        Ok(t)
    }

    /// The full 1-ring CSR (offsets, neighbours), whichever buffers hold it.
    pub fn csr(&self) -> Option<(&Mem, &Mem)> {
        if let (true, Some(o), Some(n)) = (
            self.laplacian_is_csr,
            &self.laplacian_offsets,
            &self.laplacian_neighbours,
        ) {
            Some((o, n))
        } else {
            self.csr.as_ref().map(|(o, n)| (o, n))
        }
    }

    /// Uploads whichever of the full 1-ring CSR, the vertex→face CSR and the faces is not on
    /// the device yet.
    pub(super) fn upload_csr(
        &mut self,
        ctx: &ClContext,
        keep: &mut dyn FnMut(&'static str, Mem) -> Mem,
        full: &Topology,
        triangles: &[[u32; 3]],
    ) -> Result<(), ComputeError> {
        let c = &ctx.context;
        if self.csr().is_none() {
            self.csr = Some((
                keep("1-ring offsets", upload_u32(c, &full.neighbour_offsets)?),
                keep("1-ring", upload_u32(c, &full.neighbours)?),
            ));
        }
        if self.triangles.is_none() {
            let flat: &[u32] = bytemuck::cast_slice(triangles);
            self.triangles = Some(keep("triangles", upload_u32(c, flat)?));
        }
        if self.face_offsets.is_none() {
            self.face_offsets = Some(keep(
                "vertex→face offsets",
                upload_u32(c, &full.face_offsets)?,
            ));
        }
        if self.faces.is_none() {
            self.faces = Some(keep("vertex→face", upload_u32(c, &full.faces)?));
        }
        Ok(())
    }
}
