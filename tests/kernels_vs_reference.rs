//! The OpenCL kernels (on PoCL) against the float64 CPU reference of the thesis' formulas.

mod common;

use pbrcl::compute::{device, DeviceInfoSummary, Precision};
use pbrcl::mesh::{add, generate, norm, reference, Mesh, Topology};
use pbrcl::params::{Method, NormalWeighting, Weights};
use pbrcl::smoothing::{self, Layout, SmoothJob};

/// Both device layouts: the default (ring, RCM order undone on read-back) and the CSR one.
const LAYOUTS: [Layout; 2] = [Layout::Ring, Layout::Csr];

const TAUBIN: Method = Method::Taubin {
    lambda: 0.5,
    mu: -0.53,
};

/// Runs `job` on PoCL and on the reference and returns (position deviation / diagonal,
/// max normal angle in radians over well-resolved vertices).
///
/// A vertex normal is compared against `tol`-level accuracy only where its 1-ring is
/// resolved: the ring spans ≥ 1/1000 of the diagonal (√ of its faces' area) and its faces do
/// not mostly cancel. Below that, float32's own resolution of the mesh (≈ 1e-7 × diagonal) is
/// a sizeable fraction of the ring and no float32 computation is within 1e-4 rad; those
/// vertices are held to a bound proportional to their conditioning instead, and counted.
fn compare(mesh: &Mesh, job: &SmoothJob) -> (f64, f64) {
    compare_on(&common::pocl(), mesh, job)
}

/// `compare` on the OpenCL device `dev`.
fn compare_on(dev: &DeviceInfoSummary, mesh: &Mesh, job: &SmoothJob) -> (f64, f64) {
    let cl = smoothing::run(mesh, job, Some(dev)).expect("OpenCL run");
    let reference = smoothing::run(mesh, job, None).expect("reference run");
    assert!(cl.positions.iter().flatten().all(|x| x.is_finite()));
    assert!(cl.normals.iter().flatten().all(|x| x.is_finite()));
    let diag = mesh.diagonal();
    let d = common::max_deviation(&cl.positions, &reference.positions) / diag;
    let topo = Topology::build(mesh.positions.len(), &mesh.triangles);
    let fns = reference::face_normals(&reference.positions, &mesh.triangles);
    let (mut worst, mut ill) = (0.0f64, 0usize);
    for i in 0..mesh.positions.len() {
        let a = common::max_angle(&cl.normals[i..=i], &reference.normals[i..=i]);
        let (mut sum, mut total) = ([0.0; 3], 0.0);
        for &f in topo.faces_of(i) {
            sum = add(sum, fns[f as usize]);
            total += norm(fns[f as usize]);
        }
        let ring = (0.5 * total).sqrt() / diag;
        let cancel = if total > 0.0 { norm(sum) / total } else { 0.0 };
        if ring >= 1e-3 && cancel >= 0.5 {
            worst = worst.max(a);
        } else {
            ill += 1;
            let bound = 10.0 * (d.max(1e-7) / ring.max(1e-300)) / cancel.max(1e-300);
            assert!(
                a <= bound.max(1e-4),
                "{}: vertex {i} (ring {ring:.1e} × diagonal) off by {a:e} rad > bound {bound:e}",
                mesh.source
            );
        }
    }
    if ill > 0 {
        println!("  {}: {ill} of {} vertices have an unresolved 1-ring (held to their conditioning bound)", mesh.source, mesh.positions.len());
    }
    (d, worst)
}

fn meshes() -> Vec<Mesh> {
    let mut v: Vec<Mesh> = (0..3)
        .map(|seed| generate::random_closed(4, seed))
        .collect();
    for name in ["bunny.obj", "dragon_5k.obj", "dragon_23k.obj"] {
        v.push(Mesh::load(&common::asset(name)).expect("asset"));
    }
    v
}

fn translated(mesh: &Mesh, diagonals: f64) -> Mesh {
    let d = mesh.diagonal() * diagonals / 3f64.sqrt();
    let mut m = mesh.clone();
    for p in m.positions.iter_mut() {
        *p = [p[0] + d, p[1] + d, p[2] + d];
    }
    m.source = format!("{} + {diagonals} diagonals", mesh.source);
    m
}

fn check_precision(precision: Precision, tol_positions: f64, tol_normals: f64) {
    check_precision_on(&common::pocl(), precision, tol_positions, tol_normals)
}

