//! What the four backends share: the CL context, the two CL buffers, the GL buffer names and
//! the acquire/release state, with the [`Interop`] accessors and misuse guards written once.
//! A backend implements [`Backend`] (its own hand-over steps) and gets [`Interop`] from the
//! blanket impl below.

use std::cell::Cell;
use std::mem::ManuallyDrop;

use ocl::core::{Event, Mem};

use super::{HandOver, Interop, InteropError, InteropKind};
use crate::compute::ClContext;
use crate::render::core::gpu_mesh::VertexBuffers;

/// The state every backend holds. `M` is `[positions, normals]`; external-memory keeps them in
/// a [`ManuallyDrop`] because they must go before the Vulkan memory they import.
pub struct BackendCore<M = [Mem; 2]> {
    pub(crate) kind: InteropKind,
    pub(crate) mems: M,
    pub(crate) cl: ClContext,
    pub(crate) buffers: VertexBuffers,
    /// Between a successful `acquire` and the next `release`. A `Cell`, so that one shared
    /// accessor serves the guards too.
    pub(crate) acquired: Cell<bool>,
}

impl<M> BackendCore<M> {
    /// A core not acquired.
    pub fn new(
        kind: InteropKind,
        cl: ClContext,
        buffers: VertexBuffers,
        mems: M,
    ) -> BackendCore<M> {
        BackendCore {
            kind,
            mems,
            cl,
            buffers,
            acquired: Cell::new(false),
        }
    }
}

/// How a backend stores its two CL buffers.
pub trait MemPair {
    /// `[positions, normals]`.
    fn pair(&self) -> &[Mem; 2];
}

impl MemPair for [Mem; 2] {
    fn pair(&self) -> &[Mem; 2] {
        self
    }
}

impl MemPair for ManuallyDrop<[Mem; 2]> {
    fn pair(&self) -> &[Mem; 2] {
        self
    }
}

/// What differs between backends: the steps that hand the buffers to CL and back. The misuse
/// guards (acquire twice, release without acquire) run before these and keep
/// [`BackendCore::acquired`].
pub trait Backend {
    /// How the CL buffers are stored.
    type Mems: MemPair;
    fn core(&self) -> &BackendCore<Self::Mems>;
    /// [`Interop::acquire`] once the guard passed; `Ok` marks the buffers acquired, an error
    /// leaves them GL's.
    fn hand_to_cl(&mut self, gl: &glow::Context) -> HandOver;
    /// [`Interop::release`] once the guard passed, with the buffers already marked released
    /// (a backend whose hand-back command itself failed marks them acquired again).
    fn hand_to_gl(&mut self, gl: &glow::Context, after: Option<&Event>) -> HandOver;
    /// [`Interop::destroy`]; default: nothing to free.
    fn destroy_gl(&mut self, _gl: &glow::Context) {}
}

impl<B: Backend> Interop for B {
    fn kind(&self) -> InteropKind {
        self.core().kind
    }
    fn cl(&self) -> &ClContext {
        &self.core().cl
    }
    fn buffers(&self) -> VertexBuffers {
        self.core().buffers
    }
    fn cl_positions(&self) -> &Mem {
        &self.core().mems.pair()[0]
    }
    fn cl_normals(&self) -> &Mem {
        &self.core().mems.pair()[1]
    }

    fn acquire(&mut self, gl: &glow::Context) -> HandOver {
        if self.core().acquired.get() {
            return Err(InteropError::Misuse("acquire twice without release".into()));
        }
        let event = self.hand_to_cl(gl)?;
        self.core().acquired.set(true);
        Ok(event)
    }

    fn release(&mut self, gl: &glow::Context, after: Option<&Event>) -> HandOver {
        if !self.core().acquired.get() {
            return Err(InteropError::Misuse("release without acquire".into()));
        }
        self.core().acquired.set(false);
        self.hand_to_gl(gl, after)
    }

    fn destroy(&mut self, gl: &glow::Context) {
        self.destroy_gl(gl);
    }
}
