//! Every value of a parsed scene checked before anything is loaded ([`setup`]): ranges,
//! finiteness, the actor tree's world transforms, user-kernel tables (in
//! `compute_spec.rs`) and material constants.
//! No GL here, so `compute SCENE` and tests can run it without a context.

use anyhow::{anyhow, bail};
use glam::{DMat4, DQuat, DVec3, EulerRot, Vec3};

use super::compute_spec::compute_spec;
use super::schema::{ActorDef, CameraDef, MaterialDef, ScaleDef, SceneDef};
use crate::compute::user::{FieldRange, UserKernelSpec};
use crate::engine::actor::Transform;
use crate::engine::components::{Camera, Light, OrbitController};
use crate::params::num;
use crate::render::material::MaterialConstants;
use crate::render::{
    DiffuseModel, EnvironmentSettings, MetallicBlend, PostSettings, Projection, RenderSettings,
};

/// The largest distance (world units) a scene may name: positions, targets, camera planes,
/// heights and fit sizes. Beyond it float32 view-space coordinates lose the scene.
pub const MAX_DISTANCE: f64 = 1e9;
/// The largest light quantity (intensity, colour component, exposure, ambient): radiance ×
/// exposure must stay far from float32's 3.4e38 in the shader.
pub const MAX_RADIANCE: f64 = 1e6;
/// The smallest distance: near planes, heights and fit sizes below it reach float32's
/// denormals in the projection and model matrices.
pub const MIN_DISTANCE: f64 = 1e-9;
/// The largest entry an actor's world matrix (its parents' transforms times its own) may
/// have: float32 holds it with room for the view and projection products.
pub const MAX_WORLD: f64 = 1e12;
/// The largest far/near ratio of a perspective camera: a 24-bit depth buffer resolves depth
/// ~ near·2²⁴, so beyond 10⁶ distant surfaces z-fight.
pub const MAX_DEPTH_RATIO: f64 = 1e6;

/// Everything a scene file sets that needs no GL, validated: what [`build`] uses, and what
/// a test can check for finiteness without rendering.
#[derive(Debug)]
pub struct SceneSetup {
    pub settings: RenderSettings,
    pub post: PostSettings,
    pub environment: Option<EnvironmentSettings>,
    pub actors: Vec<ActorSetup>,
    /// Legal but suspicious (a second camera, rotation_deg next to look_at, …).
    pub warnings: Vec<String>,
}

/// One actor of a [`SceneSetup`].
#[derive(Debug)]
pub struct ActorSetup {
    pub name: String,
    pub transform: Transform,
    pub camera: Option<Camera>,
    pub orbit: Option<OrbitController>,
    pub light: Option<Light>,
    /// `mesh.fit`, when the actor has a mesh.
    pub fit: Option<Option<f64>>,
    pub material: Option<MaterialConstants>,
    /// User kernels (paths as written; the loader resolves them against the scene).
    pub compute: Vec<UserKernelSpec>,
    /// The colour map's range for this actor's field.
    pub field_range: FieldRange,
    pub children: Vec<ActorSetup>,
}

/// A rejected value: where, which field, the value, the allowed range, and the fix.
pub(super) fn bad(at: &str, field: &str, value: &str, allowed: &str, fix: &str) -> anyhow::Error {
    anyhow!("{at} {field} = {value}: allowed {allowed}\n  fix: {fix}")
}

/// `v` if finite and within `[lo, hi]` (`lo` excluded when `lo_open`), else an error naming it.
pub(super) fn in_range(
    at: &str,
    field: &str,
    v: f64,
    (lo, lo_open): (f64, bool),
    hi: f64,
    fix: &str,
) -> anyhow::Result<f64> {
    let ok = v.is_finite() && (if lo_open { v > lo } else { v >= lo }) && v <= hi;
    if ok {
        return Ok(v);
    }
    let op = if lo_open { "<" } else { "≤" };
    Err(bad(
        at,
        field,
        &num(v),
        &format!(
            "a finite number with {} {op} {field} ≤ {}",
            num(lo),
            num(hi)
        ),
        fix,
    ))
}

