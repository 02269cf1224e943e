//! The `[settings]` shading options under a directional light (issue 15 item 7), on llvmpipe:
//! `energy_compensation` (Filament's multiple-scattering term on the direct lights' specular,
//! from the DFG table), `metallic_blend = "gltf"` (glTF 2.0's dielectric/metal mix) and
//! `diffuse = "burley"` (Disney 2012):
//! - a lit sphere, pixel by pixel, against the Rust mirror (src/render/brdf.rs) of each option;
//! - the compensated direct lobe of an F0 = 1 metal reflects all the light (a float64
//!   quadrature over the light's direction: the table is the right normaliser for this lobe);
//! - the DFG table is allocated only when compensation is on; bad values name the key and fix.
//!
//! Run with `--nocapture` to see the numbers.

mod common;

use std::path::Path;

use glam::{DMat4, DVec3, Vec3};
use pbrcl::engine::scene_file;
use pbrcl::mesh::generate;
use pbrcl::platform::GlContext;
use pbrcl::render::brdf::{
    brdf_cos, brdf_cos_options, dfg_quadrature, energy_compensation, f0_from, Cosines,
};
use pbrcl::render::material::MaterialConstants;
use pbrcl::render::passes::ibl;
use pbrcl::render::passes::pbr::{DrawItem, LightData, LightKind, PointOfView, RenderSettings};
use pbrcl::render::{
    ColorFormat, DiffuseModel, FrameOptions, Framebuffer, GpuMesh, Material, MetallicBlend,
    PbrPass, PostSettings, Projection, RenderTarget,
};

use common::gl_context as context;

const PX: u32 = 64;
const HEIGHT: f64 = 2.5;

/// Towards the light: up, right and towards the viewer, so the sphere shows its lit side, a
/// terminator and a highlight.
fn light_dir() -> [f64; 3] {
    let l = DVec3::new(0.35, 0.45, 0.82).normalize();
    [l.x, l.y, l.z]
}

/// A unit icosphere of one material, orthographic, one directional light of irradiance 1, no
/// ambient, linear output: (n, rgb) for the pixels well inside the silhouette.
fn lit_sphere(
    gl: &glow::Context,
    pass: &PbrPass,
    c: MaterialConstants,
    settings: RenderSettings,
) -> Vec<([f64; 3], [f32; 3])> {
    let mesh = GpuMesh::upload(gl, &generate::icosphere(5, 1.0)).unwrap();
    let material = Material::constant(c);
    let fb = Framebuffer::new(gl, PX, PX, 1, ColorFormat::Rgba32f, 1).unwrap();
    let pov = PointOfView {
        view: DMat4::look_at_rh(DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO, DVec3::Y),
        projection: Projection::Orthographic {
            height: HEIGHT,
            near: 1.0,
            far: 10.0,
        },
    };
    let settings = RenderSettings {
        background: Vec3::ZERO,
        ambient_sky: Vec3::ZERO,
        ambient_ground: Vec3::ZERO,
        ..settings
    };
    let l = light_dir();
    let lights = [LightData {
        kind: LightKind::Directional,
        vector: DVec3::from_array(l),
        radiance: Vec3::ONE,
        range: 0.0,
        shadows: false,
    }];
    let items = [DrawItem {
        mesh: &mesh,
        material: &material,
        model: DMat4::from_translation(mesh.centre),
    }];
    let frame = FrameOptions {
        environment: None,
        post: PostSettings::default(),
        output_linear: true,
        ground: None,
    };
    pass.render_with(
        gl,
        &RenderTarget::Offscreen(&fb),
        &pov,
        &settings,
        &lights,
        &items,
        &frame,
    )
    .unwrap();
    let px = fb.read_rgba32f(gl, 0);
    fb.destroy(gl);
    mesh.destroy(gl);
    let n = PX as f64;
    let mut out = Vec::new();
    for y in 0..PX {
        for x in 0..PX {
            // Bottom row first (GL order): y grows upwards, as world y does.
            let wx = ((x as f64 + 0.5) / n * 2.0 - 1.0) * HEIGHT / 2.0;
            let wy = ((y as f64 + 0.5) / n * 2.0 - 1.0) * HEIGHT / 2.0;
            let r2 = wx * wx + wy * wy;
            if r2 < 0.9 * 0.9 {
                let p = px[(y * PX + x) as usize];
                out.push(([wx, wy, (1.0 - r2).sqrt()], [p[0], p[1], p[2]]));
            }
        }
    }
    out
}

