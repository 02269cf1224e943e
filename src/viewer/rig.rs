//! The viewer's camera rig: the scene's first camera gets an OrbitController if it has none,
//! and mouse gestures in pixels become orbit, pan and zoom in the controller's units.

use glam::DVec3;

use super::input::{self, Drag};
use crate::engine::{Actor, Camera, OrbitController, Scene};
use crate::render::Projection;

/// Makes sure the first camera (depth first) carries an OrbitController; one is added looking
/// along the camera's current view, at a target as far away as the world origin.
pub fn ensure_orbit(scene: &mut Scene) -> anyhow::Result<()> {
    let camera = camera_actor(&mut scene.root).ok_or_else(|| {
        anyhow::anyhow!("the scene has no camera: add an actor with a [actor.camera] table")
    })?;
    if camera.component::<OrbitController>().is_none() {
        let t = camera.transform;
        let forward = t.rotation * DVec3::NEG_Z;
        let distance = t.translation.length().max(1.0);
        let orbit = OrbitController::looking_at(t.translation, t.translation + forward * distance);
        camera.components.push(Box::new(orbit));
    }
    Ok(())
}

/// The first actor with a Camera, depth first (the one `Scene::render` looks through).
fn camera_actor(actor: &mut Actor) -> Option<&mut Actor> {
    if actor.component::<Camera>().is_some() {
        return Some(actor);
    }
    actor.children.iter_mut().find_map(camera_actor)
}

/// The camera's orbit controller and projection.
fn rig(scene: &mut Scene) -> Option<(&mut OrbitController, Projection)> {
    let camera = camera_actor(&mut scene.root)?;
    let projection = camera.component::<Camera>()?.projection;
    Some((camera.component_mut::<OrbitController>()?, projection))
}

/// Applies a drag of (dx, dy) physical pixels in a window `height` physical pixels tall.
pub fn drag(scene: &mut Scene, drag: Drag, dx: f64, dy: f64, height: u32, scale_factor: f64) {
    let Some((orbit, projection)) = rig(scene) else {
        return;
    };
    match drag {
        Drag::Orbit => {
            let k = input::ORBIT_RADIANS_PER_PIXEL / scale_factor.max(0.1);
            orbit.orbit(-dx * k, dy * k);
        }
        Drag::Pan => {
            // World units under one pixel at the target's depth: the point under the cursor
            // follows it.
            let visible = match projection {
                Projection::Perspective { fov_y, .. } => 2.0 * orbit.distance * (fov_y / 2.0).tan(),
                Projection::Orthographic { height, .. } => height,
            };
            let per_pixel = visible / height.max(1) as f64;
            orbit.pan(-dx * per_pixel, dy * per_pixel);
        }
    }
}

/// Zooms by `notches` wheel steps (positive: closer). An orthographic camera also narrows
/// its view volume: moving closer alone changes nothing it shows.
pub fn zoom(scene: &mut Scene, notches: f64) {
    let factor = input::zoom_factor(notches);
    let Some(camera) = camera_actor(&mut scene.root) else {
        return;
    };
    if let Some(orbit) = camera.component_mut::<OrbitController>() {
        orbit.zoom(factor);
    }
    if let Some(c) = camera.component_mut::<Camera>() {
        if let Projection::Orthographic { height, .. } = &mut c.projection {
            *height = (*height * factor).max(1e-6);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::Transform;
    use crate::render::RenderSettings;

    fn scene_with_camera(orbit: bool) -> Scene {
        let mut camera = Actor::new("camera")
            .with_transform(Transform::looking_at(
                DVec3::new(0.0, 0.0, 3.0),
                DVec3::ZERO,
                DVec3::Y,
            ))
            .with_component(Camera::default());
        if orbit {
            camera = camera.with_component(OrbitController::looking_at(
                DVec3::new(0.0, 0.0, 3.0),
                DVec3::ZERO,
            ));
        }
        let root = Actor::new("scene").with_child(Actor::new("group").with_child(camera));
        Scene::new(root, RenderSettings::default())
    }

    #[test]
    fn a_camera_without_orbit_gets_one_looking_the_same_way() {
        let mut s = scene_with_camera(false);
        ensure_orbit(&mut s).unwrap();
        let (o, _) = rig(&mut s).unwrap();
        assert!((o.eye() - DVec3::new(0.0, 0.0, 3.0)).length() < 1e-9);
        assert!(o.target.length() < 1e-9);
    }

    #[test]
    fn gestures_move_the_orbit() {
        let mut s = scene_with_camera(true);
        ensure_orbit(&mut s).unwrap();
        zoom(&mut s, 1.0);
        assert!((rig(&mut s).unwrap().0.distance - 2.7).abs() < 1e-9);
        drag(&mut s, Drag::Pan, 100.0, 0.0, 720, 1.0);
        let target = rig(&mut s).unwrap().0.target;
        assert!(target.x < 0.0 && target.y.abs() < 1e-12);
        drag(&mut s, Drag::Orbit, 10.0, 0.0, 720, 2.0);
        assert!((rig(&mut s).unwrap().0.yaw + 0.04).abs() < 1e-12);
    }

    #[test]
    fn zoom_narrows_an_orthographic_view() {
        let mut s = scene_with_camera(true);
        let camera = camera_actor(&mut s.root).unwrap();
        camera.component_mut::<Camera>().unwrap().projection = Projection::Orthographic {
            height: 10.0,
            near: 0.1,
            far: 10.0,
        };
        zoom(&mut s, 1.0);
        let (_, p) = rig(&mut s).unwrap();
        assert!(
            matches!(p, Projection::Orthographic { height, .. } if (height - 9.0).abs() < 1e-9)
        );
    }

    #[test]
    fn a_scene_without_camera_is_an_error() {
        let mut s = Scene::new(Actor::new("scene"), RenderSettings::default());
        assert!(ensure_orbit(&mut s).is_err());
    }
}
