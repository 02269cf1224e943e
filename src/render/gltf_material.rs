//! A glTF material as the renderer's [`Material`] (issue 21 item 3): base colour factor and
//! sRGB texture, the packed metallic-roughness texture (B metal, G rough) × factors, normal
//! texture and scale, occlusion (R) and strength, emissive factor × texture ×
//! `KHR_materials_emissive_strength`, `alphaMode`/`alphaCutoff`, `doubleSided`, and each
//! texture's `texCoord` and `KHR_texture_transform`. A texture that cannot be read is a
//! warning naming its JSON pointer, and the factor alone is used.

use glam::Vec3;

use super::material::{Input, Material, MaterialConstants};
use super::surface::{AlphaMode, Surface, UvMap};
use super::texture::{ColorSpace, Texture};
use crate::mesh::gltf::GltfFile;

/// glTF's default material (§3.9.6: white, metallic 1, roughness 1) when a primitive names none.
pub fn default_material() -> Material {
    let mut m = Material::constant(MaterialConstants {
        albedo: Vec3::ONE,
        metallic: 1.0,
        roughness: 1.0,
        ao: 1.0,
    });
    m.surface = Surface {
        gltf: true,
        double_sided: false,
        ..Surface::default()
    };
    m
}

/// Material `index` of the file, its textures uploaded; problems go to `warnings`.
pub fn load(
    gl: &glow::Context,
    file: &GltfFile<'_>,
    index: usize,
    warnings: &mut Vec<String>,
) -> Material {
    let Some(m) = file.document.materials().nth(index) else {
        return default_material();
    };
    let at = format!("/materials/{index}");
    let pbr = m.pbr_metallic_roughness();
    let [r, g, b, a] = pbr.base_color_factor();
    let mut texture = |t: gltf::Texture, what: &str, space: ColorSpace| -> Option<Texture> {
        match super::gltf_images::load(gl, file, &t, space) {
            Ok(t) => Some(t),
            Err(e) => {
                warnings.push(format!(
                    "{}: {at}/{what}: {e}; using the factor alone",
                    file.path.display()
                ));
                None
            }
        }
    };
    let mut uv = [UvMap::default(); super::surface::UV_SLOTS as usize];
    let mut slot = |k: u32, set: u32, tt: Option<gltf::texture::TextureTransform>| {
        uv[k as usize] = match tt {
            Some(t) => UvMap::khr(
                t.tex_coord().unwrap_or(set),
                t.offset(),
                t.rotation(),
                t.scale(),
            ),
            None => UvMap {
                set,
                ..UvMap::default()
            },
        };
    };
    use super::defines::{UV_BASE, UV_EMISSIVE, UV_METAL_ROUGH, UV_NORMAL, UV_OCCLUSION};
    let base = pbr.base_color_texture().and_then(|i| {
        slot(UV_BASE, i.tex_coord(), i.texture_transform());
        texture(
            i.texture(),
            "pbrMetallicRoughness/baseColorTexture",
            ColorSpace::Srgb,
        )
    });
    let mr = pbr.metallic_roughness_texture().and_then(|i| {
        slot(UV_METAL_ROUGH, i.tex_coord(), i.texture_transform());
        texture(
            i.texture(),
            "pbrMetallicRoughness/metallicRoughnessTexture",
            ColorSpace::Linear,
        )
    });
    // Normal and occlusion textures: a UV set, no transform, and a number (scale, strength).
    let mut extra = |k: u32, t: Option<(gltf::Texture, u32, f32)>, what: &str| match t {
        Some((tex, set, value)) => {
            slot(k, set, None);
            (texture(tex, what, ColorSpace::Linear), value)
        }
        None => (None, 1.0),
    };
    let n = m
        .normal_texture()
        .map(|n| (n.texture(), n.tex_coord(), n.scale()));
    let (normal, normal_scale) = extra(UV_NORMAL, n, "normalTexture");
    let o = m
        .occlusion_texture()
        .map(|o| (o.texture(), o.tex_coord(), o.strength()));
    let (occlusion, occlusion_strength) = extra(UV_OCCLUSION, o, "occlusionTexture");
    let emissive_map = m.emissive_texture().and_then(|i| {
        slot(UV_EMISSIVE, i.tex_coord(), i.texture_transform());
        texture(i.texture(), "emissiveTexture", ColorSpace::Srgb)
    });
    let strength = m.emissive_strength().unwrap_or(1.0);
    let constants = MaterialConstants {
        albedo: Vec3::new(r, g, b),
        metallic: pbr.metallic_factor(),
        roughness: pbr.roughness_factor(),
        ao: 1.0,
    };
    let input = |t: Option<Texture>, c: f32| t.map_or(Input::Constant(c), Input::Map);
    Material {
        albedo: base.map_or(Input::Constant(constants.albedo), Input::Map),
        metallic: input(mr, constants.metallic),
        roughness: Input::Constant(constants.roughness),
        ao: input(occlusion, 1.0),
        normal,
        constants,
        surface: Surface {
            gltf: true,
            base_alpha: a,
            normal_scale,
            occlusion_strength,
            emissive: Vec3::from(m.emissive_factor()) * strength,
            emissive_map,
            alpha: match m.alpha_mode() {
                gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
                gltf::material::AlphaMode::Mask => AlphaMode::Mask(m.alpha_cutoff().unwrap_or(0.5)),
                gltf::material::AlphaMode::Blend => AlphaMode::Blend,
            },
            double_sided: m.double_sided(),
            uv,
        },
    }
}
