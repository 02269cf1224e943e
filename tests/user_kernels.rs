//! User kernels (issue 12) on PoCL: the examples in kernels/examples/ against float64 CPU
//! versions of the same formulas, the bad-kernel policy (build errors at file:line, wrong
//! signatures listing the ABI, NaN/Inf writes undone, slow kernels stopped, a failed rebuild
//! keeping the last good program), and the scene syntax's refusals. The renderer goldens are
//! in tests/user_kernels_render.rs.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use std::cell::RefCell;

use pbrcl::compute::user::{
    Clock, FrameReport, ParamValue, StageMesh, Stopped, UserKernelError, UserKernelSpec, UserStages,
};
use pbrcl::compute::{Chain, ClContext};
use pbrcl::mesh::{generate, Mesh, Topology};

fn example(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("kernels/examples")
        .join(name)
}

/// A mesh on a plain chain (csr, the mesh's order) standing in for the shared one: the
/// same buffers (welded float4 positions and normals), the same stages.
struct Rig {
    cl: ClContext,
    chain: RefCell<Chain>,
    /// As the buffers hold them at the start (normals from the chain's own pass).
    p0: Vec<[f32; 4]>,
    n0: Vec<[f32; 4]>,
    triangles: Vec<[u32; 3]>,
    topology: Topology,
    diagonal: f64,
}

fn rig(mesh: &Mesh) -> Rig {
    let cl = ClContext::new(&common::pocl()).unwrap();
    let topology = Topology::build(mesh.positions.len(), &mesh.triangles);
    let (chain, p0, n0) = common::csr_chain(&cl, mesh, &topology);
    Rig {
        p0,
        n0,
        chain: RefCell::new(chain),
        triangles: mesh.triangles.clone(),
        topology,
        diagonal: mesh.diagonal(),
        cl,
    }
}

impl Rig {
    fn stages(&self, specs: &[UserKernelSpec]) -> Result<UserStages, UserKernelError> {
        UserStages::new(
            &self.chain.borrow(),
            &StageMesh {
                positions: &self.p0,
                normals: &self.n0,
                triangles: &self.triangles,
                topology: &self.topology,
            },
            specs,
        )
    }

    fn try_frame(&self, s: &mut UserStages, frame: u32) -> Result<FrameReport, UserKernelError> {
        s.run_frame(&mut self.chain.borrow_mut(), Clock::fixed(frame))
    }

    fn frame(&self, s: &mut UserStages, frame: u32) -> FrameReport {
        self.try_frame(s, frame).unwrap()
    }

    fn raw(&self) -> (Vec<[f32; 4]>, Vec<[f32; 4]>) {
        let (p, n) = self.chain.borrow_mut().read_raw_f32().unwrap();
        let v4 = |w: &[f32]| {
            w.chunks_exact(4)
                .map(|c| [c[0], c[1], c[2], c[3]])
                .collect::<Vec<_>>()
        };
        (v4(&p), v4(&n))
    }

    fn positions(&self) -> Vec<[f32; 4]> {
        self.raw().0
    }

    fn normals(&self) -> Vec<[f32; 4]> {
        self.raw().1
    }

    /// The field, which the stages pack into normals.w.
    fn field(&self) -> Vec<f32> {
        self.normals().iter().map(|n| n[3]).collect()
    }
}

fn spec(file: &Path, params: &[(&str, ParamValue)]) -> UserKernelSpec {
    UserKernelSpec {
        params: params
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect::<BTreeMap<_, _>>(),
        ..UserKernelSpec::new(file)
    }
}

