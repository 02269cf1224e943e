//! The `external-memory` interop backend: zero-copy CL ↔ GL without `cl_khr_gl_sharing`.
//!
//! Vulkan ([`super::vulkan`]) allocates device-local memory on the GPU whose UUID GL
//! (`GL_DEVICE_UUID_EXT`) and CL (`CL_DEVICE_UUID_KHR`) both report, and exports it twice as an
//! opaque fd. GL imports one fd (`glCreateMemoryObjectsEXT`, `glImportMemoryFdEXT`) as the
//! storage of a new VBO (`glNamedBufferStorageMemEXT`) and the old VBO's contents are copied
//! in; CL imports the other (`clCreateBufferWithProperties` with
//! `CL_EXTERNAL_MEMORY_HANDLE_OPAQUE_FD_KHR` and `CL_DEVICE_HANDLE_LIST_KHR`). Each frame CL
//! brackets its use with `clEnqueueAcquire/ReleaseExternalMemObjectsKHR`; GL and CL are
//! ordered by `glFinish` before acquire and a wait on the release event after it.
//!
//! The call sequence was first proved on the H100 (driver 580) by a C probe kept outside this
//! repository; `pbrcl interop-probe` (src/cli/interop_probe.rs, run by
//! `scripts/device/interop.sh`) checks it on the GPU machines now. Every refusal (no Vulkan
//! loader, no UUID match, a missing GL or CL extension or entry point) is an
//! [`InteropError::Unavailable`] that names the reason.
//!
//! File descriptors: a successful GL import owns its fd (EXT_memory_object_fd). OpenCL's
//! extension does not say whether an import takes the fd, and NVIDIA's CUDA-based import does
//! take it (as `cudaImportExternalMemory` does), so after a successful CL import pbrcl neither
//! closes nor reuses it; failed imports close theirs.
//!
//! Files: `gl.rs` loads the `GL_EXT_memory_object(_fd)` entry points and imports an fd as a
//! buffer; `cl.rs` loads `cl_khr_external_memory` and queries the CL device; this file is the
//! backend that ties them to a Vulkan allocation.
//!
//! What may import it: [`super`] (the backend choice) only.

mod cl;
mod gl;

pub use crate::render::core::gpu_extra::gl_copy;

use std::mem::ManuallyDrop;

use glow::HasContext;
use ocl::core::{Event, Mem};

pub use cl::{
    cl_device_uuid, cl_imports_opaque_fd, cl_status_name, import_properties, ClExternalFns,
    ClRefusal, CL_DEVICE_EXTERNAL_MEMORY_IMPORT_HANDLE_TYPES_KHR, CL_DEVICE_HANDLE_LIST_END_KHR,
    CL_DEVICE_HANDLE_LIST_KHR, CL_DEVICE_UUID_KHR, CL_EXTENSIONS,
    CL_EXTERNAL_MEMORY_HANDLE_OPAQUE_FD_KHR,
};
pub use gl::{
    gl_import, gl_loader_for, GlImportedBuffer, GlLoader, GlMemoryFns, GlRefusal,
    GL_DEDICATED_MEMORY_OBJECT_EXT, GL_DEVICE_UUID_EXT, GL_EXTENSIONS,
    GL_HANDLE_TYPE_OPAQUE_FD_EXT, GL_NUM_DEVICE_UUIDS_EXT,
};

use super::vulkan::{uuid_hex, ExportableBuffer, Uuid, VulkanDevice, VulkanError};
use super::{Backend, BackendCore, HandOver, InteropError, InteropKind};
use crate::compute::{device, ClContext, ComputeError, DeviceChoice, DeviceInfoSummary};
use crate::platform::GlContext;
use crate::render::core::gpu_mesh::{GpuMesh, VertexBuffers};
use cl::cl_error;

const KIND: InteropKind = InteropKind::ExternalMemory;

fn unavailable(reason: impl ToString) -> InteropError {
    InteropError::unavailable(KIND, reason)
}

