//! The glTF metal/roughness material mapped onto what the renderer reads today
//! ([`MtlMaterial`]): base colour factor and texture, metallic and roughness factors, the
//! normal map. Only image files beside the glTF are used (their URIs checked as buffers are);
//! embedded images and the packed metallic-roughness texture are left to the material work of
//! issue 21 item 3, and said so at info level.

use super::super::{MeshError, MtlMaterial};
use super::container::{resolve_uri, GltfFile};
use super::geometry::Geometry;

/// The material of the first triangle primitive of the first instance, if it names one.
pub fn first_material(file: &GltfFile<'_>, g: &Geometry) -> Result<Option<MtlMaterial>, MeshError> {
    let doc = &file.document;
    let Some(inst) = g.instances.first() else {
        return Ok(None);
    };
    let Some(mesh) = doc.meshes().nth(inst.mesh) else {
        return Ok(None);
    };
    let Some(m) = mesh
        .primitives()
        .map(|p| p.material())
        .find(|m| m.index().is_some())
    else {
        return Ok(None);
    };
    let Some(index) = m.index() else {
        return Ok(None);
    };
    let pbr = m.pbr_metallic_roughness();
    let [r, g_, b, _] = pbr.base_color_factor();
    let image_file = |tex: gltf::Texture<'_>,
                      what: &str|
     -> Result<Option<std::path::PathBuf>, MeshError> {
        let img = tex.source();
        match img.source() {
            gltf::image::Source::Uri { uri, .. } if !uri.starts_with("data:") => {
                let at = format!("/images/{}", img.index());
                resolve_uri(uri, &at, &file.path).map(Some)
            }
            _ => {
                log::info!(
                    "{}: /materials/{index} {what}: embedded images are not read yet; using the factor",
                    file.path.display()
                );
                Ok(None)
            }
        }
    };
    let diffuse_texture = match pbr.base_color_texture() {
        Some(info) => image_file(info.texture(), "baseColorTexture")?,
        None => None,
    };
    let normal_texture = match m.normal_texture() {
        Some(n) => image_file(n.texture(), "normalTexture")?,
        None => None,
    };
    if pbr.metallic_roughness_texture().is_some() {
        log::info!(
            "{}: /materials/{index} metallicRoughnessTexture is not read yet; using the factors",
            file.path.display()
        );
    }
    Ok(Some(MtlMaterial {
        name: m
            .name()
            .map(str::to_string)
            .unwrap_or_else(|| format!("material {index}")),
        diffuse: Some([r, g_, b]),
        diffuse_texture,
        normal_texture,
        roughness: Some(pbr.roughness_factor()),
        roughness_texture: None,
        metallic: Some(pbr.metallic_factor()),
        metallic_texture: None,
    }))
}
