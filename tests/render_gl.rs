//! The GLSL against its Rust mirror, texture colour spaces, and bad input, on a headless
//! context (EGL device platform or OSMesa; `PBRCL_TEST_GL=egl|osmesa` picks one).

mod common;

use glow::HasContext;
use pbrcl::platform::{version, GlContext, GlInfo, GlVersion, PlatformError, REQUIRED_GL};
use pbrcl::render::brdf::{self, Cosines};
use pbrcl::render::core::glsl::ShaderSource;
use pbrcl::render::{
    tonemap, ColorFormat, ColorSpace, Framebuffer, PbrPass, Shader, ShaderError, Texture,
};

/// An RGBA32F texture of w×h texels, sampled with texelFetch.
fn float_texture(gl: &glow::Context, w: i32, h: i32, data: &[[f32; 4]]) -> glow::Texture {
    assert_eq!(data.len(), (w * h) as usize, "one RGBA texel per pixel");
    let bytes: &[u8] = bytemuck::cast_slice(data);
    // SAFETY: `bytes` holds exactly w·h RGBA32F texels (asserted above), alive through the
    // upload, which copies it; the texture is made and bound on this current context.
    unsafe {
        let t = gl.create_texture().unwrap();
        gl.bind_texture(glow::TEXTURE_2D, Some(t));
        gl.tex_image_2d(
            glow::TEXTURE_2D,
            0,
            glow::RGBA32F as i32,
            w,
            h,
            0,
            glow::RGBA,
            glow::FLOAT,
            glow::PixelUnpackData::Slice(Some(bytes)),
        );
        gl.tex_parameter_i32(
            glow::TEXTURE_2D,
            glow::TEXTURE_MIN_FILTER,
            glow::NEAREST as i32,
        );
        gl.tex_parameter_i32(
            glow::TEXTURE_2D,
            glow::TEXTURE_MAG_FILTER,
            glow::NEAREST as i32,
        );
        t
    }
}

/// Draws the full-screen triangle with `shader` into `fb`.
fn full_screen(gl: &glow::Context, shader: &Shader, fb: &Framebuffer) {
    let target = pbrcl::render::RenderTarget::Offscreen(fb);
    target.bind(gl);
    // SAFETY: objects of this current context only; no client pointers (the triangle comes
    // from gl_VertexID, the empty VAO is deleted after the draw).
    unsafe {
        gl.disable(glow::DEPTH_TEST);
        let vao = gl.create_vertex_array().unwrap();
        gl.bind_vertex_array(Some(vao));
        shader.bind(gl);
        gl.draw_arrays(glow::TRIANGLES, 0, 3);
        gl.bind_vertex_array(None);
        gl.delete_vertex_array(vao);
    }
    target.finish(gl);
}

