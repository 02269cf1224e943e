//! Constants the shaders share with Rust, written once here: [`crate::render::core::glsl::preprocess`]
//! puts [`DEFINES`] after each stage's `#version` line as `#define NAME value`, so no GLSL file
//! mirrors them by hand. The modules that bind these units or lights use the same names.

/// Lights the PBR pass uploads at most (`u_lights[MAX_LIGHTS]`).
pub const MAX_LIGHTS: usize = 8;
/// `LightKind::Directional` in GLSL.
pub const LIGHT_DIRECTIONAL: u32 = 0;
/// `LightKind::Point` in GLSL.
pub const LIGHT_POINT: u32 = 1;
/// `LightKind::Spot` in GLSL.
pub const LIGHT_SPOT: u32 = 2;

/// glTF `alphaMode`s (`AlphaMode` in src/render/material/surface.rs).
pub const ALPHA_OPAQUE: u32 = 0;
pub const ALPHA_MASK: u32 = 1;
pub const ALPHA_BLEND: u32 = 2;
/// A glTF material's maps, each with its UV set and transform (`u_material.uv_set[slot]`).
pub const UV_BASE: u32 = 0;
pub const UV_METAL_ROUGH: u32 = 1;
pub const UV_NORMAL: u32 = 2;
pub const UV_OCCLUSION: u32 = 3;
pub const UV_EMISSIVE: u32 = 4;
pub const UV_SLOTS: u32 = 5;

/// Texture units of the material maps (thesis §4.3: albedo, metal, roughness, AO, normal).
pub const UNIT_ALBEDO: u32 = 0;
pub const UNIT_METALLIC: u32 = 1;
pub const UNIT_ROUGHNESS: u32 = 2;
pub const UNIT_AO: u32 = 3;
pub const UNIT_NORMAL: u32 = 4;
/// Texture units of the image-based lighting: the GGX-prefiltered cube and the DFG table.
pub const UNIT_PREFILTERED: u32 = 5;
pub const UNIT_DFG: u32 = 6;
/// glTF's emissive map.
pub const UNIT_EMISSIVE: u32 = 7;
/// The shadow maps' depth array (src/render/passes/shadow/mod.rs), one layer per casting light.
pub const UNIT_SHADOW: u32 = 8;
/// Screen-space AO of the frame (src/render/passes/ssao.rs), read by the main pass at its pixel.
pub const UNIT_SSAO: u32 = 9;
/// Lights that may cast shadows in one frame (layers of the array).
pub const MAX_SHADOWS: usize = 4;

/// The table [`crate::render::core::glsl::preprocess`] writes into every stage.
pub const DEFINES: &[(&str, u32)] = &[
    ("MAX_LIGHTS", MAX_LIGHTS as u32),
    ("LIGHT_DIRECTIONAL", LIGHT_DIRECTIONAL),
    ("LIGHT_POINT", LIGHT_POINT),
    ("LIGHT_SPOT", LIGHT_SPOT),
    ("ALPHA_OPAQUE", ALPHA_OPAQUE),
    ("ALPHA_MASK", ALPHA_MASK),
    ("ALPHA_BLEND", ALPHA_BLEND),
    ("UV_BASE", UV_BASE),
    ("UV_METAL_ROUGH", UV_METAL_ROUGH),
    ("UV_NORMAL", UV_NORMAL),
    ("UV_OCCLUSION", UV_OCCLUSION),
    ("UV_EMISSIVE", UV_EMISSIVE),
    ("UV_SLOTS", UV_SLOTS),
    ("UNIT_ALBEDO", UNIT_ALBEDO),
    ("UNIT_METALLIC", UNIT_METALLIC),
    ("UNIT_ROUGHNESS", UNIT_ROUGHNESS),
    ("UNIT_AO", UNIT_AO),
    ("UNIT_NORMAL", UNIT_NORMAL),
    ("UNIT_PREFILTERED", UNIT_PREFILTERED),
    ("UNIT_DFG", UNIT_DFG),
    ("UNIT_EMISSIVE", UNIT_EMISSIVE),
    ("UNIT_SHADOW", UNIT_SHADOW),
    ("UNIT_SSAO", UNIT_SSAO),
    ("MAX_SHADOWS", MAX_SHADOWS as u32),
];
