//! The Light component: directional (along its actor's −z) or point (at its actor's origin).

use glam::{DMat4, DVec3, Vec3};

use crate::engine::Component;
use crate::render::pbr::{LightData, LightKind};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    pub kind: LightKind,
    /// Linear RGB.
    pub color: Vec3,
    pub intensity: f32,
}

impl Light {
    pub fn directional(color: Vec3, intensity: f32) -> Light {
        Light {
            kind: LightKind::Directional,
            color,
            intensity,
        }
    }

    pub fn point(color: Vec3, intensity: f32) -> Light {
        Light {
            kind: LightKind::Point,
            color,
            intensity,
        }
    }

    /// World-space data for the shader, given the actor's world transform. A directional light
    /// shines along the actor's −z, so the vector towards it is +z.
    pub fn data(&self, world: DMat4) -> LightData {
        let vector = match self.kind {
            LightKind::Directional => world.transform_vector3(DVec3::Z).normalize_or_zero(),
            LightKind::Point => world.transform_point3(DVec3::ZERO),
        };
        LightData {
            kind: self.kind,
            vector,
            radiance: self.color * self.intensity,
        }
    }
}

impl Component for Light {}
