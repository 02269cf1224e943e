//! One bracket for a frame's device work on shared buffers (issue 27): acquire → stages →
//! release, on one chain's queue and one profile. [`SharedChain`] owns an interop backend
//! and the [`Chain`] on its buffers and hands out the chain mutably only inside a
//! [`Frame`], so no stage can be enqueued before the acquire or after the release: the
//! order is in the types, not in each caller's discipline.
//!
//! A frame ends in one of three ways:
//! * [`Frame::release`]: waits for the chain's last command, releases, finishes the profile
//!   and returns the bracket's host times;
//! * dropped (a stage failed and `?` left early): released anyway, so GL gets its buffers
//!   back, and the stage's error is what the caller sees;
//! * [`Frame::abandon`]: a stage never finished (a hung user kernel): no release, no wait.

use std::time::Instant;

use crate::compute::{ms_since, Chain, ClContext};
use crate::params::Weights;

use super::{Interop, InteropError, InteropKind};
use crate::render::core::gpu_mesh::VertexBuffers;

/// An interop backend and the chain whose positions and normals are its buffers.
pub struct SharedChain {
    interop: Box<dyn Interop>,
    chain: Chain,
}

/// Host milliseconds of one bracket.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BracketTimes {
    /// `Interop::acquire` (glFinish and the hand-over).
    pub acquire_ms: f64,
    /// From the acquire to the stages' last command complete.
    pub stages_ms: f64,
    /// `Interop::release` alone (the stages were waited for first).
    pub release_ms: f64,
    /// The whole bracket, acquire to the finished profile.
    pub wall_ms: f64,
}

impl SharedChain {
    /// `chain` must be on `interop`'s buffers ([`Chain::on_shared`] or
    /// [`Chain::on_shared_for_client`] with the backend's `cl_positions` and `cl_normals`).
    pub fn new(interop: Box<dyn Interop>, chain: Chain) -> Result<SharedChain, InteropError> {
        if !chain.is_shared() || chain.normals_buffer().as_ptr() != interop.cl_normals().as_ptr() {
            return Err(InteropError::Misuse(
                "a bracket needs a chain on the backend's buffers (Chain::on_shared)".into(),
            ));
        }
        Ok(SharedChain { interop, chain })
    }

    /// Opens a frame: acquires the buffers and makes the chain's first command wait for it.
    pub fn frame<'a>(&'a mut self, gl: &'a glow::Context) -> Result<Frame<'a>, InteropError> {
        self.chain.clear_timings();
        let t0 = Instant::now();
        let acquired = self.interop.acquire(gl)?;
        if let Some(e) = &acquired {
            self.chain.wait_for(e);
        }
        Ok(Frame {
            gl,
            interop: self.interop.as_mut(),
            chain: &mut self.chain,
            t0,
            acquire_ms: ms_since(t0),
            acquired: Instant::now(),
            open: true,
        })
    }

    /// The chain, to read (its timings, buffers, layout); enqueueing needs a [`Frame`].
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// Laplacian weights from the next frame on (nothing is enqueued).
    pub fn set_weights(&mut self, weights: Weights) {
        self.chain.set_weights(weights);
    }

    pub fn interop(&self) -> &dyn Interop {
        self.interop.as_ref()
    }

    pub fn kind(&self) -> InteropKind {
        self.interop.kind()
    }

    pub fn cl(&self) -> &ClContext {
        self.interop.cl()
    }

    pub fn buffers(&self) -> VertexBuffers {
        self.interop.buffers()
    }

    /// Frees GL objects the backend created.
    pub fn destroy(&mut self, gl: &glow::Context) {
        self.interop.destroy(gl);
    }
}

/// One frame's bracket, open: the buffers are CL's until it is released or dropped.
pub struct Frame<'a> {
    gl: &'a glow::Context,
    interop: &'a mut dyn Interop,
    chain: &'a mut Chain,
    t0: Instant,
    acquire_ms: f64,
    /// When the acquire returned (the stages' time starts).
    acquired: Instant,
    /// Not yet released nor abandoned.
    open: bool,
}

impl Frame<'_> {
    /// The chain, to enqueue this frame's stages on (after the acquire, before the release).
    pub fn chain(&mut self) -> &mut Chain {
        self.chain
    }

    /// Waits for the stages, hands the buffers back to GL and finishes the profile (the
    /// chain's timings then hold every launch of the frame).
    pub fn release(mut self) -> anyhow::Result<BracketTimes> {
        self.open = false;
        // Waiting first keeps `release_ms` the release alone (host-copy's blocking read
        // would otherwise hide the kernels in it); every backend waits before GL may draw.
        let waited = match self.chain.last_event() {
            Some(e) => crate::compute::profile::wait(e).map_err(anyhow::Error::from),
            None => Ok(()),
        };
        let stages_ms = ms_since(self.acquired);
        let t1 = Instant::now();
        let last = self.chain.last_event().cloned();
        // Released even when the wait failed, so GL gets its buffers back.
        let released = self.interop.release(self.gl, last.as_ref());
        let release_ms = ms_since(t1);
        waited?;
        released?;
        self.chain.finish()?;
        Ok(BracketTimes {
            acquire_ms: self.acquire_ms,
            stages_ms,
            release_ms,
            wall_ms: ms_since(self.t0),
        })
    }

    /// Gives the frame up without releasing or waiting: a stage never finished, and both
    /// would wait for it (the caller ends the process, see `crate::exit::abandon`).
    pub fn abandon(mut self) {
        self.open = false;
    }
}

impl Drop for Frame<'_> {
    /// A frame left early (a stage's error) still hands the buffers back to GL.
    fn drop(&mut self) {
        if self.open {
            let last = self.chain.last_event().cloned();
            if let Err(e) = self.interop.release(self.gl, last.as_ref()) {
                log::warn!("releasing the buffers after a failed frame: {e}");
            }
        }
    }
}
