//! glTF in the renderer (issue 21 items 1–3 and 9): the primitives as drawn unsmoothed (the
//! file's normals, MikkTSpace tangents, COLOR_0, TEXCOORD_1), the materials and lights of
//! assets/gltf/showcase.glb (scripts/make-gltf-assets.py), its golden image on llvmpipe,
//! `[[gltf]]` and `mesh = { path, mesh }` scene entries, and images refused before decoding.

mod common;

use std::path::PathBuf;
use std::process::Command;

use pbrcl::engine::components::{Light, MeshRenderer};
use pbrcl::engine::{gltf_scene, scene_file, Actor};
use pbrcl::mesh::gltf::{container, primitives};
use pbrcl::platform::GlContext;
use pbrcl::render::material::surface::AlphaMode;
use pbrcl::render::passes::pbr::LightKind;

fn showcase() -> PathBuf {
    common::asset("gltf/showcase.glb")
}

/// The Khronos validator passes the file with 0 errors (tools/gltf/validate.js exits 1 on any).
fn assert_valid(file: &PathBuf) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let o = Command::new("node")
        .arg(root.join("tools/gltf/validate.js"))
        .arg(file)
        .output()
        .expect("gltf-validator missing: node is not installed (make deps installs it)");
    assert!(
        o.status.success(),
        "{}: gltf-validator: {}{}",
        file.display(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn count<T: 'static>(a: &Actor) -> usize {
    let mut n = 0;
    a.visit(glam::DMat4::IDENTITY, &mut |a, _| {
        n += a.components.iter().filter(|c| c.as_any().is::<T>()).count()
    });
    n
}

#[test]
fn showcase_matches_its_golden() {
    assert_valid(&showcase());
    common::golden::check(
        "gltf_showcase",
        |gl| gltf_scene::scene_for_file(gl, &showcase()),
        320,
        240,
    );
}

#[test]
fn primitives_keep_the_files_normals_and_get_mikktspace_tangents() {
    let bytes = container::read_file(&showcase()).unwrap();
    let file = container::parse(&bytes, &showcase()).unwrap();
    // The cube: 24 vertices with the file's face normals, normal-mapped without TANGENT.
    let cube = primitives::read(&file, 0).unwrap();
    let p = &cube[0];
    assert!(p.file_normals);
    assert_eq!(p.mesh.positions.len(), 24, "not welded");
    assert_eq!(p.normals[0], [1.0, 0.0, 0.0]);
    let t = p
        .tangents
        .as_ref()
        .expect("MikkTSpace for a normal-mapped primitive");
    for (k, (t, n)) in t.iter().zip(&p.normals).enumerate() {
        let dot = t[0] as f64 * n[0] + t[1] as f64 * n[1] + t[2] as f64 * n[2];
        let len = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
        assert!(
            (len - 1.0).abs() < 1e-3 && dot.abs() < 1e-3,
            "vertex {k}: {t:?}"
        );
        assert!(t[3] == 1.0 || t[3] == -1.0);
    }
    assert!(p.uv1.is_some(), "TEXCOORD_1");
    // The leaf: COLOR_0 as VEC3, read with alpha 1; no normal map, so no tangents.
    let leaf = primitives::read(&file, 2).unwrap();
    let c = leaf[0].colors.as_ref().expect("COLOR_0");
    assert_eq!(c[1], [1.0, 0.6, 0.6, 1.0]);
    assert!(leaf[0].tangents.is_none());
    // The octahedron has no NORMAL: computed, not the file's.
    assert!(!primitives::read(&file, 1).unwrap()[0].file_normals);
}

#[test]
fn the_showcase_scene_has_its_materials_and_lights() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let g = gltf_scene::load(gl, &showcase()).unwrap();
    assert!(g.warnings.is_empty(), "{:?}", g.warnings);
    assert_eq!((g.lights, g.cameras), (2, 0));
    assert_eq!(count::<MeshRenderer>(&g.root), 3);
    let mut kinds = Vec::new();
    let mut alpha = Vec::new();
    g.root.visit(glam::DMat4::IDENTITY, &mut |a, _| {
        if let Some(l) = a.component::<Light>() {
            kinds.push(l.kind);
        }
        if let Some(m) = a.component::<MeshRenderer>() {
            let s = &m.material.surface;
            alpha.push((s.gltf, s.alpha, s.double_sided, m.material.texture_count()));
        }
    });
    assert!(matches!(kinds[0], LightKind::Directional));
    match kinds[1] {
        LightKind::Spot(c) => assert_eq!((c.inner, c.outer), (0.3, 0.6)),
        k => panic!("{k:?}"),
    }
    // tiles: base, packed metal/rough, normal, occlusion; glow: emission only; leaf: masked.
    assert_eq!(alpha[0], (true, AlphaMode::Opaque, false, 4));
    assert_eq!(alpha[1], (true, AlphaMode::Opaque, false, 0));
    assert_eq!(alpha[2], (true, AlphaMode::Mask(0.5), true, 1));
    // The bare render: the default camera, the file's two lights instead of the default three.
    let scene = gltf_scene::scene_for_file(gl, &showcase()).unwrap();
    assert_eq!(count::<Light>(&scene.root), 2);
    assert_eq!(count::<MeshRenderer>(&scene.root), 3);
}

