//! What glTF's metal/roughness material adds to the thesis' [`crate::render::Material`] (issue 21):
//! factors that multiply their maps, base alpha and `alphaMode`, the packed
//! metallic-roughness map, normal scale, occlusion strength, emission, `doubleSided`, and per
//! map a UV set and `KHR_texture_transform`. [`Surface::default`] is the thesis' material
//! exactly (`u_material.gltf` off), so OBJ/MTL and scene materials take none of glTF's branches.

use glam::{Mat3, Vec3};

use crate::render::core::Shader;
use crate::render::core::Texture;

pub use crate::render::defines::{UNIT_EMISSIVE, UV_SLOTS};

/// glTF's `alphaMode`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum AlphaMode {
    #[default]
    Opaque,
    /// Fragments with alpha below the cutoff are discarded.
    Mask(f32),
    /// Blended over what is behind, drawn after the opaque pass, back to front.
    Blend,
}

impl AlphaMode {
    const fn glsl(self) -> u32 {
        match self {
            AlphaMode::Opaque => crate::render::defines::ALPHA_OPAQUE,
            AlphaMode::Mask(_) => crate::render::defines::ALPHA_MASK,
            AlphaMode::Blend => crate::render::defines::ALPHA_BLEND,
        }
    }
}

/// Which UVs a map reads: the set (`texCoord` 0 or 1) and the transform applied to them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvMap {
    pub set: u32,
    pub transform: Mat3,
}

impl Default for UvMap {
    fn default() -> Self {
        UvMap {
            set: 0,
            transform: Mat3::IDENTITY,
        }
    }
}

impl UvMap {
    /// `KHR_texture_transform`: T · R · S, the extension's reference matrix (its README's
    /// GLSL, column for column).
    pub fn khr(set: u32, offset: [f32; 2], rotation: f32, scale: [f32; 2]) -> UvMap {
        let (s, c) = rotation.sin_cos();
        let t = Mat3::from_cols(
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(offset[0], offset[1], 1.0),
        );
        let r = Mat3::from_cols(
            Vec3::new(c, s, 0.0),
            Vec3::new(-s, c, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
        );
        let sc = Mat3::from_diagonal(Vec3::new(scale[0], scale[1], 1.0));
        UvMap {
            set,
            transform: t * r * sc,
        }
    }
}

/// The glTF part of a material; the default leaves the thesis' shading untouched.
#[derive(Debug)]
pub struct Surface {
    /// glTF's model on: maps multiply the constants (a thesis/MTL map replaces its constant),
    /// `COLOR_0` multiplies the base colour, the metallic map is the packed one.
    pub gltf: bool,
    pub base_alpha: f32,
    pub normal_scale: f32,
    pub occlusion_strength: f32,
    /// Linear RGB, factor × `KHR_materials_emissive_strength`.
    pub emissive: Vec3,
    /// sRGB.
    pub emissive_map: Option<Texture>,
    pub alpha: AlphaMode,
    /// Back faces drawn; when false they are culled (glTF's default).
    pub double_sided: bool,
    /// Per map (`UV_BASE`, `UV_METAL_ROUGH`, `UV_NORMAL`, `UV_OCCLUSION`, `UV_EMISSIVE`).
    pub uv: [UvMap; UV_SLOTS as usize],
}

impl Default for Surface {
    fn default() -> Self {
        Surface {
            gltf: false,
            base_alpha: 1.0,
            normal_scale: 1.0,
            occlusion_strength: 1.0,
            emissive: Vec3::ZERO,
            emissive_map: None,
            alpha: AlphaMode::Opaque,
            double_sided: true,
            uv: [UvMap::default(); UV_SLOTS as usize],
        }
    }
}

impl Surface {
    /// Sets the `u_material` fields of glsl/gltf_material.glsl; only `gltf` when it is off.
    pub fn apply(&self, gl: &glow::Context, shader: &Shader) {
        shader.set_bool(gl, "u_material.gltf", self.gltf);
        if !self.gltf {
            return;
        }
        shader.set_f32(gl, "u_material.base_alpha", self.base_alpha);
        shader.set_f32(gl, "u_material.normal_scale", self.normal_scale);
        shader.set_f32(gl, "u_material.occlusion_strength", self.occlusion_strength);
        shader.set_vec3(gl, "u_material.emissive", self.emissive);
        shader.set_i32(gl, "u_material.alpha_mode", self.alpha.glsl() as i32);
        let cutoff = match self.alpha {
            AlphaMode::Mask(c) => c,
            _ => 0.0,
        };
        shader.set_f32(gl, "u_material.alpha_cutoff", cutoff);
        shader.set_bool(
            gl,
            "u_material.has_emissive_map",
            self.emissive_map.is_some(),
        );
        if let Some(t) = &self.emissive_map {
            t.bind(gl, UNIT_EMISSIVE);
        }
        for (i, uv) in self.uv.iter().enumerate() {
            shader.set_i32(gl, &format!("u_material.uv_set[{i}]"), uv.set as i32);
            shader.set_mat3(gl, &format!("u_material.uv_transform[{i}]"), uv.transform);
        }
    }
}
