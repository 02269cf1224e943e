//! The `mapped` interop backend on PoCL + llvmpipe (CI): persistently mapped GL buffers that
//! PoCL computes in place through `CL_MEM_USE_HOST_PTR`. After K frames the GL buffers equal
//! the kernels alone bit for bit (both layouts, Taubin and odd Gaussian sub-steps, UV seams);
//! `auto` picks it here; misuse and refusals are errors that say why.

mod common;

use glow::HasContext;
use pbrcl::compute::DeviceChoice;
use pbrcl::engine::components::{MeshSmoothing, SmoothingSettings};
use pbrcl::interop::{self, InteropChoice, InteropError, InteropKind};
use pbrcl::mesh::{generate, Mesh};
use pbrcl::params::Method;
use pbrcl::params::SmoothingParams;
use pbrcl::platform::GlContext;
use pbrcl::render::GpuMesh;
use pbrcl::smoothing::Layout;

const TAUBIN: Method = Method::Taubin {
    lambda: 0.5,
    mu: -0.53,
};

/// A noisy torus where a quarter of the triangles carry UVs of their own: seam copies the
/// gather kernel fills.
fn seamed_mesh() -> Mesh {
    let mut m = generate::torus(48, 24, 1.0, 0.35, 0.05, 7);
    let n = m.positions.len() as u32;
    let mut texcoords: Vec<[f32; 2]> = (0..n)
        .map(|i| [(i % 97) as f32 / 97.0, (i / 97) as f32 / 97.0])
        .collect();
    let mut corners = Vec::with_capacity(m.triangles.len());
    for (t, tri) in m.triangles.iter().enumerate() {
        if t % 4 == 0 {
            let base = texcoords.len() as u32;
            for k in 0..3 {
                texcoords.push([0.5 + 0.001 * k as f32, 0.25 + 1e-5 * t as f32]);
            }
            corners.push([base, base + 1, base + 2]);
        } else {
            corners.push(*tri);
        }
    }
    m.texcoords = texcoords;
    m.triangle_texcoords = Some(corners);
    m
}

fn settings(layout: Layout, method: Method, iterations_per_frame: usize) -> SmoothingSettings {
    SmoothingSettings {
        params: SmoothingParams {
            layout,
            method,
            ..Default::default()
        },
        iterations_per_frame,
        ..SmoothingSettings::default()
    }
}

/// `frames` frames through the mapped backend, then slot by slot against the kernels alone.
fn check_bit_exact(layout: Layout, method: Method, per_frame: usize, frames: usize) {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let mesh = seamed_mesh();
    let mut gpu = GpuMesh::upload(gl, &mesh).unwrap();
    let (welded, render) = (gpu.welded_count, gpu.vertex_count);
    assert!(render > welded + 100, "seam copies: {render} vs {welded}");
    let before = gpu.read_vec4_words(gl, gpu.position_vbo);
    let old_vbo = gpu.position_vbo;
    let s = settings(layout, method, per_frame);
    let mut c = MeshSmoothing::new(
        &ctx,
        &mut gpu,
        &mesh,
        s,
        InteropChoice::Mapped,
        DeviceChoice::Pocl,
    )
    .unwrap();
    assert_eq!(c.backend(), InteropKind::Mapped);
    // The VAO now draws the persistently mapped storage, not the upload's buffer.
    assert_ne!(gpu.position_vbo, old_vbo);
    for _ in 0..frames {
        c.step(gl).unwrap();
    }
    common::assert_gl_matches_kernels_alone(gl, &gpu, &mesh, &s, frames, &before);
    // No copy happens on release: the release is a clFinish, no transfer event.
    let t = c.last_timings();
    assert_eq!(t.sub_steps, per_frame * method.sub_steps().len());
    c.destroy(gl);
    gpu.destroy(gl);
}

#[test]
fn mapped_is_bit_exact_csr_taubin() {
    check_bit_exact(Layout::Csr, TAUBIN, 2, 5);
}

#[test]
fn mapped_is_bit_exact_csr_odd_gaussian() {
    check_bit_exact(Layout::Csr, Method::Gaussian { lambda: 0.3 }, 3, 4);
}

#[test]
fn mapped_is_bit_exact_ring_taubin() {
    check_bit_exact(Layout::Ring, TAUBIN, 2, 5);
}

#[test]
fn mapped_is_bit_exact_ring_odd_gaussian() {
    check_bit_exact(Layout::Ring, Method::Gaussian { lambda: 0.3 }, 3, 4);
}

