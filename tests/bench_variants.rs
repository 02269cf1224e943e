//! Every layout variant of `bench::variant_chain` (on PoCL) against the float64 reference, held
//! to the same bounds as the baseline kernels (tests/kernels_vs_reference.rs): float32
//! positions within 1e-6 × diagonal after 100 Taubin iterations (uniform weights), normals
//! within 1e-4 rad on well-resolved vertices (ring ≥ 1e-3 × diagonal, faces not cancelling).

mod common;

use pbrcl::bench::variant_chain::{self as variants, NormalsLayout, Variant};
use pbrcl::compute::ClContext;
use pbrcl::compute::Precision;
use pbrcl::mesh::reorder::Order;
use pbrcl::mesh::{add, norm, reference, Mesh, Topology};
use pbrcl::params::SmoothingParams;
use pbrcl::params::{Method, NormalWeighting, Weights};
use pbrcl::smoothing::{self, SmoothJob};

const TAUBIN: Method = Method::Taubin {
    lambda: 0.5,
    mu: -0.53,
};

/// (position deviation / diagonal, worst normal angle over well-resolved vertices, the
/// number of ill-conditioned vertices) of `variant` against the float64 reference.
fn compare(
    ctx: &ClContext,
    mesh: &Mesh,
    variant: Variant,
    iterations: usize,
    reference_run: &smoothing::SmoothOutput,
) -> (f64, f64) {
    // Poison: the device buffers start from the file's positions and +z normals; the output
    // must differ from both wherever the reference moved.
    let out = variants::run(ctx, mesh, variant, TAUBIN, iterations).expect("variant run");
    assert!(out.positions.iter().flatten().all(|x| x.is_finite()));
    assert!(out.normals.iter().flatten().all(|x| x.is_finite()));
    assert_eq!(out.laplacian_ms.len(), 2 * iterations);
    assert_eq!(out.normals_ms.len(), 1);
    let diag = mesh.diagonal();
    let d = common::max_deviation(&out.positions, &reference_run.positions) / diag;
    let topo = Topology::build(mesh.positions.len(), &mesh.triangles);
    let fns = reference::face_normals(&reference_run.positions, &mesh.triangles);
    let mut worst = 0.0f64;
    for i in 0..mesh.positions.len() {
        let a = common::max_angle(&out.normals[i..=i], &reference_run.normals[i..=i]);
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
            let bound = 10.0 * (d.max(1e-7) / ring.max(1e-300)) / cancel.max(1e-300);
            assert!(
                a <= bound.max(1e-4),
                "{} {}: vertex {i} (ring {ring:.1e}) off by {a:e} rad > bound {bound:e}",
                mesh.source,
                variant.label()
            );
        }
    }
    (d, worst)
}

fn reference_for(
    mesh: &Mesh,
    weights: Weights,
    nw: NormalWeighting,
    it: usize,
) -> smoothing::SmoothOutput {
    let job = SmoothJob {
        params: SmoothingParams {
            method: TAUBIN,
            weights,
            normal_weighting: nw,
            precision: Precision::F64,
            pin_boundary: false,
            ..Default::default()
        },
        iterations: it,
    };
    smoothing::run(mesh, &job, None).expect("reference")
}

#[test]
fn every_layout_and_order_matches_the_float64_reference() {
    let ctx = ClContext::new(&common::pocl()).unwrap();
    for name in ["bunny.obj", "dragon_23k.obj"] {
        let mesh = Mesh::load(&common::asset(name)).unwrap();
        let r = reference_for(&mesh, Weights::Uniform, NormalWeighting::Area, 100);
        // The reference really moved the mesh: a variant that wrote nothing would fail.
        let moved = common::max_deviation(&r.positions, &mesh.positions) / mesh.diagonal();
        assert!(moved > 1e-4, "{name}: reference moved only {moved:e}");
        for layout in [
            NormalsLayout::TwoPass,
            NormalsLayout::Fan,
            NormalsLayout::Ring,
        ] {
            for order in [Order::None, Order::Rcm, Order::Morton] {
                let v = Variant {
                    layout,
                    order,
                    ..Default::default()
                };
                let (d, a) = compare(&ctx, &mesh, v, 100, &r);
                println!(
                    "{name:<16} {:<40} {d:.3e} × diagonal, normals {a:.3e} rad",
                    v.label()
                );
                assert!(d <= 1e-6, "{name} {}: deviation {d:e}", v.label());
                assert!(a <= 1e-4, "{name} {}: normals {a:e} rad", v.label());
            }
        }
    }
}

