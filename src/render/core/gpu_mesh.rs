//! A mesh on the GPU: one VAO, and positions and normals each in their **own** VBO of
//! `vec4` floats (16 bytes a vertex, w unused), so the compute side can own and rewrite them;
//! UVs and tangents (for normal mapping) in their own VBOs; a u32 element buffer.
//!
//! Positions are stored relative to the mesh's bounding-box centre (float32 keeps its digits
//! for scans far from the origin); [`GpuMesh::centre`] goes into the model matrix.

use glam::DVec3;
use glow::HasContext;
use rayon::prelude::*;

use crate::mesh::reorder::Permutation;
use crate::mesh::{reference, Mesh, RenderVertices};

pub use super::draw_order::{cache_order, spatial_order, OrderStats, PARALLEL_CACHE_ORDER_ABOVE};

/// Bytes per position and per normal: one `vec4` of f32.
pub const VEC4_BYTES: usize = 16;

/// The buffers the interop code writes into: render vertex `i < welded_count` is welded
/// position `i`; `position_of` names the welded position of each seam copy after them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VertexBuffers {
    pub position: glow::Buffer,
    pub normal: glow::Buffer,
    /// Render vertices in each buffer.
    pub vertex_count: usize,
    /// Welded positions (the first `welded_count` render vertices).
    pub welded_count: usize,
    /// Size of each of the two buffers in bytes (`vertex_count × 16`).
    pub bytes: usize,
}

/// What [`GpuMesh::read_welded_state`] returns.
pub struct WeldedState {
    pub positions: Vec<[f32; 4]>,
    pub normals: Vec<[f32; 4]>,
    pub triangles: Vec<[u32; 3]>,
}

/// Welded positions (`vec4` as stored) and the triangles over them.
pub type WeldedGeometry = (Vec<[f32; 4]>, Vec<[u32; 3]>);

/// VAO and buffers of one mesh.
pub struct GpuMesh {
    pub vao: glow::VertexArray,
    pub position_vbo: glow::Buffer,
    pub normal_vbo: glow::Buffer,
    /// Texture coordinates (`vec2` f32) and tangents (`INT_2_10_10_10_REV`, normalized): only
    /// for meshes with texture coordinates. A scan without them draws with constant
    /// attributes (uv 0, tangent 0, which `pbr.frag` skips), 32 instead of 56 bytes a vertex.
    pub uv_vbo: Option<glow::Buffer>,
    pub tangent_vbo: Option<glow::Buffer>,
    pub index_buffer: glow::Buffer,
    pub index_count: usize,
    pub vertex_count: usize,
    pub welded_count: usize,
    /// For each render vertex, the welded position it shows (in the buffers' numbering).
    pub position_of: Vec<u32>,
    /// `None`: welded position `k` of the buffers is vertex `k` of the mesh as loaded.
    /// `Some(p)`: it is vertex `p.new_to_old[k]` ([`GpuMesh::renumber_welded`]).
    pub welded_order: Option<Permutation>,
    /// Bounding-box centre the positions are relative to (the file's frame).
    pub centre: DVec3,
    /// Bounding-box diagonal, for fitting cameras and scales.
    pub diagonal: f64,
    /// Half the bounding box's sides, around `centre`: the box shadow frusta and the ground
    /// are fitted to.
    pub half_extent: DVec3,
    /// How a user kernel's field (normals.w) is shown; `None`: not at all (the usual case).
    pub field: crate::render::legend::FieldSlot,
    /// glTF's `COLOR_0` (location 4) and `TEXCOORD_1` (location 5), when a primitive has them
    /// ([`GpuMesh::attach_extra`]); absent, the draw sets white and (0, 0).
    pub extra_vbos: [Option<glow::Buffer>; 2],
}

