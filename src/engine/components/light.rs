//! The Light component: directional (along its actor's −z), point (at its actor's origin) or
//! spot (at its origin, shining along its −z).

use glam::{DMat4, DVec3, Vec3};

use crate::engine::Component;
use crate::render::passes::pbr::{LightData, LightKind, SpotCone};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    pub kind: LightKind,
    /// Linear RGB.
    pub color: Vec3,
    pub intensity: f32,
    /// Point and spot: the distance where the light ends (KHR_lights_punctual's `range`, in
    /// the actor's frame), `None` for the inverse square law alone.
    pub range: Option<f32>,
    /// Casts shadows (`shadows = true`; off unless a scene asks).
    pub shadows: bool,
}

impl Light {
    pub fn directional(color: Vec3, intensity: f32) -> Light {
        Light {
            kind: LightKind::Directional,
            color,
            intensity,
            range: None,
            shadows: false,
        }
    }

    pub fn point(color: Vec3, intensity: f32) -> Light {
        Light {
            kind: LightKind::Point,
            color,
            intensity,
            range: None,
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
            range: None,
            shadows: false,
        }
    }

    /// With a `range` (point and spot lights; a directional light has none).
    pub fn with_range(mut self, range: Option<f32>) -> Light {
        self.range = range;
        self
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
            // The range scales with the actor (a scene fitted to size scales its lights').
            range: match (self.kind, self.range) {
                (LightKind::Directional, _) | (_, None) => 0.0,
                (_, Some(r)) => (f64::from(r) * world.transform_vector3(DVec3::X).length()) as f32,
            },
            shadows: self.shadows,
        }
    }
}

impl Component for Light {}
