//! Smoothing and user kernels on one mesh (issue 12's leftovers, on issue 13's chain), on
//! PoCL + llvmpipe: the kernels see the *smoothed* positions (the field against float64
//! Taubin + float64 curvature), a kernel that only writes the field leaves the smoothing bit
//! for bit as it is without it, the client chain allocates only what its kernels use, and
//! `render --smooth N --kernel` / a scene's `[[actor.compute]]` + `--smooth` run both.

mod common;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Command;

use pbrcl::compute::chain::MeshInput;
use pbrcl::compute::user::{Clock, ParamValue, UserKernelSpec};
use pbrcl::compute::{Chain, ChainConfig, ClContext, DeviceChoice};
use pbrcl::engine::components::{ComputeRequest, MeshSmoothing, SmoothingSettings, UserCompute};
use pbrcl::interop::InteropChoice;
use pbrcl::mesh::{generate, reference, Mesh, Topology};
use pbrcl::params::Layout;
use pbrcl::platform::GlContext;
use pbrcl::render::GpuMesh;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn out_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("pbrcl-user-smooth-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn curvature_request(cotangent: i64) -> ComputeRequest {
    let mut params = BTreeMap::new();
    params.insert("cotangent".to_string(), ParamValue::Int(cotangent));
    ComputeRequest {
        specs: vec![UserKernelSpec {
            params,
            ..UserKernelSpec::new(root().join("kernels/examples/mean_curvature.cl"))
        }],
        ..Default::default()
    }
}

/// Taubin, the csr layout (what runs under kernels), one iteration a frame.
fn settings() -> SmoothingSettings {
    let mut s = SmoothingSettings::default();
    s.params.layout = Layout::Csr;
    s
}

/// |Σ_j (p_j − p_i)| / |N(i)|, the uniform form of kernels/examples/mean_curvature.cl.
fn uniform_curvature(p: &[[f64; 3]], t: &Topology) -> Vec<f64> {
    (0..p.len())
        .map(|i| {
            let ring = t.neighbours_of(i);
            if ring.is_empty() {
                return 0.0;
            }
            let mut s = [0.0; 3];
            for &j in ring {
                for k in 0..3 {
                    s[k] += p[j as usize][k] - p[i][k];
                }
            }
            (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt() / ring.len() as f64
        })
        .collect()
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn the_kernels_see_the_smoothed_positions() {
    const FRAMES: u32 = 10;
    let mesh = common::load_asset("bunny.obj");
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let mut gpu = GpuMesh::upload(gl, &mesh).unwrap();
    let start = gpu.read_welded_state(gl).unwrap();
    let mut c = UserCompute::with_smoothing(
        &ctx,
        &mut gpu,
        &curvature_request(0),
        settings(),
        InteropChoice::Auto,
        DeviceChoice::Pocl,
    )
    .unwrap();
    for f in 0..FRAMES {
        let r = c.step(gl, Clock::fixed(f)).unwrap();
        assert_eq!(r.sub_steps, 2, "λ and μ before the kernel, frame {f}");
        assert!(r.failures.is_empty(), "{:?}", r.failures);
    }
    assert_eq!(c.smoothing().unwrap().frames(), FRAMES as u64);
    let end = gpu.read_welded_state(gl).unwrap();
    c.destroy(gl);
    // The float64 reference: Taubin FRAMES iterations from the same float32 start, then the
    // curvature of that.
    let topo = Topology::build(start.positions.len(), &start.triangles);
    let p0: Vec<[f64; 3]> = start
        .positions
        .iter()
        .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64])
        .collect();
    let mut smoothed = p0.clone();
    let s = settings().params;
    reference::smooth(&topo, s.weights, s.method, FRAMES as usize, &mut smoothed);
    let want = uniform_curvature(&smoothed, &topo);
    let before = uniform_curvature(&p0, &topo);
    let got: Vec<f64> = end.normals.iter().map(|n| n[3] as f64).collect();
    let diagonal = mesh.diagonal();
    let error = max_abs_diff(&got, &want) / diagonal;
    // How far the field would be off had the kernel run on the unsmoothed mesh.
    let smoothing_moved = max_abs_diff(&before, &want) / diagonal;
    println!(
        "field vs float64 curvature of the smoothed mesh: {error:.2e} × diagonal; unsmoothed differs by {smoothing_moved:.2e}"
    );
    assert!(error < 1e-6, "field off by {error:e} × diagonal");
    assert!(
        smoothing_moved > 100.0 * error,
        "the test cannot tell smoothed from unsmoothed ({smoothing_moved:e} vs {error:e})"
    );
    // And the positions are the smoothed ones.
    let pos: Vec<[f64; 3]> = end
        .positions
        .iter()
        .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64])
        .collect();
    let dev = common::max_deviation(&pos, &smoothed) / diagonal;
    assert!(
        dev < 1e-6,
        "positions off the float64 Taubin by {dev:e} × diagonal"
    );
}

