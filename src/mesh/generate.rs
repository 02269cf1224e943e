//! Deterministic test surfaces: noisy spheres (with an analytic truth), tori, height fields.
//!
//! Same seed, same mesh, on every machine: a tiny SplitMix64 generator and Box–Muller, no
//! platform RNG.

use super::{norm, scale, Mesh, Topology};

/// SplitMix64 (Steele et al. 2014): small, fast, and identical everywhere.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// The largest noise σ (relative to the radius or the grid's half-width) the CLI generates:
/// beyond it a surface folds through itself, and huge σ gives coordinates pbrcl refuses.
pub const MAX_SIGMA: f64 = 1.0;

/// A generated mesh: its recipe as the `source`, nothing but positions and faces.
fn generated(source: String, positions: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Mesh {
    Mesh {
        source,
        positions,
        triangles,
        ..Default::default()
    }
}

/// An icosphere of radius `radius`: 10·4^level + 2 vertices (level 6 → 40,962).
pub fn icosphere(level: u32, radius: f64) -> Mesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut positions: Vec<[f64; 3]> = vec![
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ];
    let mut triangles: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let (p, t) = super::subdivide::midpoint(&positions, &triangles);
        positions = p;
        triangles = t;
    }
    for p in positions.iter_mut() {
        *p = scale(*p, radius / norm(*p));
    }
    generated(
        format!("icosphere(level {level}, r {radius})"),
        positions,
        triangles,
    )
}

/// An icosphere with radial Gaussian noise of standard deviation `sigma` (in units of the
/// radius): the truth is the sphere, so the error of any smoothing is measurable exactly.
pub fn noisy_sphere(level: u32, radius: f64, sigma: f64, seed: u64) -> Mesh {
    let mut m = icosphere(level, radius);
    let mut rng = Rng::new(seed);
    for p in m.positions.iter_mut() {
        *p = scale(*p, 1.0 + sigma * rng.normal());
    }
    m.source = format!("noisy_sphere(level {level}, r {radius}, σ {sigma}, seed {seed})");
    m
}

