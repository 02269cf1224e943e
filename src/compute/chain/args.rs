//! The chain's kernels' arguments, bound by name ([`crate::compute::bind`]): each kernel's
//! parameter names are written once, here (`NAMES`, checked against the `.cl` signature
//! when the program is built, [`NamedKernel::with_args`]), and callers fill named fields.

use ocl::core::Mem;

use crate::compute::bind::{Arg, NamedKernel};
use crate::compute::error::ComputeError;
use crate::params::Precision;

/// `laplacian_{uniform,distance}` (laplacian.cl) and their `_ring` forms (ring.cl).
pub struct Laplacian<'a> {
    pub input: &'a Mem,
    pub output: &'a Mem,
    pub offsets: &'a Mem,
    pub neighbours: &'a Mem,
    pub s: f64,
    pub n: u32,
}

impl Laplacian<'_> {
    pub const NAMES: [&'static str; 6] = ["in", "out", "offsets", "neighbours", "s", "n"];
    /// The weighted forms (`*_weighted`): the same and the per-vertex `smooth_weight`.
    pub const WEIGHTED: [&'static str; 7] =
        ["in", "out", "offsets", "neighbours", "s", "n", "weight"];

    pub fn set(&self, k: &NamedKernel, p: Precision) -> Result<(), ComputeError> {
        k.set("in", self.input)?;
        k.set("out", self.output)?;
        k.set("offsets", self.offsets)?;
        k.set("neighbours", self.neighbours)?;
        k.set("s", Arg::Real(p, self.s))?;
        k.set("n", self.n)
    }
}

/// The weighted Laplacians' `weight` argument (after [`Laplacian`]'s): the per-vertex
/// `smooth_weight` buffer.
pub fn smooth_weight(k: &NamedKernel, weights: &Mem) -> Result<(), ComputeError> {
    k.set("weight", weights)
}

/// `face_normals` (normals.cl).
pub struct FaceNormals<'a> {
    pub positions: &'a Mem,
    pub triangles: &'a Mem,
    pub face_normals: &'a Mem,
    pub nf: u32,
}

impl FaceNormals<'_> {
    pub const NAMES: [&'static str; 4] = ["pos", "tris", "face_n", "nf"];

    pub fn set(&self, k: &NamedKernel) -> Result<(), ComputeError> {
        k.set("pos", self.positions)?;
        k.set("tris", self.triangles)?;
        k.set("face_n", self.face_normals)?;
        k.set("nf", self.nf)
    }
}

/// `vertex_normals` (normals.cl): the gather over the vertex→face CSR.
pub struct VertexNormals<'a> {
    pub face_normals: &'a Mem,
    pub face_offsets: &'a Mem,
    pub faces: &'a Mem,
    pub positions: &'a Mem,
    pub triangles: &'a Mem,
    pub normals: &'a Mem,
    pub n: u32,
    pub weighting: u32,
    pub min_cross: f64,
}

impl VertexNormals<'_> {
    pub const NAMES: [&'static str; 9] = [
        "face_n",
        "vf_offsets",
        "vf_faces",
        "pos",
        "tris",
        "normals",
        "n",
        "weighting",
        "min_cross",
    ];

    pub fn set(&self, k: &NamedKernel, p: Precision) -> Result<(), ComputeError> {
        k.set("face_n", self.face_normals)?;
        k.set("vf_offsets", self.face_offsets)?;
        k.set("vf_faces", self.faces)?;
        k.set("pos", self.positions)?;
        k.set("tris", self.triangles)?;
        k.set("normals", self.normals)?;
        k.set("n", self.n)?;
        k.set("weighting", self.weighting)?;
        k.set("min_cross", Arg::Real(p, self.min_cross))
    }
}

/// `vertex_normals_ring` (ring.cl), and `vertex_normals_fan` (fan.cl, bench), whose
/// parameters are the same but the row CSR's names: positions, a row CSR, normals, n,
/// weighting, min_cross.
pub struct RowNormals<'a> {
    pub positions: &'a Mem,
    pub offsets: &'a Mem,
    pub rows: &'a Mem,
    pub normals: &'a Mem,
    pub n: u32,
    pub weighting: u32,
    pub min_cross: f64,
}

impl RowNormals<'_> {
    /// `vertex_normals_ring`'s names; `vertex_normals_fan` calls its rows `vf_offsets`, `fan`.
    pub const NAMES: [&'static str; 7] = [
        "pos",
        "offsets",
        "ring",
        "normals",
        "n",
        "weighting",
        "min_cross",
    ];
    pub const FAN_NAMES: [&'static str; 7] = [
        "pos",
        "vf_offsets",
        "fan",
        "normals",
        "n",
        "weighting",
        "min_cross",
    ];

    /// Binds by the names `k` was made with ([`RowNormals::NAMES`] or `FAN_NAMES`).
    pub fn set(&self, k: &NamedKernel, p: Precision) -> Result<(), ComputeError> {
        let names = if k.declares("fan") {
            Self::FAN_NAMES
        } else {
            Self::NAMES
        };
        k.set(names[0], self.positions)?;
        k.set(names[1], self.offsets)?;
        k.set(names[2], self.rows)?;
        k.set(names[3], self.normals)?;
        k.set(names[4], self.n)?;
        k.set(names[5], self.weighting)?;
        k.set(names[6], Arg::Real(p, self.min_cross))
    }
}

/// `vertex_normals_list` (ring.cl): the ring layout's irregular vertices.
pub struct ListNormals<'a> {
    pub positions: &'a Mem,
    pub list: &'a Mem,
    pub list_offsets: &'a Mem,
    pub fan: &'a Mem,
    pub normals: &'a Mem,
    pub count: u32,
    pub weighting: u32,
    pub min_cross: f64,
}

impl ListNormals<'_> {
    pub const NAMES: [&'static str; 8] = [
        "pos",
        "list",
        "list_offsets",
        "fan",
        "normals",
        "count",
        "weighting",
        "min_cross",
    ];

    pub fn set(&self, k: &NamedKernel, p: Precision) -> Result<(), ComputeError> {
        k.set("pos", self.positions)?;
        k.set("list", self.list)?;
        k.set("list_offsets", self.list_offsets)?;
        k.set("fan", self.fan)?;
        k.set("normals", self.normals)?;
        k.set("count", self.count)?;
        k.set("weighting", self.weighting)?;
        k.set("min_cross", Arg::Real(p, self.min_cross))
    }
}

/// `gather_seams` (seams.cl).
pub struct Seams<'a> {
    pub positions: &'a Mem,
    pub normals: &'a Mem,
    pub sources: &'a Mem,
    pub welded: u32,
    pub seams: u32,
}

impl Seams<'_> {
    pub const NAMES: [&'static str; 5] = ["pos", "normals", "source", "welded", "seams"];

    pub fn set(&self, k: &NamedKernel) -> Result<(), ComputeError> {
        k.set("pos", self.positions)?;
        k.set("normals", self.normals)?;
        k.set("source", self.sources)?;
        k.set("welded", self.welded)?;
        k.set("seams", self.seams)
    }
}
