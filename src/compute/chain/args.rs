//! Typed argument setters, one per kernel of the chain: each kernel's parameter list is
//! written once, here, next to its `.cl` signature, and callers fill named fields. (ocl's
//! standard `Kernel::builder` needs `Buffer<T>`; the chain works on raw `Mem` handles because
//! interop backends hand it theirs.)

use ocl::core::{self, ArgVal, Kernel, Mem};

use crate::compute::error::ComputeError;
use crate::params::Precision;

fn mem(k: &Kernel, idx: u32, m: &Mem) -> Result<(), ComputeError> {
    Ok(core::set_kernel_arg(k, idx, ArgVal::mem(m))?)
}

fn uint(k: &Kernel, idx: u32, v: u32) -> Result<(), ComputeError> {
    Ok(core::set_kernel_arg(k, idx, ArgVal::scalar(&v))?)
}

/// A `real` argument: float or double by the program's precision.
fn real(k: &Kernel, idx: u32, precision: Precision, v: f64) -> Result<(), ComputeError> {
    match precision {
        Precision::F32 => core::set_kernel_arg(k, idx, ArgVal::scalar(&(v as f32)))?,
        Precision::F64 => core::set_kernel_arg(k, idx, ArgVal::scalar(&v))?,
    }
    Ok(())
}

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
    pub fn set(&self, k: &Kernel, p: Precision) -> Result<(), ComputeError> {
        mem(k, 0, self.input)?;
        mem(k, 1, self.output)?;
        mem(k, 2, self.offsets)?;
        mem(k, 3, self.neighbours)?;
        real(k, 4, p, self.s)?;
        uint(k, 5, self.n)
    }
}

/// The weighted Laplacians' last argument (`*_weighted`, after [`Laplacian`]'s six): the
/// per-vertex `smooth_weight` buffer.
pub fn smooth_weight(k: &Kernel, weights: &Mem) -> Result<(), ComputeError> {
    mem(k, 6, weights)
}

/// `face_normals` (normals.cl).
pub struct FaceNormals<'a> {
    pub positions: &'a Mem,
    pub triangles: &'a Mem,
    pub face_normals: &'a Mem,
    pub nf: u32,
}

impl FaceNormals<'_> {
    pub fn set(&self, k: &Kernel) -> Result<(), ComputeError> {
        mem(k, 0, self.positions)?;
        mem(k, 1, self.triangles)?;
        mem(k, 2, self.face_normals)?;
        uint(k, 3, self.nf)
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
    pub fn set(&self, k: &Kernel, p: Precision) -> Result<(), ComputeError> {
        mem(k, 0, self.face_normals)?;
        mem(k, 1, self.face_offsets)?;
        mem(k, 2, self.faces)?;
        mem(k, 3, self.positions)?;
        mem(k, 4, self.triangles)?;
        mem(k, 5, self.normals)?;
        uint(k, 6, self.n)?;
        uint(k, 7, self.weighting)?;
        real(k, 8, p, self.min_cross)
    }
}

/// `vertex_normals_ring` (ring.cl), and `vertex_normals_fan` (fan.cl, bench), whose
/// parameters are the same: positions, a row CSR, normals, n, weighting, min_cross.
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
    pub fn set(&self, k: &Kernel, p: Precision) -> Result<(), ComputeError> {
        mem(k, 0, self.positions)?;
        mem(k, 1, self.offsets)?;
        mem(k, 2, self.rows)?;
        mem(k, 3, self.normals)?;
        uint(k, 4, self.n)?;
        uint(k, 5, self.weighting)?;
        real(k, 6, p, self.min_cross)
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
    pub fn set(&self, k: &Kernel, p: Precision) -> Result<(), ComputeError> {
        mem(k, 0, self.positions)?;
        mem(k, 1, self.list)?;
        mem(k, 2, self.list_offsets)?;
        mem(k, 3, self.fan)?;
        mem(k, 4, self.normals)?;
        uint(k, 5, self.count)?;
        uint(k, 6, self.weighting)?;
        real(k, 7, p, self.min_cross)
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
    pub fn set(&self, k: &Kernel) -> Result<(), ComputeError> {
        mem(k, 0, self.positions)?;
        mem(k, 1, self.normals)?;
        mem(k, 2, self.sources)?;
        uint(k, 3, self.welded)?;
        uint(k, 4, self.seams)
    }
}
