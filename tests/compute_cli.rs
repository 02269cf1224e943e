//! `pbrcl compute` and `smooth --mask` as a user runs them (PoCL): the fields written as PLY
//! vertex properties read back bit for bit, refusals that say what to do, and a mask that
//! pins the boundary giving `--pin-boundary`'s mesh.

mod common;

use std::path::PathBuf;

use common::cli::{assert_clean_failure, json_of, pbrcl};
use pbrcl::compute::user::plain::{self, PlainJob};
use pbrcl::compute::user::UserKernelSpec;
use pbrcl::compute::ClContext;
use pbrcl::mesh::{self, generate, Mesh, Topology, VertexProperty};

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("pbrcl-compute-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn example(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("kernels/examples")
        .join(name)
        .display()
        .to_string()
}

#[test]
fn compute_writes_the_field_as_ply_properties_that_read_back_bit_for_bit() {
    let out = dir().join("curvature.ply");
    let o = pbrcl(&[
        "compute",
        "--kernel",
        &example("gaussian_curvature.cl"),
        "--device",
        "pocl",
        "-o",
        out.to_str().unwrap(),
        "--json",
    ]);
    let j = json_of(&o, "compute --json");
    let written = Mesh::load(&out).expect("the output loads");
    let quality = written.vertex_property("quality").expect("quality");
    let field = written.vertex_property("field").expect("field");
    // The same run in-process: the file holds its field bit for bit, in the input's order.
    let input = mesh::default_mesh();
    let ctx = ClContext::new(&common::pocl()).unwrap();
    let want = plain::run(
        &ctx,
        &input,
        &PlainJob {
            specs: &[UserKernelSpec::new(example("gaussian_curvature.cl"))],
            smoothing: None,
            frames: 1,
            weights: None,
        },
    )
    .unwrap()
    .field
    .unwrap();
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&quality.values), bits(&want));
    assert_eq!(bits(&field.values), bits(&want));
    assert_eq!(written.positions.len(), input.positions.len());
    assert_eq!(written.triangles, input.triangles);
    let sum: f64 = want.iter().map(|&x| x as f64).sum();
    let stats = &j["fields"][0];
    assert_eq!(stats[0], "field");
    assert!(
        (stats[1]["sum"].as_f64().unwrap() - sum).abs() < 1e-9,
        "{j}"
    );
    assert_eq!(stats[1]["nan_count"], 0);
    for k in [
        "read_ms",
        "topology_ms",
        "program_build_ms",
        "kernels_ms",
        "read_back_ms",
        "write_ms",
        "total_ms",
    ] {
        assert!(j["stages"][k].as_f64().is_some(), "stage {k}: {j}");
    }
}

#[test]
fn compute_refuses_obj_output_with_the_fix() {
    let o = pbrcl(&[
        "compute",
        "--kernel",
        &example("heat.cl"),
        "-o",
        dir().join("x.obj").to_str().unwrap(),
    ]);
    assert_clean_failure(&o, &["x.obj", "PLY vertex properties", ".ply"]);
}

/// A height field with a `mask` property: uchar 0 on the open boundary, 255 inside.
fn masked_input(tag: &str, values: impl Fn(usize, bool) -> f32, file_type: &str) -> PathBuf {
    let mut m = generate::height_field(20, 0.05, 4);
    let t = Topology::build(m.positions.len(), &m.triangles);
    let b = t.boundary_vertices(&m.triangles);
    m.vertex_properties.push(VertexProperty {
        name: "mask".into(),
        values: (0..m.positions.len()).map(|i| values(i, b[i])).collect(),
        file_type: file_type.into(),
    });
    let p = dir().join(format!("masked-{tag}-{file_type}.ply"));
    let normals = vec![[0.0, 0.0, 1.0]; m.positions.len()];
    pbrcl::output::MeshOutput::create(&p)
        .unwrap()
        .commit(&m, &m.positions, &normals, "test input")
        .unwrap();
    p
}