/// The GL buffers (positions, normals) after `frames` frames of `settings` smoothing, with
/// `kernels` (or none) after it on the same chain.
fn smoothed_buffers(
    mesh: &Mesh,
    kernels: Option<&ComputeRequest>,
    frames: u32,
) -> (Vec<u32>, Vec<u32>) {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let mut gpu = GpuMesh::upload(gl, mesh).unwrap();
    let (choice, device) = (InteropChoice::Auto, DeviceChoice::Pocl);
    let out = match kernels {
        Some(k) => {
            let mut c =
                UserCompute::with_smoothing(&ctx, &mut gpu, k, settings(), choice, device).unwrap();
            for f in 0..frames {
                c.step(gl, Clock::fixed(f)).unwrap();
            }
            let out = (
                gpu.read_vec4_words(gl, gpu.position_vbo),
                gpu.read_vec4_words(gl, gpu.normal_vbo),
            );
            c.destroy(gl);
            out
        }
        None => {
            let mut m =
                MeshSmoothing::from_gpu_mesh(&ctx, &mut gpu, settings(), choice, device).unwrap();
            assert_eq!(m.layout(), Layout::Csr);
            for _ in 0..frames {
                m.step(gl).unwrap();
            }
            let out = (
                gpu.read_vec4_words(gl, gpu.position_vbo),
                gpu.read_vec4_words(gl, gpu.normal_vbo),
            );
            m.destroy(gl);
            out
        }
    };
    out
}

#[test]
fn a_kernel_that_only_writes_the_field_leaves_the_smoothing_bit_for_bit() {
    let mesh = common::load_asset("bunny.obj");
    let start = {
        let ctx = common::gl_context();
        let g = GpuMesh::upload(ctx.gl(), &mesh).unwrap();
        g.read_vec4_words(ctx.gl(), g.position_vbo)
    };
    let (p_alone, n_alone) = smoothed_buffers(&mesh, None, 8);
    let (p_with, n_with) = smoothed_buffers(&mesh, Some(&curvature_request(1)), 8);
    assert_ne!(p_alone, start, "the smoothing moved the mesh");
    assert_eq!(p_with, p_alone, "positions (all render vertices)");
    // Normals: xyz the same; w holds the field with the kernel, 0 without.
    let xyz =
        |n: &[u32]| -> Vec<u32> { n.chunks_exact(4).flat_map(|c| [c[0], c[1], c[2]]).collect() };
    assert_eq!(xyz(&n_with), xyz(&n_alone), "normals");
    assert!(
        n_with.chunks_exact(4).any(|c| f32::from_bits(c[3]) > 0.0),
        "the field is in normals.w"
    );
}

/// The chain a kernels-only UserCompute made before this change (`Chain::on_shared` with
/// `csr_f32`): every smoothing buffer, as (name, CL_MEM_SIZE), less the shared two (and
/// less its seam sources, which a plain chain has not and the new one keeps).
fn old_client_chain(mesh: &Mesh) -> Vec<(&'static str, u64)> {
    let cl = ClContext::new(&common::pocl()).unwrap();
    let topology = Topology::build(mesh.positions.len(), &mesh.triangles);
    let chain = Chain::new(
        &cl,
        MeshInput {
            positions: &mesh.positions,
            centre: mesh.centre(),
            triangles: &mesh.triangles,
            topology: &topology,
            pinned: None,
        },
        ChainConfig::csr_f32(),
    )
    .unwrap();
    chain
        .buffers()
        .iter()
        .copied()
        .filter(|b| b.0 != "positions" && b.0 != "normals")
        .collect()
}

fn client_chain_buffers(mesh: &Mesh, request: &ComputeRequest) -> Vec<(&'static str, u64)> {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let mut gpu = GpuMesh::upload(gl, mesh).unwrap();
    let mut c = UserCompute::new(
        &ctx,
        &mut gpu,
        request,
        InteropChoice::Auto,
        DeviceChoice::Pocl,
    )
    .unwrap();
    c.step(gl, Clock::fixed(0)).unwrap();
    let out = c.chain().buffers().to_vec();
    c.destroy(gl);
    out
}

