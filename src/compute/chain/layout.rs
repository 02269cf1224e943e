//! The host half of making a chain: the device vertex order, the faces and topology in that
//! order, and the ring rows. It needs no CL context, so start-up builds it while the context
//! and the program are made on another thread ([`crate::compute::warmup`]).

use std::borrow::Cow;
use std::time::Instant;

use super::{MeshInput, RingLayout, Strategy};
use crate::compute::context::ms_since;
use crate::mesh::reorder::{Permutation, Reordered};
use crate::mesh::Topology;

/// A mesh laid out for a chain's strategy (borrowed where the order is the file's).
pub struct HostLayout<'a> {
    pub(super) perm: Permutation,
    pub(super) positions: Cow<'a, [[f64; 3]]>,
    pub(super) triangles: Cow<'a, [[u32; 3]]>,
    pub(super) topology: Cow<'a, Topology>,
    pub(super) ring: Option<RingLayout>,
    /// Host wall time of building it: the `layout` stage.
    pub layout_ms: f64,
}

impl<'a> HostLayout<'a> {
    /// Reorders `mesh` as `strategy` asks (RCM for the ring) and builds the ring rows.
    pub fn build(mesh: &MeshInput<'a>, strategy: Strategy) -> HostLayout<'a> {
        let t = Instant::now();
        let Reordered {
            perm,
            positions,
            triangles,
            topology,
        } = Reordered::new(
            strategy.order,
            mesh.positions,
            mesh.triangles,
            mesh.topology,
        );
        let t_ring = Instant::now();
        let ring = (strategy.layout == super::Layout::Ring)
            .then(|| RingLayout::build(&topology, &triangles));
        log::debug!("ring layout built in {:.1} ms", ms_since(t_ring));
        HostLayout {
            perm,
            positions,
            triangles,
            topology,
            ring,
            layout_ms: ms_since(t),
        }
    }
}
