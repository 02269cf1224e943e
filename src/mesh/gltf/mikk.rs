//! MikkTSpace tangents (the `mikktspace` crate) for normal-mapped primitives without a
//! `TANGENT`, as glTF 2.0 §3.7.2.1 requires. The UVs are given with v flipped (v up), so the
//! sign w makes `cross(n, t) · w` point to the image's top: the +Y of glTF's normal maps.

/// A primitive seen through the crate's face/corner interface.
struct Faces<'a> {
    p: &'a [[f32; 3]],
    n: &'a [[f64; 3]],
    uv: &'a [[f32; 2]],
    tris: &'a [[u32; 3]],
    out: Vec<[f32; 4]>,
}

impl Faces<'_> {
    fn vertex(&self, face: usize, corner: usize) -> usize {
        self.tris[face][corner] as usize
    }
}

impl mikktspace::Geometry for Faces<'_> {
    fn num_faces(&self) -> usize {
        self.tris.len()
    }
    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }
    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.p[self.vertex(face, vert)]
    }
    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        self.n[self.vertex(face, vert)].map(|c| c as f32)
    }
    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        let [u, v] = self.uv[self.vertex(face, vert)];
        [u, 1.0 - v]
    }
    fn set_tangent_encoded(&mut self, tangent: [f32; 4], face: usize, vert: usize) {
        // A vertex shared by faces on both sides of a tangent seam keeps the last one (the
        // primitive is drawn indexed; exporters split vertices there anyway).
        let v = self.vertex(face, vert);
        self.out[v] = tangent;
    }
}

/// One tangent a vertex (xyz, w = ±1); vertices no triangle uses get (0, 0, 0, 1), which
/// pbr.frag treats as "no tangent" (the normal map is skipped there).
pub fn tangents(
    p: &[[f32; 3]],
    n: &[[f64; 3]],
    uv: &[[f32; 2]],
    tris: &[[u32; 3]],
) -> Vec<[f32; 4]> {
    let mut f = Faces {
        p,
        n,
        uv,
        tris,
        out: vec![[0.0, 0.0, 0.0, 1.0]; p.len()],
    };
    if !mikktspace::generate_tangents(&mut f) {
        log::info!("MikkTSpace found no tangent space; the normal map is not applied");
    }
    f.out
}
