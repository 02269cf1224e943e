//! The external-memory backend where no GPU is: refusals are clean errors that name the
//! missing piece, and — on Mesa's lavapipe (Vulkan) + llvmpipe (GL), which `make test` installs
//! and which report the same device UUID — the Vulkan export half runs and GL's import is
//! asserted up to the exact call where Mesa 22.3 stops. The whole path (Vulkan export, GL
//! import, CL import: PoCL has no `cl_khr_external_memory`) needs a GPU: those tests are
//! `#[ignore]`d here and run by `scripts/device/ignored-tests.sh` (and `interop.sh`).

use glow::HasContext;
use pbrcl::compute::{device, DeviceChoice};
use pbrcl::interop::external_memory::{
    cl_imports_opaque_fd, gl_copy, gl_import, gl_loader_for, ExternalMemory, GlMemoryFns,
};
use pbrcl::interop::vulkan::{uuid_hex, VulkanDevice};
use pbrcl::interop::{self, Interop, InteropChoice, InteropError, InteropKind};
use pbrcl::mesh::generate;
use pbrcl::platform::{GlBackend, GlContext, HeadlessContext};
use pbrcl::render::GpuMesh;

/// The headless EGL context; a machine without one fails with the fix instead of skipping.
fn egl() -> HeadlessContext {
    HeadlessContext::new(GlBackend::Egl).unwrap_or_else(|e| {
        panic!(
            "these tests need an EGL device context (Mesa's llvmpipe: `make test` installs \
             libegl-mesa0 libgl1-mesa-dri): {e}"
        )
    })
}

fn reason(e: InteropError) -> String {
    match e {
        InteropError::Unavailable { kind, reason } => {
            assert_eq!(kind, InteropKind::ExternalMemory);
            reason
        }
        other => panic!("expected a refusal, got {other}"),
    }
}

#[test]
fn pocl_and_cpu_choices_are_refused_with_the_reason() {
    let ctx = egl();
    let gl = ctx.gl();
    let mesh = generate::icosphere(1, 1.0);
    let gpu = GpuMesh::upload(gl, &mesh).expect("upload");
    for (choice, needle) in [
        (DeviceChoice::Pocl, "cl_khr_external_memory_opaque_fd"),
        (DeviceChoice::Cpu, "--device cpu"),
    ] {
        let e = ExternalMemory::new(&ctx, choice, gpu.vertex_buffers())
            .err()
            .expect("refused");
        let r = reason(e);
        assert!(r.contains(needle), "{choice:?}: {r}");
    }
    gpu.destroy(gl);
}

/// Auto refuses exactly when no OpenCL device here imports opaque fds (CI: PoCL only), and
/// the refusal names each device with what it lacks.
#[test]
fn auto_refuses_exactly_when_no_cl_device_imports_opaque_fds() {
    let ctx = egl();
    let gl = ctx.gl();
    let mesh = generate::icosphere(1, 1.0);
    let gpu = GpuMesh::upload(gl, &mesh).expect("upload");
    let devices = device::list().expect("OpenCL platforms (PoCL at least)");
    let lacking: Vec<String> = devices
        .iter()
        .filter_map(|d| cl_imports_opaque_fd(d).err().map(|e| e.to_string()))
        .collect();
    let result = ExternalMemory::new(&ctx, DeviceChoice::Auto, gpu.vertex_buffers());
    match (lacking.len() == devices.len(), result) {
        (true, Err(e)) => {
            let r = reason(e);
            assert!(r.starts_with("no OpenCL device imports opaque fds"), "{r}");
            for l in &lacking {
                assert!(r.contains(l.as_str()), "{r:?} does not say {l:?}");
            }
        }
        (true, Ok(_)) => {
            panic!("external memory came up although every device lacks it: {lacking:?}")
        }
        // A device that imports: only the GL/Vulkan pairing may still refuse, never the CL side.
        (false, Err(e)) => {
            let r = reason(e);
            assert!(!r.starts_with("no OpenCL device imports"), "{r}");
        }
        // It came up (a GPU machine): it is the external-memory backend on buffers of the
        // mesh's size, whatever VBO names the import gave them.
        (false, Ok(mut em)) => {
            let (have, want) = (em.buffers(), gpu.vertex_buffers());
            assert_eq!(em.kind(), InteropKind::ExternalMemory);
            assert_eq!(
                (have.vertex_count, have.welded_count, have.bytes),
                (want.vertex_count, want.welded_count, want.bytes)
            );
            em.destroy(gl);
        }
    }
    gpu.destroy(gl);
}

