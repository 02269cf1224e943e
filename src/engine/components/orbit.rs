//! The OrbitController component: keeps its actor on a sphere around a target, looking at it.
//! Turns by `yaw_speed` on its own; a viewer feeds mouse drags to [`OrbitController::orbit`].

use glam::DVec3;

use crate::engine::{Component, Transform, UpdateContext};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitController {
    pub target: DVec3,
    pub distance: f64,
    /// Radians about world +y, 0 looking down −z.
    pub yaw: f64,
    /// Radians above the horizon, kept inside ±89°.
    pub pitch: f64,
    /// Radians per second of automatic turning.
    pub yaw_speed: f64,
}

impl OrbitController {
    /// Drag by (dx, dy) radians.
    pub fn orbit(&mut self, dx: f64, dy: f64) {
        self.yaw += dx;
        self.pitch = (self.pitch + dy).clamp(-89f64.to_radians(), 89f64.to_radians());
    }

    /// Multiplies the distance (a wheel step), kept positive.
    pub fn zoom(&mut self, factor: f64) {
        self.distance = (self.distance * factor).max(1e-6);
    }

    /// The eye position for the current angles.
    pub fn eye(&self) -> DVec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * DVec3::new(sy * cp, sp, cy * cp)
    }

    fn place(&self, t: &mut Transform) {
        let scale = t.scale;
        *t = Transform::looking_at(self.eye(), self.target, DVec3::Y);
        t.scale = scale;
    }
}

impl Component for OrbitController {
    fn start(&mut self, ctx: &mut UpdateContext) -> anyhow::Result<()> {
        self.place(ctx.transform);
        Ok(())
    }

    fn update(&mut self, ctx: &mut UpdateContext) -> anyhow::Result<()> {
        self.yaw += self.yaw_speed * ctx.dt;
        self.place(ctx.transform);
        Ok(())
    }
}
