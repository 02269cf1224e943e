//! Numerical edge cases (issue 5): none may produce NaN or Inf, on PoCL in float32 and
//! float64 and in the float64 reference, for every weighting and both methods. Then open
//! boundaries and non-manifold edges: what the uniform Laplacian does to them, and pinning.

mod common;

use pbrcl::compute::chain::MeshInput;
use pbrcl::compute::{spectral, Chain, ChainConfig, ClContext, Precision, Strategy};
use pbrcl::mesh::{self, generate, Mesh, Topology};
use pbrcl::params::SmoothingParams;
use pbrcl::params::{Method, NormalWeighting, Weights};
use pbrcl::smoothing::{self, Layout, SmoothJob};
use pbrcl::stability;

fn mesh(source: &str, positions: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Mesh {
    Mesh {
        source: source.into(),
        positions,
        triangles,
        ..Default::default()
    }
}

/// The edge cases of the issue, each a small mesh.
fn cases() -> Vec<Mesh> {
    let mut v = Vec::new();
    // Zero-area triangles: collinear corners, a repeated corner, all corners coincident.
    v.push(mesh(
        "degenerate triangles",
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [5.0, 5.0, 5.0],
            [5.0, 5.0, 5.0],
            [5.0, 5.0, 5.0],
        ],
        vec![[0, 1, 2], [0, 0, 3], [1, 3, 3], [4, 5, 6], [0, 1, 3]],
    ));
    // Duplicate triangles, same and opposite winding (the dragons have these).
    v.push(mesh(
        "duplicate triangles",
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        vec![
            [0, 1, 2],
            [0, 1, 2],
            [0, 2, 1],
            [0, 2, 1],
            [0, 1, 3],
            [0, 3, 1],
        ],
    ));
    // Isolated vertices beside a triangle.
    v.push(mesh(
        "isolated vertices",
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [9.0, 9.0, 9.0],
            [-3.0, 2.0, 1.0],
        ],
        vec![[0, 1, 2]],
    ));
    // One vertex shared by 5,000 faces (a fan, closed into a cone by a second apex).
    {
        let k = 5000u32;
        let mut p = vec![[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        for i in 0..k {
            let a = std::f64::consts::TAU * i as f64 / k as f64;
            p.push([a.cos(), a.sin(), 0.0]);
        }
        let mut t = Vec::new();
        for i in 0..k {
            let (a, b) = (2 + i, 2 + (i + 1) % k);
            t.push([0, a, b]);
            t.push([1, b, a]);
        }
        v.push(mesh("vertex with 10,000 faces", p, t));
    }
    // Far from the origin: a noisy sphere of radius 1 at 1e6 and at 1e7 (float32 spacing 1).
    for offset in [1e6, 1e7] {
        let mut m = generate::noisy_sphere(3, 1.0, 0.01, 5);
        for p in m.positions.iter_mut() {
            *p = [p[0] + offset, p[1] - offset, p[2] + offset];
        }
        m.source = format!("sphere at {offset:e}");
        v.push(m);
    }
    // Huge coordinates: a triangle 1e6 across.
    v.push(mesh(
        "triangle 1e6 across",
        vec![[0.0, 0.0, 0.0], [1e6, 0.0, 0.0], [0.0, 1e6, 0.0]],
        vec![[0, 1, 2]],
    ));
    v.push(mesh(
        "single triangle",
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        vec![[0, 1, 2]],
    ));
    v.push(mesh("one vertex", vec![[1.0, 2.0, 3.0]], vec![]));
    v.push(mesh(
        "vertices, no triangles",
        vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]],
        vec![],
    ));
    v.push(mesh("empty", vec![], vec![]));
    v
}

fn finite(p: &[[f64; 3]]) -> bool {
    p.iter().flatten().all(|x| x.is_finite())
}

fn methods() -> [Method; 3] {
    [
        Method::Taubin {
            lambda: 0.5,
            mu: -0.53,
        },
        Method::Gaussian { lambda: 0.5 },
        // Diverging on purpose: even an exploding run must not produce NaN in 20 iterations.
        Method::Taubin {
            lambda: 1.0,
            mu: -1.1,
        },
    ]
}