#[test]
fn glsl_brdf_agrees_with_the_rust_mirror() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let (w, h) = (64i32, 48i32);
    let n = (w * h) as usize;
    // Inputs from real geometry (v, l over the hemisphere, including grazing) and a sweep of
    // roughness (from 0, below the clamp, to 1), metallic and albedo; float32 like the GPU's.
    let mut angles = Vec::with_capacity(n);
    let mut material = Vec::with_capacity(n);
    for i in 0..n {
        let u =
            |k: u32| ((i as u64 * 2_654_435_761 + k as u64 * 40_503) % 10_007) as f64 / 10_007.0;
        let dir = |a: f64, b: f64| {
            let ct = a.max(0.0);
            let st = (1.0 - ct * ct).sqrt();
            [
                st * (std::f64::consts::TAU * b).cos(),
                st * (std::f64::consts::TAU * b).sin(),
                ct,
            ]
        };
        let v = dir(if i % 17 == 0 { 0.0 } else { u(1) }, u(2));
        let l = dir(if i % 13 == 0 { 0.0 } else { u(3) }, u(4));
        let c = Cosines::from_vectors([0.0, 0.0, 1.0], v, l);
        angles.push([c.nov as f32, c.nol as f32, c.noh as f32, c.voh as f32]);
        let rough = [0.0, 0.02, 0.045, 0.1, 0.25, 0.5, 0.75, 1.0][i % 8];
        let metallic = [0.0, 0.5, 1.0][(i / 8) % 3];
        material.push([
            rough as f32,
            metallic as f32,
            (0.05 + 0.9 * u(5)) as f32,
            (8.0 * u(6)) as f32,
        ]);
    }
    let t_angles = float_texture(gl, w, h, &angles);
    let t_material = float_texture(gl, w, h, &material);
    let shader =
        Shader::from_embedded(gl, "fullscreen.vert", "brdf_probe.frag").expect("probe shader");
    let fb =
        Framebuffer::new(gl, w as u32, h as u32, 1, ColorFormat::Rgba32f, 2).expect("float target");
    // SAFETY: binds two live textures of this current context to units 0 and 1.
    unsafe {
        gl.active_texture(glow::TEXTURE0);
        gl.bind_texture(glow::TEXTURE_2D, Some(t_angles));
        gl.active_texture(glow::TEXTURE1);
        gl.bind_texture(glow::TEXTURE_2D, Some(t_material));
    }
    full_screen(gl, &shader, &fb);
    let terms = fb.read_rgba32f(gl, 0);
    let combined = fb.read_rgba32f(gl, 1);
    let names = [
        "D",
        "G",
        "F",
        "specular",
        "brdf·cos",
        "env_brdf",
        "ACES",
        "sRGB",
    ];
    let mut worst = [(0.0f64, 0usize); 8];
    for i in 0..n {
        let [nov, nol, noh, voh] = angles[i].map(|x| x as f64);
        let [rough, metallic, albedo, x] = material[i].map(|x| x as f64);
        let alpha = brdf::alpha_from_roughness(rough);
        let f0 = brdf::f0_from(albedo, metallic);
        let nv = nov.max(brdf::MIN_NOV);
        let cpu = [
            brdf::d_ggx(noh, alpha),
            brdf::g_smith(nv, nol.max(brdf::MIN_NOV), brdf::k_direct(rough)),
            brdf::f_schlick(voh, 0.04),
            brdf::specular_cook_torrance(nov, nol, noh, voh, rough, f0),
            brdf::brdf_cos(nov, nol, noh, voh, albedo, metallic, rough),
            brdf::env_brdf_approx(f0, rough, nv),
            tonemap::tonemap_aces(x),
            tonemap::linear_to_srgb(x.clamp(0.0, 1.0)),
        ];
        let gpu: Vec<f64> = terms[i]
            .iter()
            .chain(combined[i].iter())
            .map(|&g| g as f64)
            .collect();
        for k in 0..8 {
            assert!(
                gpu[k].is_finite(),
                "{} is {} at texel {i}",
                names[k],
                gpu[k]
            );
            let rel = (gpu[k] - cpu[k]).abs() / cpu[k].abs().max(1e-6);
            if rel > worst[k].0 {
                worst[k] = (rel, i);
            }
        }
    }
    for (k, (rel, i)) in worst.iter().enumerate() {
        println!(
            "{:<9} max relative error GLSL vs Rust {rel:.2e} (texel {i})",
            names[k]
        );
    }
    let (max, k) = worst
        .iter()
        .enumerate()
        .map(|(k, w)| (w.0, k))
        .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
    assert!(
        max <= 1e-4,
        "{}: relative error {max:.3e} > 1e-4 at texel {}",
        names[k],
        worst[k].1
    );
}

/// Writes a 4×4 PNG of grey `value` and reads it back through the shader with `space`.
fn sample_png(gl: &glow::Context, value: u8, space: ColorSpace) -> f32 {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("grey.png");
    image::RgbaImage::from_pixel(4, 4, image::Rgba([value, value, value, 255]))
        .save(&path)
        .unwrap();
    let tex = Texture::load(gl, &path, space).unwrap();
    let shader = Shader::from_embedded(gl, "fullscreen.vert", "texture_probe.frag").unwrap();
    let fb = Framebuffer::new(gl, 4, 4, 1, ColorFormat::Rgba32f, 1).unwrap();
    tex.bind(gl, 0);
    full_screen(gl, &shader, &fb);
    fb.read_rgba32f(gl, 0)[5][0]
}

