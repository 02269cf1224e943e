//! The interop layer on PoCL + llvmpipe: host-copy leaves exactly the kernels' result in the GL
//! buffers, `auto` falls back to it with the reasons logged, explicit unavailable backends are
//! clear errors; plus the per-frame cost of the chain on GL-backed vs plain CL buffers.

mod common;

use std::sync::{Mutex, OnceLock};

use pbrcl::compute::chain::MeshInput;
use pbrcl::compute::ClContext;
use pbrcl::compute::{
    median, Chain, ChainConfig, DeviceChoice, Precision, SharedBuffers, Strategy,
};
use pbrcl::engine::components::{MeshSmoothing, SmoothingSettings};
use pbrcl::interop::{self, InteropChoice, InteropError, InteropKind};
use pbrcl::mesh::{generate, Mesh, Topology};
use pbrcl::params::SmoothingParams;
use pbrcl::params::{Method, NormalWeighting, Weights};
use pbrcl::platform::GlContext;
use pbrcl::render::GpuMesh;
use pbrcl::smoothing::Layout;

/// Records every log line, so a test can see what `auto` logged.
struct Recorder(Mutex<Vec<String>>);

impl log::Log for Recorder {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, r: &log::Record) {
        if r.target().starts_with("pbrcl") {
            self.0.lock().unwrap().push(format!("{}", r.args()));
        }
    }
    fn flush(&self) {}
}

fn recorder() -> &'static Recorder {
    static R: OnceLock<&'static Recorder> = OnceLock::new();
    R.get_or_init(|| {
        let r: &'static Recorder = Box::leak(Box::new(Recorder(Mutex::new(Vec::new()))));
        log::set_logger(r).expect("no other logger in this test binary");
        log::set_max_level(log::LevelFilter::Info);
        r
    })
}

/// A noisy torus with UV seams: a quarter of the triangles give their corners UVs of their
/// own, so those corners become extra render vertices the seam gather must fill.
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

fn settings(method: Method, iterations_per_frame: usize) -> SmoothingSettings {
    SmoothingSettings {
        params: SmoothingParams {
            method,
            ..Default::default()
        },
        iterations_per_frame,
        ..SmoothingSettings::default()
    }
}

fn settings_in(layout: Layout, method: Method, iterations_per_frame: usize) -> SmoothingSettings {
    let s = settings(method, iterations_per_frame);
    SmoothingSettings {
        params: SmoothingParams { layout, ..s.params },
        ..s
    }
}

/// Runs `frames` frames through host-copy in `layout` and compares the GL buffers with the
/// kernels alone of the same layout.
fn check_bit_exact(layout: Layout, method: Method, per_frame: usize, frames: usize) {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let mesh = seamed_mesh();
    let mut gpu = GpuMesh::upload(gl, &mesh).unwrap();
    let (welded, render) = (gpu.welded_count, gpu.vertex_count);
    assert!(
        render > welded + 100,
        "the mesh must have seam copies ({render} vs {welded})"
    );
    let before = gpu.read_vec4_words(gl, gpu.position_vbo);
    let mut c = MeshSmoothing::new(
        &ctx,
        &mut gpu,
        &mesh,
        settings_in(layout, method, per_frame),
        InteropChoice::HostCopy,
        DeviceChoice::Pocl,
    )
    .unwrap();
    assert_eq!(c.backend(), InteropKind::HostCopy);
    assert_eq!(c.layout(), layout);
    for _ in 0..frames {
        c.step(gl).unwrap();
    }
    let t = c.last_timings();
    assert_eq!(t.sub_steps, per_frame * method.sub_steps().len());
    let settings = settings_in(layout, method, per_frame);
    let (pos, nrm) =
        common::assert_gl_matches_kernels_alone(gl, &gpu, &mesh, &settings, frames, &before);
    assert!(pos
        .iter()
        .chain(&nrm)
        .all(|&b| f32::from_bits(b).is_finite()));
    // reset() brings back the input (w = 0 instead of the upload's 1: unused by the shader).
    c.reset();
    c.step(gl).unwrap();
    let after_reset = gpu.read_vec4_words(gl, gpu.position_vbo);
    assert_eq!(c.frames(), 1);
    assert_ne!(after_reset, pos);
    c.set_enabled(false);
    c.reset();
    c.step(gl).unwrap();
    let restored = gpu.read_vec4_words(gl, gpu.position_vbo);
    for r in 0..render {
        let u = gpu.uploaded_vertex(r);
        assert_eq!(
            restored[4 * r..4 * r + 3],
            before[4 * u..4 * u + 3],
            "slot {r} (uploaded vertex {u})"
        );
    }
    gpu.destroy(gl);
}

