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

/// `feature_preserving.cl` in float64: κ_i = |Σ_j (p_j − p_i)| / Σ_j |p_j − p_i|,
/// w_i = 1 / (1 + (κ_i / threshold)^4).
fn feature_weights_reference(p: &[[f64; 3]], t: &Topology, threshold: f64) -> Vec<f64> {
    (0..p.len())
        .map(|i| {
            let (mut lap, mut len) = ([0.0; 3], 0.0);
            for &j in t.neighbours_of(i) {
                let d = sub(p[j as usize], p[i]);
                lap = pbrcl::mesh::add(lap, d);
                len += norm(d);
            }
            let kappa = if len > 0.0 { norm(lap) / len } else { 0.0 };
            1.0 / (1.0 + (kappa / threshold).powi(4))
        })
        .collect()
}

/// The cube's face of a triangle of the clean cube: (axis, side) where its corners agree.
fn cube_face(clean: &[[f64; 3]], tri: [u32; 3]) -> (usize, i32) {
    (0..3)
        .flat_map(|a| [(a, -1), (a, 1)])
        .find(|&(a, s)| tri.iter().all(|&v| clean[v as usize][a] == s as f64))
        .expect("a cube triangle lies on one face")
}

/// Face flatness and crease angle of a smoothed cube (`clean`: the same vertices unnoised):
/// the RMS distance of the vertices inside each face from that face's least-squares plane,
/// and the mean dihedral angle (degrees) over the mesh edges on the cube's 12 edges.
fn cube_metrics(clean: &Mesh, p: &[[f64; 3]]) -> (f64, f64) {
    let c = &clean.positions;
    let (mut sq, mut count) = (0.0, 0);
    for (a, s) in (0..3).flat_map(|a| [(a, -1.0), (a, 1.0)]) {
        let inside: Vec<[f64; 3]> = (0..c.len())
            .filter(|&i| c[i][a] == s && (0..3).all(|b| b == a || c[i][b].abs() < 1.0))
            .map(|i| p[i])
            .collect();
        let m = inside.len() as f64;
        let mean = inside
            .iter()
            .fold([0.0; 3], |acc, q| pbrcl::mesh::add(acc, *q))
            .map(|x| x / m);
        let mut cov = [[0.0; 3]; 3];
        for q in &inside {
            let d = sub(*q, mean);
            for (r, row) in cov.iter_mut().enumerate() {
                for (k, v) in row.iter_mut().enumerate() {
                    *v += d[r] * d[k];
                }
            }
        }
        // The plane's normal: the covariance's smallest eigenvector, by power iteration on
        // tr·I − C (its largest), starting from the face's own axis.
        let tr = cov[0][0] + cov[1][1] + cov[2][2];
        let mut n = [0.0; 3];
        n[a] = 1.0;
        for _ in 0..200 {
            let y: [f64; 3] =
                std::array::from_fn(|r| tr * n[r] - (0..3).map(|k| cov[r][k] * n[k]).sum::<f64>());
            n = y.map(|x| x / norm(y));
        }
        for q in &inside {
            sq += dot(sub(*q, mean), n).powi(2);
            count += 1;
        }
    }
    let on_edge = |v: u32| c[v as usize].iter().filter(|x| x.abs() == 1.0).count() >= 2;
    let mut edges = std::collections::BTreeMap::<(u32, u32), Vec<usize>>::new();
    for (f, t) in clean.triangles.iter().enumerate() {
        for k in 0..3 {
            let (u, v) = (t[k], t[(k + 1) % 3]);
            edges.entry((u.min(v), u.max(v))).or_default().push(f);
        }
    }
    let normal = |f: usize| {
        let t = clean.triangles[f].map(|v| p[v as usize]);
        let n = cross(sub(t[1], t[0]), sub(t[2], t[0]));
        n.map(|x| x / norm(n))
    };
    let angles: Vec<f64> = edges
        .iter()
        .filter(|((u, v), fs)| {
            on_edge(*u)
                && on_edge(*v)
                && fs.len() == 2
                && cube_face(c, clean.triangles[fs[0]]) != cube_face(c, clean.triangles[fs[1]])
        })
        .map(|(_, fs)| {
            180.0
                - dot(normal(fs[0]), normal(fs[1]))
                    .clamp(-1.0, 1.0)
                    .acos()
                    .to_degrees()
        })
        .collect();
    (
        (sq / count as f64).sqrt(),
        angles.iter().sum::<f64>() / angles.len() as f64,
    )
}

