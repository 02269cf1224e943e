//! The `mapped` interop backend: zero-copy CL ↔ GL for a **CPU** OpenCL device (PoCL) and any
//! GL whose persistent mappings are host memory (Mesa llvmpipe: CI), without
//! `cl_khr_gl_sharing`.
//!
//! The position and normal VBOs are remade with immutable storage
//! (`glBufferStorage(MAP_READ | MAP_WRITE | MAP_PERSISTENT | MAP_COHERENT)`), the old contents
//! copied in on the GL side, mapped **once** with the same bits, and each mapping is wrapped by
//! `clCreateBuffer(CL_MEM_USE_HOST_PTR)`: on a CPU device the kernels then read and write the
//! very bytes GL draws from. Sync: `glFinish` before the chain (GL is done reading), `clFinish`
//! after it (the writes are in memory before the next draw); the coherent mapping makes them
//! visible to GL without a flush. `../shared/device/probe/mapped_buffer_probe.c` proved the
//! sequence on PoCL 3.1 + Mesa 22.3 (0 mismatches in 1,000 cycles).
//!
//! Refused where the host pointer might not be what GL draws: a GPU CL device
//! (`CL_MEM_USE_HOST_PTR` there may be a cached device copy), no `GL_ARB_buffer_storage`
//! (GL < 4.4), or a failed write/read round trip at creation (CL writes one vertex, GL must
//! read it back; GL's copy must be what CL reads).

use glow::HasContext;
use ocl::core::{self, Event, Mem, MemFlags};

use super::{
    pick_chain_device, Backend, BackendCore, HandOver, InteropError, InteropKind, NoChainDevice,
};
use crate::compute::{ClContext, DeviceChoice, DeviceInfoSummary};
use crate::platform::GlContext;
use crate::render::core::gpu_mesh::{GpuMesh, VertexBuffers};

const KIND: InteropKind = InteropKind::Mapped;

/// The storage and mapping bits: CL reads and writes through the mapping while GL draws.
pub const STORAGE_FLAGS: u32 =
    glow::MAP_READ_BIT | glow::MAP_WRITE_BIT | glow::MAP_PERSISTENT_BIT | glow::MAP_COHERENT_BIT;

fn unavailable(reason: impl ToString) -> InteropError {
    InteropError::unavailable(KIND, reason)
}

/// Why the mapped backend cannot work here.
#[derive(Debug, thiserror::Error)]
pub enum MappedRefusal {
    #[error(transparent)]
    NoDevice(#[from] NoChainDevice),
    #[error(
        "the CL device {} is a {}, not a CPU: CL_MEM_USE_HOST_PTR may give it a device copy, not \
         the memory GL draws from\n  fix: --device pocl (a CPU OpenCL), or a zero-copy GPU backend",
        .name.trim(),
        .kind.trim()
    )]
    NotCpu { name: String, kind: String },
    #[error("GL {version} ({renderer}) has neither GL 4.4 nor GL_ARB_buffer_storage (persistent mappings)")]
    NoBufferStorage { version: String, renderer: String },
    /// glow's message for a refused `glCreateBuffers`.
    #[error("{0}")]
    CreateBuffer(String),
    #[error("glBufferStorage(PERSISTENT | COHERENT): GL error {0:#x}")]
    Storage(u32),
    /// `ptr`: the address the mapping returned (as a number: 0x0 for null).
    #[error("glMapBufferRange(PERSISTENT | COHERENT) returned {ptr:#x}, GL error {error:#x}")]
    Map { ptr: usize, error: u32 },
    #[error("{0}")]
    Cl(#[from] ocl::core::Error),
    #[error(
        "round trip: CL read {cl:?} where GL holds {gl:?}: the host pointer is not GL's storage"
    )]
    ClSawOther { cl: [f32; 4], gl: [f32; 4] },
    #[error(
        "round trip: GL read {gl:?} after CL wrote {cl:?}: CL's writes do not reach GL's storage"
    )]
    GlSawOther { gl: [f32; 4], cl: [f32; 4] },
}