/// Why a mesh could not be uploaded or its buffers changed: the sizes that disagree, or
/// the GL object the driver would not create.
#[derive(Debug, thiserror::Error)]
pub enum GpuMeshError {
    #[error("{normals} normals for {positions} positions")]
    NormalCount { normals: usize, positions: usize },
    #[error("a permutation of {len} vertices for {welded} welded positions")]
    PermutationLength { len: usize, welded: usize },
    #[error("{given} indices for an element buffer of {count}")]
    IndexCount { given: usize, count: usize },
    #[error("index {index} past the {vertices} vertices")]
    IndexRange { index: u32, vertices: usize },
    /// [`GpuMesh::read_welded_state`] read a NaN or an infinity back.
    #[error("the GPU mesh's positions or normals are not all finite")]
    NotFinite,
    /// [`GpuMesh::read_welded_state`] read an element index past the render vertices.
    #[error("index {index} past the {vertices} render vertices")]
    RenderIndexRange { index: usize, vertices: usize },
    /// glow's message.
    #[error("{0}")]
    Gl(String),
}

impl From<String> for GpuMeshError {
    /// glow's `create_*` calls fail with a `String`.
    fn from(message: String) -> Self {
        GpuMeshError::Gl(message)
    }
}

impl GpuMesh {
    /// Builds render vertices, area-weighted vertex normals (the float64 reference), tangents
    /// from the UVs, and uploads all of it.
    pub fn upload(gl: &glow::Context, mesh: &Mesh) -> Result<GpuMesh, GpuMeshError> {
        GpuMesh::upload_with_normals(gl, mesh, &reference::area_normals(mesh))
    }

    /// As [`GpuMesh::upload`] with normals the caller computed (one per welded position).
    pub fn upload_with_normals(
        gl: &glow::Context,
        mesh: &Mesh,
        normals: &[[f64; 3]],
    ) -> Result<GpuMesh, GpuMeshError> {
        if normals.len() != mesh.positions.len() {
            return Err(GpuMeshError::NormalCount {
                normals: normals.len(),
                positions: mesh.positions.len(),
            });
        }
        let rv = RenderVertices::build(mesh);
        let centre = DVec3::from(mesh.centre());
        let (lo, hi) = mesh.bounds();
        let half_extent = 0.5 * (DVec3::from(hi) - DVec3::from(lo));
        let positions: Vec<[f32; 4]> = rv
            .position_of
            .iter()
            .map(|&p| {
                let q = DVec3::from(mesh.positions[p as usize]) - centre;
                [q.x as f32, q.y as f32, q.z as f32, 1.0]
            })
            .collect();
        let normals4: Vec<[f32; 4]> = rv
            .position_of
            .iter()
            .map(|&p| {
                let n = normals[p as usize];
                [n[0] as f32, n[1] as f32, n[2] as f32, 0.0]
            })
            .collect();
        // Tangents from the file's triangle order (their sums do not depend on the draw order),
        // packed to 4 bytes: 10 bits a component is 0.1° at worst, far below what a normal
        // map's 8-bit texels resolve.
        let surface = (rv.texcoords.len() == rv.len()).then(|| {
            let uvs = rv.texcoords.clone();
            let packed: Vec<u32> = tangents(&positions, &normals4, &uvs, &rv.indices)
                .iter()
                .map(|&t| pack_snorm_2_10_10_10(t))
                .collect();
            (uvs, packed)
        });
        let mut indices = rv.indices.clone();
        spatial_order(&mut indices, &positions);
        cache_order(&mut indices, rv.len());
        // SAFETY: buffers are created, bound and filled on the current context; attribute
        // layouts match the arrays' element types.
        unsafe {
            let vao = gl.create_vertex_array()?;
            gl.bind_vertex_array(Some(vao));
            let position_vbo =
                array_buffer(gl, bytemuck::cast_slice(&positions), glow::DYNAMIC_DRAW)?;
            attribute(gl, 0, 4);
            let normal_vbo = array_buffer(gl, bytemuck::cast_slice(&normals4), glow::DYNAMIC_DRAW)?;
            attribute(gl, 1, 4);
            let (uv_vbo, tangent_vbo) = match &surface {
                Some((uvs, packed)) => {
                    let uv = array_buffer(gl, bytemuck::cast_slice(uvs), glow::STATIC_DRAW)?;
                    attribute(gl, 2, 2);
                    let t = array_buffer(gl, bytemuck::cast_slice(packed), glow::STATIC_DRAW)?;
                    gl.enable_vertex_attrib_array(3);
                    gl.vertex_attrib_pointer_f32(3, 4, glow::INT_2_10_10_10_REV, true, 4, 0);
                    (Some(uv), Some(t))
                }
                None => (None, None),
            };
            let index_buffer = gl.create_buffer()?;
            gl.bind_buffer(glow::ELEMENT_ARRAY_BUFFER, Some(index_buffer));
            gl.buffer_data_u8_slice(
                glow::ELEMENT_ARRAY_BUFFER,
                bytemuck::cast_slice(&indices),
                glow::STATIC_DRAW,
            );
            gl.bind_vertex_array(None);
            gl.bind_buffer(glow::ARRAY_BUFFER, None);
            Ok(GpuMesh {
                vao,
                position_vbo,
                normal_vbo,
                uv_vbo,
                tangent_vbo,
                index_buffer,
                index_count: rv.indices.len(),
                vertex_count: rv.len(),
                welded_count: mesh.positions.len(),
                position_of: rv.position_of,
                welded_order: None,
                centre,
                diagonal: mesh.diagonal(),
                half_extent,
                field: Default::default(),
                extra_vbos: [None, None],
            })
        }
    }