/// A torus (closed, genus 1) with `rings` × `sides` vertices and optional radial noise.
pub fn torus(rings: u32, sides: u32, major: f64, minor: f64, sigma: f64, seed: u64) -> Mesh {
    let mut rng = Rng::new(seed);
    let mut positions = Vec::with_capacity((rings * sides) as usize);
    for i in 0..rings {
        let u = std::f64::consts::TAU * i as f64 / rings as f64;
        for j in 0..sides {
            let v = std::f64::consts::TAU * j as f64 / sides as f64;
            let r = minor * (1.0 + sigma * rng.normal());
            positions.push([
                (major + r * v.cos()) * u.cos(),
                (major + r * v.cos()) * u.sin(),
                r * v.sin(),
            ]);
        }
    }
    let id = |i: u32, j: u32| (i % rings) * sides + (j % sides);
    let mut triangles = Vec::with_capacity(2 * (rings * sides) as usize);
    for i in 0..rings {
        for j in 0..sides {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    generated(
        format!("torus({rings}×{sides}, R {major}, r {minor}, σ {sigma}, seed {seed})"),
        positions,
        triangles,
    )
}

/// An open height field z = noise over an n × n grid on [−1, 1]²: a mesh with a boundary.
pub fn height_field(n: u32, sigma: f64, seed: u64) -> Mesh {
    let mut rng = Rng::new(seed);
    let mut positions = Vec::with_capacity((n * n) as usize);
    for i in 0..n {
        for j in 0..n {
            let x = -1.0 + 2.0 * j as f64 / (n - 1) as f64;
            let y = -1.0 + 2.0 * i as f64 / (n - 1) as f64;
            positions.push([x, y, sigma * rng.normal()]);
        }
    }
    let mut triangles = Vec::new();
    for i in 0..n - 1 {
        for j in 0..n - 1 {
            let a = i * n + j;
            triangles.push([a, a + 1, a + n + 1]);
            triangles.push([a, a + n + 1, a + n]);
        }
    }
    generated(
        format!("height_field({n}×{n}, σ {sigma}, seed {seed})"),
        positions,
        triangles,
    )
}

/// The cube [−1, 1]³ with an `n` × `n` grid of quads (two triangles each) on every face,
/// outward, welded along the edges, and Gaussian noise of σ = `sigma` × the edge length
/// (2) on each coordinate: sharp 90° edges for feature-preserving smoothing. `sigma` 0
/// gives the clean cube in the same vertex order (the truth to measure against).
pub fn noisy_cube(n: u32, sigma: f64, seed: u64) -> Mesh {
    let mut rng = Rng::new(seed);
    let n = n.max(1);
    let mut ids = std::collections::HashMap::new();
    let mut positions = Vec::new();
    let mut triangles = Vec::with_capacity(12 * (n * n) as usize);
    for axis in 0..3 {
        for side in [-1i64, 1] {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            // Grid coordinates in 0..=2n (×2 so ±1 is exact), the key that welds edges.
            let mut id = |i: u32, j: u32| -> u32 {
                let mut key = [0i64; 3];
                key[axis] = side * n as i64;
                key[u] = 2 * i as i64 - n as i64;
                key[v] = 2 * j as i64 - n as i64;
                *ids.entry(key).or_insert_with(|| {
                    positions.push(key.map(|k| k as f64 / n as f64));
                    positions.len() as u32 - 1
                })
            };
            for i in 0..n {
                for j in 0..n {
                    let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                    // (u, v, axis) is right-handed: counter-clockwise seen from +axis.
                    if side > 0 {
                        triangles.extend([[a, b, c], [a, c, d]]);
                    } else {
                        triangles.extend([[a, c, b], [a, d, c]]);
                    }
                }
            }
        }
    }
    for p in positions.iter_mut() {
        for x in p.iter_mut() {
            *x += 2.0 * sigma * rng.normal();
        }
    }
    generated(
        format!("noisy_cube({n}×{n} a face, σ {sigma} × edge, seed {seed})"),
        positions,
        triangles,
    )
}

/// Root-mean-square of |p| − radius: the error against the analytic sphere.
pub fn rms_radial_error(positions: &[[f64; 3]], radius: f64) -> f64 {
    let s: f64 = positions.iter().map(|p| (norm(*p) - radius).powi(2)).sum();
    (s / positions.len().max(1) as f64).sqrt()
}

/// A random closed mesh for property tests: a noisy icosphere, randomly stretched and
/// with some vertex order shuffled (so CSR rows are not trivially local).
pub fn random_closed(level: u32, seed: u64) -> Mesh {
    let mut rng = Rng::new(seed);
    let mut m = noisy_sphere(level, 1.0, 0.01, seed ^ 0xA5A5);
    let s = [
        0.5 + rng.uniform(),
        0.5 + rng.uniform(),
        0.5 + rng.uniform(),
    ];
    for p in m.positions.iter_mut() {
        *p = [p[0] * s[0], p[1] * s[1], p[2] * s[2]];
    }
    // Fisher–Yates permutation of vertex ids.
    let n = m.positions.len();
    let mut perm: Vec<u32> = (0..n as u32).collect();
    for i in (1..n).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        perm.swap(i, j);
    }
    let mut positions = vec![[0.0; 3]; n];
    for (old, &new) in perm.iter().enumerate() {
        positions[new as usize] = m.positions[old];
    }
    m.positions = positions;
    for t in m.triangles.iter_mut() {
        *t = [
            perm[t[0] as usize],
            perm[t[1] as usize],
            perm[t[2] as usize],
        ];
    }
    m.source = format!("random_closed(level {level}, seed {seed})");
    m
}

/// Convenience: the topology of a generated mesh.
pub fn topology(m: &Mesh) -> Topology {
    Topology::build(m.positions.len(), &m.triangles)
}

/// A 2×2 square in the xz plane facing +y, UVs 0–1 (for textured materials).
pub fn plane() -> Mesh {
    Mesh {
        source: "builtin:plane".into(),
        positions: vec![
            [-1.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [1.0, 0.0, -1.0],
            [-1.0, 0.0, -1.0],
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        texcoords: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        triangle_texcoords: Some(vec![[0, 1, 2], [0, 2, 3]]),
        material: None,
        vertex_properties: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn icosphere_counts_and_closed() {
        let m = icosphere(6, 1.0);
        assert_eq!(m.positions.len(), 40_962);
        assert_eq!(m.triangles.len(), 81_920);
        let t = topology(&m);
        assert!(t.boundary_vertices(&m.triangles).iter().all(|b| !b));
        assert!((m.volume() - 4.0 / 3.0 * std::f64::consts::PI).abs() < 0.01);
    }

    #[test]
    fn torus_is_closed_and_grid_is_open() {
        let m = torus(32, 16, 1.0, 0.3, 0.0, 1);
        assert!(topology(&m)
            .boundary_vertices(&m.triangles)
            .iter()
            .all(|b| !b));
        let g = height_field(8, 0.0, 1);
        assert_eq!(
            topology(&g)
                .boundary_vertices(&g.triangles)
                .iter()
                .filter(|b| **b)
                .count(),
            28
        );
    }

    /// The clean cube is welded and closed (V = 6n² + 2, no boundary), outward (volume 8),
    /// and the noisy one keeps its vertex order and moves every vertex off the grid.
    #[test]
    fn noisy_cube_is_welded_closed_and_outward() {
        let n = 4;
        let clean = noisy_cube(n, 0.0, 7);
        assert_eq!(clean.positions.len(), (6 * n * n + 2) as usize);
        assert_eq!(clean.triangles.len(), (12 * n * n) as usize);
        assert!(topology(&clean)
            .boundary_vertices(&clean.triangles)
            .iter()
            .all(|b| !b));
        assert!((clean.volume() - 8.0).abs() < 1e-12, "{}", clean.volume());
        let noisy = noisy_cube(n, 0.01, 7);
        assert_eq!(noisy.triangles, clean.triangles);
        let moved = noisy
            .positions
            .iter()
            .zip(&clean.positions)
            .all(|(a, b)| a != b && (0..3).all(|k| (a[k] - b[k]).abs() < 0.2));
        assert!(moved);
    }
}
