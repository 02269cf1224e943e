//! The compiled kernels of a chain, a value of their own: they depend only on the chain's
//! configuration (layout, precision), never on the mesh, so start-up can build them on a
//! thread while the host reads the file and lays the mesh out ([`crate::compute::warmup`]).

use ocl::core::Program;

use super::args::{FaceNormals, Laplacian, ListNormals, RowNormals, Seams, VertexNormals};

use super::{ChainConfig, Layout};
use crate::compute::bind::NamedKernel;
use crate::compute::context::ClContext;
use crate::compute::error::ComputeError;
use crate::compute::program;
use crate::params::Precision;

/// The compiled kernels of a chain (the ring's only in the ring layout).
pub struct ChainProgram {
    _program: Program,
    /// What it was built for: a chain of another layout or precision refuses it.
    built_for: (Layout, Precision),
    pub(super) laplacian: [NamedKernel; 2],
    pub(super) face_normals: NamedKernel,
    pub(super) vertex_normals: NamedKernel,
    pub(super) gather_seams: NamedKernel,
    /// (ring normals, irregular list).
    pub(super) ring: Option<(NamedKernel, NamedKernel)>,
}

impl ChainProgram {
    /// Builds the chain's sources for `config` on `ctx`'s device.
    pub fn build(ctx: &ClContext, config: &ChainConfig) -> Result<ChainProgram, ComputeError> {
        use program::{COMMON, LAPLACIAN, NORMALS, RING, SEAMS};
        let ring = config.strategy.layout == Layout::Ring;
        let sources: &[program::Source] = if ring {
            &[COMMON, LAPLACIAN, NORMALS, SEAMS, RING]
        } else {
            &[COMMON, LAPLACIAN, NORMALS, SEAMS]
        };
        let p = program::build(ctx, sources, config.precision)?;
        // Each kernel's names are checked against the host's binding (`args`) here.
        let k = |name: &str, args: &[&str]| NamedKernel::with_args(&p, name, args);
        let laplacian = if ring {
            [
                k("laplacian_uniform_ring", &Laplacian::NAMES)?,
                k("laplacian_distance_ring", &Laplacian::NAMES)?,
            ]
        } else {
            [
                k("laplacian_uniform", &Laplacian::NAMES)?,
                k("laplacian_distance", &Laplacian::NAMES)?,
            ]
        };
        Ok(ChainProgram {
            built_for: (config.strategy.layout, config.precision),
            laplacian,
            face_normals: k("face_normals", &FaceNormals::NAMES)?,
            vertex_normals: k("vertex_normals", &VertexNormals::NAMES)?,
            gather_seams: k("gather_seams", &Seams::NAMES)?,
            ring: if ring {
                Some((
                    k("vertex_normals_ring", &RowNormals::<u32>::NAMES)?,
                    k("vertex_normals_list", &ListNormals::NAMES)?,
                ))
            } else {
                None
            },
            _program: p,
        })
    }

    /// Refuses a program built for another layout or precision than `config`'s.
    pub(super) fn check_for(&self, config: &ChainConfig) -> Result<(), ComputeError> {
        if self.built_for != (config.strategy.layout, config.precision) {
            return Err(ComputeError::NotAvailable {
                call: "Chain::from_parts",
                why: "the program was built for another layout or precision",
            });
        }
        Ok(())
    }
}