#[test]
fn srgb_albedo_is_decoded_to_linear_and_data_maps_are_not() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let srgb = sample_png(gl, 128, ColorSpace::Srgb);
    let linear = sample_png(gl, 128, ColorSpace::Linear);
    let expected = tonemap::srgb_to_linear(128.0 / 255.0) as f32;
    println!("sRGB texel 128/255 reads {srgb:.4} (expected {expected:.4}; 0.5 exactly → 0.2140); linear reads {linear:.4}");
    assert!((srgb - 0.214).abs() < 0.003, "sRGB 0.5 read back as {srgb}");
    assert!((srgb - expected).abs() < 1e-3);
    assert!(
        (linear - 128.0 / 255.0).abs() < 1e-3,
        "linear map read back as {linear}"
    );
}

#[test]
fn a_shader_error_names_the_glsl_file_and_line() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let vs = ShaderSource::embedded("fullscreen.vert").unwrap();
    let broken = ShaderSource::new(
        "broken.frag",
        "#version 450 core\n#include \"brdf.glsl\"\nout vec4 o;\nvoid main() {\n    o = vec4(no_such_thing);\n}\n",
    );
    let err = match Shader::new(gl, &vs, &broken) {
        Err(e) => e,
        Ok(_) => panic!("a broken shader compiled"),
    };
    let msg = err.to_string();
    println!("{msg}");
    assert!(matches!(err, ShaderError::Compile { .. }));
    assert!(
        msg.contains("glsl/broken.frag:5"),
        "no file:line (after the include) in: {msg}"
    );
    assert!(
        msg.contains("no_such_thing"),
        "driver log missing in: {msg}"
    );
    // An unknown include is named too.
    let bad_include = ShaderSource::new("inc.frag", "#version 450 core\n#include \"nope.glsl\"\n");
    let msg = Shader::new(gl, &vs, &bad_include)
        .err()
        .unwrap()
        .to_string();
    assert!(
        msg.contains("inc.frag:2") && msg.contains("nope.glsl"),
        "{msg}"
    );
}

#[test]
fn gl_version_check_says_found_and_needed() {
    let ctx = common::gl_context();
    assert!(ctx.info().version >= REQUIRED_GL, "{:?}", ctx.info());
    assert!(version::require(ctx.info(), REQUIRED_GL).is_ok());
    let old = GlInfo {
        vendor: "Mesa".into(),
        renderer: "softpipe".into(),
        version_string: "3.3 (Core Profile) Mesa 20.0".into(),
        version: GlVersion::parse("3.3 (Core Profile) Mesa 20.0").unwrap(),
    };
    let err = version::require(&old, REQUIRED_GL).unwrap_err();
    assert!(matches!(err, PlatformError::VersionTooLow { .. }));
    let msg = err.to_string();
    assert!(
        msg.contains("3.3") && msg.contains("4.5") && msg.contains("softpipe"),
        "{msg}"
    );
    assert_eq!(
        GlVersion::parse("OpenGL ES 3.2 NVIDIA"),
        Some(GlVersion { major: 3, minor: 2 })
    );
    assert_eq!(GlVersion::parse("no digits"), None);
}

#[test]
fn a_missing_texture_warns_by_name_and_the_constant_is_used() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let toml = r#"
        [[actor]]
        position = [0.0, 0.0, 3.0]
        look_at = [0.0, 0.0, 0.0]
        camera = { fov_deg = 40.0 }
        [[actor]]
        mesh = { path = "builtin:icosphere" }
        material = { albedo = [0.9, 0.05, 0.05], roughness = 0.6, albedo_map = "no/such/albedo.png" }
        [[actor]]
        rotation_deg = [-30.0, 0.0, 0.0]
        light = { kind = "directional", intensity = 3.0 }
    "#;
    let def = pbrcl::engine::scene_file::parse(toml, "inline").unwrap();
    let mut scene =
        pbrcl::engine::scene_file::build(gl, &def, std::path::Path::new("/tmp")).unwrap();
    assert_eq!(scene.warnings.len(), 1, "{:?}", scene.warnings);
    assert!(
        scene.warnings[0].contains("no/such/albedo.png"),
        "{}",
        scene.warnings[0]
    );
    let pass = PbrPass::new(gl).unwrap();
    let img = scene.render_to_image(gl, &pass, 64, 64, 1).unwrap();
    let c = img.get_pixel(32, 32).0;
    assert!(
        c[0] > 100 && c[0] > 2 * c[1] && c[0] > 2 * c[2],
        "centre pixel {c:?} is not the red constant albedo"
    );
    let corner = img.get_pixel(1, 1).0;
    assert_ne!(c, corner, "nothing drawn");
}
