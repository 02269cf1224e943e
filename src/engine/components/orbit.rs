//! The OrbitController component: keeps its actor on a sphere around a target, looking at it.
//! Turns by `yaw_speed` on its own; the viewer feeds mouse drags to [`OrbitController::orbit`]
//! and [`OrbitController::pan`] and wheel steps to [`OrbitController::zoom`].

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

    /// Moves the target (and so the eye) by `right` and `up` world units in the view plane.
    pub fn pan(&mut self, right: f64, up: f64) {
        let (r, u) = self.view_axes();
        self.target += right * r + up * u;
    }

    /// An orbit looking at `target` from `eye` (angles and distance taken from their offset).
    pub fn looking_at(eye: DVec3, target: DVec3) -> OrbitController {
        let d = eye - target;
        let distance = d.length().max(1e-6);
        OrbitController {
            target,
            distance,
            yaw: d.x.atan2(d.z),
            pitch: (d.y / distance).clamp(-1.0, 1.0).asin(),
            yaw_speed: 0.0,
        }
    }

    /// The camera's right and up axes in world space (up is +y's part orthogonal to the view).
    pub fn view_axes(&self) -> (DVec3, DVec3) {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        let right = DVec3::new(cy, 0.0, -sy);
        let up = DVec3::new(-sy * sp, cp, -cy * sp);
        (right, up)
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

#[cfg(test)]
mod tests {
    use super::*;

    fn orbit() -> OrbitController {
        OrbitController::looking_at(DVec3::new(1.0, 2.0, 3.0), DVec3::new(0.5, 0.0, -1.0))
    }

    #[test]
    fn looking_at_round_trips_the_eye() {
        let o = orbit();
        assert!((o.eye() - DVec3::new(1.0, 2.0, 3.0)).length() < 1e-12);
    }

    #[test]
    fn view_axes_are_orthonormal_and_match_the_camera() {
        let o = orbit();
        let (r, u) = o.view_axes();
        let forward = (o.target - o.eye()).normalize();
        assert!((r.length() - 1.0).abs() < 1e-12 && (u.length() - 1.0).abs() < 1e-12);
        assert!(r.dot(u).abs() < 1e-12 && r.dot(forward).abs() < 1e-12);
        assert!(u.dot(forward).abs() < 1e-12);
        // Same axes as the camera transform's +x and +y.
        let t = Transform::looking_at(o.eye(), o.target, DVec3::Y);
        assert!((t.rotation * DVec3::X - r).length() < 1e-9);
        assert!((t.rotation * DVec3::Y - u).length() < 1e-9);
    }

    #[test]
    fn pan_moves_eye_and_target_together() {
        let mut o = orbit();
        let (eye, target) = (o.eye(), o.target);
        o.pan(0.3, -0.2);
        let moved = o.target - target;
        assert!((moved.length() - (0.13f64).sqrt()).abs() < 1e-12);
        assert!(((o.eye() - eye) - moved).length() < 1e-12);
    }

    #[test]
    fn pitch_is_clamped_and_zoom_stays_positive() {
        let mut o = orbit();
        o.orbit(0.0, 10.0);
        assert!(o.pitch <= 89f64.to_radians());
        o.zoom(0.0);
        assert!(o.distance > 0.0);
    }
}
