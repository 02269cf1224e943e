//! The OpenCL kernels (on PoCL) against the float64 CPU reference of the thesis' formulas.

mod common;

use pbrcl::compute::{device, DeviceInfoSummary, Precision};
use pbrcl::mesh::{add, generate, norm, reference, Mesh, Topology};
use pbrcl::params::SmoothingParams;
use pbrcl::params::{Method, NormalWeighting, Weights};
use pbrcl::smoothing::{self, Layout, SmoothJob};

/// Both device layouts: the default (ring, RCM order undone on read-back) and the CSR one.
const LAYOUTS: [Layout; 2] = [Layout::Ring, Layout::Csr];

const TAUBIN: Method = Method::Taubin {
    lambda: 0.5,
    mu: -0.53,
};

/// The largest float32 rounding bound (rad) of a vertex normal that counts as resolved: the
/// callers' normal tolerance. A vertex with a larger bound is held to its own bound instead.
const RESOLVED: f64 = 1e-4;

/// Runs `job` on PoCL and on the reference and returns (position deviation / diagonal,
/// max normal angle in radians over well-resolved vertices).
///
/// Every vertex normal is held to `normal_bound`, the error float32 can make on its 1-ring
/// given the positions the kernel actually had. Where the ring is resolved (it spans ≥ 1/1000
/// of the diagonal, √ of its faces' area, its faces do not mostly cancel, and its bound is at
/// most [`RESOLVED`]) the caller's tolerance applies too; the rest ("ill-conditioned": tiny or
/// cancelling rings, where float32's resolution of the mesh is a sizeable fraction of the ring)
/// are counted and held to their own finite bound. A vertex whose bound is undetermined (its
/// float32 error could exceed its whole sum) fails the test: none of these meshes has one.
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
    let min_cross = reference::min_cross(diag);
    let (mut worst, mut ill, mut ill_worst, mut ill_bound) = (0.0f64, 0usize, 0.0f64, 0.0f64);
    let mut sliver = 0usize;
    let mut undetermined = Vec::new();
    for i in 0..mesh.positions.len() {
        let a = common::max_angle(&cl.normals[i..=i], &reference.normals[i..=i]);
        let bound = normal_bound(
            i,
            &topo,
            &mesh.triangles,
            &reference.positions,
            &cl.positions,
            job.params.normal_weighting,
            min_cross,
            job.params.precision,
        )
        .unwrap_or_else(|why| {
            // Rounding could put either side on either side of the cancellation rule; what
            // the kernels do there is keep the previous normal exactly as the reference does
            // (their faces cancel: duplicates of opposite winding). Held to that.
            undetermined.push(why);
            4.0 * (unit_roundoff(job.params.precision) + unit_roundoff(Precision::F64))
        });
        assert!(
            a <= bound,
            "{}: vertex {i} off by {a:e} rad > its float32 bound {bound:e} rad",
            mesh.source
        );
        let (mut sum, mut total) = ([0.0; 3], 0.0);
        for &f in topo.faces_of(i) {
            sum = add(sum, fns[f as usize]);
            total += norm(fns[f as usize]);
        }
        let ring = (0.5 * total).sqrt() / diag;
        let cancel = if total > 0.0 { norm(sum) / total } else { 0.0 };
        // Resolved: a ring float32 can resolve to the tolerance. The ring's size and
        // cancellation alone do not say so: a 1-ring with a sliver face passes both while its
        // own rounding bound is far above RESOLVED (dragon_5k has such vertices; the GPU's FMA
        // contraction rounds them differently from PoCL, 2.25e-4 rad within a 2.3e-3 bound).
        if ring >= 1e-3 && cancel >= 0.5 && bound <= RESOLVED {
            worst = worst.max(a);
        } else {
            if ring >= 1e-3 && cancel >= 0.5 {
                sliver += 1;
            }
            ill += 1;
            ill_worst = ill_worst.max(a);
            ill_bound = ill_bound.max(bound);
        }
    }
    if ill > 0 {
        println!(
            "  {}: {ill} of {} vertices have an unresolved 1-ring ({sliver} of them a large, \
             uncancelled ring whose rounding bound exceeds {RESOLVED:e} rad): worst \
             {ill_worst:.2e} rad, largest rounding bound {ill_bound:.2e} rad; {} held to keeping \
             their normal",
            mesh.source,
            mesh.positions.len(),
            undetermined.len()
        );
    }
    (d, worst)
}

/// The unit roundoff of the kernels' arithmetic: 2⁻²⁴ for float32, 2⁻⁵³ for float64.
fn unit_roundoff(precision: Precision) -> f64 {
    match precision {
        Precision::F32 => f32::EPSILON as f64 / 2.0,
        Precision::F64 => f64::EPSILON / 2.0,
    }
}