/// Why `dev` cannot run the mapped backend, if it cannot: only a CPU device computes in the
/// host memory `CL_MEM_USE_HOST_PTR` names.
pub fn refuse_device(name: &str, kind: &str) -> Result<(), MappedRefusal> {
    if kind.contains("CPU") {
        Ok(())
    } else {
        Err(MappedRefusal::NotCpu {
            name: name.into(),
            kind: kind.into(),
        })
    }
}

/// Why this GL context cannot give persistent coherent mappings, if it cannot.
fn refuse_gl(gl_ctx: &dyn GlContext) -> Result<(), MappedRefusal> {
    let info = gl_ctx.info();
    let v = info.version;
    if (v.major, v.minor) >= (4, 4)
        || gl_ctx
            .gl()
            .supported_extensions()
            .contains("GL_ARB_buffer_storage")
    {
        Ok(())
    } else {
        Err(MappedRefusal::NoBufferStorage {
            version: info.version_string.clone(),
            renderer: info.renderer.clone(),
        })
    }
}

fn pick(choice: DeviceChoice) -> Result<DeviceInfoSummary, MappedRefusal> {
    let dev = pick_chain_device(choice)?;
    refuse_device(&dev.name, &dev.kind)?;
    Ok(dev)
}

/// Whether the backend would work with this context, without allocating: the CL device's
/// label and the GL renderer, or why not (for `pbrcl info`).
pub fn probe(gl_ctx: &dyn GlContext, choice: DeviceChoice) -> Result<String, MappedRefusal> {
    refuse_gl(gl_ctx)?;
    let dev = pick(choice)?;
    Ok(format!(
        "{} on GL {}",
        dev.label(),
        gl_ctx.info().renderer.trim()
    ))
}

/// One persistently mapped GL buffer.
struct MappedBuffer {
    buffer: glow::Buffer,
    ptr: *mut u8,
}

/// The backend: persistently mapped position and normal VBOs and their CL wrappers.
pub struct Mapped {
    /// Its `[positions, normals]` wrap the mappings. After [`Interop::destroy`] their host
    /// memory is gone: nothing may be enqueued on them (`destroyed` guards `acquire`); releasing
    /// a `CL_MEM_USE_HOST_PTR` buffer does not touch its host memory.
    ///
    /// [`Interop::destroy`]: super::Interop::destroy
    core: BackendCore,
    destroyed: bool,
    mapped: Vec<MappedBuffer>,
}

/// Makes the mapped backend on `mesh`'s position and normal VBOs: new persistently mapped
/// VBOs with the old contents, the VAO pointed at them, the old ones deleted.
pub fn attach(
    gl_ctx: &dyn GlContext,
    choice: DeviceChoice,
    mesh: &mut GpuMesh,
) -> Result<Mapped, InteropError> {
    refuse_gl(gl_ctx).map_err(unavailable)?;
    let dev = pick(choice).map_err(unavailable)?;
    let cl = ClContext::new(&dev)?;
    let gl = gl_ctx.gl();
    let old = mesh.vertex_buffers();
    let bytes = old.bytes.max(16);
    let mut mapped = Vec::with_capacity(2);
    for from in [old.position, old.normal] {
        match map_copy(gl, from, bytes) {
            Ok(m) => mapped.push(m),
            Err(e) => {
                free(gl, &mapped);
                return Err(unavailable(e));
            }
        }
    }
    let mems = match wrap(&cl, &mapped, bytes) {
        Ok(m) => m,
        Err(e) => {
            free(gl, &mapped);
            return Err(e);
        }
    };
    if let Err(why) = round_trip(gl, &cl, &mems, &mapped) {
        drop(mems);
        free(gl, &mapped);
        return Err(unavailable(why));
    }
    let buffers = VertexBuffers {
        position: mapped[0].buffer,
        normal: mapped[1].buffer,
        ..old
    };
    mesh.set_vertex_buffers(gl, buffers.position, buffers.normal);
    // SAFETY: the VAO no longer references the old VBOs; they are this context's names.
    unsafe {
        gl.delete_buffer(old.position);
        gl.delete_buffer(old.normal);
    }
    log::debug!(
        "mapped: {} bytes a buffer at {:p} / {:p}",
        bytes,
        mapped[0].ptr,
        mapped[1].ptr
    );
    Ok(Mapped {
        core: BackendCore::new(KIND, cl, buffers, mems),
        destroyed: false,
        mapped,
    })
}

