//! The ABI examples added with issue 22, on PoCL through the GL-free path
//! (`compute::user::plain`), against float64 CPU mirrors.

mod common;

use std::f64::consts::PI;
use std::path::PathBuf;

use pbrcl::compute::user::plain::{self, PlainJob};
use pbrcl::compute::user::UserKernelSpec;
use pbrcl::compute::ClContext;
use pbrcl::mesh::{cross, dot, generate, norm, sub, Mesh, Topology};

fn example(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("kernels/examples")
        .join(name)
}

fn field_of(mesh: &Mesh, spec: UserKernelSpec, frames: usize) -> Vec<f32> {
    let ctx = ClContext::new(&common::pocl()).expect("PoCL");
    let out = plain::run(
        &ctx,
        mesh,
        &PlainJob {
            specs: &[spec],
            smoothing: None,
            frames,
            weights: None,
        },
    )
    .expect("run");
    assert!(out.failures.is_empty(), "{:?}", out.failures);
    out.field.expect("a field")
}

/// The angle defect in float64: 2π (π on an open boundary) minus the corner angles.
fn angle_defect_reference(mesh: &Mesh) -> Vec<f64> {
    let t = Topology::build(mesh.positions.len(), &mesh.triangles);
    let p = &mesh.positions;
    (0..p.len())
        .map(|i| {
            let faces = t.faces_of(i);
            if faces.is_empty() {
                return 0.0;
            }
            let mut angles = 0.0;
            for &f in faces {
                let tri = mesh.triangles[f as usize];
                let k = tri.iter().position(|&v| v as usize == i).expect("corner");
                let u = sub(p[tri[(k + 1) % 3] as usize], p[i]);
                let v = sub(p[tri[(k + 2) % 3] as usize], p[i]);
                angles += norm(cross(u, v)).atan2(dot(u, v));
            }
            let full = if t.neighbours_of(i).len() > faces.len() {
                PI
            } else {
                2.0 * PI
            };
            full - angles
        })
        .collect()
}

/// Gauss–Bonnet: Σ K = 2πχ, 4π on a closed sphere and 0 on a torus; each vertex as the
/// float64 mirror within float32's rounding of ~6 angles.
#[test]
fn angle_defect_sums_to_4pi_on_a_sphere_and_0_on_a_torus() {
    let cases = [
        (generate::noisy_sphere(3, 1.0, 0.02, 1), 4.0 * PI),
        (generate::torus(48, 24, 1.0, 0.35, 0.0, 1), 0.0),
    ];
    for (mesh, want) in cases {
        let f = field_of(
            &mesh,
            UserKernelSpec::new(example("gaussian_curvature.cl")),
            1,
        );
        let r = angle_defect_reference(&mesh);
        let worst = f
            .iter()
            .zip(&r)
            .map(|(&a, &b)| (a as f64 - b).abs())
            .fold(0.0, f64::max);
        let sum: f64 = f.iter().map(|&x| x as f64).sum();
        let ref_sum: f64 = r.iter().sum();
        eprintln!(
            "{}: Σ K = {sum:.6} (float64 {ref_sum:.9}, want {want:.6}), worst vertex {worst:.2e}",
            mesh.source
        );
        assert!(
            (ref_sum - want).abs() < 1e-9,
            "the mirror is Gauss–Bonnet exact"
        );
        assert!(worst < 2e-5, "{}: {worst:e}", mesh.source);
        assert!((sum - want).abs() < 1e-3, "{}: Σ K = {sum}", mesh.source);
    }
}