fn names(b: &[(&'static str, u64)]) -> Vec<&'static str> {
    b.iter().map(|b| b.0).collect()
}

fn total(b: &[(&'static str, u64)]) -> u64 {
    b.iter().map(|b| b.1).sum()
}

#[test]
fn the_kernels_chain_allocates_only_what_they_use() {
    let mesh = generate::icosphere(4, 1.0);
    let (n, nf) = (mesh.positions.len() as u64, mesh.triangles.len() as u64);
    let topology = Topology::build(mesh.positions.len(), &mesh.triangles);
    let ring_entries = topology.neighbours.len() as u64;
    let field_only = out_dir().join("field_only.cl");
    std::fs::write(
        &field_only,
        "__kernel void f(__global float* field, const uint vertex_count) { uint i = get_global_id(0); if (i < vertex_count) field[i] = 1.0f; }\n",
    )
    .unwrap();
    let before = old_client_chain(&mesh);
    let only_field = client_chain_buffers(
        &mesh,
        &ComputeRequest {
            specs: vec![UserKernelSpec::new(&field_only)],
            ..Default::default()
        },
    );
    // What the field-only kernel's chain still has: the seam sources (the only buffer the
    // shared chain needs of its own) and nothing of smoothing's.
    assert_eq!(names(&only_field), ["seam sources"], "{only_field:?}");
    let dropped = [
        ("positions (ping-pong)", 16 * n),
        ("1-ring offsets", 4 * (n + 1)),
        ("1-ring", 4 * ring_entries),
        ("triangles", 12 * nf),
        ("vertex→face offsets", 4 * (n + 1)),
        ("vertex→face", 12 * nf),
        ("face normals", 16 * nf),
    ];
    // The old chain was exactly those plus the seam sources (which both have).
    let mut had = before.clone();
    had.sort_unstable();
    let mut want = dropped.to_vec();
    want.sort_unstable();
    assert_eq!(had, want, "the old chain's own buffers");
    let dropped_bytes: u64 = dropped.iter().map(|d| d.1).sum();
    let old_total = total(&before) + total(&only_field);
    println!(
        "client chain, field-only kernel: {old_total} B before, {} B now ({dropped_bytes} B dropped, {:.1} B/vertex)",
        total(&only_field),
        dropped_bytes as f64 / n as f64
    );
    assert!(total(&only_field) < old_total);
    assert_eq!(old_total - total(&only_field), dropped_bytes);
    // The curvature kernel names the 1-ring, vertex→face CSR and faces: those are uploaded
    // (once), but no pong and no face normals (no normals pass asked for).
    let curvature = client_chain_buffers(&mesh, &curvature_request(1));
    let mut got = names(&curvature);
    got.sort_unstable();
    let mut want = vec![
        "seam sources",
        "1-ring offsets",
        "1-ring",
        "triangles",
        "vertex→face offsets",
        "vertex→face",
    ];
    want.sort_unstable();
    assert_eq!(got, want);
    // A kernel with normals = true gets the normals pass's buffers (face normals too).
    let mut with_normals = curvature_request(0);
    with_normals.specs[0].normals_after = true;
    let b = client_chain_buffers(&mesh, &with_normals);
    assert!(names(&b).contains(&"face normals"), "{b:?}");
    assert!(!names(&b).contains(&"positions (ping-pong)"), "{b:?}");
}

fn pbrcl(args: &[&str]) -> (bool, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_pbrcl"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr),
    )
}

/// `out` against tests/golden/NAME.png (`make goldens` writes it).
fn golden(name: &str, out: &std::path::Path) {
    let actual = image::open(out).unwrap().to_rgba8();
    common::golden::check_image(name, &actual, "the pbrcl binary's GL");
}

#[test]
fn render_smooths_and_runs_the_kernels_on_one_chain() {
    let out = out_dir().join("both.png");
    let out_s = out.display().to_string();
    let (ok, text) = pbrcl(&[
        "render",
        "assets/bunny.obj",
        "--smooth",
        "6",
        "--kernel",
        "kernels/examples/mean_curvature.cl",
        "--param",
        "cotangent=0",
        "--field-range",
        "0,0.1",
        "--device",
        "pocl",
        "--width",
        "480",
        "--height",
        "270",
        "-o",
        &out_s,
    ]);
    assert!(ok, "{text}");
    assert!(
        text.contains("before its kernels on one chain (csr layout): 6 frames"),
        "{text}"
    );
    assert!(text.contains("kernels mean_curvature on"), "{text}");
    assert!(text.contains(": 6 frames, median kernels"), "{text}");
    assert!(!text.contains("not supported"), "{text}");
    // The curvature of the smoothed bunny in viridis, with its legend.
    golden("user_smoothed_curvature", &out);
}

#[test]
fn a_scenes_compute_table_runs_after_smooth() {
    let out = out_dir().join("scene.png");
    let out_s = out.display().to_string();
    let (ok, text) = pbrcl(&[
        "render",
        "assets/scenes/smoothing_and_kernels.toml",
        "--smooth",
        "4",
        "--frames",
        "6",
        "--device",
        "pocl",
        "--width",
        "320",
        "--height",
        "180",
        "-o",
        &out_s,
    ]);
    assert!(ok, "{text}");
    // Smoothing ran in the first 4 of the 6 frames, the kernel in all 6.
    assert!(
        text.contains("before its kernels on one chain (csr layout): 4 frames"),
        "{text}"
    );
    assert!(text.contains(": 6 frames, median kernels"), "{text}");
}