/// What the mapping does, read back from GL rather than from our constants: both VBOs the
/// VAO draws are immutable storage, mappable for read and write, persistent and coherent
/// (without dynamic storage: nothing may `glBufferSubData` past the mapping), mapped over
/// their whole length with that access for the backend's life, and they hold the upload's
/// contents.
#[test]
fn mapped_vbos_are_persistent_coherent_mappings_of_the_upload() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let mesh = generate::icosphere(3, 1.0);
    let mut gpu = GpuMesh::upload(gl, &mesh).unwrap();
    let before = [
        gpu.read_vec4_words(gl, gpu.position_vbo),
        gpu.read_vec4_words(gl, gpu.normal_vbo),
    ];
    let (mut backend, _) =
        interop::create(InteropChoice::Mapped, &ctx, DeviceChoice::Pocl, &mut gpu).unwrap();
    assert_eq!(backend.kind(), InteropKind::Mapped);
    let vbos = [gpu.position_vbo, gpu.normal_vbo];
    let bytes = gpu.vertex_buffers().bytes as i32;
    let want = glow::MAP_READ_BIT
        | glow::MAP_WRITE_BIT
        | glow::MAP_PERSISTENT_BIT
        | glow::MAP_COHERENT_BIT;
    for (vbo, old) in vbos.into_iter().zip(&before) {
        let q = |what| {
            // SAFETY: `vbo` is a buffer of this context; binding it to COPY_READ_BUFFER and
            // querying its parameters neither reads nor writes its storage.
            unsafe {
                gl.bind_buffer(glow::COPY_READ_BUFFER, Some(vbo));
                let v = gl.get_buffer_parameter_i32(glow::COPY_READ_BUFFER, what);
                gl.bind_buffer(glow::COPY_READ_BUFFER, None);
                v
            }
        };
        assert_eq!(q(glow::BUFFER_IMMUTABLE_STORAGE), 1, "immutable storage");
        let flags = q(glow::BUFFER_STORAGE_FLAGS) as u32;
        assert_eq!(flags & want, want, "storage flags {flags:#x}");
        assert_eq!(
            flags & glow::DYNAMIC_STORAGE_BIT,
            0,
            "storage flags {flags:#x}"
        );
        assert_eq!(
            q(glow::BUFFER_MAPPED),
            1,
            "mapped once, for the backend's life"
        );
        assert_eq!(q(glow::BUFFER_ACCESS_FLAGS) as u32 & want, want);
        assert_eq!(q(glow::BUFFER_MAP_OFFSET), 0);
        assert_eq!(
            q(glow::BUFFER_MAP_LENGTH),
            bytes,
            "the whole buffer is mapped"
        );
        assert_eq!(&gpu.read_vec4_words(gl, vbo), old, "the upload's contents");
    }
    assert_eq!(backend.buffers(), gpu.vertex_buffers());
    backend.destroy(gl);
    gpu.destroy(gl);
}

/// `auto` on PoCL + llvmpipe: gl-sharing and external-memory refuse, mapped works.
#[test]
fn auto_picks_mapped_here_and_the_bracket_is_checked() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let mesh = generate::icosphere(3, 1.0);
    let mut gpu = GpuMesh::upload(gl, &mesh).unwrap();
    let (mut backend, refused) =
        interop::create(InteropChoice::Auto, &ctx, DeviceChoice::Pocl, &mut gpu).unwrap();
    assert_eq!(backend.kind(), InteropKind::Mapped);
    assert_eq!(refused.len(), 2, "{refused:?}");
    assert!(refused[0].starts_with("gl-sharing: "), "{refused:?}");
    assert!(refused[1].starts_with("external-memory: "), "{refused:?}");
    assert_eq!(backend.buffers(), gpu.vertex_buffers());
    // Out-of-order brackets are misuse errors, not hangs or panics.
    assert!(matches!(
        backend.release(gl, None),
        Err(InteropError::Misuse(_))
    ));
    backend.acquire(gl).unwrap();
    assert!(matches!(backend.acquire(gl), Err(InteropError::Misuse(_))));
    backend.release(gl, None).unwrap();
    // The shared buffers hold the upload (CL reads what GL has).
    let words = gpu.read_vec4_words(gl, gpu.position_vbo);
    let mut cl_words = vec![0f32; words.len()];
    // SAFETY: a blocking read of exactly the buffer's size.
    unsafe {
        ocl::core::enqueue_read_buffer(
            &backend.cl().queue,
            backend.cl_positions(),
            true,
            0,
            &mut cl_words,
            None::<ocl::core::Event>,
            None::<&mut ocl::core::Event>,
        )
        .unwrap();
    }
    assert_eq!(
        cl_words.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        words
    );
    backend.destroy(gl);
    assert!(matches!(backend.acquire(gl), Err(InteropError::Misuse(_))));
    drop(backend);
    // `--device cpu` (no OpenCL): refused with the reason.
    let mut other = GpuMesh::upload(gl, &mesh).unwrap();
    match interop::create(InteropChoice::Mapped, &ctx, DeviceChoice::Cpu, &mut other) {
        Err(InteropError::Unavailable { kind, reason }) => {
            assert_eq!(kind, InteropKind::Mapped);
            assert!(reason.contains("no OpenCL device"), "{reason}");
        }
        Err(e) => panic!("expected Unavailable, got {e}"),
        Ok(_) => panic!("mapped without an OpenCL device"),
    }
    other.destroy(gl);
}

/// `pbrcl interop-probe --interop mapped`: the GPU machine's bit-exact check, on the mapped
/// buffers here, both layouts.
#[test]
fn interop_probe_through_mapped_is_bit_exact() {
    for layout in ["csr", "ring"] {
        let o = common::cli::pbrcl(&[
            "interop-probe",
            "assets/dragon_5k.obj",
            "--interop",
            "mapped",
            "--device",
            "pocl",
            "--frames",
            "3",
            "--cycles",
            "5",
            "--layout",
            layout,
        ]);
        let r = common::cli::json_of(&o, layout);
        assert_eq!(r["mapped_vs_kernels_alone"]["bit_exact"], true, "{r}");
        assert_eq!(r["gl_survives_teardown"], true, "{r}");
    }
}