fn p3(p: &[f32; 4]) -> [f64; 3] {
    [p[0] as f64, p[1] as f64, p[2] as f64]
}
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn len(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// The float64 version of kernels/examples/mean_curvature.cl.
fn mean_curvature_reference(
    p: &[[f32; 4]],
    tris: &[[u32; 3]],
    t: &Topology,
    cotangent: bool,
) -> Vec<f64> {
    (0..p.len())
        .map(|i| {
            let pi = p3(&p[i]);
            let mut lap = [0.0; 3];
            if !cotangent {
                let (b, e) = (
                    t.neighbour_offsets[i] as usize,
                    t.neighbour_offsets[i + 1] as usize,
                );
                for &j in &t.neighbours[b..e] {
                    let d = sub(p3(&p[j as usize]), pi);
                    lap = [lap[0] + d[0], lap[1] + d[1], lap[2] + d[2]];
                }
                return if e > b {
                    len(lap) / (e - b) as f64
                } else {
                    0.0
                };
            }
            let mut area = 0.0;
            for &f in &t.faces[t.face_offsets[i] as usize..t.face_offsets[i + 1] as usize] {
                let [a, b, c] = tris[f as usize];
                let i32_ = i as u32;
                let j = if a == i32_ {
                    b
                } else if b == i32_ {
                    c
                } else {
                    a
                };
                let l = if a == i32_ {
                    c
                } else if b == i32_ {
                    a
                } else {
                    b
                };
                let (pj, pl) = (p3(&p[j as usize]), p3(&p[l as usize]));
                let twice = len(cross(sub(pj, pi), sub(pl, pi)));
                if twice <= 0.0 {
                    continue;
                }
                let cot_l = dot(sub(pi, pl), sub(pj, pl)) / twice;
                let cot_j = dot(sub(pi, pj), sub(pl, pj)) / twice;
                let (dj, dl) = (sub(pj, pi), sub(pl, pi));
                for k in 0..3 {
                    lap[k] += cot_l * dj[k] + cot_j * dl[k];
                }
                area += twice / 6.0;
            }
            if area > 0.0 {
                len(lap) / (4.0 * area)
            } else {
                0.0
            }
        })
        .collect()
}

/// The float64 version of kernels/examples/heat.cl after `frames` frames.
fn heat_reference(t: &Topology, seed: usize, rate: f64, frames: usize) -> Vec<f64> {
    let n = t.neighbour_offsets.len() - 1;
    let mut u = vec![0.0f64; n];
    for _ in 0..frames {
        let prev = u.clone();
        for i in 0..n {
            if i == seed {
                u[i] = 1.0;
                continue;
            }
            let (b, e) = (
                t.neighbour_offsets[i] as usize,
                t.neighbour_offsets[i + 1] as usize,
            );
            let s: f64 = t.neighbours[b..e]
                .iter()
                .map(|&j| prev[j as usize] - prev[i])
                .sum();
            u[i] = if e > b {
                prev[i] + rate * s / (e - b) as f64
            } else {
                prev[i]
            };
        }
    }
    u
}

/// The float64 version of kernels/examples/wave.cl at time `time`: (positions, field).
fn wave_reference(
    p: &[[f32; 4]],
    n: &[[f32; 4]],
    time: f64,
    seed: usize,
    a: f64,
    k: f64,
    w: f64,
) -> (Vec<[f64; 3]>, Vec<f64>) {
    let s = p3(&p[seed]);
    p.iter()
        .zip(n)
        .map(|(pi, ni)| {
            let r = p3(pi);
            let h = a * (k * len(sub(r, s)) - w * time).sin();
            let nn = p3(ni);
            ([r[0] + h * nn[0], r[1] + h * nn[1], r[2] + h * nn[2]], h)
        })
        .unzip()
}

fn bunny() -> Mesh {
    Mesh::load(&common::asset("bunny.obj")).unwrap()
}

#[test]
fn mean_curvature_uniform_matches_float64() {
    for mesh in [generate::noisy_sphere(3, 1.0, 0.01, 3), bunny()] {
        let r = rig(&mesh);
        let mut s = r
            .stages(&[spec(
                &example("mean_curvature.cl"),
                &[("cotangent", ParamValue::Int(0))],
            )])
            .unwrap();
        r.frame(&mut s, 0);
        let want = mean_curvature_reference(&r.p0, &r.triangles, &r.topology, false);
        let got = r.field();
        // |Δp| is a length: compare on the mesh's scale (float32 holds ~1e-7 of it).
        let worst = got
            .iter()
            .zip(&want)
            .map(|(g, w)| (*g as f64 - w).abs())
            .fold(0.0, f64::max)
            / r.diagonal;
        println!(
            "uniform |Δp|: max error {worst:.2e} × diagonal ({} v)",
            want.len()
        );
        assert!(
            worst < 1e-6,
            "uniform Laplacian magnitude off by {worst:e} × diagonal"
        );
        assert!(
            want.iter().any(|&w| w > 0.0),
            "the reference is not all zero"
        );
    }
}

#[test]
fn mean_curvature_cotangent_matches_float64() {
    for mesh in [generate::noisy_sphere(3, 1.0, 0.01, 3), bunny()] {
        let r = rig(&mesh);
        let mut s = r
            .stages(&[spec(
                &example("mean_curvature.cl"),
                &[("cotangent", ParamValue::Int(1))],
            )])
            .unwrap();
        r.frame(&mut s, 0);
        let want = mean_curvature_reference(&r.p0, &r.triangles, &r.topology, true);
        let got = r.field();
        // H has units 1/length and cot weights amplify rounding at obtuse corners: relative
        // error, against the curvature scale 1/diagonal.
        let scale = 1.0 / r.diagonal;
        let worst = got
            .iter()
            .zip(&want)
            .map(|(g, w)| (*g as f64 - w).abs() / (w.abs() + scale))
            .fold(0.0, f64::max);
        println!(
            "cotangent H: max relative error {worst:.2e} ({} v)",
            want.len()
        );
        assert!(
            worst < 1e-4,
            "cotangent mean curvature off by {worst:e} (relative)"
        );
    }
}

#[test]
fn cotangent_mean_curvature_of_a_sphere_is_one_over_its_radius() {
    let r = rig(&generate::icosphere(4, 2.0));
    let mut s = r
        .stages(&[spec(
            &example("mean_curvature.cl"),
            &[("cotangent", ParamValue::Int(1))],
        )])
        .unwrap();
    r.frame(&mut s, 0);
    let f = r.field();
    // The barycentric area is not the Voronoi one: exact only where the triangles around a
    // vertex are alike, so the 12 valence-5 vertices and their rings are off by up to ~15 %.
    let mean = f.iter().map(|&h| h as f64).sum::<f64>() / f.len() as f64;
    let worst = f
        .iter()
        .map(|h| (*h as f64 - 0.5).abs())
        .fold(0.0, f64::max);
    println!("H on a radius-2 sphere: mean {mean:.5}, worst |H − 0.5| {worst:.4}");
    assert!((mean - 0.5).abs() < 0.005, "mean H {mean}, want 0.5");
    assert!(worst < 0.1, "H on a radius-2 sphere: off 0.5 by {worst}");
}

#[test]
fn heat_matches_float64_after_200_frames() {
    let mesh = bunny();
    let r = rig(&mesh);
    let mut s = r
        .stages(&[spec(
            &example("heat.cl"),
            &[
                ("seed", ParamValue::Int(0)),
                ("rate", ParamValue::Float(0.9)),
            ],
        )])
        .unwrap();
    let mut report = Default::default();
    for frame in 0..200 {
        report = r.frame(&mut s, frame);
    }
    let want = heat_reference(&r.topology, 0, 0.9, 200);
    let got = r.field();
    let worst = got
        .iter()
        .zip(&want)
        .map(|(g, w)| (*g as f64 - w).abs())
        .fold(0.0, f64::max);
    println!(
        "heat: max |u − u_ref| {worst:.2e} after 200 frames; range {:?}",
        report.field_range
    );
    assert!(worst < 1e-5, "heat off by {worst:e}");
    assert_eq!(got[0], 1.0, "the seed is held at 1");
    assert!(
        want.iter().filter(|&&u| u > 1e-3).count() > 50,
        "heat spread"
    );
    let [lo, hi] = report.field_range.expect("a field range");
    assert_eq!(hi, 1.0);
    assert!((0.0..1e-3).contains(&lo), "{lo}");
    // Positions and normals' xyz are untouched: the kernel names neither.
    assert_eq!(r.positions(), r.p0);
}

#[test]
fn wave_with_normals_after_matches_float64() {
    let mesh = generate::icosphere(3, 1.0);
    let r = rig(&mesh);
    let params = [
        ("seed", ParamValue::Int(5)),
        ("amplitude", ParamValue::Float(0.05)),
        ("wavenumber", ParamValue::Float(6.0)),
        ("omega", ParamValue::Float(4.0)),
    ];
    let mut sp = spec(&example("wave.cl"), &params);
    sp.normals_after = true;
    let mut s = r.stages(&[sp]).unwrap();
    for frame in 0..10 {
        r.frame(&mut s, frame);
    }
    // Frame 9 at 60 Hz.
    let (want_p, want_f) = wave_reference(&r.p0, &r.n0, 9.0 / 60.0, 5, 0.05, 6.0, 4.0);
    let got_p: Vec<[f64; 3]> = r.positions().iter().map(p3).collect();
    let dev = common::max_deviation(&got_p, &want_p) / r.diagonal;
    let got_f = r.field();
    let df = got_f
        .iter()
        .zip(&want_f)
        .map(|(g, w)| (*g as f64 - w).abs())
        .fold(0.0, f64::max);
    println!("wave: positions {dev:.2e} × diagonal, field {df:.2e}");
    assert!(dev < 1e-6, "{dev:e}");
    assert!(df < 1e-6, "{df:e}");
    // Normals were recomputed from the displaced positions: no longer the sphere's.
    let got_n: Vec<[f64; 3]> = r.normals().iter().map(p3).collect();
    let n0: Vec<[f64; 3]> = r.n0.iter().map(p3).collect();
    assert!(
        common::max_angle(&got_n, &n0) > 0.01,
        "normals follow the wave"
    );
}

fn write_kernel(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pbrcl-user-kernels-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_build_error_names_the_file_and_line() {
    let r = rig(&generate::icosphere(1, 1.0));
    let p = write_kernel(
        "broken.cl",
        "#include \"pbrcl_user.h\"\n__kernel void k(__global float* field, const uint vertex_count)\n{\n    field[get_global_id(0)] = undeclared_thing;\n}\n",
    );
    let e = r
        .stages(&[UserKernelSpec::new(&p)])
        .err()
        .expect("a build error");
    let msg = e.to_string();
    println!("{msg}");
    assert!(matches!(e, UserKernelError::Build { .. }));
    assert!(
        msg.contains(&format!("{}:4:", p.display())),
        "file:line 4 in\n{msg}"
    );
    assert!(msg.contains("undeclared_thing"));
    assert!(msg.contains("fix:"));
}

#[test]
fn wrong_signatures_name_the_argument_and_list_the_abi() {
    let r = rig(&generate::icosphere(1, 1.0));
    let cases: &[(&str, &str, &str)] = &[
        (
            "positions as float*",
            "__kernel void k(__global float* positions) {}",
            "declare it `__global float4* positions`",
        ),
        (
            "writable field_prev",
            "__kernel void k(__global float* field_prev) {}",
            "declare it `__global const float* field_prev`",
        ),
        (
            "an unknown name",
            "__kernel void k(__global float* feild) {}",
            "neither an ABI name nor a scene parameter",
        ),
        (
            "vertex_count as a pointer",
            "__kernel void k(__global uint* vertex_count) {}",
            "declare it `const uint vertex_count`",
        ),
        (
            "a double parameter",
            "__kernel void k(const long amount) {}",
            "cannot pass",
        ),
    ];
    for (what, src, want) in cases {
        let p = write_kernel("sig.cl", src);
        let mut sp = UserKernelSpec::new(&p);
        if src.contains("amount") {
            sp.params.insert("amount".into(), ParamValue::Int(1));
        }
        let e = r
            .stages(&[sp])
            .err()
            .unwrap_or_else(|| panic!("{what}: accepted"));
        let msg = e.to_string();
        assert!(matches!(e, UserKernelError::Signature(_)), "{what}: {msg}");
        assert!(msg.contains(want), "{what}: no \"{want}\" in\n{msg}");
        assert!(
            msg.contains("ring_neighbours") && msg.contains("ABI 2"),
            "{what}: the ABI is listed"
        );
    }
}

#[test]
fn entries_and_params_are_checked() {
    let r = rig(&generate::icosphere(1, 1.0));
    let two = write_kernel(
        "two.cl",
        "__kernel void a(__global float* field) {}\n__kernel void b(__global float* field) {}\n",
    );
    let e = r
        .stages(&[UserKernelSpec::new(&two)])
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("2 __kernel functions") && e.contains("entry"),
        "{e}"
    );
    let e = r
        .stages(&[UserKernelSpec {
            entry: Some("c".into()),
            ..UserKernelSpec::new(&two)
        }])
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("no __kernel named \"c\"") && e.contains("a, b"),
        "{e}"
    );
    assert!(r
        .stages(&[UserKernelSpec {
            entry: Some("b".into()),
            ..UserKernelSpec::new(&two)
        }])
        .is_ok());
    let curv = example("mean_curvature.cl");
    let e = r.stages(&[spec(&curv, &[])]).err().unwrap().to_string();
    assert!(
        e.contains("`cotangent`") && e.contains("params = { cotangent = … }"),
        "{e}"
    );
    let e = r
        .stages(&[spec(&curv, &[("cotangent", ParamValue::Float(0.5))])])
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("params.cotangent = 0.5") && e.contains("whole number"),
        "{e}"
    );
    let e = r
        .stages(&[spec(
            &curv,
            &[
                ("cotangent", ParamValue::Int(1)),
                ("extra", ParamValue::Int(2)),
            ],
        )])
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("params.extra") && e.contains("no argument"),
        "{e}"
    );
    let e = r
        .stages(&[UserKernelSpec::new("/nonexistent/k.cl")])
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("/nonexistent/k.cl: cannot read") && e.contains("fix:"),
        "{e}"
    );
}

