//! Image-based lighting and post-processing (issue 6) on llvmpipe:
//! - the RG16F DFG table, read back from GL, against an independent float64 quadrature;
//! - the white furnace (`builtin:uniform`): a white rough dielectric and an F0 = 1 metal, with
//!   and without Filament's energy compensation, pixel by pixel against CPU numbers; AO scales
//!   the IBL term;
//! - a golden image of the dragon under the courtyard map (tests/golden/dragon_env.png);
//! - bloom and white balance: off by default leaves the frame byte-identical, on moves it the
//!   expected way;
//! - scenes without an environment (or `[post]`) allocate none of it.
//!
//! Run with `--nocapture` to see the numbers.

mod common;

use std::path::Path;

use glam::{DMat4, DVec3, Vec3};
use glow::HasContext;
use pbrcl::engine::{scene_file, Scene};
use pbrcl::mesh::generate;
use pbrcl::platform::GlContext;
use pbrcl::render::brdf::dfg_quadrature;
use pbrcl::render::material::MaterialConstants;
use pbrcl::render::passes::ibl::{self, DFG_SIZE};
use pbrcl::render::passes::pbr::{DrawItem, PointOfView, RenderSettings};
use pbrcl::render::{
    ColorFormat, Environment, EnvironmentSettings, EquirectImage, FrameOptions, Framebuffer,
    GpuMesh, Material, PbrPass, PostSettings, Projection, RenderTarget,
};

use common::gl_context as context;
use common::golden;

// ---------------------------------------------------------------------------------------------
// DFG table

/// Reads an environment's DFG texture back from GL: (n·v, roughness) texel pairs, row j =
/// roughness.
fn read_dfg(gl: &glow::Context, env: &Environment) -> Vec<[f32; 2]> {
    let n = (DFG_SIZE * DFG_SIZE) as usize;
    let mut px = vec![0f32; n * 2];
    // SAFETY: `px` holds n RG float texels = n·8 bytes, the DFG texture's whole level 0
    // (DFG_SIZE² texels; PACK_ALIGNMENT 4 divides the 8-byte rows), so the read stays in it.
    unsafe {
        gl.bind_texture(glow::TEXTURE_2D, Some(env.dfg));
        gl.pixel_store_i32(glow::PACK_ALIGNMENT, 4);
        let bytes: &mut [u8] = bytemuck::cast_slice_mut(&mut px);
        gl.get_tex_image(
            glow::TEXTURE_2D,
            0,
            glow::RG,
            glow::FLOAT,
            glow::PixelPackData::Slice(Some(bytes)),
        );
        gl.bind_texture(glow::TEXTURE_2D, None);
    }
    px.chunks_exact(2).map(|c| [c[0], c[1]]).collect()
}

/// Whether a float is exactly a normal IEEE half (10 mantissa bits; exponent in range) or a
/// value below the half's normal range (where the test does not look).
fn is_half(v: f32) -> bool {
    v.abs() < 6.2e-5 || (v.abs() <= 65504.0 && v.to_bits() & 0x1fff == 0)
}

/// Reference quadrature steps (w × azimuth arc) for every texel; the self-check compares it with
/// 4× the steps in both on every 16th texel, which must agree within 1e-4, far inside the 1e-3
/// tolerance.
const Q_U: usize = 256;
const Q_PHI: usize = 64;
const SELF_CHECK_STRIDE: usize = 16;

fn texel_coords(i: usize, j: usize) -> (f64, f64) {
    let n = DFG_SIZE as f64;
    ((i as f64 + 0.5) / n, (j as f64 + 0.5) / n)
}