#[test]
fn host_copy_leaves_the_kernels_result_in_the_gl_buffers_taubin() {
    check_bit_exact(
        Layout::Csr,
        Method::Taubin {
            lambda: 0.5,
            mu: -0.53,
        },
        2,
        5,
    );
}

/// Three Gaussian sub-steps a frame: an odd count, so the copy back into the GL-aliased buffer
/// runs every frame.
#[test]
fn host_copy_is_bit_exact_after_odd_sub_steps_gaussian() {
    check_bit_exact(Layout::Csr, Method::Gaussian { lambda: 0.3 }, 3, 4);
}

/// The ring layout (the live default): the GL buffers, renumbered in RCM order, are the ring's
/// state; slot by slot (seam copies included) they equal a kernels-alone plain Chain of the
/// same layout bit for bit.
#[test]
fn ring_layout_leaves_the_kernels_result_in_the_gl_buffers_taubin() {
    assert_eq!(SmoothingSettings::default().params.layout, Layout::Ring);
    check_bit_exact(
        Layout::Ring,
        Method::Taubin {
            lambda: 0.5,
            mu: -0.53,
        },
        2,
        5,
    );
}

/// Ring layout, an odd number of sub-steps a frame: the copy back from the pong buffer runs.
#[test]
fn ring_layout_is_bit_exact_after_odd_sub_steps_gaussian() {
    check_bit_exact(Layout::Ring, Method::Gaussian { lambda: 0.3 }, 3, 4);
}

/// Ring and csr in the component agree within 1e-6 × the diagonal after 10 frames (they
/// differ only in float32 summation order), seam copies included; pinning falls back to csr.
#[test]
fn ring_and_csr_components_agree() {
    const FRAMES: usize = 10;
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let mesh = seamed_mesh();
    let method = Method::Taubin {
        lambda: 0.5,
        mu: -0.53,
    };
    let (mut out, mut state) = (Vec::new(), Vec::new());
    for layout in [Layout::Ring, Layout::Csr] {
        let mut gpu = GpuMesh::upload(gl, &mesh).unwrap();
        let mut c = MeshSmoothing::new(
            &ctx,
            &mut gpu,
            &mesh,
            settings_in(layout, method, 1),
            InteropChoice::HostCopy,
            DeviceChoice::Pocl,
        )
        .unwrap();
        assert_eq!(c.layout(), layout);
        for _ in 0..FRAMES {
            c.step(gl).unwrap();
        }
        assert_eq!(c.frames(), FRAMES as u64);
        state.push(c.state_bytes() as f64 / mesh.positions.len() as f64);
        // Back in the uploaded order (the ring renumbered the welded slots in RCM order).
        let f = |v: Vec<u32>| {
            gpu.in_uploaded_order(&v)
                .into_iter()
                .map(f32::from_bits)
                .collect::<Vec<f32>>()
        };
        out.push((
            f(gpu.read_vec4_words(gl, gpu.position_vbo)),
            f(gpu.read_vec4_words(gl, gpu.normal_vbo)),
        ));
        gpu.destroy(gl);
    }
    let tol = 1e-6 * mesh.diagonal();
    let (ring, csr) = (&out[0], &out[1]);
    let dp = ring
        .0
        .iter()
        .zip(&csr.0)
        .map(|(a, b)| (a - b).abs() as f64)
        .fold(0.0, f64::max);
    let dn = ring
        .1
        .iter()
        .zip(&csr.1)
        .map(|(a, b)| (a - b).abs() as f64)
        .fold(0.0, f64::max);
    println!("ring vs csr after {FRAMES} frames: max |Δposition| {dp:.3e} (tolerance {tol:.3e}), max |Δnormal| {dn:.3e}");
    println!(
        "device bytes/vertex beyond the GL buffers: ring {:.1}, csr {:.1}",
        state[0], state[1]
    );
    assert!(state[0] < state[1], "ring state {state:?}");
    assert!(dp <= tol, "positions differ by {dp} > {tol}");
    assert!(dn <= 1e-4, "normals differ by {dn}");
    assert_ne!(
        ring.0, csr.0,
        "the two layouts should not be the very same run"
    );
    // Pinning needs the csr layout: asked for ring, the component runs csr.
    let mut gpu = GpuMesh::upload(gl, &mesh).unwrap();
    let c = MeshSmoothing::new(
        &ctx,
        &mut gpu,
        &mesh,
        SmoothingSettings {
            params: SmoothingParams {
                pin_boundary: true,
                ..settings_in(Layout::Ring, method, 1).params
            },
            ..settings_in(Layout::Ring, method, 1)
        },
        InteropChoice::HostCopy,
        DeviceChoice::Pocl,
    )
    .unwrap();
    assert_eq!(c.layout(), Layout::Csr);
    gpu.destroy(gl);
}

