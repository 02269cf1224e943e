//! `smooth_weight` (user-kernel ABI 2, `smooth --mask`): a per-vertex factor w_i ∈ [0, 1] on
//! every Laplacian sub-step, p_i' = p_i + w_i · s · Δp_i. Weight 0 pins a vertex, 1 is plain
//! smoothing. The buffer and the weighted kernels (`-D PBRCL_SMOOTH_WEIGHT`, a program of
//! their own) exist only once weights are asked for: a chain without them runs the
//! unweighted program, bit for bit. With W = diag(w) the step matrix I − s·W·K keeps the
//! eigenvalues of W·K in [0, 2] (docs/STABILITY.md, "Per-vertex weights").

use ocl::core::Program;

use super::args::Laplacian;
use super::{Chain, Layout};
use crate::compute::bind::NamedKernel;
use crate::compute::buffers::{self, mem_size, DeviceBuffer};
use crate::compute::error::ComputeError;
use crate::compute::program;

/// The define that compiles the weighted Laplacians of `laplacian.cl` and `ring.cl`.
pub const DEFINE: &str = "PBRCL_SMOOTH_WEIGHT";

/// The weights on the device (the chain's vertex order) and the kernels that read them.
pub(super) struct SmoothWeight {
    pub buffer: DeviceBuffer<f32>,
    /// (uniform, distance), in the chain's layout.
    pub laplacian: [NamedKernel; 2],
    _program: Program,
}

/// The first weight that is NaN or outside [0, 1]: (vertex, value).
pub fn first_bad_weight(weights: &[f32]) -> Option<(usize, f32)> {
    weights
        .iter()
        .position(|w| !(0.0..=1.0).contains(w))
        .map(|i| (i, weights[i]))
}

impl Chain {
    /// Turns per-vertex weights on, all 1 (plain smoothing, bit for bit), and returns the
    /// device buffer (one float a vertex, the chain's order) a client kernel may write.
    /// A second call keeps the weights there.
    pub fn enable_smooth_weight(&mut self) -> Result<&DeviceBuffer<f32>, ComputeError> {
        if self.smooth_weight.is_none() {
            let ones = vec![1f32; self.n];
            self.install_weights(&ones)?;
        }
        Ok(&self.smooth_weight.as_ref().expect("installed above").buffer)
    }

    /// Sets the weights, `weights[i]` for vertex i of the mesh's (file) order; NaN or a value
    /// outside [0, 1] is refused with the vertex.
    pub fn set_smooth_weights(&mut self, weights: &[f32]) -> Result<(), ComputeError> {
        if weights.len() != self.n {
            return Err(ComputeError::NotAvailable {
                call: "set_smooth_weights",
                why: "one weight a welded vertex is needed",
            });
        }
        if let Some((vertex, value)) = first_bad_weight(weights) {
            return Err(ComputeError::SmoothWeight { vertex, value });
        }
        let device_order = self.perm.apply(weights);
        match &self.smooth_weight {
            Some(w) => buffers::write(
                &self.cl.queue,
                &w.buffer,
                &device_order,
                self.profile.last_event(),
            ),
            None => self.install_weights(&device_order),
        }
    }

    /// The weights' buffer, when weights are on.
    pub fn smooth_weight_buffer(&self) -> Option<&DeviceBuffer<f32>> {
        self.smooth_weight.as_ref().map(|w| &w.buffer)
    }

    /// The weights in the mesh's (file) order, when weights are on.
    pub fn read_smooth_weights(&mut self) -> Result<Option<Vec<f32>>, ComputeError> {
        self.finish()?;
        self.peek_smooth_weights()
    }

    /// As [`Chain::read_smooth_weights`] through a shared borrow, for `--save-mesh`: the
    /// blocking read on the in-order queue waits for the work before it; the profile's
    /// events are left for the chain's owner to settle.
    pub fn peek_smooth_weights(&self) -> Result<Option<Vec<f32>>, ComputeError> {
        let Some(w) = &self.smooth_weight else {
            return Ok(None);
        };
        let raw = buffers::read::<f32>(&self.cl.queue, &w.buffer, self.n)?;
        Ok(Some(self.perm.undo(&raw)))
    }

    /// The weighted Laplacian of `weights` (0 uniform, 1 distance) and the weights, when on.
    pub(super) fn weighted_laplacian(
        &self,
        weights: usize,
    ) -> Option<(NamedKernel, &DeviceBuffer<f32>)> {
        self.smooth_weight
            .as_ref()
            .map(|w| (w.laplacian[weights].clone(), &w.buffer))
    }

    /// Builds the weighted kernels and uploads `device_order`.
    fn install_weights(&mut self, device_order: &[f32]) -> Result<(), ComputeError> {
        use program::{COMMON, LAPLACIAN, NORMALS, RING};
        let ring = self.config.strategy.layout == Layout::Ring;
        let sources: &[program::Source] = if ring {
            &[COMMON, LAPLACIAN, NORMALS, RING]
        } else {
            &[COMMON, LAPLACIAN]
        };
        let opts = format!(
            "{} -D {DEFINE}=1",
            program::build_options(self.config.precision)
        );
        let p = program::build_text(&self.cl, &program::join(sources), &opts)?;
        let k = |name: &str| NamedKernel::with_args(&p, name, &Laplacian::WEIGHTED);
        let laplacian = if ring {
            [
                k("laplacian_uniform_ring_weighted")?,
                k("laplacian_distance_ring_weighted")?,
            ]
        } else {
            [
                k("laplacian_uniform_weighted")?,
                k("laplacian_distance_weighted")?,
            ]
        };
        let buffer =
            DeviceBuffer::upload(&self.cl.context, ocl::core::MEM_READ_WRITE, device_order)?;
        self.buffers.push(("smooth_weight", mem_size(&buffer)));
        self.smooth_weight = Some(SmoothWeight {
            buffer,
            laplacian,
            _program: p,
        });
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::first_bad_weight;

    #[test]
    fn weights_outside_the_unit_interval_are_found() {
        assert_eq!(first_bad_weight(&[0.0, 0.5, 1.0]), None);
        assert_eq!(first_bad_weight(&[0.0, 1.5, -1.0]), Some((1, 1.5)));
        let nan = first_bad_weight(&[1.0, f32::NAN]).expect("NaN is refused");
        assert_eq!(nan.0, 1);
        assert_eq!(first_bad_weight(&[-0.0]), None, "-0 is 0");
        assert!(first_bad_weight(&[f32::INFINITY]).is_some());
    }
}
