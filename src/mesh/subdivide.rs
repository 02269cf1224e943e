//! Midpoint subdivision: each triangle into four, one new vertex per edge.
//! Used to build the benchmark ladder (the 437k dragon → 1.75M → 7M vertices).
//!
//! Edges are numbered through the 1-ring CSR (edge (i, j), i < j, is the position of j in
//! i's sorted row), so no hash map sits in the loop.

use super::Topology;

/// Returns the subdivided positions (old ones first, in order, then one per edge) and triangles.
pub fn midpoint(positions: &[[f64; 3]], triangles: &[[u32; 3]]) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let n = positions.len();
    let topo = Topology::build(n, triangles);
    // Edge ids: for each vertex, count neighbours j > i.
    let mut edge_base = vec![0u32; n + 1];
    for i in 0..n {
        let upper = topo
            .neighbours_of(i)
            .iter()
            .filter(|&&j| j as usize > i)
            .count();
        edge_base[i + 1] = edge_base[i] + upper as u32;
    }
    let mut out = Vec::with_capacity(n + edge_base[n] as usize);
    out.extend_from_slice(positions);
    for i in 0..n {
        for &j in topo.neighbours_of(i).iter().filter(|&&j| j as usize > i) {
            let (a, b) = (positions[i], positions[j as usize]);
            out.push([
                0.5 * (a[0] + b[0]),
                0.5 * (a[1] + b[1]),
                0.5 * (a[2] + b[2]),
            ]);
        }
    }
    let edge = |a: u32, b: u32| -> u32 {
        let (i, j) = if a < b { (a, b) } else { (b, a) };
        if i == j {
            return i; // a degenerate edge's midpoint is the vertex itself
        }
        let row = topo.neighbours_of(i as usize);
        let first_upper = row.partition_point(|&x| x <= i);
        let k = row[first_upper..].partition_point(|&x| x < j);
        n as u32 + edge_base[i as usize] + k as u32
    };
    let mut tris = Vec::with_capacity(4 * triangles.len());
    for t in triangles {
        let (a, b, c) = (t[0], t[1], t[2]);
        let (ab, bc, ca) = (edge(a, b), edge(b, c), edge(c, a));
        tris.push([a, ab, ca]);
        tris.push([ab, b, bc]);
        tris.push([ca, bc, c]);
        tris.push([ab, bc, ca]);
    }
    (out, tris)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_triangle_becomes_four() {
        let (p, t) = midpoint(&[[0.0; 3], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]], &[[0, 1, 2]]);
        assert_eq!(p.len(), 6);
        assert_eq!(t.len(), 4);
        assert!(p.contains(&[1.0, 1.0, 0.0]));
        for tri in &t {
            assert!(tri.iter().all(|&i| (i as usize) < p.len()));
        }
    }
}