/// Each component of a 3-vector within `[lo, hi]` (finite).
fn vec3_in(
    at: &str,
    field: &str,
    v: [f64; 3],
    lo: f64,
    hi: f64,
    fix: &str,
) -> anyhow::Result<[f64; 3]> {
    if v.iter().all(|x| x.is_finite() && (lo..=hi).contains(x)) {
        return Ok(v);
    }
    Err(bad(
        at,
        field,
        &format!("[{}, {}, {}]", num(v[0]), num(v[1]), num(v[2])),
        &format!("three finite numbers from {} to {} each", num(lo), num(hi)),
        fix,
    ))
}

/// A float32 from the file as the float64 it was written as (0.1, not 0.10000000149011612),
/// so messages quote the user's number.
fn f32_num(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

fn f32x3(v: [f32; 3]) -> [f64; 3] {
    v.map(f32_num)
}

fn colour(at: &str, field: &str, v: [f32; 3], hi: f64) -> anyhow::Result<Vec3> {
    let fix = if hi <= 1.0 {
        "give linear values from 0 to 1 (divide 8-bit values by 255), e.g. [0.8, 0.5, 0.3]"
    } else {
        "give linear RGB ≥ 0, e.g. [1.0, 0.95, 0.9]"
    };
    vec3_in(at, field, f32x3(v), 0.0, hi, fix)?;
    Ok(Vec3::from(v))
}

fn position(at: &str, field: &str, v: [f64; 3]) -> anyhow::Result<DVec3> {
    let m = MAX_DISTANCE;
    vec3_in(
        at,
        field,
        v,
        -m,
        m,
        "give world coordinates within ±1e9, e.g. [0.0, 0.5, 4.0]",
    )
    .map(DVec3::from)
}

/// Validates every value of `def` and derives the GL-free part of the scene; errors name the
/// table or actor, the field, the value and the allowed range.
pub fn setup(def: &SceneDef) -> anyhow::Result<SceneSetup> {
    let d = RenderSettings::default();
    let s = &def.settings;
    let radiance = |field: &str, v: Option<[f32; 3]>, default: Vec3| match v {
        Some(v) => colour("[settings]", field, v, MAX_RADIANCE),
        None => Ok(default),
    };
    let settings = RenderSettings {
        exposure: match s.exposure {
            Some(e) => in_range(
                "[settings]",
                "exposure",
                f32_num(e),
                (0.0, true),
                MAX_RADIANCE,
                "give a linear scale > 0, e.g. exposure = 1.0",
            )? as f32,
            None => d.exposure,
        },
        background: radiance("background", s.background, d.background)?,
        ambient_sky: radiance("ambient_sky", s.ambient_sky, d.ambient_sky)?,
        ambient_ground: radiance("ambient_ground", s.ambient_ground, d.ambient_ground)?,
        up: d.up,
        energy_compensation: match (
            s.energy_compensation,
            def.environment.as_ref().and_then(|e| e.energy_compensation),
        ) {
            (Some(a), Some(b)) if a != b => bail!(
                "[settings] energy_compensation = {a} and [environment] energy_compensation = {b} disagree\n  fix: give it once, in [settings] (it applies to the direct lights and the environment alike)"
            ),
            (a, b) => a.or(b).unwrap_or(d.energy_compensation),
        },
        metallic_blend: match s.metallic_blend.as_deref() {
            None => d.metallic_blend,
            Some("thesis") => MetallicBlend::Thesis,
            Some("gltf") => MetallicBlend::Gltf,
            Some(v) => {
                return Err(bad(
                    "[settings]",
                    "metallic_blend",
                    &format!("{v:?}"),
                    "\"thesis\" or \"gltf\"",
                    "use metallic_blend = \"thesis\" (the default) or \"gltf\"",
                ))
            }
        },
        diffuse: match s.diffuse.as_deref() {
            None => d.diffuse,
            Some("lambert") => DiffuseModel::Lambert,
            Some("burley") => DiffuseModel::Burley,
            Some(v) => {
                return Err(bad(
                    "[settings]",
                    "diffuse",
                    &format!("{v:?}"),
                    "\"lambert\" or \"burley\"",
                    "use diffuse = \"lambert\" (the default) or \"burley\"",
                ))
            }
        },
        shadow: crate::render::passes::shadow::settings::parse(
            s.shadow_resolution,
            s.ground.as_deref(),
            crate::render::passes::shadow::settings::AoInput {
                mode: s.ao.as_deref(),
                distance: s.ao_distance,
            },
        )?,
    };
    let environment = match &def.environment {
        None => None,
        Some(e) => {
            let d = EnvironmentSettings::default();
            let intensity = match e.intensity {
                Some(i) => in_range(
                    "[environment]",
                    "intensity",
                    f32_num(i),
                    (0.0, false),
                    MAX_RADIANCE,
                    "use a finite number ≥ 0 (1.0 = the map as stored)",
                )? as f32,
                None => d.intensity,
            };
            Some(EnvironmentSettings {
                intensity,
                skybox: e.skybox.unwrap_or(d.skybox),
                energy_compensation: settings.energy_compensation,
            })
        }
    };
    let p = &def.post;
    let dp = PostSettings::default();
    let post = PostSettings {
        bloom: p.bloom.unwrap_or(dp.bloom),
        bloom_strength: match p.bloom_strength {
            Some(b) => in_range(
                "[post]",
                "bloom_strength",
                f32_num(b),
                (0.0, false),
                1.0,
                "use a share between 0 and 1, e.g. bloom_strength = 0.04",
            )? as f32,
            None => dp.bloom_strength,
        },
        white_balance_k: match p.white_balance_k {
            Some(t) => Some(in_range(
                "[post]",
                "white_balance_k",
                f32_num(t),
                (1000.0, false),
                40_000.0,
                "use a colour temperature in kelvin, e.g. white_balance_k = 6504.0 (D65)",
            )? as f32),
            None => None,
        },
    };
    let mut walk = Walk::default();
    let mut actors = Vec::with_capacity(def.actor.len());
    for (i, a) in def.actor.iter().enumerate() {
        actors.push(walk.actor(a, &format!("actor[{i}]"), DMat4::IDENTITY)?);
    }
    Ok(SceneSetup {
        settings,
        post,
        environment,
        actors,
        warnings: walk.warnings,
    })
}

/// The actor tree walk of [`setup`]: remembers the first camera (the one that renders).
#[derive(Default)]
struct Walk {
    first_camera: Option<String>,
    warnings: Vec<String>,
}

impl Walk {
    fn actor(&mut self, a: &ActorDef, index: &str, parent: DMat4) -> anyhow::Result<ActorSetup> {
        // Control characters (a terminal escape, a newline) are shown escaped, never obeyed.
        let shown = a.name.as_deref().map(crate::params::printable);
        let name = shown.clone().unwrap_or_else(|| index.to_string());
        let at = match &shown {
            Some(n) => format!("{index} \"{n}\":"),
            None => format!("{index}:"),
        };
        let at = at.as_str();
        let position = position(at, "position", a.position.unwrap_or([0.0; 3]))?;
        let mut t = Transform {
            translation: position,
            ..Default::default()
        };
        if let Some(r) = a.rotation_deg {
            let [x, y, z] = vec3_in(
                at,
                "rotation_deg",
                r,
                -1e6,
                1e6,
                "give angles in degrees, e.g. [-35.0, 40.0, 0.0]",
            )?;
            t.rotation = DQuat::from_euler(
                EulerRot::ZYX,
                z.to_radians(),
                y.to_radians(),
                x.to_radians(),
            );
        }
        if let Some(target) = a.look_at {
            let target = self::position(at, "look_at", target)?;
            if (target - position).length() < 1e-9 * (1.0 + position.length()) {
                return Err(bad(
                    at,
                    "look_at",
                    &format!("[{}, {}, {}]", num(target.x), num(target.y), num(target.z)),
                    "a point other than position",
                    "move look_at or position apart, or give rotation_deg instead",
                ));
            }
            if a.rotation_deg.is_some() {
                self.warnings.push(format!(
                    "{at} rotation_deg is ignored: look_at sets the rotation"
                ));
            }
            let up = if (target - position).normalize().cross(DVec3::Y).length() < 1e-6 {
                DVec3::Z
            } else {
                DVec3::Y
            };
            t = Transform::looking_at(position, target, up);
        }
        let scale_fix = "give a scale with 1e-9 ≤ |scale| ≤ 1e9 (negative mirrors), e.g. 1.0";
        let scale_ok = |s: f64| s.is_finite() && (1e-9..=1e9).contains(&s.abs());
        t.scale = match a.scale {
            None => DVec3::ONE,
            Some(ScaleDef::Uniform(s)) if scale_ok(s) => DVec3::splat(s),
            Some(ScaleDef::Axes(s)) if s.iter().all(|&x| scale_ok(x)) => DVec3::from(s),
            Some(ScaleDef::Uniform(s)) => {
                return Err(bad(at, "scale", &num(s), "1e-9 ≤ |scale| ≤ 1e9", scale_fix))
            }
            Some(ScaleDef::Axes(s)) => {
                return Err(bad(
                    at,
                    "scale",
                    &format!("[{}, {}, {}]", num(s[0]), num(s[1]), num(s[2])),
                    "1e-9 ≤ |scale| ≤ 1e9 on each axis",
                    scale_fix,
                ))
            }
        };
        let world = parent * t.matrix();
        let largest = world
            .to_cols_array()
            .iter()
            .fold(0.0f64, |m, x| m.max(x.abs()));
        if largest > MAX_WORLD || !largest.is_finite() {
            return Err(bad(
                at,
                "world transform",
                &format!("an entry of {}", num(largest)),
                &format!(
                    "entries up to {} (its parents' scale and position times its own)",
                    num(MAX_WORLD)
                ),
                "smaller scales or positions along this actor's chain of parents",
            ));
        }
        let camera = match &a.camera {
            Some(c) => {
                match &self.first_camera {
                    None => self.first_camera = Some(name.clone()),
                    Some(first) => self.warnings.push(format!(
                        "{at} a second camera: only the first one (\"{first}\") renders"
                    )),
                }
                Some(camera(c, at)?)
            }
            None => None,
        };
        let orbit = match &a.orbit {
            Some(o) => {
                let target = self::position(at, "orbit.target", o.target.unwrap_or([0.0; 3]))?;
                let yaw_speed = in_range(
                    at,
                    "orbit.yaw_speed_deg",
                    o.yaw_speed_deg.unwrap_or(0.0),
                    (-1e6, false),
                    1e6,
                    "give degrees per second, e.g. 10.0",
                )?;
                let d = position - target;
                let distance = d.length().max(1e-6);
                Some(OrbitController {
                    target,
                    distance,
                    yaw: d.x.atan2(d.z),
                    pitch: (d.y / distance).clamp(-1.0, 1.0).asin(),
                    yaw_speed: yaw_speed.to_radians(),
                })
            }
            None => None,
        };
        let light = match &a.light {
            Some(l) => {
                let color = colour(at, "light.color", l.color.unwrap_or([1.0; 3]), MAX_RADIANCE)?;
                let intensity = in_range(
                    at,
                    "light.intensity",
                    f32_num(l.intensity.unwrap_or(1.0)),
                    (0.0, false),
                    MAX_RADIANCE,
                    "give a finite intensity ≥ 0, e.g. intensity = 3.0",
                )? as f32;
                let range = match l.range {
                    None => None,
                    Some(_) if l.kind == "directional" => {
                        return Err(bad(
                            at,
                            "light.range",
                            &num(f32_num(l.range.unwrap_or(0.0))),
                            "only point and spot lights (a directional light has no distance)",
                            "drop range, or use kind = \"point\" or \"spot\"",
                        ))
                    }
                    Some(r) => Some(in_range(
                        at,
                        "light.range",
                        f32_num(r),
                        (0.0, true),
                        1e9,
                        "give a distance > 0, e.g. range = 5.0",
                    )? as f32),
                };
                let mut light = match l.kind.as_str() {
                    "directional" => Light::directional(color, intensity),
                    "point" => Light::point(color, intensity),
                    "spot" => {
                        let deg = |field: &str, v: Option<f32>, d: f64| {
                            in_range(
                                at,
                                field,
                                v.map_or(d, f32_num),
                                (0.0, false),
                                90.0,
                                "give degrees, 0 ≤ inner_deg < outer_deg ≤ 90",
                            )
                        };
                        let inner = deg("light.inner_deg", l.inner_deg, 0.0)?;
                        let outer = deg("light.outer_deg", l.outer_deg, 45.0)?;
                        if inner >= outer {
                            return Err(bad(
                                at,
                                "light.inner_deg",
                                &num(inner),
                                "less than outer_deg",
                                "e.g. inner_deg = 20.0, outer_deg = 30.0",
                            ));
                        }
                        Light::spot(
                            color,
                            intensity,
                            inner.to_radians() as f32,
                            outer.to_radians() as f32,
                        )
                    }
                    k => {
                        return Err(bad(
                            at,
                            "light.kind",
                            &format!("\"{k}\""),
                            "\"directional\", \"point\" or \"spot\"",
                            "kind = \"directional\"",
                        ))
                    }
                };
                light.range = range;
                Some(light)
            }
            None => None,
        };
        let light = light_shadows(at, light, a.light.as_ref().and_then(|l| l.shadows))?;
        let fit = match &a.mesh {
            Some(m) => Some(match m.fit {
                Some(f) => Some(in_range(
                    at,
                    "mesh.fit",
                    f,
                    (MIN_DISTANCE, false),
                    MAX_DISTANCE,
                    "give the bounding-box diagonal in world units, e.g. fit = 2.0",
                )?),
                None => None,
            }),
            None => None,
        };
        let material = match (&a.material, &a.mesh) {
            (Some(_), None) => {
                return Err(anyhow!(
                    "{at} a material without a mesh\n  fix: add mesh = {{ path = … }} or drop the material"
                ))
            }
            (m, Some(_)) => Some(material_constants(m.as_ref(), at)?),
            (None, None) => None,
        };
        if !a.compute.is_empty() && a.mesh.is_none() {
            return Err(anyhow!(
                "{at} [[actor.compute]] without a mesh: a kernel runs on its actor's mesh\n  fix: add mesh = {{ path = … }} to this actor, or move the table under a mesh actor"
            ));
        }
        let mut compute = Vec::with_capacity(a.compute.len());
        let mut field_range = FieldRange::Auto;
        for (k, c) in a.compute.iter().enumerate() {
            let (spec, range) = compute_spec(c, &format!("{at} compute[{k}]"))?;
            compute.push(spec);
            if let Some(r) = range {
                field_range = r;
            }
        }
        let mut children = Vec::with_capacity(a.children.len());
        for (i, c) in a.children.iter().enumerate() {
            children.push(self.actor(c, &format!("{index}.children[{i}]"), world)?);
        }
        Ok(ActorSetup {
            name,
            transform: t,
            camera,
            orbit,
            light,
            fit,
            material,
            compute,
            field_range,
            children,
        })
    }
}

fn material_constants(m: Option<&MaterialDef>, at: &str) -> anyhow::Result<MaterialConstants> {
    let d = MaterialConstants::default();
    let Some(m) = m else {
        return Ok(d);
    };
    let unit = |field: &str, v: Option<f32>, default: f32| -> anyhow::Result<f32> {
        match v {
            Some(v) => Ok(in_range(
                at,
                field,
                f32_num(v),
                (0.0, false),
                1.0,
                "give a value from 0 to 1",
            )? as f32),
            None => Ok(default),
        }
    };
    Ok(MaterialConstants {
        albedo: match m.albedo {
            Some(a) => colour(at, "material.albedo", a, 1.0)?,
            None => d.albedo,
        },
        metallic: unit("material.metallic", m.metallic, d.metallic)?,
        roughness: unit("material.roughness", m.roughness, d.roughness)?,
        ao: unit("material.ao", m.ao, d.ao)?,
    })
}

/// The camera of `c`; `at` names the actor in messages.
fn camera(c: &CameraDef, at: &str) -> anyhow::Result<Camera> {
    let near = in_range(
        at,
        "camera.near",
        c.near.unwrap_or(0.05),
        (MIN_DISTANCE, false),
        MAX_DISTANCE,
        "give 0 < near < far, e.g. near = 0.1",
    )?;
    let far = in_range(
        at,
        "camera.far",
        c.far.unwrap_or(100.0),
        (near, true),
        MAX_DISTANCE,
        "give a far plane beyond near, e.g. far = 100.0",
    )?;
    let projection = match c.projection.as_str() {
        "perspective" => {
            if far / near > MAX_DEPTH_RATIO {
                return Err(bad(
                    at,
                    "camera.far / camera.near",
                    &format!("{} / {} = {}", num(far), num(near), num(far / near)),
                    &format!(
                        "at most {} (a 24-bit depth buffer cannot separate surfaces beyond it)",
                        num(MAX_DEPTH_RATIO)
                    ),
                    "raise near or lower far, e.g. near = 0.1, far = 100.0",
                ));
            }
            let fov = in_range(
                at,
                "camera.fov_deg",
                c.fov_deg.unwrap_or(45.0),
                (1e-3, false),
                179.999,
                "give the vertical field of view in degrees, e.g. fov_deg = 35.0",
            )?;
            Projection::Perspective {
                fov_y: fov.to_radians(),
                near,
                far,
            }
        }
        "orthographic" => Projection::Orthographic {
            height: in_range(
                at,
                "camera.height",
                c.height.unwrap_or(2.0),
                (MIN_DISTANCE, false),
                MAX_DISTANCE,
                "give the view's height in world units, e.g. height = 2.0",
            )?,
            near,
            far,
        },
        p => {
            return Err(bad(
                at,
                "camera.projection",
                &format!("\"{p}\""),
                "\"perspective\" or \"orthographic\"",
                "projection = \"perspective\"",
            ))
        }
    };
    let exposure = match c.exposure {
        Some(e) => in_range(
            at,
            "camera.exposure",
            f32_num(e),
            (0.0, true),
            MAX_RADIANCE,
            "give a linear scale > 0, e.g. exposure = 1.0",
        )? as f32,
        None => 1.0,
    };
    Ok(Camera {
        projection,
        exposure,
    })
}

/// `light` with its `shadows` key (default off: a scene that names none renders as before
/// shadows existed); point lights cannot cast yet.
fn light_shadows(
    at: &str,
    light: Option<Light>,
    shadows: Option<bool>,
) -> anyhow::Result<Option<Light>> {
    let Some(mut light) = light else {
        return Ok(None);
    };
    let shadows = shadows.unwrap_or(false);
    if shadows && light.kind == crate::render::passes::pbr::LightKind::Point {
        anyhow::bail!(
            "{at} light.shadows = true: a point light casts no shadow here (cube maps are not \
             done)\n  fix: use kind = \"spot\" pointed at the scene, or shadows = false"
        );
    }
    light.shadows = shadows;
    Ok(Some(light))
}
