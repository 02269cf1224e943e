//! Camera math (§5.2): the view matrix is the inverse of the camera's world transform
//! (§5.2.1), the projection maps the view frustum to GL's NDC cube, z ∈ [−1, 1] (§5.2.2).

use glam::DMat4;

/// How a camera projects (§5.2.2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Vertical field of view in radians.
    Perspective { fov_y: f64, near: f64, far: f64 },
    /// Height of the view volume in world units.
    Orthographic { height: f64, near: f64, far: f64 },
}

impl Default for Projection {
    fn default() -> Self {
        Projection::Perspective {
            fov_y: 45f64.to_radians(),
            near: 0.05,
            far: 100.0,
        }
    }
}

impl Projection {
    /// The clip-from-view matrix for a viewport of this aspect (width / height); right-handed,
    /// the camera looks down −z, NDC z ∈ [−1, 1] (OpenGL).
    pub fn matrix(&self, aspect: f64) -> DMat4 {
        match *self {
            Projection::Perspective { fov_y, near, far } => {
                DMat4::perspective_rh_gl(fov_y, aspect, near, far)
            }
            Projection::Orthographic { height, near, far } => {
                let (hh, hw) = (0.5 * height, 0.5 * height * aspect);
                DMat4::orthographic_rh_gl(-hw, hw, -hh, hh, near, far)
            }
        }
    }

    /// Near and far plane distances.
    pub fn planes(&self) -> (f64, f64) {
        match *self {
            Projection::Perspective { near, far, .. }
            | Projection::Orthographic { near, far, .. } => (near, far),
        }
    }
}

/// View-from-world: the inverse of the camera actor's world transform (§5.2.1).
pub fn view_matrix(camera_world: DMat4) -> DMat4 {
    camera_world.inverse()
}