/// Vertex `i`'s weighted face sum S = Σ t_f over positions `x`, evaluated exactly (in float64),
/// with a bound on the rounding error of evaluating it in arithmetic of unit roundoff `u`,
/// and Σ|t_f| (what the cancellation rule compares against).
///
/// Rounding bound (first order in u, cheap second-order terms kept): the edges are formed by a
/// subtraction, off by ≤ u·L₁ (L₁ ≥ L₂ the face's two longest edges, which bound any corner's
/// pair); a cross-product component is two products and a difference, so
/// |δc| ≤ δe (L₁ + L₂) + δe² + 3u·L₁L₂ with δe = u·L₁. The face terms t_f are then off by
/// area (t = c): |δc|; uniform (t = c/|c|): δn = min(2, 2|δc|/|c|) + 3u; angle (t = θ c/|c|):
/// θ·δn + δθ, with δθ ≤ asin(δe/l₁) + asin(δe/l₂) (the corner's edges turning) +
/// min(5u/sin θ, √(10u)) (acos of a rounded cosine). A face within |δc| of the degenerate
/// cut-off `min_cross` may be in the rounded sum or not: its whole term counts as error.
/// Summing k terms adds (k − 1)·u·Σ|t_f|. `read_back` is the relative error with which `x`
/// holds the coordinates the computing side used (a float64 kernel's are centred, and adding
/// the centre back rounds: 2⁻⁵³ of |x|; float32 values read back into float64 are exact).
#[allow(clippy::too_many_arguments)]
fn ring_sum(
    i: usize,
    topo: &Topology,
    triangles: &[[u32; 3]],
    x: &[[f64; 3]],
    weighting: NormalWeighting,
    min_cross: f64,
    u: f64,
    read_back: f64,
) -> ([f64; 3], f64, f64) {
    let (mut s, mut ds, mut mag, mut k) = ([0.0f64; 3], 0.0f64, 0.0f64, 0usize);
    for &f in topo.faces_of(i) {
        let t = triangles[f as usize];
        let (a, b, c) = (t[0] as usize, t[1] as usize, t[2] as usize);
        let edge = |from: usize, to: usize| pbrcl::mesh::sub(x[to], x[from]);
        let lens = [norm(edge(a, b)), norm(edge(a, c)), norm(edge(b, c))];
        let mut sorted = lens;
        sorted.sort_by(|p, q| q.total_cmp(p));
        let (l1, l2) = (sorted[0], sorted[1]);
        let far = [a, b, c]
            .map(|v| norm(x[v]))
            .into_iter()
            .fold(0.0, f64::max);
        let de = u * l1 + 2.0 * read_back * far;
        let dc = de * (l1 + l2) + de * de + 3.0 * u * l1 * l2;
        let cf = pbrcl::mesh::cross(edge(a, b), edge(a, c));
        let len = norm(cf);
        let (term, dterm, weight) = match weighting {
            NormalWeighting::Area => (cf, dc, len),
            _ if len == 0.0 => ([0.0; 3], 0.0, 0.0),
            NormalWeighting::Uniform => (
                pbrcl::mesh::scale(cf, 1.0 / len),
                (2.0 * dc / len).min(2.0) + 3.0 * u,
                1.0,
            ),
            NormalWeighting::Angle => {
                let theta = reference::corner_angle(x, t, i as u32);
                let (ea, eb) = if i == a {
                    (lens[0], lens[1])
                } else if i == b {
                    (lens[0], lens[2])
                } else {
                    (lens[1], lens[2])
                };
                let turn = |l: f64| {
                    if de < l {
                        (de / l).asin()
                    } else {
                        std::f64::consts::PI
                    }
                };
                let acos_err = (5.0 * u / theta.sin().max(1e-300)).min((10.0 * u).sqrt());
                let dn = (2.0 * dc / len).min(2.0) + 3.0 * u;
                (
                    pbrcl::mesh::scale(cf, theta / len),
                    theta * dn + turn(ea) + turn(eb) + acos_err,
                    theta,
                )
            }
        };
        if (len - min_cross).abs() <= dc {
            // In the rounded sum or not: its whole term is uncertain.
            if len > min_cross {
                s = add(s, term);
            }
            ds += weight + dterm;
            mag += weight;
            k += 1;
        } else if len > min_cross {
            s = add(s, term);
            ds += dterm;
            mag += weight;
            k += 1;
        }
    }
    ds += k.saturating_sub(1) as f64 * u * (mag + ds);
    (s, ds, mag)
}

