//! Render vertices: the (position, uv) corner tuples the GPU draws, mapped to welded positions.
//!
//! Render vertex `i < positions.len()` *is* welded position `i` (identity), so the compute side
//! can write straight into the first part of the GL position/normal buffers; a UV seam adds
//! extra render vertices after them, each naming the welded position it copies
//! (`position_of`). Normals are recomputed per welded position, so a seam never tears.

use std::collections::HashMap;

use super::Mesh;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct RenderVertices {
    /// For each render vertex, the welded position (and normal) it shows.
    pub position_of: Vec<u32>,
    /// Per render vertex UV; empty when the mesh has none.
    pub texcoords: Vec<[f32; 2]>,
    /// Three render-vertex indices per triangle.
    pub indices: Vec<u32>,
}

impl RenderVertices {
    /// Splits welded positions only where a position carries two different UVs.
    pub fn build(mesh: &Mesh) -> RenderVertices {
        let n = mesh.positions.len();
        let Some(corner_uv) = &mesh.triangle_texcoords else {
            return RenderVertices {
                position_of: (0..n as u32).collect(),
                texcoords: Vec::new(),
                indices: mesh.triangles.iter().flatten().copied().collect(),
            };
        };
        const UNSET: u32 = u32::MAX;
        let mut uv_of_position = vec![UNSET; n];
        let mut position_of: Vec<u32> = (0..n as u32).collect();
        let mut texcoords = vec![[0.0f32; 2]; n];
        let mut extra: HashMap<(u32, u32), u32> = HashMap::new();
        let mut indices = Vec::with_capacity(mesh.triangles.len() * 3);
        for (tri, uvs) in mesh.triangles.iter().zip(corner_uv) {
            for k in 0..3 {
                let (p, t) = (tri[k], uvs[k]);
                let uv = mesh.texcoords.get(t as usize).copied().unwrap_or([0.0; 2]);
                let slot = &mut uv_of_position[p as usize];
                let r = if *slot == UNSET || *slot == t {
                    *slot = t;
                    texcoords[p as usize] = uv;
                    p
                } else {
                    *extra.entry((p, t)).or_insert_with(|| {
                        position_of.push(p);
                        texcoords.push(uv);
                        (position_of.len() - 1) as u32
                    })
                };
                indices.push(r);
            }
        }
        RenderVertices {
            position_of,
            texcoords,
            indices,
        }
    }

    /// Number of render vertices (welded positions plus seam copies).
    pub fn len(&self) -> usize {
        self.position_of.len()
    }

    pub fn is_empty(&self) -> bool {
        self.position_of.is_empty()
    }

    /// True when no seam split any position: the GL buffers are exactly the welded arrays.
    pub fn is_identity(&self) -> bool {
        self.position_of
            .iter()
            .enumerate()
            .all(|(i, &p)| p as usize == i)
    }
}
