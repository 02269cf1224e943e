//! The scene file as serde reads it: one `*Def` struct per table, unknown fields refused.
//! Nothing here checks a value (that is [`super::validation`]), except that a 3-vector must
//! have exactly three numbers.

use serde::de::Error as _;
use serde::{Deserialize, Deserializer};

/// A 3-vector field: exactly three values. serde's `[T; 3]` under toml takes the first three
/// of a longer array and drops the rest, so `position = [1, 2, 3, 4]` loaded as `[1, 2, 3]`;
/// a length other than three is refused instead (the message follows the quoted line that
/// names the field). For `Option<[T; 3]>` fields: `#[serde(default, deserialize_with = "three")]`.
pub(crate) fn three<'de, D, T>(d: D) -> Result<Option<[T; 3]>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    exactly_three(d).map(Some)
}

/// See [`three`]; for a plain `[T; 3]`.
fn exactly_three<'de, D, T>(d: D) -> Result<[T; 3], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    let v = Vec::<T>::deserialize(d)?;
    let n = v.len();
    <[T; 3]>::try_from(v).map_err(|_| {
        D::Error::custom(format!(
            "{n} values where this field takes exactly three ([x, y, z])\n  fix: give three numbers, e.g. [0.0, 0.5, 4.0]"
        ))
    })
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneDef {
    #[serde(default)]
    pub settings: SettingsDef,
    pub environment: Option<EnvironmentDef>,
    #[serde(default)]
    pub post: PostDef,
    #[serde(default)]
    pub actor: Vec<ActorDef>,
    /// `[[gltf]]`: a glTF file's default scene as actors (src/engine/gltf_scene.rs).
    #[serde(default)]
    pub gltf: Vec<crate::engine::gltf_scene::GltfDef>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentDef {
    pub path: String,
    pub intensity: Option<f32>,
    pub skybox: Option<bool>,
    pub energy_compensation: Option<bool>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PostDef {
    pub bloom: Option<bool>,
    pub bloom_strength: Option<f32>,
    pub white_balance_k: Option<f32>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SettingsDef {
    pub exposure: Option<f32>,
    #[serde(default, deserialize_with = "three")]
    pub background: Option<[f32; 3]>,
    #[serde(default, deserialize_with = "three")]
    pub ambient_sky: Option<[f32; 3]>,
    #[serde(default, deserialize_with = "three")]
    pub ambient_ground: Option<[f32; 3]>,
    pub energy_compensation: Option<bool>,
    pub metallic_blend: Option<String>,
    pub diffuse: Option<String>,
    /// Shadow maps' texels a side and the ground (src/render/passes/shadow/settings.rs).
    pub shadow_resolution: Option<i64>,
    pub ground: Option<String>,
    /// Screen-space AO and its reach (src/render/passes/shadow/settings.rs, passes/ssao.rs).
    pub ao: Option<String>,
    pub ao_distance: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActorDef {
    pub name: Option<String>,
    #[serde(default, deserialize_with = "three")]
    pub position: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "three")]
    pub rotation_deg: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "three")]
    pub look_at: Option<[f64; 3]>,
    pub scale: Option<ScaleDef>,
    pub camera: Option<CameraDef>,
    pub orbit: Option<OrbitDef>,
    pub light: Option<LightDef>,
    pub mesh: Option<MeshDef>,
    pub material: Option<MaterialDef>,
    /// `[[actor.compute]]`: user kernels on this actor's mesh, in order.
    #[serde(default)]
    pub compute: Vec<ComputeDef>,
    #[serde(default)]
    pub children: Vec<ActorDef>,
}

/// One `[[actor.compute]]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComputeDef {
    pub kernel: String,
    pub entry: Option<String>,
    #[serde(default)]
    pub params: toml::Table,
    #[serde(default)]
    pub normals: bool,
    pub field_range: Option<toml::Value>,
    pub max_ms: Option<f64>,
    /// `--kernel-timeout` for this kernel; a command line's wins.
    pub timeout_s: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum ScaleDef {
    Uniform(f64),
    Axes(#[serde(deserialize_with = "exactly_three")] [f64; 3]),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDef {
    #[serde(default = "perspective")]
    pub projection: String,
    pub fov_deg: Option<f64>,
    pub height: Option<f64>,
    pub near: Option<f64>,
    pub far: Option<f64>,
    pub exposure: Option<f32>,
}

fn perspective() -> String {
    "perspective".into()
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrbitDef {
    #[serde(default, deserialize_with = "three")]
    pub target: Option<[f64; 3]>,
    pub yaw_speed_deg: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightDef {
    pub kind: String,
    #[serde(default, deserialize_with = "three")]
    pub color: Option<[f32; 3]>,
    pub intensity: Option<f32>,
    /// Spot lights: the cone's half-angles in degrees (default 0 and 45, as glTF's).
    pub inner_deg: Option<f32>,
    pub outer_deg: Option<f32>,
    /// Casts shadows (default false).
    pub shadows: Option<bool>,
    /// Point and spot lights: where the light ends (KHR_lights_punctual's `range`, in the
    /// actor's frame); without it the inverse square law alone.
    pub range: Option<f32>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshDef {
    pub path: String,
    /// Centre the mesh on its actor and scale it to this bounding-box diagonal.
    pub fit: Option<f64>,
    /// A glTF file's mesh by name or index, drawn with the file's own materials.
    pub mesh: Option<crate::engine::gltf_scene::MeshSelector>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialDef {
    #[serde(default, deserialize_with = "three")]
    pub albedo: Option<[f32; 3]>,
    pub metallic: Option<f32>,
    pub roughness: Option<f32>,
    pub ao: Option<f32>,
    pub albedo_map: Option<String>,
    pub metallic_map: Option<String>,
    pub roughness_map: Option<String>,
    pub ao_map: Option<String>,
    pub normal_map: Option<String>,
}