    /// Renumbers the welded render vertices by `perm` (`new_to_old` over the buffers' current
    /// welded numbering): every attribute buffer, the element buffer and `position_of`
    /// follow; seam copies keep their slots. The same triangles are drawn in the same order
    /// over the same vertex values, so the image does not change. Why: the ring layout keeps
    /// its vertices in RCM order, and with the buffers in that order too its state can live
    /// in them, with no per-frame gather. Call before an interop backend takes the buffers.
    pub fn renumber_welded(
        &mut self,
        gl: &glow::Context,
        perm: &Permutation,
    ) -> Result<(), GpuMeshError> {
        let n = self.welded_count;
        if perm.len() != n {
            return Err(GpuMeshError::PermutationLength {
                len: perm.len(),
                welded: n,
            });
        }
        // Slot k < n takes slot new_to_old[k]; seam copies stay.
        let source = |k: usize| {
            if k < n {
                perm.new_to_old[k] as usize
            } else {
                k
            }
        };
        let remap = |i: u32| {
            if (i as usize) < n {
                perm.old_to_new[i as usize]
            } else {
                i
            }
        };
        // SAFETY: each buffer is read and rewritten at the size it was created with
        // (`vertex_count` vertices of `stride` bytes, `index_count` u32 indices); the element
        // buffer is reached through the VAO, which is unbound after.
        unsafe {
            for (buffer, stride) in [
                (Some(self.position_vbo), VEC4_BYTES),
                (Some(self.normal_vbo), VEC4_BYTES),
                (self.uv_vbo, 8),
                (self.tangent_vbo, 4),
            ] {
                let Some(buffer) = buffer else { continue };
                let mut old = vec![0u8; self.vertex_count * stride];
                gl.bind_buffer(glow::ARRAY_BUFFER, Some(buffer));
                gl.get_buffer_sub_data(glow::ARRAY_BUFFER, 0, &mut old);
                let mut new = vec![0u8; old.len()];
                new.par_chunks_mut(stride).enumerate().for_each(|(k, d)| {
                    d.copy_from_slice(&old[source(k) * stride..(source(k) + 1) * stride]);
                });
                gl.buffer_sub_data_u8_slice(glow::ARRAY_BUFFER, 0, &new);
            }
            gl.bind_buffer(glow::ARRAY_BUFFER, None);
            let mut idx = vec![0u8; self.index_count * 4];
            gl.bind_vertex_array(Some(self.vao));
            gl.get_buffer_sub_data(glow::ELEMENT_ARRAY_BUFFER, 0, &mut idx);
            let new: Vec<u32> = idx
                .par_chunks_exact(4)
                .map(|c| remap(u32::from_ne_bytes([c[0], c[1], c[2], c[3]])))
                .collect();
            // Same triangles in the same order under new names: the post-transform cache sees
            // the same vertex sequence (ACMR unchanged), and the fetch locality follows the
            // new numbering as well as a second cache-order pass would (measured in
            // tests/render_order.rs), which would cost seconds on a 14M-triangle mesh.
            gl.buffer_sub_data_u8_slice(glow::ELEMENT_ARRAY_BUFFER, 0, bytemuck::cast_slice(&new));
            gl.bind_vertex_array(None);
        }
        for (k, p) in self.position_of.iter_mut().enumerate() {
            *p = if k < n { k as u32 } else { remap(*p) };
        }
        self.welded_order = Some(match self.welded_order.take() {
            None => perm.clone(),
            Some(prev) => Permutation::from_new_to_old(
                perm.new_to_old
                    .iter()
                    .map(|&o| prev.new_to_old[o as usize])
                    .collect(),
            ),
        });
        Ok(())
    }