#[test]
fn scene_files_bring_in_a_gltf_scene_or_one_of_its_meshes() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/gltf");
    let text = r#"
[[actor]]
name = "camera"
position = [0.0, 1.0, 6.0]
camera = { projection = "perspective", fov_deg = 40.0 }

[[actor]]
name = "one mesh"
position = [0.0, 2.0, 0.0]
mesh = { path = "showcase.glb", mesh = "glow", fit = 1.0 }

[[actor]]
name = "by index"
mesh = { path = "showcase.glb", mesh = 2 }

[[gltf]]
path = "showcase.glb"
position = [0.0, -1.0, 0.0]
scale = 0.5
"#;
    let def = scene_file::parse(text, "test scene").unwrap();
    let scene = scene_file::build(gl, &def, &dir).unwrap();
    assert_eq!(count::<MeshRenderer>(&scene.root), 3 + 1 + 1);
    assert_eq!(count::<Light>(&scene.root), 2);
    // A mesh the file does not have is refused with the names it has.
    let bad = scene_file::parse(
        "[[actor]]\nmesh = { path = \"showcase.glb\", mesh = \"nope\" }\n",
        "t",
    )
    .unwrap();
    let e = format!("{:#}", scene_file::build(gl, &bad, &dir).err().unwrap());
    assert!(
        e.contains("no mesh \"nope\"") && e.contains("\"tiles\""),
        "{e}"
    );
    // `mesh = …` on a file that is not glTF says so.
    let obj = scene_file::parse(
        "[[actor]]\nmesh = { path = \"../bunny.obj\", mesh = 0 }\n",
        "t",
    )
    .unwrap();
    let e = format!("{:#}", scene_file::build(gl, &obj, &dir).err().unwrap());
    assert!(e.contains("not one") && e.contains("fix:"), "{e}");
}

#[test]
fn oversized_images_are_refused_from_their_header() {
    // A PNG whose header claims 100000 × 100000 texels (and whose data is a few bytes):
    // refused from the header, before any texel is allocated.
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend(100_000u32.to_be_bytes());
    ihdr.extend(100_000u32.to_be_bytes());
    ihdr.extend([8, 6, 0, 0, 0]);
    for (kind, data) in [
        (&b"IHDR"[..], &ihdr[..]),
        (b"IDAT", &[0x78, 0x9c, 0x03, 0x00][..]),
        (b"IEND", &[][..]),
    ] {
        png.extend((data.len() as u32).to_be_bytes());
        let body = [kind, data].concat();
        png.extend(&body);
        png.extend(crc32(&body).to_be_bytes());
    }
    let e = pbrcl::render::material::gltf_images::decode_checked(&png).unwrap_err();
    assert!(e.contains("100000×100000") && e.contains("fix:"), "{e}");
    assert!(pbrcl::render::material::gltf_images::decode_checked(b"not an image").is_err());
    // A small image of the same kind decodes, texel for texel.
    let small = image::RgbaImage::from_fn(3, 2, |x, y| {
        image::Rgba([x as u8 * 80, y as u8 * 200, 7, 255])
    });
    let mut bytes = std::io::Cursor::new(Vec::new());
    small.write_to(&mut bytes, image::ImageFormat::Png).unwrap();
    let back = pbrcl::render::material::gltf_images::decode_checked(bytes.get_ref()).unwrap();
    assert_eq!(back, small);
}

