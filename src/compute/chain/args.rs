//! The chain's kernels' arguments, bound by name ([`crate::compute::bind`]): each kernel's
//! parameter names are written once, here (`NAMES`, checked against the `.cl` signature
//! when the program is built, [`NamedKernel::with_args`]), and callers fill named fields
//! whose element types ([`DeviceBuffer`]) are the `.cl` parameters'.

use crate::compute::bind::{Arg, NamedKernel};
use crate::compute::buffers::{DeviceBuffer, Real4};
use crate::compute::error::ComputeError;
use crate::params::Precision;

/// `laplacian_{uniform,distance}` (laplacian.cl) and their `_ring` forms (ring.cl).
pub struct Laplacian<'a> {
    pub input: &'a DeviceBuffer<Real4>,
    pub output: &'a DeviceBuffer<Real4>,
    pub offsets: &'a DeviceBuffer<u32>,
    pub neighbours: &'a DeviceBuffer<u32>,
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
pub fn smooth_weight(k: &NamedKernel, weights: &DeviceBuffer<f32>) -> Result<(), ComputeError> {
    k.set("weight", weights)
}

/// `face_normals` (normals.cl).
pub struct FaceNormals<'a> {
    pub positions: &'a DeviceBuffer<Real4>,
    pub triangles: &'a DeviceBuffer<u32>,
    pub face_normals: &'a DeviceBuffer<Real4>,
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

/// What every vertex-normals pass writes and how: the normals, the weighting code and the
/// degenerate-face threshold (the same three parameters in each of them).
#[derive(Clone, Copy)]
pub struct NormalsOut<'a> {
    pub normals: &'a DeviceBuffer<Real4>,
    pub weighting: u32,
    pub min_cross: f64,
}

impl NormalsOut<'_> {
    fn set(&self, k: &NamedKernel, p: Precision) -> Result<(), ComputeError> {
        k.set("normals", self.normals)?;
        k.set("weighting", self.weighting)?;
        k.set("min_cross", Arg::Real(p, self.min_cross))
    }
}

/// `vertex_normals` (normals.cl): the gather over the vertex→face CSR.
pub struct VertexNormals<'a> {
    pub face_normals: &'a DeviceBuffer<Real4>,
    pub face_offsets: &'a DeviceBuffer<u32>,
    pub faces: &'a DeviceBuffer<u32>,
    pub positions: &'a DeviceBuffer<Real4>,
    pub triangles: &'a DeviceBuffer<u32>,
    pub n: u32,
    pub out: NormalsOut<'a>,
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
        k.set("n", self.n)?;
        self.out.set(k, p)
    }
}

/// `vertex_normals_ring` (ring.cl), and `vertex_normals_fan` (fan.cl, bench), whose
/// parameters are the same but the rows' element and names ([`RowEntry`]): positions, a
/// row CSR, normals, n, weighting, min_cross.
pub struct RowNormals<'a, R> {
    pub positions: &'a DeviceBuffer<Real4>,
    pub offsets: &'a DeviceBuffer<u32>,
    /// `uint` ring entries, or the fan's `uint2` (b, c) corners.
    pub rows: &'a DeviceBuffer<R>,
    pub n: u32,
    pub out: NormalsOut<'a>,
}

/// The row element of a fused normals pass, and the names its kernel declares.
pub trait RowEntry {
    const NAMES: [&'static str; 7];
}

/// `vertex_normals_ring`: the Laplacian's fan-ordered `uint` rows.
impl RowEntry for u32 {
    const NAMES: [&'static str; 7] = [
        "pos",
        "offsets",
        "ring",
        "normals",
        "n",
        "weighting",
        "min_cross",
    ];
}

/// `vertex_normals_fan`: per-vertex `uint2` face corners over the vertex→face rows.
impl RowEntry for [u32; 2] {
    const NAMES: [&'static str; 7] = [
        "pos",
        "vf_offsets",
        "fan",
        "normals",
        "n",
        "weighting",
        "min_cross",
    ];
}

impl<R: RowEntry> RowNormals<'_, R> {
    pub const NAMES: [&'static str; 7] = R::NAMES;

    pub fn set(&self, k: &NamedKernel, p: Precision) -> Result<(), ComputeError> {
        let names = Self::NAMES;
        k.set(names[0], self.positions)?;
        k.set(names[1], self.offsets)?;
        k.set(names[2], self.rows)?;
        k.set(names[4], self.n)?;
        self.out.set(k, p)
    }
}

/// `vertex_normals_list` (ring.cl): the ring layout's irregular vertices.
pub struct ListNormals<'a> {
    pub positions: &'a DeviceBuffer<Real4>,
    pub list: &'a DeviceBuffer<u32>,
    pub list_offsets: &'a DeviceBuffer<u32>,
    pub fan: &'a DeviceBuffer<[u32; 2]>,
    pub count: u32,
    pub out: NormalsOut<'a>,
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
        k.set("count", self.count)?;
        self.out.set(k, p)
    }
}

/// `gather_seams` (seams.cl).
pub struct Seams<'a> {
    pub positions: &'a DeviceBuffer<Real4>,
    pub normals: &'a DeviceBuffer<Real4>,
    pub sources: &'a DeviceBuffer<u32>,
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
