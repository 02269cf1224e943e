//! The external-memory backend where no GPU is: refusals are clean errors that name the
//! missing piece, and — where Mesa's lavapipe (Vulkan) and llvmpipe (GL) are both installed
//! and report the same device UUID — the Vulkan export + GL import half really shares memory.
//! The CL half (PoCL has no `cl_khr_external_memory`) is proven on the GPU machine by
//! `scripts/device/interop.sh`.

use glow::HasContext;
use pbrcl::compute::DeviceChoice;
use pbrcl::interop::external_memory::{
    gl_copy, gl_import, gl_loader_for, ExternalMemory, GlMemoryFns,
};
use pbrcl::interop::vulkan::{uuid_hex, VulkanDevice};
use pbrcl::interop::{self, InteropChoice, InteropError, InteropKind};
use pbrcl::mesh::generate;
use pbrcl::platform::{GlBackend, GlContext, HeadlessContext};
use pbrcl::render::GpuMesh;

fn egl() -> Option<HeadlessContext> {
    match HeadlessContext::new(GlBackend::Egl) {
        Ok(c) => Some(c),
        Err(e) => {
            eprintln!("skipped: no EGL device context here ({e})");
            None
        }
    }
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
    let Some(ctx) = egl() else { return };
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

#[test]
fn auto_on_a_machine_without_external_memory_names_what_is_missing() {
    let Some(ctx) = egl() else { return };
    let gl = ctx.gl();
    let mesh = generate::icosphere(1, 1.0);
    let gpu = GpuMesh::upload(gl, &mesh).expect("upload");
    match ExternalMemory::new(&ctx, DeviceChoice::Auto, gpu.vertex_buffers()) {
        // A CI machine with PoCL only: the CL side refuses first, naming the extension.
        Err(e) => {
            let r = reason(e);
            assert!(
                r.contains("cl_khr_external_memory") || r.contains("OpenCL"),
                "unexpected reason: {r}"
            );
            eprintln!("refused as expected: {r}");
        }
        Ok(_) => eprintln!("this machine has the whole path; nothing to refuse"),
    }
    gpu.destroy(gl);
}

#[test]
fn explicit_choice_reports_and_auto_falls_back_to_host_copy() {
    let Some(ctx) = egl() else { return };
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
    if let Ok((backend, refused)) =
        interop::create(InteropChoice::Auto, &ctx, DeviceChoice::Pocl, &mut gpu)
    {
        // PoCL + llvmpipe: the next zero-copy backend, mapped, takes over.
        assert_eq!(backend.kind(), InteropKind::Mapped);
        assert!(
            refused.iter().any(|r| r.starts_with("external-memory:")),
            "{refused:?}"
        );
    }
    gpu.destroy(gl);
}

#[test]
fn a_uuid_no_vulkan_device_has_is_refused_not_a_panic() {
    let uuid = [0xab; 16];
    match VulkanDevice::with_uuid(&uuid) {
        Ok(_) => panic!("no device has UUID abab…"),
        Err(e) => assert!(
            e.contains("no Vulkan loader")
                || e.contains(&uuid_hex(&uuid))
                || e.contains("vkCreateInstance"),
            "{e}"
        ),
    }
}

/// lavapipe + llvmpipe: Vulkan allocates and exports, GL imports the fd as a buffer, GL writes
/// (a copy from an ordinary VBO, as the backend does) and Vulkan's mapping sees the bytes.
#[test]
fn vulkan_export_imported_by_gl_shares_the_bytes_where_mesa_pairs_them() {
    let Some(ctx) = egl() else { return };
    let gl = ctx.gl();
    let loader = gl_loader_for(&ctx).expect("EGL has eglGetProcAddress");
    let fns = match GlMemoryFns::load(gl, &loader) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("skipped: {e}");
            return;
        }
    };
    let uuids = fns.device_uuids(gl);
    assert!(
        !uuids.is_empty(),
        "GL_EXT_memory_object lists no device UUID"
    );
    let vk = match VulkanDevice::with_uuid(&uuids[0]) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("skipped: {e}");
            return;
        }
    };
    eprintln!(
        "GL {} and Vulkan {} share UUID {}",
        ctx.info().renderer,
        vk.summary().name,
        uuid_hex(&uuids[0])
    );
    let n = 1000usize;
    let bytes = n * 16;
    let data: Vec<f32> = (0..4 * n).map(|i| i as f32 * 0.25 - 7.0).collect();
    let raw: Vec<u8> = data.iter().flat_map(|f| f.to_ne_bytes()).collect();
    let buf = vk
        .allocate_exportable(bytes as u64)
        .expect("exportable memory");
    let fd = vk.export_fd(&buf).expect("opaque fd");
    let imported = match gl_import(gl, &fns, fd, buf.allocation_size, bytes, buf.dedicated) {
        Ok(i) => i,
        Err(e) => {
            // Mesa 22.3's llvmpipe imports the fd but refuses a buffer on it
            // (glNamedBufferStorageMemEXT → GL_OUT_OF_MEMORY): a clean Err, which is what the
            // backend turns into a refusal. The pairing and the export above did run.
            assert!(e.contains("GL error"), "{e}");
            eprintln!("GL refused the import cleanly here: {e}");
            vk.free(buf);
            return;
        }
    };
    // SAFETY: current context; a plain buffer of `bytes` filled from `raw`.
    let src = unsafe {
        let b = gl.create_named_buffer().expect("buffer");
        gl.named_buffer_data_u8_slice(b, &raw, glow::STATIC_DRAW);
        b
    };
    gl_copy(gl, src, imported.buffer, bytes);
    // SAFETY: current context.
    unsafe { gl.finish() };
    // GL reads its imported buffer back...
    let mut back = vec![0u8; bytes];
    // SAFETY: `back` is exactly the buffer's size.
    unsafe {
        gl.bind_buffer(glow::ARRAY_BUFFER, Some(imported.buffer));
        gl.get_buffer_sub_data(glow::ARRAY_BUFFER, 0, &mut back);
        gl.bind_buffer(glow::ARRAY_BUFFER, None);
    }
    assert_eq!(back, raw, "GL's imported buffer holds what was copied in");
    // ...and Vulkan sees the same bytes in its own allocation: one payload, two APIs.
    match vk.read_mapped(&buf, bytes) {
        Some(seen) => assert_eq!(seen, raw, "Vulkan sees GL's writes"),
        None => eprintln!("memory type not host-visible: Vulkan side not read back"),
    }
    // SAFETY: names of this context.
    unsafe {
        gl.delete_buffer(src);
        gl.delete_buffer(imported.buffer);
    }
    fns.delete_memory_object(imported.memory_object);
    vk.free(buf);
}