/// Issue 22 item 6(b): on an 8×8-a-face cube with noise σ = 1 % of the edge, 50 frames of
/// Taubin steered by `feature_preserving.cl` flatten the faces to ≤ 0.3× the input's RMS and
/// keep the creases within 5° of 90°, where plain Taubin rounds them; the device run is the
/// float64 mirror's (same Taubin, same weights each frame) within float32's rounding.
#[test]
fn feature_preserving_weights_flatten_the_faces_and_keep_the_creases() {
    use pbrcl::compute::user::plain::PlainSmoothing;
    use pbrcl::params::{Method, SmoothingParams, Weights};
    let (frames, threshold) = (50, 0.17);
    let clean = generate::noisy_cube(8, 0.0, 7);
    let noisy = generate::noisy_cube(8, 0.01, 7);
    let t = Topology::build(noisy.positions.len(), &noisy.triangles);
    let mut spec = UserKernelSpec::new(example("feature_preserving.cl"));
    spec.params.insert(
        "threshold".into(),
        pbrcl::compute::user::ParamValue::Float(threshold),
    );
    let ctx = ClContext::new(&common::pocl()).expect("PoCL");
    let out = plain::run(
        &ctx,
        &noisy,
        &PlainJob {
            specs: &[spec],
            smoothing: Some(PlainSmoothing {
                params: SmoothingParams::default(),
                frames,
            }),
            frames,
            weights: None,
        },
    )
    .expect("run");
    assert!(out.failures.is_empty(), "{:?}", out.failures);
    // The mirror: each frame one weighted Taubin iteration, then the kernel's weights.
    let mut p = noisy.positions.clone();
    let mut w = vec![1.0f32; p.len()];
    for _ in 0..frames {
        pbrcl::mesh::reference::smooth_weighted(
            &t,
            Weights::Uniform,
            Method::DEFAULT,
            1,
            &mut p,
            &w,
        );
        w = feature_weights_reference(&p, &t, threshold)
            .into_iter()
            .map(|x| x as f32)
            .collect();
    }
    let worst = common::max_deviation(&out.positions, &p);
    let device_w = out.smooth_weight.expect("the kernel wrote weights");
    let worst_w = device_w
        .iter()
        .zip(&w)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    let mut plain_p = noisy.positions.clone();
    pbrcl::mesh::reference::smooth(&t, Weights::Uniform, Method::DEFAULT, frames, &mut plain_p);
    let (flat0, crease0) = cube_metrics(&clean, &noisy.positions);
    let (flat_fp, crease_fp) = cube_metrics(&clean, &out.positions);
    let (flat_t, crease_t) = cube_metrics(&clean, &plain_p);
    eprintln!(
        "{}: {} vertices, {frames} frames, threshold {threshold}",
        noisy.source,
        p.len()
    );
    eprintln!("input: face flatness RMS {flat0:.3e}, crease dihedral {crease0:.2} deg");
    eprintln!(
        "feature-preserving: flatness {:.3}x the input's, crease dihedral {crease_fp:.2} deg",
        flat_fp / flat0
    );
    eprintln!(
        "plain Taubin: flatness {:.3}x the input's, crease dihedral {crease_t:.2} deg",
        flat_t / flat0
    );
    eprintln!("device vs float64 mirror: positions {worst:.2e}, weights {worst_w:.2e}");
    assert!(worst < 1e-4, "positions {worst:e} off the float64 mirror");
    assert!(worst_w < 1e-3, "weights {worst_w:e} off the float64 mirror");
    assert!(
        flat_fp <= 0.3 * flat0,
        "flatness {flat_fp:e} vs input {flat0:e}"
    );
    assert!((crease_fp - 90.0).abs() <= 5.0, "crease {crease_fp}°");
    // Plain Taubin rounds the creases: the weights are what keeps them.
    assert!(
        (crease_t - 90.0).abs() > 5.0,
        "plain Taubin's crease {crease_t}°"
    );
}