#[test]
fn no_edge_case_produces_nan_or_inf() {
    let dev = common::pocl();
    let mut runs = 0;
    for m in cases() {
        for method in methods() {
            for weights in [Weights::Uniform, Weights::Distance] {
                for normals in [
                    NormalWeighting::Area,
                    NormalWeighting::Uniform,
                    NormalWeighting::Angle,
                ] {
                    // The reference, then each precision in both device layouts.
                    for device in [
                        None,
                        Some((Precision::F32, Layout::Csr)),
                        Some((Precision::F32, Layout::Ring)),
                        Some((Precision::F64, Layout::Csr)),
                        Some((Precision::F64, Layout::Ring)),
                    ] {
                        let job = SmoothJob {
                            params: SmoothingParams {
                                method,
                                weights,
                                normal_weighting: normals,
                                precision: device.map_or(Precision::F32, |d| d.0),
                                pin_boundary: false,
                                layout: device.map_or(Layout::Ring, |d| d.1),
                            },
                            iterations: 20,
                        };
                        let out =
                            smoothing::run(&m, &job, device.map(|_| &dev)).unwrap_or_else(|e| {
                                panic!("{} / {method} / {weights:?} / {device:?}: {e}", m.source)
                            });
                        assert_eq!(out.positions.len(), m.positions.len());
                        assert!(
                            finite(&out.positions) && finite(&out.normals),
                            "{} / {method} / {weights:?} / {normals:?} / {device:?}: NaN or Inf",
                            m.source
                        );
                        // Unit normals, or the defined default for vertices without a face.
                        for n in &out.normals {
                            assert!((mesh::norm(*n) - 1.0).abs() < 1e-5, "{}: {n:?}", m.source);
                        }
                        runs += 1;
                    }
                }
            }
        }
    }
    println!("{runs} runs, all finite");
}

#[test]
fn raw_device_buffers_stay_finite_and_vertices_without_faces_stay_put() {
    // The float32 words the GL buffers would receive, not only the float64 read-back.
    let dev = common::pocl();
    let ctx = ClContext::new(&dev).unwrap();
    for m in cases() {
        let t = Topology::build(m.positions.len(), &m.triangles);
        let mut s = Chain::new(
            &ctx,
            MeshInput {
                positions: &m.positions,
                centre: m.centre(),
                triangles: &m.triangles,
                topology: &t,
                pinned: None,
            },
            ChainConfig {
                precision: Precision::F32,
                weights: Weights::Distance,
                normal_weighting: NormalWeighting::Angle,
                strategy: Strategy::of(Layout::Csr),
            },
        )
        .unwrap();
        s.iterate(
            Method::Taubin {
                lambda: 0.5,
                mu: -0.53,
            },
            10,
        )
        .unwrap();
        s.recompute_normals().unwrap();
        let (p, n) = s.read_raw_f32().unwrap();
        assert!(p.iter().chain(&n).all(|x| x.is_finite()), "{}", m.source);
        let out = s.read_positions().unwrap();
        for (i, q) in out.iter().enumerate() {
            if t.neighbours_of(i).is_empty() {
                // float32 relative to the centre, so compare at float32's resolution.
                let tol = 1e-6 * (1.0 + mesh::norm(m.positions[i]));
                assert!(common::max_deviation(&[*q], &[m.positions[i]]) <= tol);
            }
        }
        // k_max, on the device and the CPU, is finite and in [0, 2].
        let k_cpu = stability::k_max(&t, 200);
        let k_dev = spectral::k_max(&ctx, &t, Precision::F32, 200)
            .unwrap()
            .k_max;
        assert!((0.0..=2.0 + 1e-6).contains(&k_cpu), "{}: {k_cpu}", m.source);
        assert!(
            (k_dev - k_cpu).abs() < 1e-4,
            "{}: {k_dev} vs {k_cpu}",
            m.source
        );
    }
}