fn crc32(data: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in data {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// A spot light lights inside its cone only: the showcase's flat leaf (z = 0, facing the
/// camera), no ambient light, one light 3 above its centre. The same light as a point lights
/// both probes; as a spot with an 8° outer cone (0.42 wide there) only the centre.
#[test]
fn a_spot_light_lights_inside_its_cone_only() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let pass = pbrcl::render::PbrPass::new(gl).unwrap();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/gltf");
    let render = |light: &str| {
        let text = format!(
            r#"
[settings]
background = [0.0, 0.0, 0.0]
ambient_sky = [0.0, 0.0, 0.0]
ambient_ground = [0.0, 0.0, 0.0]

[[actor]]
position = [0.0, 0.0, 4.0]
camera = {{ projection = "perspective", fov_deg = 40.0 }}

[[actor]]
mesh = {{ path = "showcase.glb", mesh = "leaf" }}

[[actor]]
position = [0.0, 0.0, 3.0]
light = {{ {light}, intensity = 20.0 }}
"#
        );
        let def = scene_file::parse(&text, "spot test").unwrap();
        let mut scene = scene_file::build(gl, &def, &dir).unwrap();
        let img = scene.render_to_image(gl, &pass, 320, 240, 1).unwrap();
        scene.destroy(gl);
        // The centre, and 0.7 to the right of it (inside the leaf's alpha-masked disc of 0.875).
        let luma = |x: u32| {
            let p = img.get_pixel(x, 120).0;
            p[0] as u32 + p[1] as u32 + p[2] as u32
        };
        (luma(160), luma(160 + 58))
    };
    let point = render("kind = \"point\"");
    let spot = render("kind = \"spot\", inner_deg = 4.0, outer_deg = 8.0");
    println!("point: {point:?}, spot: {spot:?}");
    assert!(
        point.0 > 60 && point.1 > 30,
        "the point lights both: {point:?}"
    );
    assert!(spot.0 > 60, "the spot lights its centre: {spot:?}");
    assert_eq!(spot.1, 0, "outside the cone: {spot:?}");
    // Bad cones are refused naming the key and the fix.
    for (cone, key) in [
        ("inner_deg = 30.0, outer_deg = 20.0", "light.inner_deg"),
        ("outer_deg = 95.0", "light.outer_deg"),
    ] {
        let text = format!("[[actor]]\nlight = {{ kind = \"spot\", {cone} }}\n");
        let def = scene_file::parse(&text, "t").unwrap();
        let e = format!("{:#}", scene_file::build(gl, &def, &dir).err().unwrap());
        assert!(e.contains(key) && e.contains("fix:"), "{e}");
    }
}

/// A scene of `assets/gltf` rendered with no ambient light on a black background.
fn render_dark(
    body: &str,
    w: u32,
    h: u32,
) -> (image::RgbaImage, Vec<std::rc::Rc<pbrcl::render::Material>>) {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let pass = pbrcl::render::PbrPass::new(gl).unwrap();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/gltf");
    let text = format!(
        "[settings]\nbackground = [0.0, 0.0, 0.0]\nambient_sky = [0.0, 0.0, 0.0]\n\
         ambient_ground = [0.0, 0.0, 0.0]\n{body}"
    );
    let def = scene_file::parse(&text, "dark test").unwrap();
    let mut scene = scene_file::build(gl, &def, &dir).unwrap();
    let mut materials = Vec::new();
    scene.root.visit(glam::DMat4::IDENTITY, &mut |a, _| {
        for c in &a.components {
            if let Some(m) = c.as_any().downcast_ref::<MeshRenderer>() {
                materials.push(m.material.clone());
            }
        }
    });
    let img = scene.render_to_image(gl, &pass, w, h, 1).unwrap();
    scene.destroy(gl);
    (img, materials)
}

fn luma(img: &image::RgbaImage, x: u32, y: u32) -> i32 {
    let p = img.get_pixel(x, y).0;
    p[0] as i32 + p[1] as i32 + p[2] as i32
}

/// KHR_texture_transform on a normal texture (item 3): the quad's normal map tilts the left
/// half of the image towards the light (+x), the right half away. Untransformed, the quad's
/// left and right halves differ and its top and bottom do not; rotated by 90° (u' = −v) the
/// stripes run across v, so top and bottom differ and left and right do not. The occlusion
/// texture of the same material carries the same transform.
#[test]
fn a_rotated_texture_transform_turns_the_normal_map() {
    assert_valid(&common::asset("gltf/texture_transform.glb"));
    let quadrants = |mesh: &str| {
        let body = format!(
            r#"
[[actor]]
position = [0.0, 0.0, 3.0]
camera = {{ projection = "perspective", fov_deg = 40.0 }}

[[actor]]
mesh = {{ path = "texture_transform.glb", mesh = "{mesh}" }}

[[actor]]
position = [3.0, 0.0, 1.0]
look_at = [0.0, 0.0, 0.0]
light = {{ kind = "directional", intensity = 3.0 }}
"#
        );
        let (img, materials) = render_dark(&body, 160, 120);
        // (±0.5, ±0.5) on the quad: 27 px from the centre at this distance and field of view.
        let q = [(53, 33), (107, 33), (53, 87), (107, 87)].map(|(x, y)| luma(&img, x, y));
        (q, materials)
    };
    let ([tl, tr, bl, br], plain) = quadrants("plain");
    println!("plain: {tl} {tr} / {bl} {br}");
    assert!(tl - tr > 60 && bl - br > 60, "left lit, right not");
    assert!((tl - bl).abs() < 6 && (tr - br).abs() < 6, "top = bottom");
    let ([tl, tr, bl, br], rotated) = quadrants("rotated");
    println!("rotated: {tl} {tr} / {bl} {br}");
    assert!(
        bl - tl > 60 && br - tr > 60,
        "bottom (v > 0.5 → u' in 0…0.5) lit, top not"
    );
    assert!((tl - tr).abs() < 6 && (bl - br).abs() < 6, "left = right");
    use pbrcl::render::defines::{UV_NORMAL, UV_OCCLUSION};
    let turned = pbrcl::render::material::surface::UvMap::khr(
        0,
        [0.0, 0.0],
        std::f32::consts::FRAC_PI_2,
        [1.0, 1.0],
    );
    for slot in [UV_NORMAL, UV_OCCLUSION] {
        assert_eq!(rotated[0].surface.uv[slot as usize], turned, "slot {slot}");
    }
    assert_eq!(plain[0].surface.uv[UV_NORMAL as usize], Default::default());
}

/// KHR_lights_punctual's `range` (item 3): the point light 1 above the floor's centre with
/// range 3 lights nothing at d ≥ 3 (the window clamp(1 − (d/r)⁴, 0, 1)² is 0 there) and lights
/// within it; the same light from the scene file, without a range, still lights d > 3.
#[test]
fn a_point_light_with_a_range_ends_there() {
    assert_valid(&common::asset("gltf/range_light.glb"));
    let camera = "[[actor]]\nposition = [0.0, 0.0, 6.0]\n\
                  camera = { projection = \"perspective\", fov_deg = 60.0 }\n";
    let (ranged, _) = render_dark(
        &format!("{camera}[[gltf]]\npath = \"range_light.glb\"\n"),
        320,
        240,
    );
    let (plain, _) = render_dark(
        &format!(
            "{camera}[[actor]]\nmesh = {{ path = \"range_light.glb\", mesh = \"floor\" }}\n\
             [[actor]]\nposition = [0.0, 0.0, 1.0]\nlight = {{ kind = \"point\", intensity = 20.0 }}\n"
        ),
        320,
        240,
    );
    // The centre row (y = 0 on the floor): x of each pixel's centre, d from the light.
    let half = 6.0 * (30.0f64).to_radians().tan();
    let (mut beyond, mut within, mut lit_beyond) = (0, 0, 0);
    for px in 0..320u32 {
        let x = (px as f64 + 0.5 - 160.0) / 120.0 * half;
        let d = (1.0 + x * x).sqrt();
        if x.abs() > 3.9 {
            continue; // off the floor
        }
        if d >= 3.02 {
            beyond += 1;
            assert_eq!(luma(&ranged, px, 120), 0, "px {px}: d = {d:.3} ≥ range 3");
            lit_beyond += (luma(&plain, px, 120) > 0) as u32;
        } else if d <= 2.7 {
            within += 1;
            assert!(
                luma(&ranged, px, 120) > 0,
                "px {px}: d = {d:.3} within the range"
            );
            assert!(
                luma(&plain, px, 120) >= luma(&ranged, px, 120),
                "the window only darkens"
            );
        }
    }
    assert!(
        beyond > 20 && within > 100,
        "{beyond} px beyond, {within} within"
    );
    assert_eq!(lit_beyond, beyond, "without the range the light goes on");
}
