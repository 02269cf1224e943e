//! Camera math (§5.2): view × camera transform = identity; near/far planes map to NDC z = ∓1.

use glam::{DQuat, DVec3, DVec4};
use pbrcl::engine::{OrbitController, Transform};
use pbrcl::render::camera::{view_matrix, Projection};

#[test]
fn view_times_camera_transform_is_identity() {
    let transforms = [
        Transform::looking_at(DVec3::new(3.0, 2.0, 5.0), DVec3::ZERO, DVec3::Y),
        Transform {
            translation: DVec3::new(-1e5, 3.0, 2e5),
            rotation: DQuat::from_euler(glam::EulerRot::ZYX, 0.3, -1.2, 0.7),
            scale: DVec3::ONE,
        },
    ];
    for t in transforms {
        let world = t.matrix();
        let product = view_matrix(world) * world;
        assert!(
            product.abs_diff_eq(glam::DMat4::IDENTITY, 1e-9),
            "{product:?}"
        );
        // The camera looks down its −z: the target ends up on the view's −z axis.
    }
    let t = Transform::looking_at(DVec3::new(3.0, 2.0, 5.0), DVec3::ZERO, DVec3::Y);
    let p = view_matrix(t.matrix()).transform_point3(DVec3::ZERO);
    assert!(
        p.x.abs() < 1e-9 && p.y.abs() < 1e-9 && p.z < 0.0,
        "target in view space: {p}"
    );
}

fn ndc_z(proj: &Projection, view_z: f64) -> f64 {
    let c = proj.matrix(16.0 / 9.0) * DVec4::new(0.3, -0.2, view_z, 1.0);
    c.z / c.w
}

#[test]
fn near_and_far_planes_map_to_ndc_minus_one_and_plus_one() {
    let projections = [
        Projection::Perspective {
            fov_y: 50f64.to_radians(),
            near: 0.1,
            far: 250.0,
        },
        Projection::Orthographic {
            height: 4.0,
            near: 0.5,
            far: 30.0,
        },
    ];
    for p in projections {
        let (near, far) = p.planes();
        // The camera looks down −z: the near plane is at z = −near.
        let (zn, zf) = (ndc_z(&p, -near), ndc_z(&p, -far));
        assert!((zn + 1.0).abs() < 1e-9, "{p:?}: near → {zn}");
        assert!((zf - 1.0).abs() < 1e-9, "{p:?}: far → {zf}");
        let mid = ndc_z(&p, -0.5 * (near + far));
        assert!(mid > -1.0 && mid < 1.0);
    }
}

#[test]
fn orbit_controller_keeps_its_distance_and_looks_at_the_target() {
    let mut o = OrbitController {
        target: DVec3::new(1.0, 2.0, 3.0),
        distance: 4.0,
        yaw: 0.4,
        pitch: 0.2,
        yaw_speed: 0.0,
    };
    o.orbit(1.0, 5.0);
    assert!(o.pitch < 90f64.to_radians(), "pitch clamped");
    let eye = o.eye();
    assert!(((eye - o.target).length() - 4.0).abs() < 1e-9);
    let t = Transform::looking_at(eye, o.target, DVec3::Y);
    let p = view_matrix(t.matrix()).transform_point3(o.target);
    assert!(
        p.x.abs() < 1e-9 && p.y.abs() < 1e-9 && (p.z + 4.0).abs() < 1e-9,
        "{p}"
    );
}