const NAN_AT_7: &str = r#"#include "pbrcl_user.h"
// Moves every vertex a little; on frame 2, vertex 7 becomes NaN.
__kernel void bad(__global float4* positions, __global float* field, const uint frame, const uint vertex_count)
{
    const uint i = get_global_id(0);
    if (i >= vertex_count) return;
    positions[i].x += 0.001f;
    field[i] = (float)frame;
    if (frame == 2 && i == 7) positions[i].y = sqrt(-1.0f);
}
"#;

#[test]
fn a_nan_write_is_undone_and_the_kernel_stopped() {
    let r = rig(&generate::icosphere(2, 1.0));
    let p = write_kernel("nan.cl", NAN_AT_7);
    let mut s = r.stages(&[UserKernelSpec::new(&p)]).unwrap();
    r.frame(&mut s, 0);
    r.frame(&mut s, 1);
    let before = r.positions();
    let field_before = r.field();
    let report = r.frame(&mut s, 2);
    assert_eq!(report.failures.len(), 1, "{report:?}");
    let f = &report.failures[0];
    assert_eq!(f.why, Stopped::NonFinite { vertex: 7 });
    assert!(
        f.message.contains("nan.cl")
            && f.message.contains("vertex 7")
            && f.message.contains("fix:"),
        "{}",
        f.message
    );
    let after = r.positions();
    assert_eq!(after, before, "frame 2 was undone");
    assert!(after.iter().flatten().all(|x| x.is_finite()));
    assert_eq!(r.field(), field_before, "the field too");
    assert!(s.stopped()[0].is_some());
    // Stopped: the next frame changes nothing.
    let report = r.frame(&mut s, 3);
    assert!(report.kernel_ms.is_empty());
    assert_eq!(r.positions(), before);
}