/// Open boundary: a noisy height field. The uniform Laplacian pulls a boundary vertex toward
/// the mean of its neighbours, all of which lie on one side of it: the boundary shrinks
/// inward along itself (corners most), every iteration, and Taubin's μ step only partly
/// undoes it. Pinning keeps the boundary exactly where it was.
#[test]
fn open_boundary_shrinks_inward_unless_pinned() {
    let dev = common::pocl();
    let m = generate::height_field(32, 0.01, 4);
    let t = Topology::build(m.positions.len(), &m.triangles);
    let boundary = t.boundary_vertices(&m.triangles);
    assert_eq!(boundary.iter().filter(|b| **b).count(), 4 * 31);
    let extent = |p: &[[f64; 3]]| {
        // Mean max(|x|, |y|) of the boundary vertices: 1 for the square's rim.
        p.iter()
            .zip(&boundary)
            .filter(|(_, b)| **b)
            .map(|(q, _)| q[0].abs().max(q[1].abs()))
            .sum::<f64>()
            / boundary.iter().filter(|b| **b).count() as f64
    };
    let rough =
        |p: &[[f64; 3]]| (p.iter().map(|q| q[2] * q[2]).sum::<f64>() / p.len() as f64).sqrt();
    let run = |pin, iterations, device: bool| {
        let job = SmoothJob {
            params: SmoothingParams {
                pin_boundary: pin,
                ..Default::default()
            },
            iterations,
        };
        smoothing::run(&m, &job, device.then_some(&dev)).unwrap()
    };
    let free = run(false, 100, true);
    let pinned = run(true, 100, true);
    let e_free = extent(&free.positions);
    let corner = [0usize, 31, 32 * 31, 32 * 32 - 1]
        .map(|i| free.positions[i][0].abs().max(free.positions[i][1].abs()));
    println!(
        "height field 32×32, Taubin × 100: unpinned rim at {e_free:.4} (corners {corner:.3?}), pinned rim at {:.6}; roughness {:.2e} → {:.2e} (free) / {:.2e} (pinned)",
        extent(&pinned.positions),
        rough(&m.positions),
        rough(&free.positions),
        rough(&pinned.positions)
    );
    assert!(e_free < 0.99, "the unpinned rim must move inward: {e_free}");
    // The two corners whose 1-ring includes the diagonal are pulled inward the most.
    assert!(corner[0] < e_free && corner[3] < e_free, "{corner:?}");
    // Pinned: bit-identical to what the device holds before any iteration (float32 of the
    // input relative to the centre), and the reference keeps them exactly.
    let zero = run(true, 0, true);
    let reference = run(true, 100, false);
    // The reference smooths relative to the centre too; its 0-iteration round trip is the
    // baseline (p − c + c may differ from p in the last bit, pinned or not).
    let reference_zero = run(true, 0, false);
    for (i, b) in boundary.iter().enumerate() {
        if *b {
            assert_eq!(pinned.positions[i], zero.positions[i], "vertex {i} moved");
            assert_eq!(
                reference.positions[i], reference_zero.positions[i],
                "vertex {i} moved"
            );
        }
    }
    // Both still smooth the interior.
    assert!(rough(&pinned.positions) < 0.5 * rough(&m.positions));
    assert!(rough(&free.positions) < 0.5 * rough(&m.positions));
}

