//! A glTF material as the renderer's [`Material`] (issue 21 item 3): base colour factor and
//! sRGB texture, the packed metallic-roughness texture (B metal, G rough) × factors, normal
//! texture and scale, occlusion (R) and strength, emissive factor × texture ×
//! `KHR_materials_emissive_strength`, `alphaMode`/`alphaCutoff`, `doubleSided`, and each
//! texture's `texCoord` and `KHR_texture_transform`. A texture that cannot be read is a
//! warning naming its JSON pointer, and the factor alone is used.

use glam::Vec3;

use super::surface::{AlphaMode, Surface, UvMap};
use super::{Input, Material, MaterialConstants};
use crate::mesh::gltf::GltfFile;
use crate::render::core::{ColorSpace, Texture};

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
    use crate::render::defines::{UV_BASE, UV_EMISSIVE, UV_METAL_ROUGH, UV_NORMAL, UV_OCCLUSION};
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
    // Normal and occlusion textures: a UV set, its KHR_texture_transform (which the crate
    // reads only on base/metal-rough/emissive textures: taken from the JSON here) and a number
    // (scale, strength).
    let mut transformed: Vec<(u32, UvMap)> = Vec::new();
    let mut notes = Vec::new();
    let mut extra = |k: u32,
                     t: Option<(gltf::Texture, u32, f32, Option<gltf::json::Value>)>,
                     what: &str| match t {
        Some((tex, set, value, tt)) => {
            slot(k, set, None);
            if let Some(v) = tt {
                let (map, bad) = khr_from_json(set, &v);
                transformed.push((k, map));
                if let Some(bad) = bad {
                    notes.push(format!(
                        "{}: {at}/{what}/extensions/KHR_texture_transform: {bad}; using the \
                         extension's default there",
                        file.path.display()
                    ));
                }
            }
            (texture(tex, what, ColorSpace::Linear), value)
        }
        None => (None, 1.0),
    };
    const KHR: &str = "KHR_texture_transform";
    let n = m.normal_texture().map(|n| {
        (
            n.texture(),
            n.tex_coord(),
            n.scale(),
            n.extension_value(KHR).cloned(),
        )
    });
    let (normal, normal_scale) = extra(UV_NORMAL, n, "normalTexture");
    let o = m.occlusion_texture().map(|o| {
        (
            o.texture(),
            o.tex_coord(),
            o.strength(),
            o.extension_value(KHR).cloned(),
        )
    });
    let (occlusion, occlusion_strength) = extra(UV_OCCLUSION, o, "occlusionTexture");
    let emissive_map = m.emissive_texture().and_then(|i| {
        slot(UV_EMISSIVE, i.tex_coord(), i.texture_transform());
        texture(i.texture(), "emissiveTexture", ColorSpace::Srgb)
    });
    for (k, map) in transformed {
        uv[k as usize] = map;
    }
    warnings.extend(notes);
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

/// A `KHR_texture_transform` object (offset, rotation, scale, texCoord; each defaulted as the
/// extension says) as a [`UvMap`] on UV set `set`; the second value names a malformed field.
fn khr_from_json(set: u32, v: &gltf::json::Value) -> (UvMap, Option<String>) {
    let mut bad = None;
    let mut num = |key: &str, default: f32| -> f32 {
        match v.get(key) {
            None => default,
            Some(x) => match x.as_f64().filter(|x| x.is_finite()) {
                Some(x) => x as f32,
                None => {
                    bad = Some(format!("{key} is {x}, not a number"));
                    default
                }
            },
        }
    };
    let rotation = num("rotation", 0.0);
    let mut pair = |key: &str, default: [f32; 2]| -> [f32; 2] {
        let Some(x) = v.get(key) else {
            return default;
        };
        let a: Option<Vec<f32>> = x.as_array().and_then(|a| {
            a.iter()
                .map(|c| c.as_f64().filter(|c| c.is_finite()).map(|c| c as f32))
                .collect()
        });
        match a.as_deref() {
            Some(&[a, b]) => [a, b],
            _ => {
                bad = Some(format!("{key} is {x}, not two numbers"));
                default
            }
        }
    };
    let offset = pair("offset", [0.0, 0.0]);
    let scale = pair("scale", [1.0, 1.0]);
    let set = match v.get("texCoord") {
        None => set,
        Some(x) => match x.as_u64().and_then(|c| u32::try_from(c).ok()) {
            Some(c) => c,
            None => {
                bad = Some(format!("texCoord is {x}, not a set index"));
                set
            }
        },
    };
    (UvMap::khr(set, offset, rotation, scale), bad)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn khr_json_defaults_and_overrides_like_the_crate() {
        let v: gltf::json::Value = serde_json::json!({"offset": [0.5, 0.25], "rotation": 1.0, "scale": [2.0, 3.0], "texCoord": 1});
        let (m, bad) = khr_from_json(0, &v);
        assert_eq!(bad, None);
        assert_eq!(m, UvMap::khr(1, [0.5, 0.25], 1.0, [2.0, 3.0]));
        let (m, bad) = khr_from_json(1, &serde_json::json!({}));
        assert_eq!(
            (m, bad),
            (
                UvMap {
                    set: 1,
                    ..UvMap::default()
                },
                None
            )
        );
        let (m, bad) = khr_from_json(0, &serde_json::json!({"scale": [2.0], "rotation": 0.5}));
        assert_eq!(m, UvMap::khr(0, [0.0, 0.0], 0.5, [1.0, 1.0]));
        assert!(
            bad.is_some_and(|b| b.contains("scale")),
            "malformed scale named"
        );
    }
}