#[test]
fn dfg_table_matches_a_cpu_quadrature_within_1e_3() {
    let ctx = context();
    let gl = ctx.gl();
    let env = Environment::new(
        gl,
        &EquirectImage::uniform([1.0; 3]),
        EnvironmentSettings::default(),
    )
    .unwrap();
    let table = read_dfg(gl, &env);
    env.destroy(gl);
    // Stored as 16-bit floats: every texel read back is exactly a half (an RG8 table would give
    // k/255, an RG32F one the shader's full float32 sums).
    let not_half = table.iter().flatten().filter(|v| !is_half(**v)).count();
    assert_eq!(not_half, 0, "DFG texels that are not 16-bit floats");
    assert!(table.iter().flatten().all(|v| v.is_finite() && *v >= 0.0));
    let size = DFG_SIZE as usize;
    let (mut worst, mut worst_at) = (0f64, (0.0, 0.0));
    let mut worst_8bit = 0f64;
    let mut worst_self = 0f64;
    for j in 0..size {
        for i in 0..size {
            let (nov, r) = texel_coords(i, j);
            let (x, y) = dfg_quadrature(nov, r, Q_U, Q_PHI);
            let g = table[j * size + i];
            for (gpu, cpu) in [(g[0] as f64, x), (g[1] as f64, y)] {
                let e = (gpu - cpu).abs();
                if e > worst {
                    worst = e;
                    worst_at = (nov, r);
                }
                // What an 8-bit table would store.
                worst_8bit = worst_8bit.max(((cpu * 255.0).round() / 255.0 - cpu).abs());
            }
            if i % SELF_CHECK_STRIDE == 0 && j % SELF_CHECK_STRIDE == 0 {
                let (x4, y4) = dfg_quadrature(nov, r, 4 * Q_U, 4 * Q_PHI);
                worst_self = worst_self.max((x4 - x).abs()).max((y4 - y).abs());
            }
        }
    }
    println!(
        "DFG RG16F vs float64 quadrature ({Q_U}×{Q_PHI}), all {} texels: max |Δ| {worst:.2e} at n·v = {:.3}, roughness = {:.3}; quadrature self-check (4× steps) {worst_self:.1e}; an 8-bit table would be off by {worst_8bit:.2e}",
        size * size,
        worst_at.0,
        worst_at.1
    );
    assert!(
        worst_self < 1e-4,
        "the reference quadrature is not converged: {worst_self:.2e}"
    );
    assert!(
        worst <= 1e-3,
        "DFG table off by {worst:.2e} at n·v = {:.3}, roughness = {:.3}",
        worst_at.0,
        worst_at.1
    );
    // The tolerance is tight enough to tell 16 from 8 bits.
    assert!(worst_8bit > 1e-3, "{worst_8bit}");
}

// ---------------------------------------------------------------------------------------------
// White furnace

const FURNACE_PX: u32 = 48;
/// Orthographic view volume height: the unit sphere fills 80 % of the frame.
const FURNACE_HEIGHT: f64 = 2.5;

struct Furnace {
    /// (n·v, linear RGB) of the pixels well inside the sphere's silhouette.
    sphere: Vec<(f64, [f32; 3])>,
    /// Linear RGB of the pixels well outside it (the skybox: the map itself).
    background: Vec<[f32; 3]>,
}

/// Renders a unit icosphere of one constant material, orthographic, in a uniform environment of
/// radiance 1, no lights, linear output.
fn furnace(
    gl: &glow::Context,
    pass: &PbrPass,
    c: MaterialConstants,
    energy_compensation: bool,
) -> Furnace {
    let mesh = GpuMesh::upload(gl, &generate::icosphere(5, 1.0)).unwrap();
    let material = Material::constant(c);
    let env = Environment::new(
        gl,
        &EquirectImage::uniform([1.0; 3]),
        EnvironmentSettings {
            intensity: 1.0,
            skybox: true,
            energy_compensation,
        },
    )
    .unwrap();
    let fb = Framebuffer::new(gl, FURNACE_PX, FURNACE_PX, 1, ColorFormat::Rgba32f, 1).unwrap();
    let pov = PointOfView {
        view: DMat4::look_at_rh(DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO, DVec3::Y),
        projection: Projection::Orthographic {
            height: FURNACE_HEIGHT,
            near: 1.0,
            far: 10.0,
        },
    };
    let settings = RenderSettings {
        background: Vec3::ZERO,
        ambient_sky: Vec3::ZERO,
        ambient_ground: Vec3::ZERO,
        ..RenderSettings::default()
    };
    let items = [DrawItem {
        mesh: &mesh,
        material: &material,
        model: DMat4::from_translation(mesh.centre),
    }];
    let frame = FrameOptions {
        environment: Some(&env),
        post: PostSettings::default(),
        output_linear: true,
        ground: None,
    };
    pass.render_with(
        gl,
        &RenderTarget::Offscreen(&fb),
        &pov,
        &settings,
        &[],
        &items,
        &frame,
    )
    .unwrap();
    let px = fb.read_rgba32f(gl, 0);
    fb.destroy(gl);
    env.destroy(gl);
    mesh.destroy(gl);
    let mut out = Furnace {
        sphere: Vec::new(),
        background: Vec::new(),
    };
    let n = FURNACE_PX as f64;
    for y in 0..FURNACE_PX {
        for x in 0..FURNACE_PX {
            let wx = ((x as f64 + 0.5) / n * 2.0 - 1.0) * FURNACE_HEIGHT / 2.0;
            let wy = ((y as f64 + 0.5) / n * 2.0 - 1.0) * FURNACE_HEIGHT / 2.0;
            let r = (wx * wx + wy * wy).sqrt();
            let p = px[(y * FURNACE_PX + x) as usize];
            if r < 0.9 {
                out.sphere.push(((1.0 - r * r).sqrt(), [p[0], p[1], p[2]]));
            } else if r > 1.1 {
                out.background.push([p[0], p[1], p[2]]);
            }
        }
    }
    out
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n.max(1) as f64
}