/// A new buffer with persistent coherent storage of `bytes`, `from`'s contents copied in on
/// the GL side, mapped once.
fn map_copy(
    gl: &glow::Context,
    from: glow::Buffer,
    bytes: usize,
) -> Result<MappedBuffer, MappedRefusal> {
    // SAFETY: a buffer of this context is created, given storage and mapped; the mapping stays
    // valid until `free` unmaps it (persistent). `from` is at least `bytes` long.
    unsafe {
        let buffer = gl.create_buffer().map_err(MappedRefusal::CreateBuffer)?;
        gl.bind_buffer(glow::COPY_WRITE_BUFFER, Some(buffer));
        gl.buffer_storage(glow::COPY_WRITE_BUFFER, bytes as i32, None, STORAGE_FLAGS);
        let e = gl.get_error();
        if e != glow::NO_ERROR {
            gl.bind_buffer(glow::COPY_WRITE_BUFFER, None);
            gl.delete_buffer(buffer);
            return Err(MappedRefusal::Storage(e));
        }
        gl.bind_buffer(glow::COPY_WRITE_BUFFER, None);
        crate::render::core::gpu_extra::gl_copy(gl, from, buffer, bytes);
        gl.bind_buffer(glow::COPY_WRITE_BUFFER, Some(buffer));
        let ptr = gl.map_buffer_range(glow::COPY_WRITE_BUFFER, 0, bytes as i32, STORAGE_FLAGS);
        gl.bind_buffer(glow::COPY_WRITE_BUFFER, None);
        let e = gl.get_error();
        if ptr.is_null() || e != glow::NO_ERROR {
            gl.delete_buffer(buffer);
            return Err(MappedRefusal::Map {
                ptr: ptr as usize,
                error: e,
            });
        }
        // The copy must be in memory before CL reads through the mapping.
        gl.finish();
        Ok(MappedBuffer { buffer, ptr })
    }
}

/// CL buffers over the mappings.
fn wrap(cl: &ClContext, mapped: &[MappedBuffer], bytes: usize) -> Result<[Mem; 2], InteropError> {
    let one = |m: &MappedBuffer| -> Result<Mem, InteropError> {
        // SAFETY: the mapping is `bytes` long, f32-aligned (GL maps at ≥ 64-byte alignment) and
        // outlives the CL buffer: `destroy`/`Drop` release the CL buffers before unmapping.
        unsafe {
            let words = std::slice::from_raw_parts(m.ptr.cast::<f32>(), bytes / 4);
            core::create_buffer(
                &cl.context,
                MemFlags::new().read_write().use_host_ptr(),
                words.len(),
                Some(words),
            )
            .map_err(|e| unavailable(format!("clCreateBuffer(CL_MEM_USE_HOST_PTR): {e}")))
        }
    };
    Ok([one(&mapped[0])?, one(&mapped[1])?])
}

