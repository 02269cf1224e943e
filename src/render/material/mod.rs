//! What a surface is made of, as the PBR shader's `u_material` uniforms: the thesis' material
//! (§4.6: albedo, metallic, roughness, AO and a normal map, each a map or a constant; a map that
//! cannot be loaded falls back to the constant with a warning naming it), what glTF adds to it
//! ([`surface`]), and a glTF material and its images read into both ([`gltf`],
//! [`gltf_images`]).
//!
//! May import `render::core` (textures, shaders), `render::defines`, meshes (the glTF file) and
//! values; never `render::passes`, which draws with these.

pub mod gltf;
pub mod gltf_images;
pub mod surface;

use std::path::{Path, PathBuf};

use glam::Vec3;

use crate::render::core::Shader;
use crate::render::core::{ColorSpace, Texture};
use surface::Surface;

/// Texture units of the maps: glsl/pbr.frag's bindings, through [`crate::render::core::glsl::DEFINES`].
pub use crate::render::defines::{
    UNIT_ALBEDO, UNIT_AO, UNIT_METALLIC, UNIT_NORMAL, UNIT_ROUGHNESS,
};

/// One material input: a texture, or the same value everywhere.
#[derive(Debug)]
pub enum Input<T> {
    Constant(T),
    Map(Texture),
}

impl<T> Input<T> {
    fn map(&self) -> Option<&Texture> {
        match self {
            Input::Map(t) => Some(t),
            Input::Constant(_) => None,
        }
    }
}

/// A metallic-roughness material.
#[derive(Debug)]
pub struct Material {
    /// Linear RGB albedo (base colour); a map is sRGB.
    pub albedo: Input<Vec3>,
    pub metallic: Input<f32>,
    /// Perceptual roughness (α = roughness²).
    pub roughness: Input<f32>,
    /// Ambient occlusion: darkens ambient light only.
    pub ao: Input<f32>,
    /// Tangent-space normal map (OpenGL convention, +y up), linear.
    pub normal: Option<Texture>,
    /// The constants used when a map is absent (also what a failed map falls back to).
    pub constants: MaterialConstants,
    /// glTF's additions (alpha, emission, UV sets, …); the default changes nothing.
    pub surface: Surface,
}

/// The constant part of a material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaterialConstants {
    pub albedo: Vec3,
    pub metallic: f32,
    pub roughness: f32,
    pub ao: f32,
}

impl Default for MaterialConstants {
    fn default() -> Self {
        MaterialConstants {
            albedo: Vec3::splat(0.8),
            metallic: 0.0,
            roughness: 0.5,
            ao: 1.0,
        }
    }
}

/// Map file paths, any of which may be absent.
#[derive(Clone, Debug, Default)]
pub struct MaterialMaps {
    pub albedo: Option<PathBuf>,
    pub metallic: Option<PathBuf>,
    pub roughness: Option<PathBuf>,
    pub ao: Option<PathBuf>,
    pub normal: Option<PathBuf>,
}

impl Material {
    /// Constants only: no texture is allocated.
    pub fn constant(c: MaterialConstants) -> Material {
        Material {
            albedo: Input::Constant(c.albedo),
            metallic: Input::Constant(c.metallic),
            roughness: Input::Constant(c.roughness),
            ao: Input::Constant(c.ao),
            normal: None,
            constants: c,
            surface: Surface::default(),
        }
    }

    /// Loads the maps that are given; each that fails is reported in `warnings` with its path
    /// (the caller prints them: logging here too printed every warning twice), and its
    /// constant is used instead. Never fails.
    pub fn load(
        gl: &glow::Context,
        constants: MaterialConstants,
        maps: &MaterialMaps,
        warnings: &mut Vec<String>,
    ) -> Material {
        let mut load = |path: &Option<PathBuf>, what: &str, space: ColorSpace| -> Option<Texture> {
            let p: &Path = path.as_deref()?;
            match Texture::load(gl, p, space) {
                Ok(t) => Some(t),
                Err(e) => {
                    let w = format!(
                        "{what} map {}: {e}; using the constant {what} instead",
                        p.display()
                    );
                    warnings.push(w);
                    None
                }
            }
        };
        let albedo = load(&maps.albedo, "albedo", ColorSpace::Srgb);
        let metallic = load(&maps.metallic, "metallic", ColorSpace::Linear);
        let roughness = load(&maps.roughness, "roughness", ColorSpace::Linear);
        let ao = load(&maps.ao, "ao", ColorSpace::Linear);
        let normal = load(&maps.normal, "normal", ColorSpace::Linear);
        Material {
            albedo: albedo.map_or(Input::Constant(constants.albedo), Input::Map),
            metallic: metallic.map_or(Input::Constant(constants.metallic), Input::Map),
            roughness: roughness.map_or(Input::Constant(constants.roughness), Input::Map),
            ao: ao.map_or(Input::Constant(constants.ao), Input::Map),
            normal,
            constants,
            surface: Surface::default(),
        }
    }

    /// Sets the PBR shader's `u_material` and binds the maps to their units.
    pub fn apply(&self, gl: &glow::Context, shader: &Shader) {
        let c = &self.constants;
        shader.set_vec3(gl, "u_material.albedo", c.albedo);
        shader.set_f32(gl, "u_material.metallic", c.metallic);
        shader.set_f32(gl, "u_material.roughness", c.roughness);
        shader.set_f32(gl, "u_material.ao", c.ao);
        let maps = [
            ("u_material.has_albedo_map", UNIT_ALBEDO, self.albedo.map()),
            (
                "u_material.has_metallic_map",
                UNIT_METALLIC,
                self.metallic.map(),
            ),
            (
                "u_material.has_roughness_map",
                UNIT_ROUGHNESS,
                self.roughness.map(),
            ),
            ("u_material.has_ao_map", UNIT_AO, self.ao.map()),
            (
                "u_material.has_normal_map",
                UNIT_NORMAL,
                self.normal.as_ref(),
            ),
        ];
        for (flag, unit, map) in maps {
            shader.set_bool(gl, flag, map.is_some());
            if let Some(t) = map {
                t.bind(gl, unit);
            }
        }
        self.surface.apply(gl, shader);
    }

    /// How many textures this material holds.
    pub fn texture_count(&self) -> usize {
        [
            self.albedo.map(),
            self.metallic.map(),
            self.roughness.map(),
            self.ao.map(),
            self.normal.as_ref(),
            self.surface.emissive_map.as_ref(),
        ]
        .iter()
        .filter(|m| m.is_some())
        .count()
    }

    pub fn destroy(&self, gl: &glow::Context) {
        for t in [
            self.albedo.map(),
            self.metallic.map(),
            self.roughness.map(),
            self.ao.map(),
            self.normal.as_ref(),
            self.surface.emissive_map.as_ref(),
        ]
        .into_iter()
        .flatten()
        {
            t.destroy(gl);
        }
    }
}