/// What the mirror expects at normal `n` (v = +z, the light of [`lit_sphere`]), per channel.
fn expected(n: [f64; 3], c: &MaterialConstants, s: &RenderSettings) -> [f64; 3] {
    let cos = Cosines::from_vectors(n, [0.0, 0.0, 1.0], light_dir());
    let r = (c.roughness as f64).clamp(0.045, 1.0);
    let e1 = dfg_quadrature(cos.nov.max(1e-4), r, 128, 64).1;
    let options = s.energy_compensation
        || s.metallic_blend == MetallicBlend::Gltf
        || s.diffuse == DiffuseModel::Burley;
    let mut out = [0.0; 3];
    for (k, o) in out.iter_mut().enumerate() {
        let albedo = c.albedo[k] as f64;
        let m = c.metallic as f64;
        *o = if options {
            let scale = match s.energy_compensation {
                true => energy_compensation(f0_from(albedo, m), e1),
                false => 1.0,
            };
            brdf_cos_options(
                cos,
                albedo,
                m,
                r,
                s.metallic_blend == MetallicBlend::Gltf,
                s.diffuse == DiffuseModel::Burley,
                scale,
            )
        } else {
            brdf_cos(cos.nov, cos.nol, cos.noh, cos.voh, albedo, m, r)
        };
    }
    out
}

/// Mean |Δ| and the mean of the expectation over the pixels (all channels), and the largest
/// |Δ| relative to max(expected, 0.05).
fn against(
    px: &[([f64; 3], [f32; 3])],
    c: &MaterialConstants,
    s: &RenderSettings,
) -> (f64, f64, f64) {
    let (mut sum, mut sum_e, mut worst, mut count) = (0.0, 0.0, 0f64, 0usize);
    for (n, rgb) in px {
        let e = expected(*n, c, s);
        for k in 0..3 {
            let d = (rgb[k] as f64 - e[k]).abs();
            sum += d;
            sum_e += e[k];
            worst = worst.max(d / e[k].max(0.05));
            count += 1;
        }
    }
    (sum / count as f64, sum_e / count as f64, worst)
}

fn mean_red(px: &[([f64; 3], [f32; 3])]) -> f64 {
    px.iter().map(|(_, c)| c[0] as f64).sum::<f64>() / px.len() as f64
}

#[test]
fn direct_light_options_match_the_rust_mirror() {
    let ctx = context();
    let gl = ctx.gl();
    let pass = PbrPass::new(gl).unwrap();
    let d = RenderSettings::default();
    let configs = [
        ("defaults", d),
        (
            "energy_compensation",
            RenderSettings {
                energy_compensation: true,
                ..d
            },
        ),
        (
            "metallic_blend = gltf",
            RenderSettings {
                metallic_blend: MetallicBlend::Gltf,
                ..d
            },
        ),
        (
            "diffuse = burley",
            RenderSettings {
                diffuse: DiffuseModel::Burley,
                ..d
            },
        ),
        (
            "all three",
            RenderSettings {
                energy_compensation: true,
                metallic_blend: MetallicBlend::Gltf,
                diffuse: DiffuseModel::Burley,
                ..d
            },
        ),
    ];
    // The material grid's orange, as a half-metal and a metal, glossy and rough.
    let materials = [
        (0.5f32, 0.5f32),
        (0.5, 1.0),
        (1.0, 0.5),
        (1.0, 1.0),
        (0.0, 1.0),
    ]
    .map(|(metallic, roughness)| MaterialConstants {
        albedo: Vec3::new(0.9, 0.45, 0.1),
        metallic,
        roughness,
        ao: 1.0,
    });
    let mut red = std::collections::HashMap::new();
    for (name, s) in &configs {
        for c in &materials {
            let px = lit_sphere(gl, &pass, *c, *s);
            let (mean_d, mean_e, worst) = against(&px, c, s);
            println!(
                "{name:<22} m {:.2} r {:.2}: mean |Δ| {mean_d:.5} (mean expected {mean_e:.4}), worst relative {worst:.4}",
                c.metallic, c.roughness
            );
            // Tessellation (level 5) and f16 DFG texels: measured ≤ 6e-4 mean, ≤ 1.3 % worst
            // (the compensated rough metal, where 1/dfg.y amplifies the table's rounding).
            assert!(
                mean_d < 2e-3 && worst < 0.04,
                "{name}, m {} r {}: mean |Δ| {mean_d}, worst relative {worst}",
                c.metallic,
                c.roughness
            );
            red.insert(
                (*name, c.metallic.to_bits(), c.roughness.to_bits()),
                mean_red(&px),
            );
        }
    }
    let at = |name: &str, m: f32, r: f32| red[&(name, m.to_bits(), r.to_bits())];
    // Each option moves the image the way its formula says (so the agreement above is not
    // agreement with a no-op): compensation brightens a rough metal by far more than noise,
    // glTF's blend gives the half-metal its untinted diffuse back, Burley's retro-reflection
    // brightens a rough dielectric seen head on.
    let comp = at("energy_compensation", 1.0, 1.0) / at("defaults", 1.0, 1.0);
    let gltf = at("metallic_blend = gltf", 0.5, 0.5) / at("defaults", 0.5, 0.5);
    let burley = at("diffuse = burley", 0.0, 1.0) / at("defaults", 0.0, 1.0);
    println!("red channel ratios: compensation {comp:.3}, gltf {gltf:.3}, burley {burley:.3}");
    assert!(comp > 1.5, "compensation on a rough metal: ×{comp}");
    assert!(gltf > 1.3, "glTF blend on a half-metal: ×{gltf}");
    assert!(burley > 1.02, "Burley on a rough dielectric: ×{burley}");
    pass.destroy(gl);
}

