//! An actor's placement (§5.1), in a file of its own: components see it (`UpdateContext`)
//! without depending on the actor tree.

use glam::{DMat4, DQuat, DVec3};

/// Translation, rotation and scale, applied as T·R·S. Float64 so a scan's own coordinates
/// survive composition; converted to float32 only for the shader.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    pub translation: DVec3,
    pub rotation: DQuat,
    pub scale: DVec3,
}

impl Default for Transform {
    fn default() -> Self {
        Transform {
            translation: DVec3::ZERO,
            rotation: DQuat::IDENTITY,
            scale: DVec3::ONE,
        }
    }
}

impl Transform {
    /// Parent-from-local.
    pub fn matrix(&self) -> DMat4 {
        DMat4::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }

    /// A transform at `eye` whose −z axis points at `target` (the camera convention).
    pub fn looking_at(eye: DVec3, target: DVec3, up: DVec3) -> Transform {
        let view = DMat4::look_at_rh(eye, target, up);
        let (_, rotation, _) = view.inverse().to_scale_rotation_translation();
        Transform {
            translation: eye,
            rotation,
            scale: DVec3::ONE,
        }
    }
}
