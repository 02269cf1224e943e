//! `kernels/ao.cl` on PoCL against analytic AO (issue 25's wall and open plane) and against
//! the float64 mirror; the BVH's layout and its device refit against the host.
//!
//! Tolerances: AO from N cosine-weighted rays has the standard error sqrt(p(1 − p) / N) of a
//! binomial fraction; the sequence is fixed (rotated Hammersley), so every run sees the same
//! rays and the bound below (3 standard errors) either always holds or never.

use ocl::core::{Mem, MemFlags};

use super::bvh::{Bvh, LEAF_SIZE};
use super::{mirror, AoSettings, VertexAo};
use crate::compute::buffers;
use crate::compute::context::ClContext;
use crate::compute::device::{self, DeviceChoice};
use crate::mesh::{generate, reference, Mesh};
use crate::params::NormalWeighting;

fn pocl() -> ClContext {
    let dev = device::choose(DeviceChoice::Pocl)
        .ok()
        .flatten()
        .expect("these tests need PoCL (`apt-get install pocl-opencl-icd`)");
    ClContext::new(&dev).unwrap()
}

fn vec4(p: &[[f64; 3]], w: f32) -> Vec<[f32; 4]> {
    p.iter()
        .map(|v| [v[0] as f32, v[1] as f32, v[2] as f32, w])
        .collect()
}

/// Plain CL buffers of the positions and normals (float4), as the GL buffers hold them.
fn buffers_of(cl: &ClContext, p: &[[f32; 4]], n: &[[f32; 4]]) -> (Mem, Mem) {
    let rw = MemFlags::new().read_write();
    (
        buffers::upload(&cl.context, rw, p.as_flattened()).unwrap(),
        buffers::upload(&cl.context, rw, n.as_flattened()).unwrap(),
    )
}

/// The device's AO and its normals' w after a trace of `settings`.
fn device_ao(
    cl: &ClContext,
    p: &[[f64; 3]],
    n: &[[f64; 3]],
    tris: &[[u32; 3]],
    settings: &AoSettings,
) -> (Vec<f32>, Vec<f32>) {
    let (p4, n4) = (vec4(p, 0.0), vec4(n, 0.0));
    let (pm, nm) = buffers_of(cl, &p4, &n4);
    let mut ao = VertexAo::new(cl, &p4, tris, &[]).unwrap();
    ao.trace(&pm, &nm, settings).unwrap();
    let w = buffers::read::<f32>(&cl.queue, &nm, 4 * p.len()).unwrap();
    (ao.read().unwrap(), w.chunks(4).map(|c| c[3]).collect())
}

/// Positions, normals, triangles.
type Scene = (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<[u32; 3]>);

/// A floor fan around the origin (vertex 0, normal +z) on x ≥ 0, and (`wall`) a wall of
/// 2000 × 1000 standing at x = −δ: the origin is a floor point at the foot of a large wall.
fn floor_and_wall(wall: bool, delta: f64) -> Scene {
    let mut p = vec![
        [0.0, 0.0, 0.0],
        [10.0, -10.0, 0.0],
        [10.0, 10.0, 0.0],
        [0.0, -10.0, 0.0],
        [0.0, 10.0, 0.0],
    ];
    let mut n = vec![[0.0, 0.0, 1.0]; 5];
    let mut t = vec![[0, 1, 2], [3, 1, 0], [0, 2, 4]];
    if wall {
        let x = -delta;
        p.extend([
            [x, -1000.0, -1.0],
            [x, 1000.0, -1.0],
            [x, 1000.0, 1000.0],
            [x, -1000.0, 1000.0],
        ]);
        n.extend([[1.0, 0.0, 0.0]; 4]);
        t.extend([[5, 6, 7], [5, 7, 8]]);
    }
    (p, n, t)
}

fn std_error(p: f64, rays: u32) -> f64 {
    (p * (1.0 - p) / rays as f64).sqrt()
}

