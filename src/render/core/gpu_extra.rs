//! The vertex attributes only a glTF primitive brings (its own `TANGENT`s, `COLOR_0`,
//! `TEXCOORD_1`), added to a [`GpuMesh`] after its upload: the OBJ/PLY path never pays for them.

use glow::HasContext;

use super::gpu_mesh::{array_buffer, attribute, pack_snorm_2_10_10_10, GpuMesh, GpuMeshError};

/// Per render vertex (the mesh's own order: a primitive's vertices are not welded), each
/// optional.
#[derive(Clone, Copy, Default)]
pub struct ExtraAttributes<'a> {
    /// Replace the tangents computed from the UVs (the file's, or MikkTSpace's).
    pub tangents: Option<&'a [[f32; 4]]>,
    pub colors: Option<&'a [[f32; 4]]>,
    pub uv1: Option<&'a [[f32; 2]]>,
}

impl GpuMesh {
    /// Uploads `extra`; every array must hold one element a render vertex.
    pub fn attach_extra(
        &mut self,
        gl: &glow::Context,
        extra: &ExtraAttributes,
    ) -> Result<(), GpuMeshError> {
        let n = self.vertex_count;
        let check = |len: usize| match len == n {
            true => Ok(()),
            false => Err(GpuMeshError::IndexCount {
                given: len,
                count: n,
            }),
        };
        // SAFETY: lengths checked against the buffers' vertex count; the VAO is bound while
        // its attribute pointers are set.
        unsafe {
            gl.bind_vertex_array(Some(self.vao));
            if let (Some(t), Some(vbo)) = (extra.tangents, self.tangent_vbo) {
                check(t.len())?;
                let packed: Vec<u32> = t.iter().map(|&t| pack_snorm_2_10_10_10(t)).collect();
                gl.bind_buffer(glow::ARRAY_BUFFER, Some(vbo));
                gl.buffer_sub_data_u8_slice(glow::ARRAY_BUFFER, 0, bytemuck::cast_slice(&packed));
            }
            // (slot in `extra_vbos`, location, components, the f32s): COLOR_0 and TEXCOORD_1.
            let arrays: [(usize, u32, usize, Option<&[f32]>); 2] = [
                (0, 4, 4, extra.colors.map(|c| c.as_flattened())),
                (1, 5, 2, extra.uv1.map(|uv| uv.as_flattened())),
            ];
            for (k, location, components, data) in arrays {
                if let Some(d) = data {
                    check(d.len() / components)?;
                    let vbo = array_buffer(gl, bytemuck::cast_slice(d), glow::STATIC_DRAW)?;
                    self.extra_vbos[k] = Some(vbo);
                    attribute(gl, location, components as i32);
                }
            }
            gl.bind_vertex_array(None);
            gl.bind_buffer(glow::ARRAY_BUFFER, None);
        }
        Ok(())
    }
}

/// Copies the first `bytes` of `from` into `to` on the GL side.
pub fn gl_copy(gl: &glow::Context, from: glow::Buffer, to: glow::Buffer, bytes: usize) {
    // SAFETY: both buffers are at least `bytes` long (VertexBuffers::bytes); the copy targets
    // are unbound again afterwards.
    unsafe {
        gl.bind_buffer(glow::COPY_READ_BUFFER, Some(from));
        gl.bind_buffer(glow::COPY_WRITE_BUFFER, Some(to));
        gl.copy_buffer_sub_data(
            glow::COPY_READ_BUFFER,
            glow::COPY_WRITE_BUFFER,
            0,
            0,
            bytes as i32,
        );
        gl.bind_buffer(glow::COPY_READ_BUFFER, None);
        gl.bind_buffer(glow::COPY_WRITE_BUFFER, None);
    }
}
