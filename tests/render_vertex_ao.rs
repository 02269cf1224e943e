//! Vertex AO in the picture (issue 25): `kernels/ao.cl` traced on the dragon's shared GL
//! buffers darkens its ambient term only (darker where it folds, not brighter), matches its
//! golden, and leaves a picture without it as it was; bad flags are refused with the fix.
//! The kernel's own numbers (analytic wall and plane, float64 mirror) are in
//! `src/compute/ao/tests.rs`.

mod common;

use pbrcl::compute::DeviceChoice;
use pbrcl::engine::components::{
    vertex_ao, MeshRenderer, MeshSmoothing, SmoothingSettings, VertexAo,
};
use pbrcl::engine::{input_scene, Actor, Scene};
use pbrcl::interop::InteropChoice;
use pbrcl::platform::GlContext;
use pbrcl::render::PbrPass;

const W: u32 = 320;
const H: u32 = 240;

/// The actor that draws a mesh (depth first).
fn mesh_actor(actor: &mut Actor) -> Option<&mut Actor> {
    if actor.component::<MeshRenderer>().is_some() {
        return Some(actor);
    }
    actor.children.iter_mut().find_map(mesh_actor)
}

/// The dragon as `pbrcl render assets/dragon_23k.obj --vertex-ao 64` sets it up: a never
/// stepped MeshSmoothing for the shared buffers, and a VertexAo beside it (BVH built).
fn dragon(ctx: &dyn GlContext) -> Scene {
    let gl = ctx.gl();
    let path = common::asset("dragon_23k.obj");
    let mut scene = input_scene::scene_for_input(gl, Some(&path), true).unwrap();
    let actor = mesh_actor(&mut scene.root).unwrap();
    let settings = SmoothingSettings {
        params: Default::default(),
        iterations_per_frame: 1,
        enabled: false,
    };
    let mr = actor.component_mut::<MeshRenderer>().unwrap();
    let gpu = std::rc::Rc::get_mut(&mut mr.mesh).unwrap();
    let s =
        MeshSmoothing::from_gpu_mesh(ctx, gpu, settings, InteropChoice::Auto, DeviceChoice::Pocl)
            .unwrap();
    let ao = VertexAo::new(gl, &mr.mesh, &s, 64, 0.25).unwrap();
    actor.components.push(Box::new(s));
    actor.components.push(Box::new(ao));
    scene
}

fn mean_luma(img: &image::RgbaImage) -> f64 {
    img.pixels()
        .map(|p| 0.2126 * p.0[0] as f64 + 0.7152 * p.0[1] as f64 + 0.0722 * p.0[2] as f64)
        .sum::<f64>()
        / (img.width() * img.height()) as f64
}

#[test]
fn vertex_ao_darkens_the_dragon_only_and_matches_its_golden() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let pass = PbrPass::new(gl).unwrap();
    let mut scene = dragon(&ctx);
    let before = scene.render_to_image(gl, &pass, W, H, 4).unwrap();
    let reports = vertex_ao::trace_all(gl, &mut scene.root, false).unwrap();
    assert_eq!(reports.len(), 1);
    let r = &reports[0];
    println!("{}", r.summary());
    // A dragon folds onto itself: some vertices see much less sky; a convex patch sees all.
    assert!(r.vertices > 20_000 && r.settings.rays == 64);
    assert!(r.mean > 0.5 && r.mean < 0.98, "mean AO {}", r.mean);
    assert!(r.min < 0.3, "least AO {}", r.min);
    let after = scene.render_to_image(gl, &pass, W, H, 4).unwrap();
    // Only the ambient term darkens: no pixel gets brighter (pbr.frag clamps the occlusion,
    // which MSAA samples outside a triangle extrapolate), and the picture is darker.
    let lifted: Vec<u8> = before
        .pixels()
        .zip(after.pixels())
        .map(|(b, a)| {
            (0..3)
                .map(|k| a.0[k].saturating_sub(b.0[k]))
                .max()
                .unwrap_or(0)
        })
        .filter(|&d| d > 0)
        .collect();
    let worst = lifted.iter().copied().max().unwrap_or(0);
    println!(
        "{} pixels brighter with AO, by at most {worst}/255",
        lifted.len()
    );
    assert!(lifted.is_empty(), "AO brightened the picture");
    assert!(
        mean_luma(&after) < mean_luma(&before) - 0.2,
        "AO changed too little"
    );
    common::golden::check_image("vertex_ao", &after, &ctx.info().renderer);
    scene.destroy(gl);
    pass.destroy(gl);
}

#[test]
fn bad_vertex_ao_flags_name_the_value_and_the_fix() {
    for (args, want) in [
        (&["--vertex-ao", "-3"][..], "--vertex-ao -3"),
        (&["--vertex-ao", "5000"][..], "--vertex-ao 5000"),
        (
            &["--vertex-ao", "8", "--ao-distance", "0"][..],
            "--ao-distance 0",
        ),
        (
            &["--vertex-ao", "8", "--ao-distance", "nan"][..],
            "--ao-distance NaN",
        ),
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_pbrcl"))
            .arg("render")
            .args(args)
            .arg("-o")
            .arg(std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("bad_vertex_ao.png"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}");
        assert!(
            err.contains(want) && err.contains("fix:"),
            "{args:?}: {err}"
        );
    }
}