#[test]
fn floor_point_at_the_foot_of_a_large_wall_sees_half_the_sky() {
    let cl = pocl();
    // Geometry's own error: rays over the wall's top or past its ends or beyond `distance`
    // need |dx| below ~1e-6, a cosine-weighted measure far under 1e-4.
    let (p, n, t) = floor_and_wall(true, 1e-3);
    for rays in [64u32, 256, 1024] {
        let s = AoSettings {
            rays,
            distance: 1e4,
            bias: 1e-5,
        };
        let (ao, w) = device_ao(&cl, &p, &n, &t, &s);
        let tol = 3.0 * std_error(0.5, rays) + 1e-4;
        println!(
            "wall foot, {rays} rays: device AO {}, tolerance ±{tol:.4}",
            ao[0]
        );
        assert!(
            (ao[0] as f64 - 0.5).abs() <= tol,
            "{rays} rays: AO {} not 0.5 ± {tol:.4}",
            ao[0]
        );
        assert_eq!(w[0], 1.0 - ao[0], "normals.w holds the occlusion");
        let cpu = mirror::vertex_ao(&p, &n, &t, &s);
        assert!((cpu[0] - 0.5).abs() <= tol, "mirror: {}", cpu[0]);
        assert!((cpu[0] - ao[0] as f64).abs() <= 1.0 / rays as f64);
        // Without the wall the same point is open.
        let (p1, n1, t1) = floor_and_wall(false, 1e-3);
        assert_eq!(device_ao(&cl, &p1, &n1, &t1, &s).0[0], 1.0);
    }
}

#[test]
fn every_vertex_of_an_open_plane_is_unoccluded() {
    let cl = pocl();
    let m = generate::height_field(12, 0.0, 1);
    let n = vec![[0.0, 0.0, 1.0]; m.positions.len()];
    let s = AoSettings {
        rays: 128,
        distance: 100.0,
        bias: 1e-4,
    };
    assert!(m.positions.iter().all(|p| p[2] == 0.0), "a flat plane");
    let (ao, w) = device_ao(&cl, &m.positions, &n, &m.triangles, &s);
    assert!(
        ao.iter().all(|&a| a == 1.0),
        "{:?}",
        ao.iter().cloned().fold(1.0, f32::min)
    );
    assert!(w.iter().all(|&x| x == 0.0));
    let cpu = mirror::vertex_ao(&m.positions, &n, &m.triangles, &s);
    assert!(cpu.iter().all(|&a| a == 1.0));
}

fn normals_of(m: &Mesh) -> Vec<[f64; 3]> {
    reference::vertex_normals(
        &m.positions,
        &m.triangles,
        &generate::topology(m),
        NormalWeighting::Area,
    )
}

#[test]
fn device_matches_the_float64_mirror_ray_for_ray() {
    let cl = pocl();
    // A torus has real self-occlusion inside its hole; a noisy one has grazing rays too.
    let m = generate::torus(24, 12, 1.0, 0.45, 0.05, 7);
    let n = normals_of(&m);
    let rays = 64;
    let s = AoSettings {
        rays,
        distance: 1.5,
        bias: 1e-4,
    };
    let (ao, _) = device_ao(&cl, &m.positions, &n, &m.triangles, &s);
    let cpu = mirror::vertex_ao(&m.positions, &n, &m.triangles, &s);
    let mean: f64 = cpu.iter().sum::<f64>() / cpu.len() as f64;
    assert!(
        mean > 0.3 && mean < 0.95,
        "the torus occludes itself: mean AO {mean}"
    );
    // Rays that graze an edge may land on either side in float32: a ray a vertex at most,
    // and few of them.
    let differing: Vec<f64> = ao
        .iter()
        .zip(&cpu)
        .map(|(&a, &c)| (a as f64 - c).abs() * rays as f64)
        .collect();
    assert!(
        differing.iter().all(|&d| d <= 1.0 + 1e-9),
        "max {:?}",
        differing.iter().cloned().fold(0.0, f64::max)
    );
    let total: f64 = differing.iter().sum();
    println!(
        "torus, {} vertices × {rays} rays: mean AO {mean:.4}, {total} rays differ from the float64 mirror",
        cpu.len()
    );
    assert!(
        total <= 0.002 * (rays as usize * cpu.len()) as f64,
        "{total} rays differ"
    );
}

