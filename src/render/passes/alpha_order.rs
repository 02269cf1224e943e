//! Draw order and per-draw GL state for glTF's `alphaMode` and `doubleSided`: opaque and
//! masked items first, in the caller's order; blended ones after them, back to front by
//! their origin's view depth (per object, not per triangle), with depth writes off.
//! [`state`] is the [`GlState`] each draws with.

use super::pbr::DrawItem;
use crate::render::core::{Blend, GlState};
use crate::render::material::surface::{AlphaMode, Surface};
use glam::DMat4;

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

/// Culling, blending and depth writes for one draw of a surface: a blended one is drawn
/// "over" without writing depth, one that is not `doubleSided` with its back faces culled.
pub fn state(s: &Surface) -> GlState {
    let blended = s.alpha == AlphaMode::Blend;
    GlState {
        cull_back: !s.double_sided,
        blend: if blended { Blend::Over } else { Blend::Off },
        depth_write: !blended,
        ..GlState::OPAQUE
    }
}