/// CL must read what GL holds, and GL must read what CL writes, through the one mapping:
/// CL reads the first vec4 of each buffer and compares it with GL's; CL writes a sentinel,
/// GL reads it back; the original is restored.
fn round_trip(
    gl: &glow::Context,
    cl: &ClContext,
    mems: &[Mem; 2],
    mapped: &[MappedBuffer],
) -> Result<(), MappedRefusal> {
    const SENTINEL: [f32; 4] = [1.5, -2.25, 3.125, -4.0625];
    for (mem, m) in mems.iter().zip(mapped) {
        let gl_read = |gl: &glow::Context| -> [f32; 4] {
            let mut b = [0u8; 16];
            // SAFETY: 16 bytes of a buffer at least 16 long.
            unsafe {
                gl.bind_buffer(glow::COPY_READ_BUFFER, Some(m.buffer));
                gl.get_buffer_sub_data(glow::COPY_READ_BUFFER, 0, &mut b);
                gl.bind_buffer(glow::COPY_READ_BUFFER, None);
            }
            std::array::from_fn(|i| {
                f32::from_ne_bytes([b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]])
            })
        };
        // A blocking write of 4 floats at the buffer's start, finished.
        let cl_write = |v: &[f32; 4]| -> Result<(), ocl::core::Error> {
            // SAFETY: a blocking transfer of 4 floats within the buffer, from a live array.
            unsafe {
                core::enqueue_write_buffer(
                    &cl.queue,
                    mem,
                    true,
                    0,
                    v,
                    None::<Event>,
                    None::<&mut Event>,
                )?;
            }
            core::finish(&cl.queue)
        };
        let original = gl_read(gl);
        let mut cl_saw = [0f32; 4];
        // SAFETY: blocking transfers of 4 floats within the buffer, into/from live arrays.
        unsafe {
            core::enqueue_read_buffer(
                &cl.queue,
                mem,
                true,
                0,
                &mut cl_saw,
                None::<Event>,
                None::<&mut Event>,
            )?;
        }
        if cl_saw.map(f32::to_bits) != original.map(f32::to_bits) {
            return Err(MappedRefusal::ClSawOther {
                cl: cl_saw,
                gl: original,
            });
        }
        cl_write(&SENTINEL)?;
        let gl_saw = gl_read(gl);
        cl_write(&original)?;
        if gl_saw.map(f32::to_bits) != SENTINEL.map(f32::to_bits) {
            return Err(MappedRefusal::GlSawOther {
                gl: gl_saw,
                cl: SENTINEL,
            });
        }
    }
    Ok(())
}

/// Unmaps and deletes the buffers.
fn free(gl: &glow::Context, mapped: &[MappedBuffer]) {
    for m in mapped {
        // SAFETY: names of this context, mapped by `map_copy`; unmapped and deleted once.
        unsafe {
            gl.bind_buffer(glow::COPY_WRITE_BUFFER, Some(m.buffer));
            gl.unmap_buffer(glow::COPY_WRITE_BUFFER);
            gl.bind_buffer(glow::COPY_WRITE_BUFFER, None);
            gl.delete_buffer(m.buffer);
        }
    }
}

impl Backend for Mapped {
    type Mems = [Mem; 2];
    fn core(&self) -> &BackendCore {
        &self.core
    }

    /// `glFinish`: GL has finished reading the buffers before CL writes them.
    fn hand_to_cl(&mut self, gl: &glow::Context) -> HandOver {
        if self.destroyed {
            return Err(InteropError::Misuse("acquire after destroy".into()));
        }
        // SAFETY: a current context; glFinish has no preconditions.
        unsafe { gl.finish() };
        Ok(None)
    }

    /// `clFinish` after `after`: every write is in the coherent mapping before GL draws.
    fn hand_to_gl(&mut self, _gl: &glow::Context, after: Option<&Event>) -> HandOver {
        if let Some(e) = after {
            core::wait_for_event(e)?;
        }
        core::finish(&self.core.cl.queue)?;
        Ok(None)
    }

    /// Finishes CL, then unmaps and deletes the GL buffers (the mesh must not draw them
    /// afterwards, and the CL wrappers are never used again).
    fn destroy_gl(&mut self, gl: &glow::Context) {
        if self.destroyed {
            return;
        }
        let _ = core::finish(&self.core.cl.queue);
        self.destroyed = true;
        free(gl, &self.mapped);
        self.mapped.clear();
    }
}

impl Drop for Mapped {
    /// Without `destroy` (no GL context at hand) the CL side still finishes before its
    /// buffers go; the GL buffers are left to their owner, the mesh.
    fn drop(&mut self) {
        let _ = core::finish(&self.core.cl.queue);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_cpu_devices_are_accepted() {
        assert!(refuse_device("pthread-Intel", "CPU").is_ok());
        let e = refuse_device("NVIDIA H100", "GPU").unwrap_err().to_string();
        assert!(
            e.contains("not a CPU") && e.contains("fix: --device pocl"),
            "{e}"
        );
    }
}