/// The largest angle (rad) between vertex `i`'s device normal and its float64 reference that
/// rounding can explain, given the positions each side actually had (`p` the reference's, `q`
/// the kernel's, read back exactly), or why the normal is not determined.
///
/// The kernel's sum is S̃ with |S̃ − S(q)| ≤ ε_q (`ring_sum` at the kernel's precision), the
/// reference's |S_ref − S(p)| ≤ ε_p (float64). The directions of S and S + δ differ by at most
/// asin(|δ|/|S|) when |δ| < |S|, so the bound is angle(S(p), S(q)) — exact, from the two
/// position sets — + asin(ε_q/|S(q)|) + asin(ε_p/|S(p)|) + the normalisations' 4u each.
/// This is finite wherever the sums exceed their rounding, including tiny rings, whose
/// conditioning shows up as a large ε/|S|. Where both sums are certainly below the cancellation
/// rule (|S| ≤ 1e-5 Σ|t_f| keeps the previous normal; duplicate faces of opposite winding
/// cancel exactly), both keep the normal they started with. Where either side might fall on
/// either side of that rule, or a sum is within its rounding of zero, `Err`.
#[allow(clippy::too_many_arguments)]
fn normal_bound(
    i: usize,
    topo: &Topology,
    triangles: &[[u32; 3]],
    p: &[[f64; 3]],
    q: &[[f64; 3]],
    weighting: NormalWeighting,
    min_cross: f64,
    precision: Precision,
) -> Result<f64, String> {
    let (uq, up) = (unit_roundoff(precision), unit_roundoff(Precision::F64));
    let back = if precision == Precision::F64 { up } else { 0.0 };
    let (sq, eq, mq) = ring_sum(i, topo, triangles, q, weighting, min_cross, uq, back);
    let (sp, ep, mp) = ring_sum(i, topo, triangles, p, weighting, min_cross, up, 0.0);
    let keep = reference::NORMAL_CANCELLATION;
    let (nq, np) = (norm(sq), norm(sp));
    let surely_kept = |n: f64, e: f64, m: f64| n + e <= keep * (m - e).max(0.0) || m == 0.0;
    let surely_computed = |n: f64, e: f64, m: f64| e < n && n - e > keep * (m + e);
    if surely_kept(nq, eq, mq) && surely_kept(np, ep, mp) {
        return Ok(4.0 * (uq + up));
    }
    if !(surely_computed(nq, eq, mq) && surely_computed(np, ep, mp)) {
        return Err(format!(
            "its normal is not determined at this precision: |S| = {nq:e} ± {eq:e} (kernel), \
             {np:e} ± {ep:e} (reference), Σ|t_f| = {mq:e}"
        ));
    }
    let between = common::max_angle(
        &[pbrcl::mesh::scale(sq, 1.0 / nq)],
        &[pbrcl::mesh::scale(sp, 1.0 / np)],
    );
    // S(q) itself is evaluated here in float64: its own rounding, which matters only for a
    // float64 kernel (and `max_angle`'s few ulps).
    let here = ring_sum(i, topo, triangles, q, weighting, min_cross, up, 0.0).1;
    Ok(between + (eq / nq).asin() + (ep / np).asin() + (here / nq).asin() + 8.0 * (uq + up))
}

fn meshes() -> Vec<Mesh> {
    let mut v: Vec<Mesh> = (0..3)
        .map(|seed| generate::random_closed(4, seed))
        .collect();
    for name in ["bunny.obj", "dragon_5k.obj", "dragon_23k.obj"] {
        v.push(common::load_asset(name));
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
                    params: SmoothingParams {
                        method: TAUBIN,
                        weights,
                        precision,
                        layout,
                        ..Default::default()
                    },
                    iterations: 100,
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
    let mesh = common::load_asset("dragon_5k.obj");
    for nw in [
        NormalWeighting::Area,
        NormalWeighting::Uniform,
        NormalWeighting::Angle,
    ] {
        for layout in LAYOUTS {
            let job = SmoothJob {
                params: SmoothingParams {
                    normal_weighting: nw,
                    layout,
                    ..Default::default()
                },
                iterations: 5,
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
    let mesh = common::load_asset("dragon_23k.obj");
    for layout in LAYOUTS {
        let job = SmoothJob {
            params: SmoothingParams {
                weights: Weights::Distance,
                layout,
                ..Default::default()
            },
            iterations: 20,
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
    let mut mesh = common::load_asset("dragon_5k.obj");
    let job = SmoothJob::default();
    assert_eq!(job.params.layout, Layout::Ring);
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
            params: SmoothingParams {
                layout: Layout::Csr,
                ..job.params
            },
            ..job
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
        params: SmoothingParams {
            pin_boundary: true,
            ..job.params
        },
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
                        params: SmoothingParams {
                            weights,
                            precision,
                            normal_weighting: nw,
                            layout,
                            ..Default::default()
                        },
                        iterations: 10,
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