fn check_precision_on(
    dev: &DeviceInfoSummary,
    precision: Precision,
    tol_positions: f64,
    tol_normals: f64,
) {
    for weights in [Weights::Uniform, Weights::Distance] {
        for base in meshes() {
            // Inverse-edge-length weights are ill-conditioned on the decimated dragons: where
            // one short edge dominates a 1-ring, a λ = 0.5 step moves both ends onto each
            // other (distance × (1 − 2λ) = 0) and the next step divides by that distance, so
            // a 1e-12 perturbation of the float64 input already changes the result by 1e-4 ×
            // diagonal (the 5k one even diverges). Accuracy is not defined there; the
            // stability tests assert that behaviour instead.
            if weights == Weights::Distance && base.source.contains("dragon_") {
                continue;
            }
            for (mesh, layout) in [translated(&base, 0.0), translated(&base, 1000.0)]
                .into_iter()
                .flat_map(|m| LAYOUTS.map(|l| (m.clone(), l)))
            {
                let job = SmoothJob {
                    method: TAUBIN,
                    iterations: 100,
                    weights,
                    precision,
                    layout,
                    ..Default::default()
                };
                let (d, a) = compare_on(dev, &mesh, &job);
                println!(
                    "{} {precision:?} {weights:?} {layout:?} {:<48} max deviation {d:.3e} × diagonal, normals {a:.3e} rad",
                    dev.name.trim(),
                    mesh.source
                );
                assert!(
                    d <= tol_positions,
                    "{}: deviation {d:e} > {tol_positions:e}",
                    mesh.source
                );
                assert!(
                    a <= tol_normals,
                    "{}: normal angle {a:e} > {tol_normals:e}",
                    mesh.source
                );
            }
        }
    }
}

#[test]
fn float32_kernels_match_float64_reference() {
    check_precision(Precision::F32, 1e-6, 1e-4);
}

#[test]
fn float64_kernels_match_float64_reference() {
    let dev = common::pocl();
    assert!(
        dev.fp64,
        "PoCL offers cl_khr_fp64; the float64 kernels must be tested"
    );
    check_precision(Precision::F64, 1e-12, 1e-8);
}

/// The same tolerances on the GPU machine's OpenCL GPU (its own float32 rounding, FMA
/// contraction and work-group sizes).
#[test]
#[ignore = "needs an OpenCL GPU; scripts/device/ignored-tests.sh"]
fn gpu_float32_kernels_match_float64_reference() {
    let dev = device::choose(device::DeviceChoice::Gpu)
        .expect("OpenCL")
        .expect("a GPU");
    check_precision_on(&dev, Precision::F32, 1e-6, 1e-4);
}

#[test]
fn every_normal_weighting_matches() {
    let mesh = Mesh::load(&common::asset("dragon_5k.obj")).unwrap();
    for nw in [
        NormalWeighting::Area,
        NormalWeighting::Uniform,
        NormalWeighting::Angle,
    ] {
        for layout in LAYOUTS {
            let job = SmoothJob {
                iterations: 5,
                normal_weighting: nw,
                layout,
                ..Default::default()
            };
            let (_, a) = compare(&mesh, &job);
            println!("normals {nw:?} {layout:?}: {a:.3e} rad");
            assert!(a <= 1e-4, "{nw:?} {layout:?}: {a:e} rad");
        }
    }
}

#[test]
fn two_runs_are_bit_identical() {
    let dev = common::pocl();
    let mesh = Mesh::load(&common::asset("dragon_23k.obj")).unwrap();
    for layout in LAYOUTS {
        let job = SmoothJob {
            iterations: 20,
            weights: Weights::Distance,
            layout,
            ..Default::default()
        };
        let a = smoothing::run(&mesh, &job, Some(&dev)).unwrap();
        let b = smoothing::run(&mesh, &job, Some(&dev)).unwrap();
        assert_eq!(a.layout, Some(layout));
        let bits = |v: &[[f64; 3]]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.positions), bits(&b.positions), "{layout:?}");
        assert_eq!(bits(&a.normals), bits(&b.normals), "{layout:?}");
    }
}

#[test]
fn the_default_is_the_ring_layout_and_pinning_runs_csr() {
    let dev = common::pocl();
    let mut mesh = Mesh::load(&common::asset("dragon_5k.obj")).unwrap();
    let job = SmoothJob::default();
    assert_eq!(job.layout, Layout::Ring);
    let ring = smoothing::run(&mesh, &job, Some(&dev)).unwrap();
    assert_eq!(ring.layout, Some(Layout::Ring));
    // One Laplacian event per sub-step, one (fused) normals launch, face pass reported as 0.
    assert_eq!(ring.timings.laplacian_ms.len(), 2 * job.iterations);
    assert_eq!(ring.timings.vertex_normals_ms.len(), 1);
    assert_eq!(ring.timings.face_normals_ms, vec![0.0]);
    // The RCM order is undone: vertex i of the output is vertex i of the input, so the ring
    // and CSR runs agree vertex by vertex at float32's level.
    let csr = smoothing::run(
        &mesh,
        &SmoothJob {
            layout: Layout::Csr,
            ..job.clone()
        },
        Some(&dev),
    )
    .unwrap();
    let (d, a) = smoothing::deviation(&ring, &csr);
    assert!(d <= 1e-6 * mesh.diagonal(), "ring vs csr {d:e}");
    assert!(a <= 1e-4, "ring vs csr normals {a:e} rad");
    // Pinned boundaries: the ring layout cannot pin, the CSR one runs and keeps them.
    mesh.triangles.truncate(mesh.triangles.len() - 40);
    let pinned = SmoothJob {
        pin_boundary: true,
        ..job
    };
    assert_eq!(pinned.device_layout(), Layout::Csr);
    let out = smoothing::run(&mesh, &pinned, Some(&dev)).unwrap();
    assert_eq!(out.layout, Some(Layout::Csr));
    let topo = Topology::build(mesh.positions.len(), &mesh.triangles);
    let boundary = topo.boundary_vertices(&mesh.triangles);
    assert!(boundary.iter().any(|&b| b));
    for (i, _) in boundary.iter().enumerate().filter(|(_, &b)| b) {
        let moved = norm(pbrcl::mesh::sub(out.positions[i], mesh.positions[i]));
        assert!(
            moved <= 1e-6 * mesh.diagonal(),
            "pinned vertex {i} moved {moved:e}"
        );
    }
}

