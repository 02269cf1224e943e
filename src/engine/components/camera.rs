//! The Camera component (§5.2): the view is the inverse of its actor's world transform
//! (§5.2.1); it carries the projection (§5.2.2) and an exposure.

use crate::engine::Component;
use crate::render::Projection;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub projection: Projection,
    /// Multiplies the scene's exposure (a camera's EV setting, linear).
    pub exposure: f32,
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            projection: Projection::default(),
            exposure: 1.0,
        }
    }
}

impl Component for Camera {}