#[test]
fn a_mask_pinning_the_boundary_is_pin_boundary_from_the_command_line() {
    let input = masked_input(
        "pin",
        |_, boundary| if boundary { 0.0 } else { 1.0 },
        "float",
    );
    let (a, b) = (dir().join("masked.ply"), dir().join("pinned.ply"));
    let run = |extra: &[&str], out: &PathBuf| {
        let mut args = vec![
            "smooth",
            input.to_str().unwrap(),
            "-n",
            "20",
            "--device",
            "pocl",
            "--layout",
            "csr",
            "-o",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = pbrcl(&args);
        common::cli::success_stdout(&o, "smooth")
    };
    let masked = run(&["--mask", "mask"], &a);
    assert!(masked.contains("conservative"), "{masked}");
    run(&["--pin-boundary"], &b);
    let (ma, mb) = (Mesh::load(&a).unwrap(), Mesh::load(&b).unwrap());
    assert_eq!(
        ma.positions, mb.positions,
        "--mask = --pin-boundary, bit for bit"
    );
}

#[test]
fn bad_masks_are_refused_before_any_work() {
    let input = masked_input("bad", |i, _| if i == 7 { 1.5 } else { 0.5 }, "float");
    let o = pbrcl(&[
        "smooth",
        input.to_str().unwrap(),
        "--mask",
        "mask",
        "--device",
        "pocl",
    ]);
    assert_clean_failure(&o, &["--mask mask", "vertex 7", "1.5"]);
    let o = pbrcl(&[
        "smooth",
        input.to_str().unwrap(),
        "--mask",
        "nope",
        "--device",
        "pocl",
    ]);
    assert_clean_failure(&o, &["--mask nope", "it has: mask"]);
}

/// `compute SCENE.toml`: the mesh and kernels of the scene's one `[[actor.compute]]` actor
/// (kernel paths relative to the scene) give the same field as the mesh and `--kernel`.
#[test]
fn compute_of_a_scene_runs_its_actors_kernels() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let scene = root.join("assets/scenes/smoothing_and_kernels.toml");
    let from_scene = dir().join("scene.ply");
    let o = pbrcl(&[
        "compute",
        scene.to_str().unwrap(),
        "--device",
        "pocl",
        "-o",
        from_scene.to_str().unwrap(),
    ]);
    let stdout = common::cli::success_stdout(&o, "compute SCENE");
    assert!(stdout.contains("mean_curvature"), "{stdout}");
    // The scene's mesh is the embedded bunny, its kernel mean_curvature with cotangent = 0.
    let from_args = dir().join("args.ply");
    let o = pbrcl(&[
        "compute",
        "--kernel",
        &example("mean_curvature.cl"),
        "--param",
        "cotangent=0",
        "--device",
        "pocl",
        "-o",
        from_args.to_str().unwrap(),
    ]);
    common::cli::success_stdout(&o, "compute --kernel");
    let a = Mesh::load(&from_scene).unwrap();
    let b = Mesh::load(&from_args).unwrap();
    let bits = |m: &Mesh| {
        m.vertex_property("field")
            .expect("field")
            .values
            .iter()
            .map(|x| x.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.positions, b.positions);
}

#[test]
fn compute_of_a_scene_refuses_what_it_cannot_pick() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let out = dir().join("refused.ply");
    // Two actors with kernels: which mesh to write is the user's choice.
    let two = root.join("assets/scenes/user_kernels.toml");
    let o = pbrcl(&[
        "compute",
        two.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_clean_failure(&o, &["user_kernels.toml", "2 actors", "[[actor.compute]]"]);
    // No kernels anywhere and no --kernel.
    let none = root.join("assets/scenes/default.toml");
    let o = pbrcl(&[
        "compute",
        none.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_clean_failure(
        &o,
        &["default.toml", "no actor has [[actor.compute]]", "--kernel"],
    );
    assert!(!out.exists());
}
