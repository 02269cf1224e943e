//! The float64 CPU reference of the thesis' formulas: what every kernel is measured against.
//!
//! Laplacian step (eq. 2.1–2.2): p'_i = p_i + s · Σ_j w_ij (p_j − p_i), with Σ_j w_ij = 1,
//! s = λ or μ, computed Jacobi-style (read one array, write the other). Taubin (eq. 2.3–2.4)
//! is a λ step then a μ step. Weights are recomputed from the current positions each sub-step.

use super::{add, cross, dot, norm, scale, sub, Topology};
use crate::params::{Method, NormalWeighting, Weights};

/// One Laplacian sub-step with scale `s` from `p` into `out`.
/// A vertex without neighbours (isolated, or pinned) is copied unchanged.
pub fn laplacian_step(
    topology: &Topology,
    weights: Weights,
    s: f64,
    p: &[[f64; 3]],
    out: &mut [[f64; 3]],
) {
    for (i, o) in out.iter_mut().enumerate() {
        let pi = p[i];
        let ring = topology.neighbours_of(i);
        let mut sum = [0.0; 3];
        let mut total = 0.0;
        for &j in ring {
            let d = sub(p[j as usize], pi);
            match weights {
                Weights::Uniform => {
                    sum = add(sum, d);
                    total += 1.0;
                }
                Weights::Distance => {
                    let len = norm(d);
                    // A coincident neighbour has no direction: it adds nothing.
                    if len > 0.0 {
                        let w = 1.0 / len;
                        sum = add(sum, scale(d, w));
                        total += w;
                    }
                }
            }
        }
        *o = if total > 0.0 {
            add(pi, scale(sum, s / total))
        } else {
            pi
        };
    }
}

/// Runs `iterations` iterations of `method` in place (ping-pong through a scratch array).
pub fn smooth(
    topology: &Topology,
    weights: Weights,
    method: Method,
    iterations: usize,
    positions: &mut Vec<[f64; 3]>,
) {
    let mut scratch = positions.clone();
    for _ in 0..iterations {
        for s in method.sub_steps() {
            laplacian_step(topology, weights, s, positions, &mut scratch);
            std::mem::swap(positions, &mut scratch);
        }
    }
}

/// `smooth` with per-vertex step weights (`smooth_weight`, docs/STABILITY.md): vertex i
/// moves by w_i · s · Δp_i each sub-step (w = 0: fixed; 1: plain).
pub fn smooth_weighted(
    topology: &Topology,
    weights: Weights,
    method: Method,
    iterations: usize,
    positions: &mut Vec<[f64; 3]>,
    w: &[f32],
) {
    let mut scratch = positions.clone();
    for _ in 0..iterations {
        for s in method.sub_steps() {
            laplacian_step(topology, weights, s, positions, &mut scratch);
            for ((o, p), &wi) in scratch.iter_mut().zip(positions.iter()).zip(w) {
                *o = add(*p, scale(sub(*o, *p), wi as f64));
            }
            std::mem::swap(positions, &mut scratch);
        }
    }
}

/// Face normals as (b − a) × (c − a): length twice the area, zero for a degenerate face.
pub fn face_normals(p: &[[f64; 3]], triangles: &[[u32; 3]]) -> Vec<[f64; 3]> {
    triangles
        .iter()
        .map(|t| {
            let a = p[t[0] as usize];
            cross(sub(p[t[1] as usize], a), sub(p[t[2] as usize], a))
        })
        .collect()
}

/// Below this fraction of Σ|w·n_f| a vertex's face normals are taken to cancel (scans carry
/// duplicate faces of opposite winding): the direction of such a sum is rounding noise, so
/// the vertex keeps its previous normal. The kernels use the same constant.
pub const NORMAL_CANCELLATION: f64 = 1e-5;