/// Mean and largest per-pixel |Δ| of the sphere's pixels (all three channels) against the
/// expected value at each pixel's n·v; the mean of the expectation.
fn against(f: &Furnace, expected: impl Fn(f64) -> f64) -> (f64, f64, f64) {
    let mut worst = 0f64;
    for (nov, c) in &f.sphere {
        let e = expected(*nov);
        for k in c {
            worst = worst.max((*k as f64 - e).abs());
        }
    }
    let gpu = mean(f.sphere.iter().map(|(_, c)| c[0] as f64));
    let cpu = mean(f.sphere.iter().map(|(nov, _)| expected(*nov)));
    (gpu, cpu, worst)
}

fn material(albedo: f32, metallic: f32, roughness: f32, ao: f32) -> MaterialConstants {
    MaterialConstants {
        albedo: Vec3::splat(albedo),
        metallic,
        roughness,
        ao,
    }
}

#[test]
fn white_furnace_dielectric_and_metal_with_and_without_compensation() {
    let ctx = context();
    let gl = ctx.gl();
    let pass = PbrPass::new(gl).unwrap();

    // The background is the map: radiance 1.
    let f = furnace(gl, &pass, material(1.0, 0.0, 1.0, 1.0), false);
    let bg = mean(f.background.iter().map(|c| c[0] as f64));
    println!("furnace background {bg:.4}");
    assert!((bg - 1.0).abs() < 2e-3, "skybox of a uniform map: {bg}");

    // A white dielectric: what the specular lobe does not reflect (1 − E) goes to the Lambertian
    // base, so the surface returns exactly the background, with and without compensation.
    for comp in [false, true] {
        for r in [0.5f32, 1.0] {
            let f = furnace(gl, &pass, material(1.0, 0.0, r, 1.0), comp);
            let (gpu, cpu, worst) = against(&f, |_| 1.0);
            println!(
                "white dielectric r = {r}, compensation {comp}: mean {gpu:.4} (expected {cpu:.4}), max |Δ| {worst:.4}"
            );
            assert!(
                (gpu - cpu).abs() < 0.01 && worst < 0.03,
                "dielectric r = {r}: {gpu} vs {cpu}"
            );
        }
    }

    // An F0 = 1 metal. Without compensation it returns E(n·v) = dfg.y, the single-scatter
    // albedo, from the CPU quadrature per pixel; with it, exactly the background.
    for r in [0.25f32, 0.5, 1.0] {
        let f = furnace(gl, &pass, material(1.0, 1.0, r, 1.0), false);
        let (gpu, cpu, worst) = against(&f, |nov| dfg_quadrature(nov, r as f64, 128, 64).1);
        let fc = furnace(gl, &pass, material(1.0, 1.0, r, 1.0), true);
        let (gpu_c, _, worst_c) = against(&fc, |_| 1.0);
        println!(
            "F0 = 1 metal r = {r}: single scatter mean {gpu:.4} (CPU {cpu:.4}, max |Δ| {worst:.4}); compensated mean {gpu_c:.4} (background {bg:.4}, max |Δ| {worst_c:.4})"
        );
        assert!(
            (gpu - cpu).abs() < 0.01 && worst < 0.03,
            "metal r = {r} without compensation: {gpu} vs CPU {cpu}"
        );
        assert!(
            (gpu_c - bg).abs() < 0.01 && worst_c < 0.03,
            "metal r = {r} with compensation: {gpu_c} vs background {bg}"
        );
        if r == 1.0 {
            // The loss is real at high roughness, and the uncompensated render shows it.
            assert!(
                cpu < 0.85 && gpu < 0.85,
                "single-scatter loss at r = 1: {cpu}, {gpu}"
            );
        }
    }

    // AO darkens the IBL term.
    let f = furnace(gl, &pass, material(1.0, 0.0, 0.5, 0.5), false);
    let (gpu, _, worst) = against(&f, |_| 0.5);
    println!("white dielectric, ao = 0.5: mean {gpu:.4}, max |Δ| {worst:.4}");
    assert!((gpu - 0.5).abs() < 0.01 && worst < 0.02, "AO: {gpu}");
    pass.destroy(gl);
}