/// Non-manifold edges: three strips glued along one spine (a T: two collinear strips in the
/// plane z = 0, one standing up along +z). Each spine edge has three faces; `boundary_vertices`
/// does not call it boundary, so pinning leaves it free. The uniform Laplacian averages all
/// fins' neighbours, so the spine is pulled into the standing fin: it rises off the plane.
#[test]
fn non_manifold_spine_is_pulled_toward_the_fins_average() {
    let dev = common::pocl();
    let (len, width) = (12u32, 6u32);
    let mut p: Vec<[f64; 3]> = Vec::new();
    // Spine: x = 0..len, at the origin's y, z.
    for i in 0..len {
        p.push([i as f64, 0.0, 0.0]);
    }
    let mut tris = Vec::new();
    let mut strip = |dir: [f64; 3], p: &mut Vec<[f64; 3]>| {
        let base = p.len() as u32;
        for j in 1..=width {
            for i in 0..len {
                p.push([
                    i as f64 + dir[0] * j as f64,
                    dir[1] * j as f64,
                    dir[2] * j as f64,
                ]);
            }
        }
        let id = |i: u32, j: u32| if j == 0 { i } else { base + (j - 1) * len + i };
        for j in 0..width {
            for i in 0..len - 1 {
                tris.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                tris.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
    };
    strip([0.0, 1.0, 0.0], &mut p);
    strip([0.0, -1.0, 0.0], &mut p);
    strip([0.0, 0.0, 1.0], &mut p);
    let m = mesh("T of three strips", p, tris);
    let t = Topology::build(m.positions.len(), &m.triangles);
    let boundary = t.boundary_vertices(&m.triangles);
    // Interior spine vertices are on non-manifold edges only; the two ends are on rims.
    for i in 1..len - 1 {
        assert!(
            !boundary[i as usize],
            "spine vertex {i} counted as boundary"
        );
        assert_eq!(t.neighbours_of(i as usize).len(), 2 + 3 * 2);
    }
    for pin in [false, true] {
        let job = SmoothJob {
            params: SmoothingParams {
                pin_boundary: pin,
                ..Default::default()
            },
            iterations: 50,
        };
        let out = smoothing::run(&m, &job, Some(&dev)).unwrap();
        assert!(finite(&out.positions) && finite(&out.normals));
        let mid = (len / 2) as usize;
        let rise = out.positions[mid][2];
        println!("T junction, Taubin × 50, pin {pin}: mid-spine vertex rose to z = {rise:.4}, y = {:.2e}", out.positions[mid][1]);
        assert!(
            rise > 0.05,
            "spine should be pulled into the standing fin: {rise}"
        );
        // Symmetric in y: the two flat fins cancel.
        assert!(out.positions[mid][1].abs() < 1e-5);
    }
}

/// The MeshSmoothing component on every edge case, in both layouts, through host-copy: the GL
/// buffers stay finite, and the ring layout (the GL buffers renumbered in RCM order) lands
/// where the csr layout does.
#[test]
fn the_component_handles_every_edge_case_in_both_layouts() {
    use pbrcl::compute::DeviceChoice;
    use pbrcl::engine::components::{MeshSmoothing, SmoothingSettings};
    use pbrcl::interop::InteropChoice;
    use pbrcl::platform::{GlBackend, GlContext, HeadlessContext};
    use pbrcl::render::GpuMesh;

    let ctx = HeadlessContext::new(GlBackend::Auto).expect("a headless GL context");
    let gl = ctx.gl();
    let read = |gpu: &GpuMesh, vbo| -> Vec<f32> {
        let words = gpu.read_vec4_words(gl, vbo);
        words.into_iter().map(f32::from_bits).collect()
    };
    for m in cases() {
        let Ok(probe) = GpuMesh::upload(gl, &m) else {
            continue; // nothing to draw (the empty mesh): nothing to smooth either
        };
        probe.destroy(gl);
        let mut out: Vec<Vec<f32>> = Vec::new();
        for layout in [Layout::Ring, Layout::Csr] {
            let mut gpu = GpuMesh::upload(gl, &m).unwrap();
            let settings = SmoothingSettings {
                params: SmoothingParams {
                    layout,
                    ..Default::default()
                },
                iterations_per_frame: 2,
                ..SmoothingSettings::default()
            };
            let mut c = MeshSmoothing::new(
                &ctx,
                &mut gpu,
                &m,
                settings,
                InteropChoice::HostCopy,
                DeviceChoice::Pocl,
            )
            .unwrap_or_else(|e| panic!("{} ({layout:?}): {e:#}", m.source));
            assert_eq!(c.layout(), layout);
            for _ in 0..3 {
                c.step(gl).unwrap();
            }
            let p = read(&gpu, gpu.position_vbo);
            let n = read(&gpu, gpu.normal_vbo);
            assert!(
                p.iter().chain(&n).all(|x| x.is_finite()),
                "{} ({layout:?}): non-finite GL buffer contents",
                m.source
            );
            // Back in the uploaded order (the ring renumbers the welded slots in RCM order).
            out.push(gpu.in_uploaded_order(&p));
            gpu.destroy(gl);
        }
        let tol = 1e-5 * m.diagonal().max(1e-30) + 1e-6;
        let d = out[0]
            .iter()
            .zip(&out[1])
            .map(|(a, b)| (a - b).abs() as f64)
            .fold(0.0, f64::max);
        assert!(d <= tol, "{}: ring vs csr differ by {d} > {tol}", m.source);
    }
}