#[test]
fn auto_falls_back_to_mapped_and_logs_why() {
    let rec = recorder();
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let mesh = generate::icosphere(2, 1.0);
    let mut gpu = GpuMesh::upload(gl, &mesh).unwrap();
    let (backend, refused) =
        interop::create(InteropChoice::Auto, &ctx, DeviceChoice::Pocl, &mut gpu).unwrap();
    // On PoCL + llvmpipe the zero-copy mapped backend comes before host-copy.
    assert_eq!(backend.kind(), InteropKind::Mapped);
    assert_eq!(refused.len(), 2, "{refused:?}");
    assert!(refused[0].starts_with("gl-sharing: "), "{refused:?}");
    assert!(refused[1].starts_with("external-memory: "), "{refused:?}");
    let logged = rec.0.lock().unwrap().clone();
    for why in &refused {
        assert!(
            logged.iter().any(|l| l.contains(why.as_str())),
            "{why} not in {logged:?}"
        );
    }
    assert!(
        logged
            .iter()
            .any(|l| l.starts_with("interop: using mapped")),
        "{logged:?}"
    );
    gpu.destroy(gl);
}

#[test]
fn explicit_unavailable_backends_are_clear_errors() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let mesh = generate::icosphere(2, 1.0);
    for (choice, kind) in [
        (InteropChoice::GlSharing, InteropKind::GlSharing),
        (InteropChoice::ExternalMemory, InteropKind::ExternalMemory),
    ] {
        let mut gpu = GpuMesh::upload(gl, &mesh).unwrap();
        match interop::create(choice, &ctx, DeviceChoice::Pocl, &mut gpu) {
            Err(InteropError::Unavailable { kind: k, reason }) => {
                assert_eq!(k, kind);
                assert!(!reason.is_empty());
                let msg = InteropError::Unavailable { kind, reason }.to_string();
                assert!(msg.contains(&format!("the {kind} interop backend is not available")));
            }
            Err(e) => panic!("{choice}: expected Unavailable, got {e}"),
            Ok((b, _)) => panic!("{choice} worked on PoCL+llvmpipe ({})?", b.kind()),
        }
        // The mesh is untouched and still drawable.
        assert_eq!(gpu.vertex_buffers().vertex_count, gpu.vertex_count);
        gpu.destroy(gl);
    }
    // f64 on GL buffers is refused with the reason.
    let mut gpu = GpuMesh::upload(gl, &mesh).unwrap();
    let (backend, _) =
        interop::create(InteropChoice::HostCopy, &ctx, DeviceChoice::Pocl, &mut gpu).unwrap();
    let topo = Topology::build(mesh.positions.len(), &mesh.triangles);
    let input = MeshInput {
        positions: &mesh.positions,
        centre: mesh.centre(),
        triangles: &mesh.triangles,
        topology: &topo,
        pinned: None,
    };
    let err = Chain::on_shared(
        backend.cl(),
        input,
        ChainConfig {
            precision: Precision::F64,
            weights: Weights::Uniform,
            normal_weighting: NormalWeighting::Area,
            strategy: Strategy::of(Layout::Csr),
        },
        SharedBuffers {
            positions: backend.cl_positions(),
            normals: backend.cl_normals(),
            position_of: &gpu.position_of,
        },
    )
    .err()
    .expect("f64 must be refused");
    assert!(err.to_string().contains("float32"), "{err}");
    // A ring smoother in RCM order cannot work in buffers of the file's order: refused, naming
    // the renumbering that makes the orders agree.
    let err = Chain::on_shared(
        backend.cl(),
        input,
        ChainConfig {
            precision: Precision::F32,
            weights: Weights::Uniform,
            normal_weighting: NormalWeighting::Area,
            strategy: Strategy::of(Layout::Ring),
        },
        SharedBuffers {
            positions: backend.cl_positions(),
            normals: backend.cl_normals(),
            position_of: &gpu.position_of,
        },
    )
    .err()
    .expect("an RCM-ordered smoother on file-ordered buffers must be refused");
    assert!(err.to_string().contains("renumber_welded"), "{err}");
    // An invalid μ is refused by the component.
    let bad = MeshSmoothing::new(
        &ctx,
        &mut gpu,
        &mesh,
        settings(
            Method::Taubin {
                lambda: 0.5,
                mu: -0.4,
            },
            1,
        ),
        InteropChoice::HostCopy,
        DeviceChoice::Pocl,
    );
    assert!(bad.err().expect("invalid μ").to_string().contains("|μ|"));
    gpu.destroy(gl);
}