#[test]
fn a_kernel_slower_than_max_ms_is_stopped_and_its_frame_kept() {
    let r = rig(&generate::icosphere(3, 1.0));
    let mut sp = spec(
        &example("mean_curvature.cl"),
        &[("cotangent", ParamValue::Int(1))],
    );
    sp.max_ms = 1e-6;
    let mut s = r.stages(&[sp]).unwrap();
    let report = r.frame(&mut s, 0);
    assert!(
        matches!(
            report.failures.first().map(|f| &f.why),
            Some(Stopped::TooSlow { .. })
        ),
        "{report:?}"
    );
    assert!(
        report.failures[0].message.contains("max_ms"),
        "{}",
        report.failures[0].message
    );
    assert!(
        r.field().iter().any(|&h| h > 0.5),
        "the frame's field is kept"
    );
    assert!(r.frame(&mut s, 1).kernel_ms.is_empty(), "stopped");
}

#[test]
fn a_failed_rebuild_keeps_the_last_good_program() {
    let r = rig(&generate::icosphere(2, 1.0));
    let good = "__kernel void k(__global float* field, const uint vertex_count) { uint i = get_global_id(0); if (i < vertex_count) field[i] = 2.0f; }\n";
    let p = write_kernel("reload.cl", good);
    let mut s = r.stages(&[UserKernelSpec::new(&p)]).unwrap();
    r.frame(&mut s, 0);
    assert!(r.field().iter().all(|&f| f == 2.0));
    std::fs::write(&p, "__kernel void k(__global float* field) { oops }\n").unwrap();
    let e = s
        .rebuild(&r.cl, 0)
        .expect_err("the broken file does not build")
        .to_string();
    assert!(e.contains("reload.cl:1:"), "{e}");
    assert_eq!(s.stages_of(&p), vec![0]);
    r.frame(&mut s, 1);
    assert!(
        r.field().iter().all(|&f| f == 2.0),
        "the old program still runs"
    );
    std::fs::write(&p, good.replace("2.0f", "3.0f")).unwrap();
    s.rebuild(&r.cl, 0).unwrap();
    r.frame(&mut s, 2);
    assert!(r.field().iter().all(|&f| f == 3.0), "the new program runs");
}

