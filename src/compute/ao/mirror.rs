//! The float64 CPU mirror of `kernels/ao.cl`: the same sample sequence, basis, ray origin and
//! self-exclusion, cast against every triangle (no BVH), so the tests check the device's
//! sampling, its traversal and its float32 arithmetic at once.

use super::AoSettings;
use crate::mesh::{cross, dot, sub};

/// The integer hash of `kernels/ao.cl` (`ao_hash`).
pub fn hash(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// 24 bits of `x` as a number in [0, 1) (exact in float32 and float64 alike).
fn unit(x: u32) -> f64 {
    (x >> 8) as f64 * (1.0 / (1u32 << 24) as f64)
}

fn wrap(x: f64) -> f64 {
    if x >= 1.0 {
        x - 1.0
    } else {
        x
    }
}

/// Ray `k` of `rays` of vertex `i` in the frame of its unit normal (z): cosine-weighted,
/// the rotated Hammersley point of `kernels/ao.cl`.
pub fn local_direction(i: u32, k: u32, rays: u32) -> [f64; 3] {
    let h = hash(i);
    let (r1, r2) = (unit(h), unit(hash(h)));
    let u1 = wrap((k as f64 + 0.5) / rays as f64 + r1);
    let u2 = wrap(unit(k.reverse_bits()) + r2);
    let r = u1.sqrt();
    let phi = std::f64::consts::TAU * u2;
    [r * phi.cos(), r * phi.sin(), (1.0 - u1).max(0.0).sqrt()]
}

/// Möller–Trumbore, as `ao_triangle`.
fn hits(o: [f64; 3], d: [f64; 3], p: [[f64; 3]; 3], tmax: f64) -> bool {
    let (e1, e2) = (sub(p[1], p[0]), sub(p[2], p[0]));
    let q = cross(d, e2);
    let det = dot(e1, q);
    if det == 0.0 {
        return false;
    }
    let f = 1.0 / det;
    let s = sub(o, p[0]);
    let u = f * dot(s, q);
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let r = cross(s, e1);
    let v = f * dot(d, r);
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    let t = f * dot(e2, r);
    t > 0.0 && t < tmax
}

/// Per vertex, the unoccluded fraction of its rays (1 for a zero normal), in float64.
pub fn vertex_ao(
    positions: &[[f64; 3]],
    normals: &[[f64; 3]],
    triangles: &[[u32; 3]],
    settings: &AoSettings,
) -> Vec<f64> {
    let rays = settings.rays;
    (0..positions.len())
        .map(|i| {
            let n = normals[i];
            let len = dot(n, n).sqrt();
            if rays == 0 || len <= 0.0 || !len.is_finite() {
                return 1.0;
            }
            let z = n.map(|c| c / len);
            let sign = if z[2] >= 0.0 { 1.0 } else { -1.0 };
            let a = -1.0 / (sign + z[2]);
            let b = z[0] * z[1] * a;
            let x = [1.0 + sign * z[0] * z[0] * a, sign * b, -sign * z[0]];
            let y = [b, sign + z[1] * z[1] * a, -z[1]];
            let bias = settings.bias as f64;
            let o = [0, 1, 2].map(|c| positions[i][c] + z[c] * bias);
            let me = i as u32;
            let open = (0..rays)
                .filter(|&k| {
                    let l = local_direction(me, k, rays);
                    let d = [0, 1, 2].map(|c| x[c] * l[0] + y[c] * l[1] + z[c] * l[2]);
                    !triangles.iter().any(|t| {
                        !t.contains(&me)
                            && hits(
                                o,
                                d,
                                t.map(|v| positions[v as usize]),
                                settings.distance as f64,
                            )
                    })
                })
                .count();
            open as f64 / rays as f64
        })
        .collect()
}
