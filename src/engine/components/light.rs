//! The Light component: directional (along its actor's −z), point (at its actor's origin) or
//! spot (at its origin, shining along its −z).

use glam::{DMat4, DVec3, Vec3};

use crate::engine::Component;
use crate::render::pbr::{LightData, LightKind, SpotCone};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    pub kind: LightKind,
    /// Linear RGB.
    pub color: Vec3,
    pub intensity: f32,
    /// Casts shadows (`shadows = true`; off unless a scene asks).
    pub shadows: bool,
}

impl Light {
    pub fn directional(color: Vec3, intensity: f32) -> Light {
        Light {
            kind: LightKind::Directional,
            color,
            intensity,
            shadows: false,
        }
    }

    pub fn point(color: Vec3, intensity: f32) -> Light {
        Light {
            kind: LightKind::Point,
            color,
            intensity,
            shadows: false,
        }
    }

    /// A spot at the actor's origin shining along its −z; half-angles in radians.
    pub fn spot(color: Vec3, intensity: f32, inner: f32, outer: f32) -> Light {
        Light {
            kind: LightKind::Spot(SpotCone {
                inner,
                outer,
                direction: DVec3::NEG_Z,
            }),
            color,
            intensity,
            shadows: false,
        }
    }

    /// World-space data for the shader, given the actor's world transform. A directional light
    /// shines along the actor's −z, so the vector towards it is +z.
    pub fn data(&self, world: DMat4) -> LightData {
        let vector = match self.kind {
            LightKind::Directional => world.transform_vector3(DVec3::Z).normalize_or_zero(),
            LightKind::Point | LightKind::Spot(_) => world.transform_point3(DVec3::ZERO),
        };
        let kind = match self.kind {
            LightKind::Spot(c) => LightKind::Spot(SpotCone {
                direction: world.transform_vector3(c.direction).normalize_or_zero(),
                ..c
            }),
            k => k,
        };
        LightData {
            kind,
            vector,
            radiance: self.color * self.intensity,
            shadows: self.shadows,
        }
    }
}

impl Component for Light {}