#[test]
fn explicit_choice_reports_and_auto_falls_back_to_host_copy() {
    let ctx = egl();
    let gl = ctx.gl();
    let mesh = generate::icosphere(1, 1.0);
    let mut gpu = GpuMesh::upload(gl, &mesh).expect("upload");
    let before = gpu.vertex_buffers();
    match interop::create(
        InteropChoice::ExternalMemory,
        &ctx,
        DeviceChoice::Pocl,
        &mut gpu,
    ) {
        Err(e) => {
            let _ = reason(e);
        }
        Ok(_) => panic!("PoCL cannot import external memory"),
    }
    // A refusal leaves the mesh's buffers as they were.
    assert_eq!(gpu.vertex_buffers(), before);
    let (backend, refused) =
        interop::create(InteropChoice::Auto, &ctx, DeviceChoice::Pocl, &mut gpu)
            .expect("auto falls back to mapped (PoCL + llvmpipe)");
    assert_eq!(backend.kind(), InteropKind::Mapped);
    assert!(
        refused.iter().any(|r| r.starts_with("external-memory:")),
        "{refused:?}"
    );
    gpu.destroy(gl);
}

/// With lavapipe installed the loader and a driver are there, so the refusal is the lookup's
/// own: it names the UUID it did not find.
#[test]
fn a_uuid_no_vulkan_device_has_is_refused_naming_it() {
    let uuid = [0xab; 16];
    let e = VulkanDevice::with_uuid(&uuid)
        .err()
        .expect("no device has UUID abab…")
        .to_string();
    assert!(e.contains(&uuid_hex(&uuid)), "{e}");
}

/// GL's memory-object functions, and the Vulkan device GL names by its UUID (lavapipe pairs
/// with llvmpipe; an NVIDIA GL with the NVIDIA Vulkan driver).
fn gl_and_vulkan(ctx: &HeadlessContext) -> (GlMemoryFns, VulkanDevice) {
    let gl = ctx.gl();
    let loader = gl_loader_for(ctx).expect("EGL has eglGetProcAddress");
    let fns = GlMemoryFns::load(gl, &loader).expect("GL_EXT_memory_object_fd (llvmpipe has it)");
    let uuids = fns.device_uuids(gl);
    assert!(
        !uuids.is_empty(),
        "GL_EXT_memory_object lists no device UUID"
    );
    let vk = VulkanDevice::with_uuid(&uuids[0]).unwrap_or_else(|e| {
        panic!(
            "GL {} names UUID {}, and Vulkan has no such device: {e} (fix: `make test` installs \
             libvulkan1 + mesa-vulkan-drivers)",
            ctx.info().renderer,
            uuid_hex(&uuids[0])
        )
    });
    (fns, vk)
}

/// Test bytes: 1000 vec4s of distinct values.
fn payload() -> Vec<u8> {
    (0..4000)
        .map(|i| i as f32 * 0.25 - 7.0)
        .flat_map(|f| f.to_ne_bytes())
        .collect()
}

/// Vulkan allocates and exports, GL imports the fd as a buffer, GL writes it (a copy from an
/// ordinary VBO, as the backend does); returns what GL reads back from its imported buffer and
/// what Vulkan's own mapping of the allocation sees (`None`: not host-visible). `Err` is the
/// first GL call that refused.
fn share_through_gl(
    ctx: &HeadlessContext,
    fns: &GlMemoryFns,
    vk: &VulkanDevice,
) -> Result<(Vec<u8>, Option<Vec<u8>>), String> {
    let gl = ctx.gl();
    let raw = payload();
    let bytes = raw.len();
    let buf = vk
        .allocate_exportable(bytes as u64)
        .expect("exportable memory");
    let fd = vk.export_fd(&buf).expect("opaque fd");
    let imported = match gl_import(gl, fns, fd, buf.allocation_size, bytes, buf.dedicated) {
        Ok(i) => i,
        Err(e) => {
            vk.free(buf);
            return Err(e.to_string());
        }
    };
    // SAFETY: current context; a plain buffer of `bytes` filled from `raw`.
    let src = unsafe {
        let b = gl.create_named_buffer().expect("buffer");
        gl.named_buffer_data_u8_slice(b, &raw, glow::STATIC_DRAW);
        b
    };
    gl_copy(gl, src, imported.buffer, bytes);
    let mut back = vec![0u8; bytes];
    // SAFETY: current context; `back` is exactly the buffer's size; names of this context.
    unsafe {
        gl.finish();
        gl.bind_buffer(glow::ARRAY_BUFFER, Some(imported.buffer));
        gl.get_buffer_sub_data(glow::ARRAY_BUFFER, 0, &mut back);
        gl.bind_buffer(glow::ARRAY_BUFFER, None);
        gl.delete_buffer(src);
        gl.delete_buffer(imported.buffer);
    }
    let seen = vk.read_mapped(&buf, bytes);
    fns.delete_memory_object(imported.memory_object);
    vk.free(buf);
    Ok((back, seen))
}

