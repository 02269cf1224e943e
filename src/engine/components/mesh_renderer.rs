//! The MeshRenderer component (§5.3): a GPU mesh, its material, and the mesh-to-actor matrix.

use std::rc::Rc;

use glam::{DMat4, DVec3};

use crate::engine::Component;
use crate::render::{GpuMesh, Material};

pub struct MeshRenderer {
    pub mesh: Rc<GpuMesh>,
    pub material: Rc<Material>,
    /// Actor-from-buffer. By default the translation by the mesh centre (the buffers hold
    /// positions relative to it), so the mesh sits in its file's frame.
    pub local: DMat4,
}

impl MeshRenderer {
    /// The mesh in its file's frame.
    pub fn new(mesh: Rc<GpuMesh>, material: Rc<Material>) -> MeshRenderer {
        let local = DMat4::from_translation(mesh.centre);
        MeshRenderer {
            mesh,
            material,
            local,
        }
    }

    /// The mesh centred on the actor and scaled so its bounding-box diagonal is `size`.
    pub fn fitted(mesh: Rc<GpuMesh>, material: Rc<Material>, size: f64) -> MeshRenderer {
        let s = if mesh.diagonal > 0.0 {
            size / mesh.diagonal
        } else {
            1.0
        };
        MeshRenderer {
            local: DMat4::from_scale(DVec3::splat(s)),
            mesh,
            material,
        }
    }
}

impl Component for MeshRenderer {
    fn destroy(&mut self, gl: &glow::Context) {
        if let Some(m) = Rc::get_mut(&mut self.mesh) {
            m.destroy(gl);
        }
        if let Some(m) = Rc::get_mut(&mut self.material) {
            m.destroy(gl);
        }
    }
}