#[test]
fn isolated_vertices_stay_and_degenerate_faces_give_no_nan() {
    let dev = common::pocl();
    let mut mesh = generate::icosphere(2, 1.0);
    let isolated = [5.0, -3.0, 2.0];
    mesh.positions.push(isolated);
    // A zero-area face (three coincident points) and a face with a repeated index.
    let n = mesh.positions.len() as u32;
    mesh.positions.extend_from_slice(&[[2.0, 2.0, 2.0]; 3]);
    mesh.triangles.push([n, n + 1, n + 2]);
    mesh.triangles.push([0, 0, 1]);
    for precision in [Precision::F32, Precision::F64] {
        for weights in [Weights::Uniform, Weights::Distance] {
            for nw in [
                NormalWeighting::Area,
                NormalWeighting::Uniform,
                NormalWeighting::Angle,
            ] {
                for layout in LAYOUTS {
                    let job = SmoothJob {
                        iterations: 10,
                        weights,
                        precision,
                        normal_weighting: nw,
                        layout,
                        ..Default::default()
                    };
                    let out = smoothing::run(&mesh, &job, Some(&dev)).unwrap();
                    assert!(out.positions.iter().flatten().all(|x| x.is_finite()));
                    assert!(out.normals.iter().flatten().all(|x| x.is_finite()));
                    let p = out.positions[n as usize - 1];
                    let moved = ((p[0] - isolated[0]).powi(2)
                        + (p[1] - isolated[1]).powi(2)
                        + (p[2] - isolated[2]).powi(2))
                    .sqrt();
                    assert!(moved < 1e-6, "isolated vertex moved by {moved}");
                }
            }
        }
    }
}

/// The selection rule on synthetic device lists (PoCL's summary relabelled as a vendor GPU),
/// so CI checks the GPU case too: auto takes a non-PoCL GPU over PoCL whatever the platform
/// order, PoCL over a non-GPU platform, and `cpu` is the reference.
#[test]
fn auto_device_prefers_a_gpu_and_never_the_first_platform_blindly() {
    let pocl = common::pocl();
    let mut gpu = pocl.clone();
    gpu.platform = "NVIDIA CUDA".into();
    gpu.name = "Fake GPU".into();
    gpu.kind = "GPU".into();
    let mut other_cpu = pocl.clone();
    other_cpu.platform = "Intel(R) OpenCL".into();
    other_cpu.kind = "CPU".into();
    let auto = |list: &[pbrcl::compute::DeviceInfoSummary]| {
        device::select(device::DeviceChoice::Auto, list)
            .unwrap()
            .expect("a device")
    };
    for list in [
        vec![pocl.clone(), gpu.clone()],
        vec![gpu.clone(), pocl.clone()],
        vec![other_cpu.clone(), pocl.clone(), gpu.clone()],
    ] {
        assert_eq!(auto(&list).name, "Fake GPU", "{list:?}");
    }
    assert!(auto(&[other_cpu.clone(), pocl.clone()]).is_pocl());
    // A PoCL "GPU" (pocl-cuda) is not preferred over PoCL's CPU device as a vendor GPU.
    let mut pocl_gpu = pocl.clone();
    pocl_gpu.kind = "GPU".into();
    assert!(!device::select(device::DeviceChoice::Gpu, &[pocl_gpu]).is_ok_and(|d| d.is_some()));
    assert!(device::select(device::DeviceChoice::Cpu, &[gpu])
        .unwrap()
        .is_none());
}

/// The same on the GPU machine's real list.
#[test]
#[ignore = "needs an OpenCL GPU; scripts/device/ignored-tests.sh"]
fn auto_device_on_a_gpu_machine_is_the_gpu() {
    let devices = device::list().unwrap();
    let auto = device::select(device::DeviceChoice::Auto, &devices)
        .unwrap()
        .expect("a device");
    assert!(auto.is_gpu() && !auto.is_pocl(), "{}", auto.label());
}
