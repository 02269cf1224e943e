//! A chain on memory it does not own: the interop backend's CL views of the GL position and
//! normal VBOs (render vertices, the welded ones first and in order, then UV-seam copies).

use ocl::core::{CommandQueue, Event, Mem};

use crate::compute::buffers::{self, mem_size, DeviceBuffer};
use crate::compute::context::ClContext;
use crate::compute::error::{ComputeError, SharedError};

/// The interop backend's buffers a chain works in (see [`super::Chain::on_shared`]).
pub struct SharedBuffers<'a> {
    /// `vec4` f32 positions of `position_of.len()` render vertices.
    pub positions: &'a Mem,
    /// `vec4` f32 normals, same count.
    pub normals: &'a Mem,
    /// For each render vertex, the welded position it shows (`position_of[i] == i` for the
    /// welded ones, which come first).
    pub position_of: &'a [u32],
}

/// What a chain on shared buffers keeps beyond a plain one.
pub(crate) struct Shared {
    /// Render vertices in the shared buffers (≥ `n`).
    pub render_count: usize,
    /// The welded position of each seam copy (render vertex `n + e`).
    pub seam_sources: DeviceBuffer<u32>,
    /// The welded positions at creation, `vec4` f32 relative to the centre, for `reset`.
    pub initial: Vec<f32>,
}

impl Shared {
    /// For `positions` (welded, in the buffers' order) stored relative to `centre` in buffers
    /// of `position_of.len()` render vertices (checked by [`check_shared`]).
    pub fn new(
        ctx: &ClContext,
        positions: &[[f64; 3]],
        centre: [f64; 3],
        position_of: &[u32],
    ) -> Result<Shared, ComputeError> {
        Ok(Shared {
            render_count: position_of.len(),
            seam_sources: buffers::upload_u32(&ctx.context, &position_of[positions.len()..])?,
            initial: buffers::real4_words(positions, centre, |x| x as f32),
        })
    }

    /// Seam copies beyond the `n` welded vertices.
    pub fn seams(&self, n: usize) -> usize {
        self.render_count - n
    }

    /// Writes the initial positions into the shared `positions` and "up" into `normals`
    /// (blocking, after `wait`): the start of a reset.
    pub fn restore(
        &self,
        queue: &CommandQueue,
        positions: &Mem,
        normals: &Mem,
        n: usize,
        wait: Option<&Event>,
    ) -> Result<(), ComputeError> {
        if n == 0 {
            return Ok(());
        }
        let up: Vec<f32> = [0.0f32, 0.0, 1.0, 0.0].repeat(n);
        // Both buffers hold at least `n` render vertices (`check_shared`).
        buffers::write(queue, positions, &self.initial, wait)?;
        buffers::write(queue, normals, &up, None)
    }

    /// Device bytes of what it allocated itself.
    pub fn bytes(&self) -> u64 {
        mem_size(&self.seam_sources)
    }
}

/// Checks that `shared` fits `n` welded positions: at least `n` render vertices, the welded
/// ones first and in order, seam copies naming welded positions, buffers big enough.
pub fn check_shared(n: usize, shared: &SharedBuffers) -> Result<(), ComputeError> {
    let render = shared.position_of.len();
    let bad = |e: SharedError| Err(ComputeError::Shared(e));
    if render < n {
        return bad(SharedError::TooFewVertices { render, welded: n });
    }
    if let Some(i) = (0..n).find(|&i| shared.position_of[i] as usize != i) {
        return bad(SharedError::NotWeldedFirst(i));
    }
    if let Some(&s) = shared.position_of[n..].iter().find(|&&s| s as usize >= n) {
        return bad(SharedError::SeamOutOfRange {
            seam_source: s,
            welded: n,
        });
    }
    for (what, mem) in [("positions", shared.positions), ("normals", shared.normals)] {
        let bytes = mem_size(mem) as usize;
        if bytes < render * 16 {
            return bad(SharedError::BufferTooSmall {
                what,
                bytes,
                vertices: render,
                needed: render * 16,
            });
        }
    }
    Ok(())
}