/// The Vulkan half on lavapipe, as far as it goes without GL: the device GL names exists, has
/// VK_KHR_external_memory_fd, allocates exportable host-visible memory and hands out a live fd.
#[test]
fn lavapipe_allocates_exportable_memory_and_exports_a_live_fd() {
    let ctx = egl();
    let (_fns, vk) = gl_and_vulkan(&ctx);
    assert!(vk.summary().external_memory_fd, "{:?}", vk.summary());
    let buf = vk.allocate_exportable(16_000).expect("exportable memory");
    assert!(buf.allocation_size >= 16_000, "{}", buf.allocation_size);
    let fd = vk.export_fd(&buf).expect("opaque fd");
    let meta = std::fs::File::from(fd)
        .metadata()
        .expect("fstat on the exported fd");
    assert!(!meta.is_dir());
    if ctx.info().renderer.contains("llvmpipe") {
        assert!(buf.host_visible, "lavapipe's memory is host memory");
        assert_eq!(vk.read_mapped(&buf, 16_000).map(|v| v.len()), Some(16_000));
    }
    vk.free(buf);
}

/// Where Mesa 22.3 stops: llvmpipe imports lavapipe's fd (glImportMemoryFdEXT succeeds) but
/// refuses a buffer on it, with exactly this error; a clean `Err` the backend turns into a
/// refusal. On any other GL the bytes must make the round trip instead.
#[test]
fn gl_imports_the_vulkan_fd_and_mesa_22_3_refuses_the_buffer_exactly() {
    let ctx = egl();
    let (fns, vk) = gl_and_vulkan(&ctx);
    let version = ctx.info().version_string.clone();
    let result = share_through_gl(&ctx, &fns, &vk);
    if version.contains("Mesa 22.3") {
        assert_eq!(
            result.err().as_deref(),
            Some("glNamedBufferStorageMemEXT: GL error 0x505"),
            "{version}: Mesa 22.3's llvmpipe answers GL_OUT_OF_MEMORY on the imported memory"
        );
    } else {
        let (back, seen) = result.unwrap_or_else(|e| panic!("{version}: {e}"));
        assert_eq!(
            back,
            payload(),
            "GL's imported buffer holds what was copied in"
        );
        if let Some(seen) = seen {
            assert_eq!(seen, payload(), "Vulkan sees GL's writes");
        }
    }
}

/// The whole GL/Vulkan sharing on a GPU: one payload, two APIs.
#[test]
#[ignore = "needs a GPU whose GL imports Vulkan memory (NVIDIA); scripts/device/ignored-tests.sh"]
fn gpu_gl_and_vulkan_share_the_bytes() {
    let ctx = egl();
    let (fns, vk) = gl_and_vulkan(&ctx);
    let (back, _seen) =
        share_through_gl(&ctx, &fns, &vk).unwrap_or_else(|e| panic!("GL refused: {e}"));
    assert_eq!(
        back,
        payload(),
        "GL's imported buffer holds what was copied in"
    );
}

/// The backend itself comes up on a GPU (CL imports the Vulkan memory GL draws from).
#[test]
#[ignore = "needs an OpenCL GPU with cl_khr_external_memory_opaque_fd; scripts/device/ignored-tests.sh"]
fn gpu_external_memory_backend_comes_up() {
    let ctx = egl();
    let gl = ctx.gl();
    let mesh = generate::icosphere(2, 1.0);
    let gpu = GpuMesh::upload(gl, &mesh).expect("upload");
    let em = ExternalMemory::new(&ctx, DeviceChoice::Auto, gpu.vertex_buffers())
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(!em.vulkan_device_name().is_empty());
    drop(em);
    gpu.destroy(gl);
}