#[test]
fn only_named_buffers_are_allocated() {
    let r = rig(&generate::icosphere(3, 1.0));
    let n = r.p0.len() as u64;
    let only_field = write_kernel(
        "f.cl",
        "__kernel void k(__global float* field, const uint vertex_count) { uint i = get_global_id(0); if (i < vertex_count) field[i] = 1.0f; }\n",
    );
    let mut s = r.stages(&[UserKernelSpec::new(&only_field)]).unwrap();
    r.frame(&mut s, 0);
    let small = s.device_bytes();
    // field + its snapshot + the scan's per-group results; no CSR, no positions snapshot.
    assert!(small < 8 * n + 1024, "{small} bytes for {n} vertices");
    let mut s = r
        .stages(&[spec(
            &example("mean_curvature.cl"),
            &[("cotangent", ParamValue::Int(1))],
        )])
        .unwrap();
    let chain_bytes = r.chain.borrow().device_bytes();
    r.frame(&mut s, 0);
    // The CSRs and faces it names are the chain's own (its csr Laplacian and normals pass):
    // bound, not copied; the stages add the same field, snapshot and scan as before.
    assert_eq!(s.device_bytes(), small);
    assert_eq!(r.chain.borrow().device_bytes(), chain_bytes);
    // A wave (rest_positions, rest_normals, a positions snapshot) makes what it names.
    let mut sp = spec(
        &example("wave.cl"),
        &[
            ("seed", ParamValue::Int(0)),
            ("amplitude", ParamValue::Float(0.01)),
            ("wavenumber", ParamValue::Float(1.0)),
            ("omega", ParamValue::Float(1.0)),
        ],
    );
    sp.normals_after = true;
    let mut s = r.stages(&[sp]).unwrap();
    r.frame(&mut s, 0);
    assert!(
        s.device_bytes() >= small + 3 * 16 * n,
        "{} bytes",
        s.device_bytes()
    );
}