    /// The element buffer as drawn (slot numbering).
    pub fn read_indices(&self, gl: &glow::Context) -> Vec<u32> {
        let mut idx = vec![0u8; self.index_count * 4];
        // SAFETY: the element buffer holds `index_count` u32s; reached through the VAO.
        unsafe {
            gl.bind_vertex_array(Some(self.vao));
            gl.get_buffer_sub_data(glow::ELEMENT_ARRAY_BUFFER, 0, &mut idx);
            gl.bind_vertex_array(None);
        }
        idx.chunks_exact(4)
            .map(|c| u32::from_ne_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    }

    /// Replaces the element buffer with `indices` given in the numbering of the mesh as
    /// uploaded (e.g. `RenderVertices::build(mesh).indices`: the file's triangle order), mapped
    /// to the buffers' slots. For comparisons (`bench frame --index-order file`, tests).
    pub fn set_uploaded_indices(
        &mut self,
        gl: &glow::Context,
        indices: &[u32],
    ) -> Result<(), GpuMeshError> {
        if indices.len() != self.index_count {
            return Err(GpuMeshError::IndexCount {
                given: indices.len(),
                count: self.index_count,
            });
        }
        let mut slot_of = vec![0u32; self.vertex_count];
        for r in 0..self.vertex_count {
            slot_of[self.uploaded_vertex(r)] = r as u32;
        }
        let mut mapped = Vec::with_capacity(indices.len());
        for &i in indices {
            match slot_of.get(i as usize) {
                Some(&s) => mapped.push(s),
                None => {
                    return Err(GpuMeshError::IndexRange {
                        index: i,
                        vertices: self.vertex_count,
                    })
                }
            }
        }
        // SAFETY: same size as the element buffer; reached through the VAO.
        unsafe {
            gl.bind_vertex_array(Some(self.vao));
            gl.buffer_sub_data_u8_slice(
                glow::ELEMENT_ARRAY_BUFFER,
                0,
                bytemuck::cast_slice(&mapped),
            );
            gl.bind_vertex_array(None);
        }
        Ok(())
    }

    /// The raw 32-bit words of a `vec4` vertex buffer of this mesh (`position_vbo`,
    /// `normal_vbo`), 4 a render vertex, in slot order: for read-back checks.
    pub fn read_vec4_words(&self, gl: &glow::Context, buffer: glow::Buffer) -> Vec<u32> {
        let mut bytes = vec![0u8; self.vertex_count * VEC4_BYTES];
        // SAFETY: the buffer holds `vertex_count` vec4s (as `upload` made it, or an interop
        // backend's buffer of the same layout).
        unsafe {
            gl.bind_buffer(glow::ARRAY_BUFFER, Some(buffer));
            gl.get_buffer_sub_data(glow::ARRAY_BUFFER, 0, &mut bytes);
            gl.bind_buffer(glow::ARRAY_BUFFER, None);
        }
        bytes
            .chunks_exact(4)
            .map(|b| u32::from_ne_bytes([b[0], b[1], b[2], b[3]]))
            .collect()
    }

    /// Per-vertex data of 4 items a slot (as [`GpuMesh::read_vec4_words`] returns) put back
    /// in the order of the mesh as uploaded, undoing [`GpuMesh::renumber_welded`].
    pub fn in_uploaded_order<T: Copy + Default>(&self, slots: &[T]) -> Vec<T> {
        let mut out = vec![T::default(); slots.len()];
        for r in 0..self.vertex_count {
            let u = self.uploaded_vertex(r);
            out[4 * u..4 * u + 4].copy_from_slice(&slots[4 * r..4 * r + 4]);
        }
        out
    }

    /// The render vertex of the mesh as uploaded that slot `r` of the buffers holds (`r`
    /// itself unless [`GpuMesh::renumber_welded`] ran).
    pub fn uploaded_vertex(&self, r: usize) -> usize {
        match &self.welded_order {
            Some(p) if r < self.welded_count => p.new_to_old[r] as usize,
            _ => r,
        }
    }

    /// The vertex of the mesh as loaded whose position slot `r` of the buffers shows.
    pub fn mesh_vertex(&self, r: usize) -> usize {
        let w = self.position_of[r] as usize;
        match &self.welded_order {
            Some(p) => p.new_to_old[w] as usize,
            None => w,
        }
    }

    /// The position and normal VBOs, for the interop code.
    pub fn vertex_buffers(&self) -> VertexBuffers {
        VertexBuffers {
            position: self.position_vbo,
            normal: self.normal_vbo,
            vertex_count: self.vertex_count,
            welded_count: self.welded_count,
            bytes: self.vertex_count * VEC4_BYTES,
        }
    }

    /// Makes the VAO read positions (location 0) and normals (location 1) from other VBOs of
    /// the same layout (`vec4` f32, `vertex_count` of them), e.g. buffers an interop backend
    /// imported. The old VBOs are not deleted (the caller decides); `destroy` frees the new ones.
    pub fn set_vertex_buffers(
        &mut self,
        gl: &glow::Context,
        position: glow::Buffer,
        normal: glow::Buffer,
    ) {
        // SAFETY: the VAO and the buffers belong to this context; same layout as `upload`.
        unsafe {
            gl.bind_vertex_array(Some(self.vao));
            gl.bind_buffer(glow::ARRAY_BUFFER, Some(position));
            attribute(gl, 0, 4);
            gl.bind_buffer(glow::ARRAY_BUFFER, Some(normal));
            attribute(gl, 1, 4);
            gl.bind_vertex_array(None);
            gl.bind_buffer(glow::ARRAY_BUFFER, None);
        }
        self.position_vbo = position;
        self.normal_vbo = normal;
    }

    /// Host-side update of the first `data.len()` positions (already relative to the centre).
    pub fn write_positions(&self, gl: &glow::Context, first: usize, data: &[[f32; 4]]) {
        write(gl, self.position_vbo, first, data, self.vertex_count);
    }

    /// Host-side update of the first `data.len()` normals.
    pub fn write_normals(&self, gl: &glow::Context, first: usize, data: &[[f32; 4]]) {
        write(gl, self.normal_vbo, first, data, self.vertex_count);
    }

    /// Draws all triangles with the bound program.
    /// The welded positions (`vec4` as stored, not checked) and the triangles over welded
    /// indices, read back from the position and index buffers.
    pub fn read_welded_geometry(&self, gl: &glow::Context) -> Result<WeldedGeometry, GpuMeshError> {
        let mut idx = vec![0u8; self.index_count * 4];
        let positions = read_vec4s(gl, self.position_vbo, self.welded_count);
        // SAFETY: the read is the element buffer's first bytes, within the size it was made
        // with; the VAO (which holds the element buffer) is unbound after.
        unsafe {
            gl.bind_vertex_array(Some(self.vao));
            gl.get_buffer_sub_data(glow::ELEMENT_ARRAY_BUFFER, 0, &mut idx);
            gl.bind_vertex_array(None);
        }
        let mut triangles = Vec::with_capacity(self.index_count / 3);
        for t in idx.chunks_exact(12) {
            let mut tri = [0u32; 3];
            for (k, c) in t.chunks_exact(4).enumerate() {
                let r = u32::from_ne_bytes([c[0], c[1], c[2], c[3]]) as usize;
                tri[k] = *self
                    .position_of
                    .get(r)
                    .ok_or(GpuMeshError::RenderIndexRange {
                        index: r,
                        vertices: self.vertex_count,
                    })?;
            }
            triangles.push(tri);
        }
        Ok((positions, triangles))
    }

    /// The welded positions and normals (`vec4` as stored) and the triangles over welded
    /// indices, read back from the buffers: what compute on the GL buffers starts from.
    pub fn read_welded_state(&self, gl: &glow::Context) -> Result<WeldedState, GpuMeshError> {
        let (positions, triangles) = self.read_welded_geometry(gl)?;
        let normals = read_vec4s(gl, self.normal_vbo, self.welded_count);
        if positions
            .iter()
            .chain(&normals)
            .flatten()
            .any(|x| !x.is_finite())
        {
            return Err(GpuMeshError::NotFinite);
        }
        Ok(WeldedState {
            positions,
            normals,
            triangles,
        })
    }

    pub fn draw(&self, gl: &glow::Context) {
        // SAFETY: the VAO and its element buffer belong to this context; locations 2 and 3
        // are the shader's a_uv and a_tangent, whose arrays are disabled when absent.
        unsafe {
            gl.bind_vertex_array(Some(self.vao));
            if self.uv_vbo.is_none() {
                // Constant attributes are context state, not VAO state: set them per draw.
                gl.vertex_attrib_2_f32(2, 0.0, 0.0);
                gl.vertex_attrib_4_f32(3, 0.0, 0.0, 0.0, 1.0);
            }
            if self.extra_vbos[0].is_none() {
                gl.vertex_attrib_4_f32(4, 1.0, 1.0, 1.0, 1.0);
            }
            if self.extra_vbos[1].is_none() {
                gl.vertex_attrib_2_f32(5, 0.0, 0.0);
            }
            gl.draw_elements(
                glow::TRIANGLES,
                self.index_count as i32,
                glow::UNSIGNED_INT,
                0,
            );
            gl.bind_vertex_array(None);
        }
    }

    pub fn destroy(&self, gl: &glow::Context) {
        // SAFETY: objects of this context.
        unsafe {
            gl.delete_vertex_array(self.vao);
            let optional = [self.uv_vbo, self.tangent_vbo]
                .into_iter()
                .chain(self.extra_vbos)
                .flatten();
            for b in [self.position_vbo, self.normal_vbo, self.index_buffer]
                .into_iter()
                .chain(optional)
            {
                gl.delete_buffer(b);
            }
        }
    }
}

/// The first `n` `vec4`s of the array buffer `buffer`.
fn read_vec4s(gl: &glow::Context, buffer: glow::Buffer, n: usize) -> Vec<[f32; 4]> {
    let mut bytes = vec![0u8; n * VEC4_BYTES];
    // SAFETY: the read is the buffer's first bytes, within the size it was made with; the
    // binding is cleared after.
    unsafe {
        gl.bind_buffer(glow::ARRAY_BUFFER, Some(buffer));
        gl.get_buffer_sub_data(glow::ARRAY_BUFFER, 0, &mut bytes);
        gl.bind_buffer(glow::ARRAY_BUFFER, None);
    }
    let f = |b: &[u8]| f32::from_ne_bytes([b[0], b[1], b[2], b[3]]);
    bytes
        .chunks_exact(16)
        .map(|v| [f(&v[0..4]), f(&v[4..8]), f(&v[8..12]), f(&v[12..16])])
        .collect()
}

fn write(gl: &glow::Context, buffer: glow::Buffer, first: usize, data: &[[f32; 4]], count: usize) {
    if first + data.len() > count {
        log::error!(
            "vertex write of {} at {first} past the {count} vertices; ignored",
            data.len()
        );
        return;
    }
    // SAFETY: range checked above.
    unsafe {
        gl.bind_buffer(glow::ARRAY_BUFFER, Some(buffer));
        gl.buffer_sub_data_u8_slice(
            glow::ARRAY_BUFFER,
            (first * VEC4_BYTES) as i32,
            bytemuck::cast_slice(data),
        );
        gl.bind_buffer(glow::ARRAY_BUFFER, None);
    }
}

pub(super) unsafe fn array_buffer(
    gl: &glow::Context,
    data: &[u8],
    usage: u32,
) -> Result<glow::Buffer, GpuMeshError> {
    let b = gl.create_buffer()?;
    gl.bind_buffer(glow::ARRAY_BUFFER, Some(b));
    gl.buffer_data_u8_slice(glow::ARRAY_BUFFER, data, usage);
    Ok(b)
}

pub(super) unsafe fn attribute(gl: &glow::Context, location: u32, components: i32) {
    gl.enable_vertex_attrib_array(location);
    gl.vertex_attrib_pointer_f32(location, components, glow::FLOAT, false, components * 4, 0);
}

/// A unit tangent and its handedness as `INT_2_10_10_10_REV` (x in the low 10 bits, w ±1 in
/// the top 2), read back by GL as normalized signed values.
pub fn pack_snorm_2_10_10_10(t: [f32; 4]) -> u32 {
    let q = |v: f32, max: f32, bits: u32| {
        let v = if v.is_finite() {
            v.clamp(-1.0, 1.0)
        } else {
            0.0
        };
        ((v * max).round() as i32 as u32) & ((1 << bits) - 1)
    };
    q(t[0], 511.0, 10) | q(t[1], 511.0, 10) << 10 | q(t[2], 511.0, 10) << 20 | q(t[3], 1.0, 2) << 30
}

/// Per-vertex tangents from UV gradients (Lengyel 2001), Gram-Schmidt against the normal; w
/// carries the bitangent's handedness. Without usable UVs any vector ⟂ n is returned.
pub fn tangents(p: &[[f32; 4]], n: &[[f32; 4]], uv: &[[f32; 2]], indices: &[u32]) -> Vec<[f32; 4]> {
    use glam::{Vec2, Vec3};
    let v3 = |a: [f32; 4]| Vec3::new(a[0], a[1], a[2]);
    let mut t = vec![Vec3::ZERO; p.len()];
    let mut b = vec![Vec3::ZERO; p.len()];
    for tri in indices.chunks_exact(3) {
        let [i0, i1, i2] = [tri[0] as usize, tri[1] as usize, tri[2] as usize];
        let (e1, e2) = (v3(p[i1]) - v3(p[i0]), v3(p[i2]) - v3(p[i0]));
        let (d1, d2) = (
            Vec2::from(uv[i1]) - Vec2::from(uv[i0]),
            Vec2::from(uv[i2]) - Vec2::from(uv[i0]),
        );
        let det = d1.x * d2.y - d2.x * d1.y;
        if det.abs() < 1e-12 {
            continue;
        }
        let r = 1.0 / det;
        let sdir = (e1 * d2.y - e2 * d1.y) * r;
        let tdir = (e2 * d1.x - e1 * d2.x) * r;
        for i in [i0, i1, i2] {
            t[i] += sdir;
            b[i] += tdir;
        }
    }
    (0..p.len())
        .map(|i| {
            let nn = v3(n[i]).normalize_or_zero();
            let mut tt = t[i] - nn * nn.dot(t[i]);
            if tt.length_squared() < 1e-20 {
                tt = nn.any_orthonormal_vector();
            }
            let tt = tt.normalize_or_zero();
            let w = if nn.cross(tt).dot(b[i]) < 0.0 {
                -1.0
            } else {
                1.0
            };
            [tt.x, tt.y, tt.z, w]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::pack_snorm_2_10_10_10;

    /// GL's rule for normalized signed fixed point: max(c / (2^(b−1) − 1), −1).
    fn unpack(p: u32) -> [f32; 4] {
        let s = |shift: u32, bits: u32| {
            let raw = (p >> shift) & ((1 << bits) - 1);
            let c = ((raw << (32 - bits)) as i32) >> (32 - bits);
            (c as f32 / ((1 << (bits - 1)) - 1) as f32).max(-1.0)
        };
        [s(0, 10), s(10, 10), s(20, 10), s(30, 2)]
    }

    #[test]
    fn packed_tangents_keep_direction_and_handedness() {
        let mut worst = 0.0f32;
        for k in 0..2000 {
            let a = k as f32 * 0.754_877_7;
            let z = (k as f32 / 1000.0) - 1.0;
            let r = (1.0 - z * z).sqrt();
            let t = [
                r * a.cos(),
                r * a.sin(),
                z,
                if k % 2 == 0 { 1.0 } else { -1.0 },
            ];
            let u = unpack(pack_snorm_2_10_10_10(t));
            for i in 0..3 {
                worst = worst.max((u[i] - t[i]).abs());
            }
            assert_eq!(u[3], t[3], "handedness of {t:?}");
        }
        // Half a step of 1/511 is the rounding bound; it would be ~1 with a wrong shift.
        assert!(worst <= 0.5 / 511.0 + 1e-6, "worst component error {worst}");
        assert_eq!(
            unpack(pack_snorm_2_10_10_10([f32::NAN, 0.0, 1.0, 1.0]))[0],
            0.0
        );
    }
}
