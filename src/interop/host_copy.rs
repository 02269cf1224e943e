//! The fallback interop backend: plain CL buffers that stand in for the GL VBOs; `release`
//! reads them back and writes them into the VBOs with `glBufferSubData`. Works with any CL
//! and any GL (PoCL + llvmpipe in CI), at the price of two transfers through the host a frame.

use ocl::core::{self, Event, Mem, MemFlags};

use super::{
    pick_chain_device as pick, Backend, BackendCore, HandOver, InteropError, InteropKind,
    NoChainDevice,
};
use crate::compute::{ClContext, DeviceChoice};
use crate::platform::GlContext;
use crate::render::VertexBuffers;

const KIND: InteropKind = InteropKind::HostCopy;

/// The CL device host-copy would use, or why there is none.
pub fn probe(choice: DeviceChoice) -> Result<String, NoChainDevice> {
    pick(choice).map(|d| d.label())
}

/// CL copies of the position and normal VBOs, and a host staging area for the copy back.
pub struct HostCopy {
    core: BackendCore,
    staging: Vec<u8>,
}

impl HostCopy {
    /// CL buffers on the device `choice` picks, filled from the VBOs' current contents.
    pub fn new(
        gl_ctx: &dyn GlContext,
        choice: DeviceChoice,
        buffers: VertexBuffers,
    ) -> Result<HostCopy, InteropError> {
        let dev = pick(choice).map_err(|r| InteropError::unavailable(KIND, r))?;
        let cl = ClContext::new(&dev)?;
        let gl = gl_ctx.gl();
        let mut staging = vec![0u8; buffers.bytes.max(16)];
        let mut upload = |vbo: glow::Buffer| -> Result<Mem, InteropError> {
            read_vbo(gl, vbo, &mut staging[..buffers.bytes]);
            let words: Vec<f32> = staging
                .chunks_exact(4)
                .map(|b| f32::from_ne_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            // SAFETY: `words` outlives the call; CL copies it (COPY_HOST_PTR).
            Ok(unsafe {
                core::create_buffer(
                    &cl.context,
                    MemFlags::new().read_write().copy_host_ptr(),
                    words.len(),
                    Some(&words),
                )?
            })
        };
        let mems = [upload(buffers.position)?, upload(buffers.normal)?];
        Ok(HostCopy {
            core: BackendCore::new(KIND, cl, buffers, mems),
            staging,
        })
    }
}

/// `glGetBufferSubData` of the first `dst.len()` bytes of `vbo`.
fn read_vbo(gl: &glow::Context, vbo: glow::Buffer, dst: &mut [u8]) {
    use glow::HasContext;
    // SAFETY: `dst` is no longer than the buffer (`VertexBuffers::bytes`).
    unsafe {
        gl.bind_buffer(glow::ARRAY_BUFFER, Some(vbo));
        gl.get_buffer_sub_data(glow::ARRAY_BUFFER, 0, dst);
        gl.bind_buffer(glow::ARRAY_BUFFER, None);
    }
}

impl Backend for HostCopy {
    type Mems = [Mem; 2];
    fn core(&self) -> &BackendCore {
        &self.core
    }

    /// Nothing to hand over: the CL buffers are always CL's.
    fn hand_to_cl(&mut self, _gl: &glow::Context) -> HandOver {
        Ok(None)
    }

    /// Blocking reads after `after`, then `glBufferSubData` into each VBO. Returns the last
    /// read's event.
    fn hand_to_gl(&mut self, gl: &glow::Context, after: Option<&Event>) -> HandOver {
        use glow::HasContext;
        let HostCopy {
            core: state,
            staging,
        } = self;
        let bytes = state.buffers.bytes;
        let mut last = None;
        for (mem, vbo) in state
            .mems
            .iter()
            .zip([state.buffers.position, state.buffers.normal])
        {
            let dst = &mut staging[..bytes];
            let mut event = Event::null();
            // SAFETY: blocking read into a live slice of exactly the buffer's size.
            unsafe {
                core::enqueue_read_buffer(
                    &state.cl.queue,
                    mem,
                    true,
                    0,
                    dst,
                    after,
                    Some(&mut event),
                )?;
                gl.bind_buffer(glow::ARRAY_BUFFER, Some(vbo));
                gl.buffer_sub_data_u8_slice(glow::ARRAY_BUFFER, 0, dst);
            }
            last = Some(event);
        }
        // SAFETY: unbinding is always valid.
        unsafe { gl.bind_buffer(glow::ARRAY_BUFFER, None) };
        Ok(last)
    }
}