// ---------------------------------------------------------------------------------------------
// Golden image

#[test]
fn dragon_under_the_environment_matches_its_golden() {
    golden::check(
        "dragon_env",
        |gl| scene_file::load_file(gl, &common::asset("env/dragon_env.toml")),
        256,
        256,
    );
}

// ---------------------------------------------------------------------------------------------
// Allocation

fn scene_from(gl: &glow::Context, toml: &str) -> Scene {
    let def = scene_file::parse(toml, "test scene").unwrap();
    scene_file::build(gl, &def, Path::new(".")).unwrap()
}

#[test]
fn scenes_without_an_environment_allocate_no_ibl_objects() {
    let ctx = context();
    let gl = ctx.gl();
    let pass = PbrPass::new(gl).unwrap();
    let before = ibl::textures_created();
    for make in [scene_file::default_scene, scene_file::material_grid] {
        let mut scene = make(gl).unwrap();
        assert!(scene.environment.is_none());
        assert!(!scene.post.active());
        scene.render_to_image(gl, &pass, 64, 48, 1).unwrap();
        scene.destroy(gl);
    }
    assert_eq!(
        ibl::textures_created(),
        before,
        "a scene without [environment] created IBL textures"
    );
    assert!(
        !pass.post_allocated(),
        "a scene without [post] allocated the post buffers"
    );

    // The counters do count: a scene with an environment creates its textures, one with
    // [post] the post buffers.
    let mut scene = scene_from(
        gl,
        "[environment]\npath = \"builtin:uniform\"\n[post]\nbloom = true\n[[actor]]\ncamera = {}\nposition = [0.0, 0.0, 3.0]\n",
    );
    scene.render_to_image(gl, &pass, 64, 48, 1).unwrap();
    assert!(scene.environment.is_some());
    let created = ibl::textures_created() - before;
    println!("IBL textures created by one environment: {created}");
    assert!(created >= 3, "{created}");
    assert!(pass.post_allocated());
    scene.destroy(gl);
    pass.destroy(gl);
}

// ---------------------------------------------------------------------------------------------
// Bloom and white balance

fn grid_with_post(gl: &glow::Context, post: &str) -> Scene {
    scene_from(gl, &format!("{post}\n{}", scene_file::MATERIAL_GRID_SCENE))
}

fn render(gl: &glow::Context, pass: &PbrPass, scene: Scene) -> image::RgbaImage {
    render_msaa(gl, pass, scene, 4)
}

fn render_msaa(
    gl: &glow::Context,
    pass: &PbrPass,
    mut scene: Scene,
    samples: u32,
) -> image::RgbaImage {
    let img = scene.render_to_image(gl, pass, 128, 128, samples).unwrap();
    scene.destroy(gl);
    img
}

fn channel_means(img: &image::RgbaImage) -> [f64; 3] {
    let n = (img.width() * img.height()) as f64;
    let mut s = [0f64; 3];
    for p in img.pixels() {
        for (acc, c) in s.iter_mut().zip(p.0) {
            *acc += c as f64;
        }
    }
    s.map(|v| v / n)
}