/// ∫ f_spec(l, v) (n·l) dω_l for an F0 = 1 metal, the direct lobe of glsl/brdf.glsl (mirror),
/// times the compensation or not: a midpoint rule in (cos θ_l, φ_l).
fn direct_albedo(nov: f64, roughness: f64, compensated: bool) -> f64 {
    use std::f64::consts::PI;
    let v = [(1.0 - nov * nov).sqrt(), 0.0, nov];
    let e1 = dfg_quadrature(nov, roughness, 512, 128).1;
    let (nt, np) = (800, 400);
    let mut sum = 0.0;
    for i in 0..nt {
        let ct = (i as f64 + 0.5) / nt as f64;
        let st = (1.0 - ct * ct).sqrt();
        for j in 0..np {
            let phi = PI * (j as f64 + 0.5) / np as f64; // symmetric about the n-v plane
            let l = [st * phi.cos(), st * phi.sin(), ct];
            let c = Cosines::from_vectors([0.0, 0.0, 1.0], v, l);
            let scale = if compensated {
                energy_compensation(1.0, e1)
            } else {
                1.0
            };
            sum += brdf_cos_options(c, 1.0, 1.0, roughness, false, false, scale);
        }
    }
    sum * 2.0 * PI / (nt * np) as f64
}

#[test]
fn compensated_direct_lobe_of_a_white_metal_reflects_all_the_light() {
    for r in [0.5, 0.75, 1.0] {
        for nov in [0.3, 0.6, 0.9] {
            let single = direct_albedo(nov, r, false);
            let comp = direct_albedo(nov, r, true);
            println!("r {r} n·v {nov}: single scatter {single:.4}, compensated {comp:.4}");
            assert!(
                (comp - 1.0).abs() < 0.01,
                "r {r} n·v {nov}: compensated albedo {comp}"
            );
            if r == 1.0 {
                assert!(single < 0.8, "single-scatter loss at r = 1: {single}");
            }
        }
    }
}

#[test]
fn the_dfg_table_is_allocated_only_when_compensation_is_on() {
    let ctx = context();
    let gl = ctx.gl();
    let pass = PbrPass::new(gl).unwrap();
    let grid = |settings: &str| {
        let toml = scene_file::MATERIAL_GRID_SCENE.replacen("[settings]", settings, 1);
        let def = scene_file::parse(&toml, "grid").unwrap();
        scene_file::build(gl, &def, Path::new(".")).unwrap()
    };
    let before = ibl::textures_created();
    let mut off = grid("[settings]\nmetallic_blend = \"gltf\"\ndiffuse = \"burley\"");
    off.render_to_image(gl, &pass, 64, 48, 1).unwrap();
    off.destroy(gl);
    assert_eq!(
        ibl::textures_created(),
        before,
        "no compensation, no DFG table"
    );
    let mut on = grid("[settings]\nenergy_compensation = true");
    assert!(on.settings.energy_compensation);
    on.render_to_image(gl, &pass, 64, 48, 1).unwrap();
    on.render_to_image(gl, &pass, 64, 48, 1).unwrap();
    on.destroy(gl);
    let created = ibl::textures_created() - before;
    println!("IBL textures created by two compensated frames without an environment: {created}");
    // The table itself, plus the one-off render target if this thread had no table yet.
    assert!((1..=2).contains(&created), "{created}");
    pass.destroy(gl);
}

#[test]
fn bad_shading_options_name_the_key_and_the_fix() {
    let cases = [
        ("[settings]\nmetallic_blend = \"disney\"\n", "metallic_blend = \"disney\""),
        ("[settings]\ndiffuse = \"oren-nayar\"\n", "diffuse = \"oren-nayar\""),
        (
            "[settings]\nenergy_compensation = true\n[environment]\npath = \"builtin:uniform\"\nenergy_compensation = false\n",
            "disagree",
        ),
        ("[settings]\nenergy_compensation = 1\n", "energy_compensation"),
    ];
    for (toml, needle) in cases {
        let err = scene_file::parse(toml, "bad.toml")
            .and_then(|def| scene_file::setup(&def).map(|_| ()))
            .expect_err(toml);
        let msg = format!("{err:#}");
        println!("{msg}");
        assert!(msg.contains(needle), "{toml:?}: {msg:?} lacks {needle:?}");
        assert!(
            msg.contains("fix") || msg.contains("expected"),
            "{toml:?}: {msg:?} gives no fix"
        );
    }
    // The [environment] spelling alone still works and now reaches the direct lights too.
    let def = scene_file::parse(
        "[environment]\npath = \"builtin:uniform\"\nenergy_compensation = true\n",
        "ok.toml",
    )
    .unwrap();
    let s = scene_file::setup(&def).unwrap();
    assert!(s.settings.energy_compensation);
    assert!(s.environment.unwrap().energy_compensation);
}
