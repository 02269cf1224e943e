//! The fixed-function state of a draw as one value: every pass says what it draws with as a
//! [`GlState`] and [`GlState::apply`] is the one place that turns it into GL calls, so no draw
//! depends on what an earlier pass happened to leave enabled. [`draw_full_screen`] is the
//! full-screen triangle the skybox, the post pass and the IBL precomputation draw.

use glow::HasContext;

use crate::render::RenderError;

/// How a fragment's colour is combined with the target's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Blend {
    /// The fragment replaces what is there.
    Off,
    /// "Over" by the fragment's alpha; the target's alpha goes towards 1, so an opaque image
    /// stays opaque whatever is blended into it (glTF's `BLEND` materials).
    Over,
    /// "Over" by the fragment's alpha with the target's alpha kept (the shadow catcher, drawn
    /// over a background that must stay as it is).
    OverKeepAlpha,
}

/// Depth, culling, blending and the shadow maps' depth clamp and offset. The depth function
/// is always `LESS` and the front face GL's default (counter-clockwise); cube maps are always
/// filtered across their seams (the only cube map is an environment's prefiltered one), and
/// multisampling is GL's default, on, which nothing turns off.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GlState {
    pub depth_test: bool,
    /// Depth writes (`glDepthMask`); without the depth test nothing is written either way.
    pub depth_write: bool,
    /// Back faces culled (a glTF material that is not `doubleSided`); else both sides drawn.
    pub cull_back: bool,
    pub blend: Blend,
    /// Depth clamped instead of clipped at the near and far planes (shadow casters in front
    /// of a light's frustum still cast).
    pub depth_clamp: bool,
    /// Slope-scaled depth offset (factor, units) on filled polygons.
    pub polygon_offset: Option<(f32, f32)>,
}

impl GlState {
    /// Opaque surfaces: depth tested and written, both sides, no blending.
    pub const OPAQUE: GlState = GlState {
        depth_test: true,
        depth_write: true,
        cull_back: false,
        blend: Blend::Off,
        depth_clamp: false,
        polygon_offset: None,
    };

    /// A full-screen triangle (skybox, post, IBL precomputation): no depth at all.
    pub const FULL_SCREEN: GlState = GlState {
        depth_test: false,
        depth_write: false,
        ..GlState::OPAQUE
    };

    /// Sets every field, whatever the context had before.
    pub fn apply(&self, gl: &glow::Context) {
        let set = |cap: u32, on: bool| {
            // SAFETY: a capability of the current context; no memory is passed.
            unsafe {
                if on {
                    gl.enable(cap)
                } else {
                    gl.disable(cap)
                }
            }
        };
        set(glow::DEPTH_TEST, self.depth_test);
        set(glow::CULL_FACE, self.cull_back);
        set(glow::BLEND, self.blend != Blend::Off);
        set(glow::DEPTH_CLAMP, self.depth_clamp);
        set(glow::POLYGON_OFFSET_FILL, self.polygon_offset.is_some());
        set(glow::TEXTURE_CUBE_MAP_SEAMLESS, true);
        // SAFETY: fixed-function state of the current context; no memory is passed.
        unsafe {
            gl.depth_func(glow::LESS);
            gl.depth_mask(self.depth_write);
            if self.cull_back {
                gl.cull_face(glow::BACK);
            }
            match self.blend {
                Blend::Off => {}
                Blend::Over => gl.blend_func_separate(
                    glow::SRC_ALPHA,
                    glow::ONE_MINUS_SRC_ALPHA,
                    glow::ONE,
                    glow::ONE_MINUS_SRC_ALPHA,
                ),
                Blend::OverKeepAlpha => gl.blend_func_separate(
                    glow::SRC_ALPHA,
                    glow::ONE_MINUS_SRC_ALPHA,
                    glow::ZERO,
                    glow::ONE,
                ),
            }
            if let Some((factor, units)) = self.polygon_offset {
                gl.polygon_offset(factor, units);
            }
        }
    }
}

/// Draws the full-screen triangle with the bound program in [`GlState::FULL_SCREEN`]: no
/// vertex buffers, the vertex stage makes the corners from `gl_VertexID` (glsl/fullscreen.vert,
/// glsl/ibl_skybox.vert).
pub fn draw_full_screen(gl: &glow::Context) -> Result<(), RenderError> {
    GlState::FULL_SCREEN.apply(gl);
    // SAFETY: a throwaway VAO on the current context; nothing is read from it.
    unsafe {
        let vao = gl.create_vertex_array().map_err(RenderError::Gl)?;
        gl.bind_vertex_array(Some(vao));
        gl.draw_arrays(glow::TRIANGLES, 0, 3);
        gl.bind_vertex_array(None);
        gl.delete_vertex_array(vao);
    }
    Ok(())
}