#[test]
fn bvh_holds_every_triangle_once_level_by_level() {
    let m = generate::noisy_sphere(3, 1.0, 0.02, 3);
    let p = vec4(&m.positions, 0.0);
    let b = Bvh::build(&p, &m.triangles);
    let mut seen: Vec<[u32; 3]> = b.tris.iter().map(|t| [t[0], t[1], t[2]]).collect();
    let mut all = m.triangles.clone();
    seen.sort();
    all.sort();
    assert_eq!(seen, all);
    // Levels tile the nodes in order; an inner node's children sit on the next level.
    let mut next = 0;
    for (d, &(first, count)) in b.levels.iter().enumerate() {
        assert_eq!(first, next);
        next += count;
        for node in first..first + count {
            let [x, c] = b.link[node as usize];
            if c == 0 {
                let (f1, n1) = b.levels[d + 1];
                assert!(x >= f1 && x + 1 < f1 + n1);
            } else {
                assert!(c as usize <= LEAF_SIZE);
            }
        }
    }
    assert_eq!(next as usize, b.node_count());
    assert!(b.depth() <= 1 + (m.triangles.len() as f64).log2().ceil() as usize);
}

#[test]
fn device_refit_gives_the_hosts_boxes_and_the_same_ao_as_a_rebuild() {
    let cl = pocl();
    let m = generate::torus(24, 12, 1.0, 0.45, 0.0, 1);
    let p0 = vec4(&m.positions, 0.0);
    // The mesh moves: a shear and a squash, as smoothing would move it (topology unchanged).
    let moved: Vec<[f64; 3]> = m
        .positions
        .iter()
        .map(|v| [v[0] + 0.3 * v[2], v[1], 0.6 * v[2] + 0.1 * v[0] * v[0]])
        .collect();
    let moved_mesh = Mesh {
        positions: moved.clone(),
        ..m.clone()
    };
    let n = normals_of(&moved_mesh);
    let (p1, n1) = (vec4(&moved, 0.0), vec4(&n, 0.0));
    let (pm, nm) = buffers_of(&cl, &p1, &n1);
    let mut refit = VertexAo::new(&cl, &p0, &m.triangles, &[]).unwrap();
    refit.refit(&pm).unwrap();
    // The host's boxes of the same tree over the moved positions.
    let tree = Bvh::build(&p0, &m.triangles);
    let (lo, hi) = refit.read_boxes().unwrap();
    for node in (0..tree.node_count()).rev() {
        let [x, c] = tree.link[node];
        let corners: Vec<[f32; 4]> = if c == 0 {
            let (a, b) = tree_box(&lo, &hi, x as usize);
            let (c, d) = tree_box(&lo, &hi, x as usize + 1);
            vec![a, b, c, d]
        } else {
            tree.tris[x as usize..(x + c) as usize]
                .iter()
                .flat_map(|t| [p1[t[0] as usize], p1[t[1] as usize], p1[t[2] as usize]])
                .collect()
        };
        let (l, h) = tree_box(&lo, &hi, node);
        for a in 0..3 {
            let want_lo = corners.iter().map(|q| q[a]).fold(f32::INFINITY, f32::min);
            let want_hi = corners
                .iter()
                .map(|q| q[a])
                .fold(f32::NEG_INFINITY, f32::max);
            assert_eq!((l[a], h[a]), (want_lo, want_hi), "node {node} axis {a}");
        }
    }
    let s = AoSettings {
        rays: 32,
        distance: 1.0,
        bias: 1e-4,
    };
    refit.trace(&pm, &nm, &s).unwrap();
    let rebuilt = device_ao(&cl, &moved, &n, &m.triangles, &s).0;
    assert_eq!(
        refit.read().unwrap(),
        rebuilt,
        "the refit tree finds the same hits"
    );
    let before = device_ao(&cl, &m.positions, &normals_of(&m), &m.triangles, &s).0;
    assert_ne!(
        before, rebuilt,
        "the move changed the AO, so the refit mattered"
    );
}

fn tree_box(lo: &[f32], hi: &[f32], node: usize) -> ([f32; 4], [f32; 4]) {
    let g = |v: &[f32]| [v[4 * node], v[4 * node + 1], v[4 * node + 2], 0.0];
    (g(lo), g(hi))
}

#[test]
fn settings_out_of_range_are_refused() {
    let ok = AoSettings::for_diagonal(64, 0.25, 2.0);
    assert!(ok.check().is_ok());
    for bad in [
        AoSettings { rays: 5000, ..ok },
        AoSettings {
            distance: 0.0,
            ..ok
        },
        AoSettings {
            distance: f32::NAN,
            ..ok
        },
    ] {
        assert!(bad.check().is_err(), "{bad:?}");
    }
}