/// Why external-memory cannot work here.
#[derive(Debug, thiserror::Error)]
pub enum ExternalRefusal {
    #[error("--device cpu runs no OpenCL, so nothing can import the memory")]
    CpuChoice,
    #[error("PoCL has no cl_khr_external_memory_opaque_fd (use --device gpu or auto)")]
    PoclChoice,
    /// `why`: each listed device's reason.
    #[error(
        "no OpenCL device is the GL device (GL UUID {}) with opaque-fd import: {}",
        .gl_uuids.iter().map(uuid_hex).collect::<Vec<_>>().join(", "),
        if .why.is_empty() {
            "no OpenCL devices".to_string()
        } else {
            .why.iter().map(ToString::to_string).collect::<Vec<_>>().join("; ")
        }
    )]
    NoMatch {
        gl_uuids: Vec<Uuid>,
        why: Vec<DeviceMismatch>,
    },
    #[error(transparent)]
    Gl(#[from] GlRefusal),
    #[error(transparent)]
    Cl(#[from] ClRefusal),
    #[error(transparent)]
    Devices(#[from] ComputeError),
    #[error(transparent)]
    Vulkan(#[from] VulkanError),
}

/// Why one CL device is not the GL device's twin.
#[derive(Debug, thiserror::Error)]
pub enum DeviceMismatch {
    /// `device`: its label.
    #[error("{device}: no cl_khr_device_uuid")]
    NoUuid { device: String },
    #[error("{device}: UUID {} is not the GL device's", uuid_hex(.uuid))]
    OtherUuid { device: String, uuid: Uuid },
    #[error(transparent)]
    Import(ClRefusal),
}

/// The CL device for `choice` that is the GL device (same UUID) and imports opaque fds.
pub fn pick_device(
    choice: DeviceChoice,
    gl_uuids: &[Uuid],
    devices: &[DeviceInfoSummary],
) -> Result<DeviceInfoSummary, ExternalRefusal> {
    match choice {
        DeviceChoice::Cpu => return Err(ExternalRefusal::CpuChoice),
        DeviceChoice::Pocl => return Err(ExternalRefusal::PoclChoice),
        DeviceChoice::Auto | DeviceChoice::Gpu => {}
    }
    let mut why = Vec::new();
    for d in devices {
        match cl_device_uuid(d) {
            None => why.push(DeviceMismatch::NoUuid { device: d.label() }),
            Some(u) if !gl_uuids.contains(&u) => why.push(DeviceMismatch::OtherUuid {
                device: d.label(),
                uuid: u,
            }),
            Some(_) => match cl_imports_opaque_fd(d) {
                Ok(()) => return Ok(d.clone()),
                Err(e) => why.push(DeviceMismatch::Import(e)),
            },
        }
    }
    Err(ExternalRefusal::NoMatch {
        gl_uuids: gl_uuids.to_vec(),
        why,
    })
}

/// Whether the backend would work with this context, without allocating: the CL device's
/// label, or why not (for `pbrcl info`).
pub fn probe(gl_ctx: &dyn GlContext, choice: DeviceChoice) -> Result<String, ExternalRefusal> {
    let gl = gl_ctx.gl();
    let loader = gl_loader_for(gl_ctx)?;
    let fns = GlMemoryFns::load(gl, &loader)?;
    let uuids = fns.device_uuids(gl);
    let devices = device::list()?;
    let dev = pick_device(choice, &uuids, &devices)?;
    let uuid = cl_device_uuid(&dev).unwrap_or_default();
    let vk = VulkanDevice::with_uuid(&uuid).map_err(ExternalRefusal::Vulkan)?;
    Ok(format!("{} (Vulkan: {})", dev.label(), vk.summary().name))
}

/// One shared buffer: the Vulkan allocation and its GL and CL imports.
struct Shared {
    vk: ExportableBuffer,
    gl: GlImportedBuffer,
}

/// The backend: imported position and normal VBOs, their CL twins, and the Vulkan memory.
pub struct ExternalMemory {
    /// Its `[positions, normals]` are dropped first (see `Drop`); its `cl` (queue, context)
    /// drops after `Drop::drop`, before `vulkan`.
    core: BackendCore<ManuallyDrop<[Mem; 2]>>,
    cl_fns: ClExternalFns,
    gl_fns: GlMemoryFns,
    shared: Vec<Shared>,
    gl_destroyed: bool,
    vulkan: VulkanDevice,
}

impl ExternalMemory {
    /// `clEnqueueAcquireExternalMemObjectsKHR`, or with `release`
    /// `clEnqueueReleaseExternalMemObjectsKHR`, on both buffers after `after`.
    fn enqueue_hand_over(
        &self,
        release: bool,
        after: Option<&Event>,
    ) -> Result<Event, InteropError> {
        let (f, call) = if release {
            (self.cl_fns.release, "clEnqueueReleaseExternalMemObjectsKHR")
        } else {
            (self.cl_fns.acquire, "clEnqueueAcquireExternalMemObjectsKHR")
        };
        let (queue, mems) = (&self.core.cl.queue, &self.core.mems);
        self.cl_fns
            .enqueue(f, queue, mems, after)
            .map_err(|s| cl_error(call, s))
    }

    /// Makes shared storage for `buffers`' position and normal VBOs and copies their current
    /// contents in. The caller points the mesh at [`ExternalMemory::buffers`] (see
    /// [`attach`]); the old VBOs are left alone.
    pub fn new(
        gl_ctx: &dyn GlContext,
        choice: DeviceChoice,
        buffers: VertexBuffers,
    ) -> Result<ExternalMemory, InteropError> {
        let loader = gl_loader_for(gl_ctx).map_err(unavailable)?;
        Self::with_loader(gl_ctx.gl(), &loader, choice, buffers)
    }

    /// As [`ExternalMemory::new`] with an explicit GL loader.
    pub fn with_loader(
        gl: &glow::Context,
        loader: GlLoader,
        choice: DeviceChoice,
        buffers: VertexBuffers,
    ) -> Result<ExternalMemory, InteropError> {
        // Cheapest refusals first: the CL device, then GL, then Vulkan.
        if let DeviceChoice::Cpu | DeviceChoice::Pocl = choice {
            return Err(unavailable(pick_device(choice, &[], &[]).unwrap_err()));
        }
        let devices = device::list().map_err(|e| unavailable(e.to_string()))?;
        if !devices.iter().any(|d| cl_imports_opaque_fd(d).is_ok()) {
            let why: Vec<String> = devices
                .iter()
                .filter_map(|d| cl_imports_opaque_fd(d).err().map(|e| e.to_string()))
                .collect();
            return Err(unavailable(format!(
                "no OpenCL device imports opaque fds ({})",
                why.join("; ")
            )));
        }
        let gl_fns = GlMemoryFns::load(gl, loader).map_err(unavailable)?;
        let uuids = gl_fns.device_uuids(gl);
        let dev = pick_device(choice, &uuids, &devices).map_err(unavailable)?;
        let uuid = cl_device_uuid(&dev).unwrap_or_default();
        let cl_fns = ClExternalFns::load(&dev.platform_id).map_err(unavailable)?;
        let vulkan = VulkanDevice::with_uuid(&uuid).map_err(unavailable)?;
        let cl = ClContext::new(&dev)?;
        log::info!(
            "external-memory: GL, CL ({}) and Vulkan ({}) share UUID {}",
            dev.label(),
            vulkan.summary().name,
            uuid_hex(&uuid)
        );

        let bytes = buffers.bytes.max(16);
        let mut shared: Vec<Shared> = Vec::with_capacity(2);
        let mut mems: Vec<Mem> = Vec::with_capacity(2);
        let result = (|| -> Result<(), ExternalRefusal> {
            for old in [buffers.position, buffers.normal] {
                let vk = vulkan
                    .allocate_exportable(bytes as u64)
                    .map_err(ExternalRefusal::Vulkan)?;
                let (gl_fd, cl_fd) = match (vulkan.export_fd(&vk), vulkan.export_fd(&vk)) {
                    (Ok(a), Ok(b)) => (a, b),
                    (Err(e), _) | (_, Err(e)) => {
                        vulkan.free(vk);
                        return Err(ExternalRefusal::Vulkan(e));
                    }
                };
                let imported =
                    match gl_import(gl, &gl_fns, gl_fd, vk.allocation_size, bytes, vk.dedicated) {
                        Ok(i) => i,
                        Err(e) => {
                            vulkan.free(vk);
                            return Err(e.into());
                        }
                    };
                if buffers.bytes > 0 {
                    gl_copy(gl, old, imported.buffer, buffers.bytes);
                }
                shared.push(Shared { vk, gl: imported });
                mems.push(cl_fns.import(&cl.context, dev.device_id.as_raw(), cl_fd, bytes)?);
            }
            // SAFETY: a current context; the copies must land before CL first reads.
            unsafe { gl.finish() };
            Ok(())
        })();
        if let Err(e) = result {
            drop(mems);
            for s in shared {
                // SAFETY: names made above on this (current) context.
                unsafe { gl.delete_buffer(s.gl.buffer) };
                gl_fns.delete_memory_object(s.gl.memory_object);
                vulkan.free(s.vk);
            }
            return Err(unavailable(e));
        }
        let mut it = mems.into_iter();
        let (Some(p), Some(n)) = (it.next(), it.next()) else {
            return Err(InteropError::Misuse("two imports expected".into()));
        };
        let buffers = VertexBuffers {
            position: shared[0].gl.buffer,
            normal: shared[1].gl.buffer,
            ..buffers
        };
        Ok(ExternalMemory {
            core: BackendCore::new(KIND, cl, buffers, ManuallyDrop::new([p, n])),
            cl_fns,
            gl_fns,
            shared,
            gl_destroyed: false,
            vulkan,
        })
    }

    /// The Vulkan device the memory lives on.
    pub fn vulkan_device_name(&self) -> &str {
        &self.vulkan.summary().name
    }
}

/// Creates the backend for `mesh`, points the mesh's VAO at the imported buffers and deletes
/// the old position and normal VBOs (nothing else uses them).
pub fn attach(
    gl_ctx: &dyn GlContext,
    choice: DeviceChoice,
    mesh: &mut GpuMesh,
) -> Result<ExternalMemory, InteropError> {
    let old = mesh.vertex_buffers();
    let em = ExternalMemory::new(gl_ctx, choice, old)?;
    let gl = gl_ctx.gl();
    let new = em.core.buffers;
    mesh.set_vertex_buffers(gl, new.position, new.normal);
    // SAFETY: the VAO no longer references the old VBOs; they are this context's names.
    unsafe {
        gl.delete_buffer(old.position);
        gl.delete_buffer(old.normal);
    }
    Ok(em)
}

impl Backend for ExternalMemory {
    type Mems = ManuallyDrop<[Mem; 2]>;
    fn core(&self) -> &BackendCore<Self::Mems> {
        &self.core
    }

    /// `glFinish` (GL is done with the buffers), then `clEnqueueAcquireExternalMemObjectsKHR`.
    fn hand_to_cl(&mut self, gl: &glow::Context) -> HandOver {
        // SAFETY: a current context; glFinish has no preconditions.
        unsafe { gl.finish() };
        let ev = self.enqueue_hand_over(false, None)?;
        Ok((!ev.is_null()).then_some(ev))
    }

    /// `clEnqueueReleaseExternalMemObjectsKHR` after `after`, then waits for it: GL commands
    /// issued after this see every CL write.
    fn hand_to_gl(&mut self, _gl: &glow::Context, after: Option<&Event>) -> HandOver {
        let ev = self.enqueue_hand_over(true, after)?;
        ocl::core::finish(&self.core.cl.queue)?;
        Ok((!ev.is_null()).then_some(ev))
    }

    /// Deletes the imported buffers and their memory objects (the mesh must not draw them
    /// afterwards).
    fn destroy_gl(&mut self, gl: &glow::Context) {
        if self.gl_destroyed {
            return;
        }
        self.gl_destroyed = true;
        for s in &self.shared {
            // SAFETY: names of this context, deleted once (guarded by `gl_destroyed`).
            unsafe { gl.delete_buffer(s.gl.buffer) };
            self.gl_fns.delete_memory_object(s.gl.memory_object);
        }
    }
}

impl Drop for ExternalMemory {
    /// CL first (finish, release if still acquired, drop the mems), then the GL memory objects
    /// if `destroy` did not run (buffers are left to their owner: the mesh), then Vulkan.
    fn drop(&mut self) {
        let queue = &self.core.cl.queue;
        let _ = ocl::core::finish(queue);
        if self.core.acquired.get() {
            let _ = self
                .cl_fns
                .enqueue(self.cl_fns.release, queue, &self.core.mems, None);
            let _ = ocl::core::finish(queue);
        }
        // SAFETY: dropped exactly once, here; never used afterwards.
        unsafe { ManuallyDrop::drop(&mut self.core.mems) };
        if !self.gl_destroyed {
            log::debug!("external-memory dropped without destroy(gl): deleting memory objects");
            for s in &self.shared {
                self.gl_fns.delete_memory_object(s.gl.memory_object);
            }
        }
        for s in self.shared.drain(..) {
            self.vulkan.free(s.vk);
        }
        // `cl` (queue, context) then `vulkan` (device, instance, loader) drop after this.
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_and_pocl_choices_are_refused_by_name() {
        let e = pick_device(DeviceChoice::Pocl, &[], &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("cl_khr_external_memory_opaque_fd"), "{e}");
        let e = pick_device(DeviceChoice::Cpu, &[], &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("--device cpu"), "{e}");
        let e = pick_device(DeviceChoice::Auto, &[[1; 16]], &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("01010101"), "{e}");
    }
}