/// Median per-frame costs over 120 frames on a 40 962-vertex sphere, printed for the report:
/// the chain's kernel time on the GL-backed (host-copy) buffers vs on plain CL buffers, and
/// what host-copy adds. Asserts only what must hold whatever the machine.
#[test]
fn per_frame_costs_on_gl_backed_vs_plain_buffers() {
    const FRAMES: usize = 120;
    let method = Method::Taubin {
        lambda: 0.5,
        mu: -0.53,
    };
    let mesh = generate::noisy_sphere(6, 1.0, 0.01, 3);
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let mut gpu = GpuMesh::upload(gl, &mesh).unwrap();
    let mut c = MeshSmoothing::new(
        &ctx,
        &mut gpu,
        &mesh,
        // The csr layout, as the plain-buffer Chain below: like for like.
        settings_in(Layout::Csr, method, 1),
        InteropChoice::HostCopy,
        DeviceChoice::Pocl,
    )
    .unwrap();
    let (mut k_gl, mut overhead, mut wall, mut chain) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..FRAMES {
        let t = c.step(gl).unwrap();
        k_gl.push(t.kernels_ms());
        overhead.push(t.overhead_ms());
        wall.push(t.wall_ms);
        chain.push(t.chain_ms);
    }
    let cl = ClContext::new(&common::pocl()).unwrap();
    let topo = Topology::build(mesh.positions.len(), &mesh.triangles);
    let mut s = Chain::new(
        &cl,
        MeshInput {
            positions: &mesh.positions,
            centre: mesh.centre(),
            triangles: &mesh.triangles,
            topology: &topo,
            pinned: None,
        },
        ChainConfig::csr_f32(),
    )
    .unwrap();
    let mut k_plain = Vec::new();
    for _ in 0..FRAMES {
        s.clear_timings();
        s.iterate(method, 1).unwrap();
        s.recompute_normals().unwrap();
        s.publish().unwrap();
        s.finish().unwrap();
        let t = s.timings();
        k_plain.push(
            [
                &t.laplacian_ms,
                &t.face_normals_ms,
                &t.vertex_normals_ms,
                &t.copy_back_ms,
                &t.seams_ms,
            ]
            .iter()
            .flat_map(|v| v.iter())
            .sum(),
        );
    }
    let (mk_gl, mk_plain, mo, mw) = (
        median(&k_gl),
        median(&k_plain),
        median(&overhead),
        median(&wall),
    );
    println!(
        "interop cost, {} vertices, {FRAMES} frames, {} on {}: median kernels on GL-backed \
         (host-copy) buffers {mk_gl:.3} ms, on plain CL buffers {mk_plain:.3} ms; host-copy \
         overhead (acquire + read back + glBufferSubData) {mo:.3} ms; chain on the host {:.3} ms; \
         whole frame {mw:.3} ms",
        mesh.positions.len(),
        c.backend(),
        c.device(),
        median(&chain)
    );
    assert!(mk_gl > 0.0 && mk_plain > 0.0 && mo > 0.0);
    assert!(
        wall.iter()
            .zip(&overhead)
            .zip(&chain)
            .all(|((w, o), c)| *w >= o + c),
        "a frame's wall time must include its acquire, chain and release"
    );
    gpu.destroy(gl);
}