/// Vertex normals as a gather over the vertex→face CSR, written into `normals`.
/// A vertex whose faces sum to (nearly) zero — none, all degenerate, or cancelling — keeps
/// its previous normal.
pub fn vertex_normals_into(
    p: &[[f64; 3]],
    triangles: &[[u32; 3]],
    topology: &Topology,
    weighting: NormalWeighting,
    min_cross: f64,
    normals: &mut [[f64; 3]],
) {
    let fnormals = face_normals(p, triangles);
    for (i, n) in normals.iter_mut().enumerate() {
        let mut sum = [0.0; 3];
        let mut magnitude = 0.0;
        for &f in topology.faces_of(i) {
            let fnrm = fnormals[f as usize];
            let len = norm(fnrm);
            if len <= min_cross {
                continue;
            }
            let w = match weighting {
                NormalWeighting::Area => 1.0,
                NormalWeighting::Uniform => 1.0 / len,
                NormalWeighting::Angle => corner_angle(p, triangles[f as usize], i as u32) / len,
            };
            sum = add(sum, scale(fnrm, w));
            magnitude += w * len;
        }
        let len = norm(sum);
        if len > NORMAL_CANCELLATION * magnitude && len.is_finite() {
            *n = scale(sum, 1.0 / len);
        }
    }
}

/// A face whose |(b − a) × (c − a)| is at most this times diagonal² has no direction worth
/// trusting: its edges are below float32's resolution of the mesh (≈ 1e-6 × diagonal), so
/// float32 and float64 would disagree on it. It contributes to no vertex normal.
pub const DEGENERATE_CROSS: f64 = 1e-12;

/// The `min_cross` for a mesh of bounding-box diagonal `diagonal`.
pub fn min_cross(diagonal: f64) -> f64 {
    DEGENERATE_CROSS * diagonal * diagonal
}

/// `mesh`'s area-weighted vertex normals over its own topology: what a mesh is drawn and
/// written with before any smoothing.
pub fn area_normals(mesh: &super::Mesh) -> Vec<[f64; 3]> {
    let topology = Topology::build(mesh.positions.len(), &mesh.triangles);
    vertex_normals(
        &mesh.positions,
        &mesh.triangles,
        &topology,
        NormalWeighting::Area,
    )
}

/// Vertex normals starting from +z for vertices without a usable face.
pub fn vertex_normals(
    p: &[[f64; 3]],
    triangles: &[[u32; 3]],
    topology: &Topology,
    weighting: NormalWeighting,
) -> Vec<[f64; 3]> {
    let (lo, hi) = super::bounds(p);
    let mut n = vec![[0.0, 0.0, 1.0]; p.len()];
    vertex_normals_into(
        p,
        triangles,
        topology,
        weighting,
        min_cross(norm(sub(hi, lo))),
        &mut n,
    );
    n
}

/// The interior angle of triangle `t` at its corner `v`; 0 for a degenerate corner.
pub fn corner_angle(p: &[[f64; 3]], t: [u32; 3], v: u32) -> f64 {
    let k = t.iter().position(|&x| x == v).unwrap_or(0);
    let a = p[t[k] as usize];
    let e1 = sub(p[t[(k + 1) % 3] as usize], a);
    let e2 = sub(p[t[(k + 2) % 3] as usize], a);
    let (l1, l2) = (norm(e1), norm(e2));
    if l1 == 0.0 || l2 == 0.0 {
        return 0.0;
    }
    (dot(e1, e2) / (l1 * l2)).clamp(-1.0, 1.0).acos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isolated_vertex_stays_and_uniform_step_moves_to_centroid() {
        // A fan around vertex 0 in the plane, plus an isolated vertex 5.
        let p = vec![
            [0.2, 0.1, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, -1.0, 0.0],
            [7.0, 7.0, 7.0],
        ];
        let tris = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]];
        let t = Topology::build(6, &tris);
        let mut out = p.clone();
        laplacian_step(&t, Weights::Uniform, 1.0, &p, &mut out);
        assert!(norm(out[0]) < 1e-15, "{:?}", out[0]);
        assert_eq!(out[5], p[5]);
    }

    #[test]
    fn degenerate_faces_give_finite_normals() {
        let p = vec![[0.0; 3], [0.0; 3], [0.0; 3]];
        let t = Topology::build(3, &[[0, 1, 2]]);
        for w in [
            NormalWeighting::Area,
            NormalWeighting::Uniform,
            NormalWeighting::Angle,
        ] {
            let n = vertex_normals(&p, &[[0, 1, 2]], &t, w);
            assert!(n.iter().flatten().all(|x| x.is_finite()));
            assert_eq!(n[0], [0.0, 0.0, 1.0]);
        }
    }
}
