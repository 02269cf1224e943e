//! Shared test helpers.
#![allow(dead_code)]

pub mod cli;
pub mod fuzz;
pub mod golden;
pub mod xvfb;

use pbrcl::compute::{device, DeviceChoice, DeviceInfoSummary};
use pbrcl::mesh::Mesh;
use pbrcl::platform::{GlBackend, HeadlessContext};

/// The headless context the GL tests use (`PBRCL_TEST_GL=egl|osmesa` picks one).
pub fn gl_context() -> HeadlessContext {
    let backend = match std::env::var("PBRCL_TEST_GL").as_deref() {
        Ok("egl") => GlBackend::Egl,
        Ok("osmesa") => GlBackend::Osmesa,
        _ => GlBackend::Auto,
    };
    HeadlessContext::new(backend)
        .expect("a headless GL 4.5 context (install libegl-mesa0 or libosmesa6)")
}

/// `assets/NAME` loaded; a missing or broken asset fails the test naming it.
pub fn load_asset(name: &str) -> Mesh {
    let path = asset(name);
    Mesh::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The pixel (top row first) of a `width`×`height` frame that world point `p` projects to
/// through the scene's camera.
pub fn pixel_of(scene: &pbrcl::engine::Scene, p: glam::DVec3, (w, h): (u32, u32)) -> (u32, u32) {
    let (camera, world) = scene.camera().unwrap();
    let view = pbrcl::render::camera::view_matrix(world);
    let clip = camera.projection.matrix(w as f64 / h as f64) * view * p.extend(1.0);
    let ndc = clip.truncate() / clip.w;
    let x = ((ndc.x * 0.5 + 0.5) * w as f64) as u32;
    let y = ((0.5 - ndc.y * 0.5) * h as f64) as u32;
    (x.min(w - 1), y.min(h - 1))
}

/// Moves the first mesh of `root` (see [`first_mesh`]) by `dx` of its own units along x in
/// its GL position buffer, as the smoothing kernels write it, with no other call.
pub fn shift_first_mesh_x(gl: &glow::Context, root: &mut pbrcl::engine::Actor, dx: f32) {
    let gpu = first_mesh(root).expect("a mesh no other actor shares");
    let words = gpu.read_vec4_words(gl, gpu.position_vbo);
    let moved: Vec<[f32; 4]> = words
        .chunks_exact(4)
        .map(|v| {
            let [x, y, z, w] = [v[0], v[1], v[2], v[3]].map(f32::from_bits);
            [x + dx, y, z, w]
        })
        .collect();
    gpu.write_positions(gl, 0, &moved);
}

/// A 6 × 6 grey floor at y = 0 and a camera above and in front of it, as scene-file TOML (the
/// shadow and AO tests put a ball on it).
pub const FLOOR_AND_CAMERA: &str = r#"[[actor]]
name = "floor"
scale = 3.0
mesh = { path = "builtin:plane" }
material = { albedo = [0.8, 0.8, 0.8], roughness = 0.6 }

[[actor]]
name = "camera"
position = [0.0, 5.0, 4.0]
look_at = [0.0, 0.0, 0.0]
camera = { fov_deg = 40.0 }
"#;

/// The first actor (depth first) with a MeshRenderer whose GpuMesh no other actor shares.
pub fn first_mesh(actor: &mut pbrcl::engine::Actor) -> Option<&mut pbrcl::render::GpuMesh> {
    use pbrcl::engine::components::MeshRenderer;
    if actor.component_mut::<MeshRenderer>().is_some() {
        let mr = actor.component_mut::<MeshRenderer>()?;
        return std::rc::Rc::get_mut(&mut mr.mesh);
    }
    actor.children.iter_mut().find_map(first_mesh)
}

/// The PoCL device the test command installs (`make test` installs `pocl-opencl-icd`).
/// A missing device fails the test with the fix, rather than skipping silently.
pub fn pocl() -> DeviceInfoSummary {
    match device::choose(DeviceChoice::Pocl) {
        Ok(Some(d)) => d,
        other => panic!(
            "these tests need PoCL (`apt-get install pocl-opencl-icd`, or run `make test`, which installs it): {:?}",
            other.err().map(|e| e.to_string())
        ),
    }
}

/// Largest per-vertex distance between two point sets.
pub fn max_deviation(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

/// Largest angle (radians) between corresponding unit vectors.
pub fn max_angle(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| {
            let d = (p[0] * q[0] + p[1] * q[1] + p[2] * q[2]).clamp(-1.0, 1.0);
            let c = [
                p[1] * q[2] - p[2] * q[1],
                p[2] * q[0] - p[0] * q[2],
                p[0] * q[1] - p[1] * q[0],
            ];
            (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt().atan2(d)
        })
        .fold(0.0, f64::max)
}

/// `assets/NAME` of the checkout: `PBRCL_ROOT` where the test binary runs away from the tree it
/// was built in (scripts/device/ignored-tests.sh on the GPU machine), else the build's own.
pub fn asset(name: &str) -> std::path::PathBuf {
    std::env::var_os("PBRCL_ROOT")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into())
        .join("assets")
        .join(name)
}

/// After `frames` frames of `settings` through an interop backend: the GL buffers of `gpu`,
/// slot by slot, bit for bit against the kernels alone of the same settings on PoCL (slot r
/// shows mesh vertex `gpu.mesh_vertex(r)`, welded or a seam copy), and the welded positions
/// moved from `before`. Returns the positions' and normals' words as GL has them.
pub fn assert_gl_matches_kernels_alone(
    gl: &glow::Context,
    gpu: &pbrcl::render::GpuMesh,
    mesh: &Mesh,
    settings: &pbrcl::engine::components::SmoothingSettings,
    frames: usize,
    before: &[u32],
) -> (Vec<u32>, Vec<u32>) {
    use pbrcl::engine::components::MeshSmoothing;
    let (welded, render) = (gpu.welded_count, gpu.vertex_count);
    let pos = gpu.read_vec4_words(gl, gpu.position_vbo);
    let nrm = gpu.read_vec4_words(gl, gpu.normal_vbo);
    let cl = pbrcl::compute::ClContext::new(&pocl()).unwrap();
    let (ref_p, ref_n) = MeshSmoothing::kernels_alone(&cl, mesh, settings, frames).unwrap();
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
    let (ref_p, ref_n) = (bits(&ref_p), bits(&ref_n));
    // The ring renumbers the welded slots in RCM order; csr leaves them in the file's.
    assert_eq!(
        gpu.welded_order.is_some(),
        settings.device_layout() == pbrcl::params::Layout::Ring
    );
    for r in 0..render {
        let w = gpu.mesh_vertex(r);
        assert_eq!(
            pos[4 * r..4 * r + 4],
            ref_p[4 * w..4 * w + 4],
            "position in slot {r} (mesh vertex {w}, {welded} welded)"
        );
        assert_eq!(
            nrm[4 * r..4 * r + 4],
            ref_n[4 * w..4 * w + 4],
            "normal in slot {r} (mesh vertex {w})"
        );
    }
    assert_ne!(
        pos[..4 * welded],
        before[..4 * welded],
        "nothing was smoothed"
    );
    (pos, nrm)
}

/// `mesh` on a plain csr float32 chain (the mesh's order, standing in for a shared one),
/// its normals from the chain's own pass, and the float4 positions and normals it starts
/// from (what user kernels see as their rest state).
pub fn csr_chain(
    cl: &pbrcl::compute::ClContext,
    mesh: &Mesh,
    topology: &pbrcl::mesh::Topology,
) -> (pbrcl::compute::Chain, Vec<[f32; 4]>, Vec<[f32; 4]>) {
    let mut chain = pbrcl::compute::Chain::new(
        cl,
        pbrcl::compute::chain::MeshInput {
            positions: &mesh.positions,
            centre: mesh.centre(),
            triangles: &mesh.triangles,
            topology,
            pinned: None,
        },
        pbrcl::compute::ChainConfig::csr_f32(),
    )
    .expect("a csr chain");
    chain.recompute_normals().expect("normals");
    chain.finish().expect("finish");
    let (p, n) = chain.read_raw_f32().expect("read-back");
    let v4 = |w: &[f32]| bytemuck::cast_slice::<f32, [f32; 4]>(w).to_vec();
    (chain, v4(&p), v4(&n))
}