#[test]
fn bloom_and_white_balance_are_off_by_default_and_act_in_the_expected_direction() {
    let ctx = context();
    let gl = ctx.gl();
    let pass = PbrPass::new(gl).unwrap();
    let plain = render(gl, &pass, scene_file::material_grid(gl).unwrap());
    // An explicit [post] table with everything off is the plain pass, byte for byte.
    let off = render(
        gl,
        &pass,
        grid_with_post(gl, "[post]\nbloom = false\nbloom_strength = 0.5\n"),
    );
    assert!(plain == off, "[post] with everything off changed the image");
    assert!(!pass.post_allocated());

    // The post path itself (white balance at D65 ≈ identity) keeps the image, up to RGBA16F
    // rounding (without MSAA: resolving before the tone curve instead of after changes edges).
    let plain_1x = render_msaa(gl, &pass, scene_file::material_grid(gl).unwrap(), 1);
    let neutral = render_msaa(
        gl,
        &pass,
        grid_with_post(gl, "[post]\nwhite_balance_k = 6504.0\n"),
        1,
    );
    assert!(pass.post_allocated());
    let (fraction, worst, _) = golden::compare(&neutral, &plain_1x);
    println!(
        "post pass at D65: {:.2} % of pixels within {}/255 of the plain pass, largest |Δ| {worst}",
        fraction * 100.0,
        golden::TOLERANCE
    );
    assert!(fraction > 0.999, "{fraction}");

    // Bloom spreads light into the dark gaps between the spheres.
    let bg = *plain.get_pixel(0, 0);
    let gap_mean = |img: &image::RgbaImage| {
        mean(
            plain
                .pixels()
                .zip(img.pixels())
                .filter(|(p, _)| **p == bg)
                .map(|(_, q)| q.0[0] as f64 + q.0[1] as f64 + q.0[2] as f64),
        )
    };
    let bloom = render(
        gl,
        &pass,
        grid_with_post(gl, "[post]\nbloom = true\nbloom_strength = 0.2\n"),
    );
    let (g0, g1) = (gap_mean(&plain), gap_mean(&bloom));
    println!("background pixels, R+G+B: plain {g0:.2}, bloom {g1:.2}");
    assert!(
        g1 > g0 + 3.0,
        "bloom did not brighten the background: {g0} → {g1}"
    );

    // White balance for tungsten (3200 K) renders neutral light blue; for 10000 K, orange.
    let [r0, _, b0] = channel_means(&plain);
    for (k, bluer) in [(3200.0, true), (10_000.0, false)] {
        let img = render(
            gl,
            &pass,
            grid_with_post(gl, &format!("[post]\nwhite_balance_k = {k:.1}\n")),
        );
        let [r, _, b] = channel_means(&img);
        println!("white balance {k} K: mean R {r:.1} B {b:.1} (plain R {r0:.1} B {b0:.1})");
        if bluer {
            assert!(b / r > 1.1 * b0 / r0, "{k} K: B/R {} vs {}", b / r, b0 / r0);
        } else {
            assert!(b / r < b0 / r0 / 1.1, "{k} K: B/R {} vs {}", b / r, b0 / r0);
        }
    }
    pass.destroy(gl);
}

// ---------------------------------------------------------------------------------------------
// Bad input

#[test]
fn bad_environment_input_names_the_key_and_the_fix() {
    let ctx = context();
    let gl = ctx.gl();
    let cases = [
        (
            "[environment]\npath = \"no/such/file.hdr\"\n",
            "path = \"no/such/file.hdr\": give an equirectangular",
        ),
        ("[environment]\npath = \"builtin:sky\"\n", "builtin:uniform"),
        (
            "[environment]\npath = \"builtin:uniform\"\nblur = 1\n",
            "blur",
        ),
        ("[post]\nwhite_balance_k = 5.0\n", "white_balance_k"),
        ("[post]\nbloom_strength = 2.0\n", "bloom_strength"),
        (
            "[environment]\npath = \"builtin:uniform\"\nintensity = -1.0\n",
            "intensity",
        ),
        ("[post]\nbloom = \"yes\"\n", "bloom"),
    ];
    for (toml, needle) in cases {
        let err = scene_file::parse(toml, "bad.toml")
            .and_then(|def| scene_file::build(gl, &def, Path::new(".")).map(|_| ()))
            .expect_err(toml);
        let msg = format!("{err:#}");
        println!("{msg}");
        assert!(msg.contains(needle), "{toml:?}: {msg:?} lacks {needle:?}");
    }
}