// ---- the scene syntax --------------------------------------------------------------------

fn scene_error(toml: &str) -> String {
    let def = pbrcl::engine::scene_file::parse(toml, "t.toml").map_err(|e| e.to_string());
    match def {
        Err(e) => e,
        Ok(d) => pbrcl::engine::scene_file::setup(&d)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default(),
    }
}

#[test]
fn compute_tables_are_validated() {
    let mesh = "[[actor]]\nname = \"m\"\nmesh = { path = \"builtin:icosphere\" }\n";
    let ok = format!("{mesh}[[actor.compute]]\nkernel = \"a.cl\"\nparams = {{ rate = 0.5, seed = 2, axis = [0.0, 1.0, 0.0] }}\nfield_range = [0.0, 1.0]\nnormals = true\n[[actor.compute]]\nkernel = \"b.cl\"\n");
    let def = pbrcl::engine::scene_file::parse(&ok, "t.toml").unwrap();
    let setup = pbrcl::engine::scene_file::setup(&def).unwrap();
    let a = &setup.actors[0];
    assert_eq!(a.compute.len(), 2, "both, in order");
    assert_eq!(a.compute[0].path, PathBuf::from("a.cl"));
    assert!(a.compute[0].normals_after && !a.compute[1].normals_after);
    assert_eq!(a.compute[0].params["seed"], ParamValue::Int(2));
    assert_eq!(
        a.compute[0].params["axis"],
        ParamValue::Vector(vec![0.0, 1.0, 0.0])
    );
    assert_eq!(
        a.field_range,
        pbrcl::compute::user::FieldRange::Fixed(0.0, 1.0)
    );
    for (bad, want) in [
        (
            format!("{mesh}[[actor.compute]]\nkernel = \"a.cl\"\nfield_range = [1.0, 0.0]\n"),
            "field_range",
        ),
        (
            format!("{mesh}[[actor.compute]]\nkernel = \"a.cl\"\nfield_range = \"fixed\"\n"),
            "\"auto\"",
        ),
        (
            format!("{mesh}[[actor.compute]]\nkernel = \"a.cl\"\nmax_ms = -1.0\n"),
            "max_ms",
        ),
        (
            format!("{mesh}[[actor.compute]]\nkernel = \"a.cl\"\nentry = \"1x\"\n"),
            "C identifier",
        ),
        (
            format!("{mesh}[[actor.compute]]\nkernel = \"a.cl\"\nparams = {{ s = \"x\" }}\n"),
            "params.s",
        ),
        (
            format!(
                "{mesh}[[actor.compute]]\nkernel = \"a.cl\"\nparams = {{ v = [1, 2, 3, 4, 5] }}\n"
            ),
            "1 to 4",
        ),
        (
            format!("{mesh}[[actor.compute]]\nkernel = \"a.cl\"\nkernal = 1\n"),
            "unknown field `kernal`",
        ),
        (
            format!("{mesh}[[actor.compute]]\nkernel = \"\"\n"),
            "kernel",
        ),
        (
            "[[actor]]\nname = \"x\"\n[[actor.compute]]\nkernel = \"a.cl\"\n".to_string(),
            "without a mesh",
        ),
    ] {
        let e = scene_error(&bad);
        assert!(e.contains(want), "{bad}\n→ {e}");
    }
}