#[test]
fn work_group_sizes_and_normal_weightings_match() {
    let ctx = ClContext::new(&common::pocl()).unwrap();
    let mesh = Mesh::load(&common::asset("dragon_5k.obj")).unwrap();
    for nw in [
        NormalWeighting::Area,
        NormalWeighting::Uniform,
        NormalWeighting::Angle,
    ] {
        let r = reference_for(&mesh, Weights::Uniform, nw, 5);
        for (layout, wg) in [
            (NormalsLayout::TwoPass, 32),
            (NormalsLayout::Fan, 128),
            (NormalsLayout::Ring, 256),
            (NormalsLayout::Ring, 1),
        ] {
            let v = Variant {
                layout,
                normals: nw,
                work_group: wg,
                order: Order::Rcm,
                ..Default::default()
            };
            let (d, a) = compare(&ctx, &mesh, v, 5, &r);
            println!("{:<40} {d:.3e} × diagonal, normals {a:.3e} rad", v.label());
            assert!(d <= 1e-6 && a <= 1e-4, "{}: {d:e}, {a:e} rad", v.label());
        }
    }
}

#[test]
fn float64_and_distance_weights_in_the_ring_layout() {
    let ctx = ClContext::new(&common::pocl()).unwrap();
    let mesh = Mesh::load(&common::asset("bunny.obj")).unwrap();
    let r = reference_for(&mesh, Weights::Distance, NormalWeighting::Area, 100);
    for (precision, tol_p, tol_n) in [(Precision::F32, 1e-6, 1e-4), (Precision::F64, 1e-12, 1e-8)] {
        let v = Variant {
            precision,
            weights: Weights::Distance,
            layout: NormalsLayout::Ring,
            order: Order::Rcm,
            ..Default::default()
        };
        let (d, a) = compare(&ctx, &mesh, v, 100, &r);
        println!("{:<40} {d:.3e} × diagonal, normals {a:.3e} rad", v.label());
        assert!(d <= tol_p && a <= tol_n, "{}: {d:e}, {a:e} rad", v.label());
    }
}

#[test]
fn the_ring_layout_handles_boundaries_and_non_manifold_vertices() {
    // The bunny is open (holes at the base); add a second fan glued at one vertex and a
    // degenerate face so the irregular list is exercised.
    let ctx = ClContext::new(&common::pocl()).unwrap();
    let mut mesh = Mesh::load(&common::asset("bunny.obj")).unwrap();
    let n = mesh.positions.len() as u32;
    let p0 = mesh.positions[0];
    mesh.positions.push([p0[0] + 0.01, p0[1], p0[2]]);
    mesh.positions.push([p0[0], p0[1] + 0.01, p0[2]]);
    mesh.triangles.push([0, n, n + 1]);
    mesh.triangles.push([1, 1, 2]);
    let r = reference_for(&mesh, Weights::Uniform, NormalWeighting::Area, 20);
    let v = Variant {
        layout: NormalsLayout::Ring,
        ..Default::default()
    };
    let out = variants::run(&ctx, &mesh, v, TAUBIN, 20).unwrap();
    assert!(out.irregular >= 2, "irregular vertices: {}", out.irregular);
    let (d, a) = compare(&ctx, &mesh, v, 20, &r);
    assert!(d <= 1e-6 && a <= 1e-4, "{d:e}, {a:e} rad");
}
