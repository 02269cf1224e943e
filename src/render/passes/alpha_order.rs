//! Draw order and per-draw GL state for glTF's `alphaMode` and `doubleSided`: opaque and
//! masked items first, in the caller's order; blended ones after them, back to front by
//! their origin's view depth (per object, not per triangle), with depth writes off.

use glam::DMat4;
use glow::HasContext;

use super::pbr::DrawItem;
use crate::render::material::surface::{AlphaMode, Surface};

/// Indices of `items` in drawing order.
pub fn draw_order(items: &[DrawItem], view: DMat4) -> Vec<usize> {
    let blended = |i: &DrawItem| i.material.surface.alpha == AlphaMode::Blend;
    let mut order: Vec<usize> = (0..items.len()).filter(|&k| !blended(&items[k])).collect();
    let mut back: Vec<(f64, usize)> = (0..items.len())
        .filter(|&k| blended(&items[k]))
        .map(|k| ((view * items[k].model).w_axis.z, k))
        .collect();
    // View space looks down −z: the most negative z is the farthest, drawn first.
    back.sort_by(|a, b| a.0.total_cmp(&b.0));
    order.extend(back.into_iter().map(|(_, k)| k));
    order
}

/// Culling, blending and depth writes for one draw.
pub fn set_state(gl: &glow::Context, s: &Surface) {
    // SAFETY: fixed-function state on the current context.
    unsafe {
        if s.double_sided {
            gl.disable(glow::CULL_FACE);
        } else {
            gl.enable(glow::CULL_FACE);
            gl.cull_face(glow::BACK);
        }
        if s.alpha == AlphaMode::Blend {
            gl.enable(glow::BLEND);
            // The target's alpha stays 1: the image is opaque whatever was blended into it.
            gl.blend_func_separate(
                glow::SRC_ALPHA,
                glow::ONE_MINUS_SRC_ALPHA,
                glow::ONE,
                glow::ONE_MINUS_SRC_ALPHA,
            );
            gl.depth_mask(false);
        } else {
            gl.disable(glow::BLEND);
            gl.depth_mask(true);
        }
    }
}

/// The state the pass starts from (no culling, no blending, depth writes on).
pub fn reset_state(gl: &glow::Context) {
    set_state(gl, &Surface::default());
}