#[test]
fn a_kernel_that_does_not_finish_is_reported_as_hung() {
    let r = rig(&generate::icosphere(1, 1.0));
    // One work-item spins through a dependency chain of `spins` multiply-adds (seconds).
    let p = write_kernel(
        "spin.cl",
        "__kernel void spin(__global float* field, const uint spins) {\n  if (get_global_id(0) != 0) return;\n  float a = 0.0f;\n  for (uint k = 0; k < spins; ++k) a = a * 1.0000001f + 1e-7f;\n  field[0] = a;\n}\n",
    );
    let mut sp = spec(&p, &[("spins", ParamValue::Int(3_000_000_000))]);
    sp.max_ms = 20.0;
    let mut s = r.stages(&[sp]).unwrap();
    let t = std::time::Instant::now();
    let e = r
        .try_frame(&mut s, 0)
        .expect_err("the frame does not finish within 10 × max_ms + 1 s");
    let waited = t.elapsed().as_secs_f64();
    let msg = e.to_string();
    assert!(matches!(e, UserKernelError::Hung { .. }), "{msg}");
    assert!(
        msg.contains("spin.cl: kernel spin has run for") && msg.contains("fix:"),
        "{msg}"
    );
    assert!(
        (1.1..5.0).contains(&waited),
        "gave up after {waited:.2} s (budget 1.2 s)"
    );
}

#[test]
fn several_kernels_run_in_order() {
    let r = rig(&generate::icosphere(2, 1.0));
    let guard = "uint i = get_global_id(0); if (i >= vertex_count) return;";
    let a = write_kernel(
        "order_a.cl",
        &format!("__kernel void set_one(__global float* field, const uint vertex_count) {{ {guard} field[i] = 1.0f; }}\n"),
    );
    let b = write_kernel(
        "order_b.cl",
        &format!("__kernel void triple(__global float* field, const uint vertex_count) {{ {guard} field[i] *= 3.0f; }}\n"),
    );
    let mut s = r
        .stages(&[UserKernelSpec::new(&a), UserKernelSpec::new(&b)])
        .unwrap();
    assert_eq!(s.entries(), ["set_one", "triple"]);
    let report = r.frame(&mut s, 0);
    assert!(r.field().iter().all(|&f| f == 3.0), "set_one, then triple");
    let names: Vec<&str> = report.kernel_ms.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        ["set_one", "triple"],
        "each timed under its name, in order"
    );
    // The frame's last part (the field packed for the renderer) is a stage of the chain
    // too, in its profile after run_frame.
    let t = r.chain.borrow().timings().clone();
    assert!(
        t.external_ms.iter().any(|(n, _)| *n == "pbrcl_pack_field"),
        "{t:?}"
    );
}
