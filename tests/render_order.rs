//! Draw order for the post-transform vertex cache (`gpu_mesh::cache_order`, meshoptimizer):
//! a shuffled mesh and its original reach the same ACMR after ordering, the ordering pays on
//! both, and the picture does not change.

mod common;

use pbrcl::mesh::reorder::{self, Order};
use pbrcl::mesh::{generate, Mesh, RenderVertices, Topology};
use pbrcl::platform::GlContext;
use pbrcl::render::core::gpu_mesh::{
    cache_order, spatial_order, GpuMeshError, OrderStats, PARALLEL_CACHE_ORDER_ABOVE,
};

use common::golden::{compare, MIN_FRACTION};

fn shuffled(mesh: &Mesh, seed: u64) -> Mesh {
    pbrcl::bench::frame::shuffled(mesh, seed)
}

fn flat(m: &Mesh) -> Vec<u32> {
    m.triangles.iter().flatten().copied().collect()
}

/// The ring layout's RCM renumbering of `m`, applied to its triangles as the live path does:
/// renumbered, then sorted by their smallest new corner (so the blocks the parallel cache
/// order works on are spatially local even when the file's face order is random).
fn rcm_indices(m: &Mesh) -> Vec<u32> {
    let topo = Topology::build(m.positions.len(), &m.triangles);
    let perm = reorder::permutation(Order::Rcm, &m.positions, &topo);
    perm.triangles(&m.triangles).into_iter().flatten().collect()
}

fn ordered(mut idx: Vec<u32>, n: usize) -> OrderStats {
    cache_order(&mut idx, n);
    OrderStats::of(&idx, n)
}

/// Same triangles (as sets of corner triples, winding kept) before and after ordering.
fn same_triangles(a: &[u32], b: &[u32]) -> bool {
    let key = |i: &[u32]| {
        let mut t: Vec<[u32; 3]> = i
            .chunks_exact(3)
            .map(|c| {
                // Rotate so the smallest index leads: a rotation keeps the winding.
                let r = (0..3).min_by_key(|&k| c[k]).unwrap();
                [c[r], c[(r + 1) % 3], c[(r + 2) % 3]]
            })
            .collect();
        t.sort_unstable();
        t
    };
    key(a) == key(b)
}

#[test]
fn a_shuffled_mesh_and_its_original_reach_the_same_acmr() {
    let original = generate::torus(300, 120, 1.0, 0.3, 0.01, 3);
    let n = original.positions.len();
    let mixed = shuffled(&original, 11);
    let file = OrderStats::of(&flat(&original), n);
    let raw = OrderStats::of(&flat(&mixed), n);
    let (a, b) = (ordered(flat(&original), n), ordered(flat(&mixed), n));
    // As the live ring path: RCM renumbering, then the cache order.
    let (ra, rb) = (
        ordered(rcm_indices(&original), n),
        ordered(rcm_indices(&mixed), n),
    );
    println!(
        "ACMR file {:.3} shuffled {:.3} -> ordered {:.3} / {:.3}, after RCM {:.3} / {:.3}; \
         overfetch shuffled {:.2} -> after RCM {:.2} / {:.2}",
        file.acmr,
        raw.acmr,
        a.acmr,
        b.acmr,
        ra.acmr,
        rb.acmr,
        raw.overfetch,
        ra.overfetch,
        rb.overfetch
    );
    assert!(
        raw.acmr > 2.0,
        "a shuffled order shades most corners anew: {raw:?}"
    );
    for (x, y) in [(a, b), (ra, rb)] {
        assert!(
            (x.acmr - y.acmr).abs() <= 0.10 * x.acmr.min(y.acmr),
            "{x:?} vs {y:?}"
        );
        assert!(x.acmr < 0.8 && y.acmr < 0.8, "{x:?} {y:?}");
    }
    // The restarts follow the RCM numbering: once renumbered, the shuffled file wins back
    // nearly all the locality the shuffle cost (RCM's start vertex depends on the numbering,
    // and faces of equal smallest corner keep the file's order, so the two differ a little).
    assert!(rb.overfetch < 0.2 * raw.overfetch, "{rb:?} vs {raw:?}");
    let recovered = (raw.overfetch - rb.overfetch) / (raw.overfetch - ra.overfetch);
    assert!(
        recovered >= 0.95,
        "RCM recovers {:.1} % of the shuffle's overfetch: {ra:?} vs {rb:?}",
        100.0 * recovered
    );
    let mut idx = flat(&mixed);
    cache_order(&mut idx, n);
    assert!(same_triangles(&idx, &flat(&mixed)));
    assert_ne!(idx, flat(&mixed));
}

/// The live ring path: the upload's order (spatial sort + cache order, blocked above the
/// threshold), then the RCM renumbering, which renames the indices and keeps their order
/// (`GpuMesh::renumber_welded`). The cache sees the same vertex sequence (ACMR exactly the
/// upload's), and the fetches follow the new numbering as well as a second cache-order pass
/// on the renamed indices would, for a serially and a block-wise ordered mesh.
#[test]
fn renaming_keeps_the_cache_order_and_fetches_as_well_as_a_second_pass() {
    let mut saw_blocked = false;
    for (rings, sides) in [(300, 120), (620, 240)] {
        let mixed = shuffled(&generate::torus(rings, sides, 1.0, 0.3, 0.01, 5), 13);
        let n = mixed.positions.len();
        let pos4: Vec<[f32; 4]> = mixed
            .positions
            .iter()
            .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32, 1.0])
            .collect();
        let mut uploaded = flat(&mixed);
        spatial_order(&mut uploaded, &pos4);
        cache_order(&mut uploaded, n);
        let up = OrderStats::of(&uploaded, n);
        let topo = Topology::build(n, &mixed.triangles);
        let perm = reorder::permutation(Order::Rcm, &mixed.positions, &topo);
        let renamed: Vec<u32> = uploaded
            .iter()
            .map(|&v| perm.old_to_new[v as usize])
            .collect();
        let kept = OrderStats::of(&renamed, n);
        let mut again = renamed.clone();
        cache_order(&mut again, n);
        let again = OrderStats::of(&again, n);
        let blocked = mixed.triangles.len() > PARALLEL_CACHE_ORDER_ABOVE;
        saw_blocked |= blocked;
        println!(
            "{} triangles ({}): upload ACMR {:.3} overfetch {:.2}; renamed ACMR {:.3} \
             overfetch {:.2}; a second pass ACMR {:.3} overfetch {:.2}",
            mixed.triangles.len(),
            if blocked { "blocked" } else { "one pass" },
            up.acmr,
            up.overfetch,
            kept.acmr,
            kept.overfetch,
            again.acmr,
            again.overfetch
        );
        assert_eq!(kept.acmr, up.acmr, "renaming changes what the cache sees");
        assert!(
            kept.overfetch < 0.5 * up.overfetch,
            "the shuffled file's fetches did not follow the RCM numbering: {kept:?} vs {up:?}"
        );
        assert!(
            kept.overfetch <= 1.05 * again.overfetch && kept.acmr <= 1.05 * again.acmr,
            "a second pass would pay: {kept:?} vs {again:?}"
        );
    }
    assert!(saw_blocked, "the larger torus should take the blocked path");
}

/// The default scene's bunny drawn in cache order (the upload's) and in the file's face order
/// gives the same picture: the triangles are the same, only the order of equal-depth ties
/// could differ.
#[test]
fn the_cache_order_leaves_the_image_unchanged() {
    use pbrcl::engine::scene_file;
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let pass = pbrcl::render::PbrPass::new(gl).unwrap();
    let mut ordered_scene = scene_file::default_scene(gl).unwrap();
    let drawn = common::first_mesh(&mut ordered_scene.root)
        .expect("the default scene draws a mesh")
        .read_indices(gl);
    let after = ordered_scene
        .render_to_image(gl, &pass, 320, 240, 4)
        .unwrap();
    let bunny = common::load_asset("bunny.obj");
    let file_order = RenderVertices::build(&bunny).indices;
    assert_ne!(drawn, file_order, "the upload reordered nothing");
    assert!(same_triangles(&drawn, &file_order));
    let mut file_scene = scene_file::default_scene(gl).unwrap();
    let gpu = common::first_mesh(&mut file_scene.root).unwrap();
    gpu.set_uploaded_indices(gl, &file_order).unwrap();
    assert_eq!(gpu.read_indices(gl), file_order);
    // Wrong indices are refused, not drawn.
    let e = gpu.set_uploaded_indices(gl, &file_order[3..]).unwrap_err();
    assert!(
        matches!(e, GpuMeshError::IndexCount { given, .. } if given == file_order.len() - 3),
        "{e:?}"
    );
    assert!(
        e.to_string().contains("indices for an element buffer"),
        "{e}"
    );
    let before = file_scene.render_to_image(gl, &pass, 320, 240, 4).unwrap();
    let differing = before
        .pixels()
        .zip(after.pixels())
        .filter(|(a, b)| a != b)
        .count();
    let (fraction, worst, _) = compare(&after, &before);
    println!("cache order vs file order: {differing} pixels differ, largest |Δ| {worst}/255");
    assert!(fraction >= MIN_FRACTION, "{fraction} {worst}");
    assert!(differing <= 20, "{differing} pixels differ");
    ordered_scene.destroy(gl);
    file_scene.destroy(gl);
    pass.destroy(gl);
}

/// The numbers for the report on the 437k Stanford dragon: file order, shuffled, ordered.
#[test]
#[ignore = "needs assets/big/dragon_vrip.ply.gz (scripts/fetch-assets.sh); prints ACMR/ATVR"]
fn dragon_order_figures() {
    // PBRCL_ROOT where the test binary runs away from its build tree (the GPU machine).
    let path = common::asset("big/dragon_vrip.ply.gz");
    let dragon = Mesh::load(&path).unwrap();
    let n = dragon.positions.len();
    let mixed = shuffled(&dragon, 11);
    let rows = [
        ("file order", OrderStats::of(&flat(&dragon), n)),
        ("shuffled", OrderStats::of(&flat(&mixed), n)),
        ("file, cache order", ordered(flat(&dragon), n)),
        ("shuffled, cache order", ordered(flat(&mixed), n)),
        ("file, RCM + cache order", ordered(rcm_indices(&dragon), n)),
        (
            "shuffled, RCM + cache order",
            ordered(rcm_indices(&mixed), n),
        ),
    ];
    println!("| {n} v | ACMR | ATVR | overfetch (vec4) |");
    for (name, s) in rows {
        println!(
            "| {name} | {:.3} | {:.3} | {:.3} |",
            s.acmr, s.atvr, s.overfetch
        );
    }
    assert!(rows[5].1.acmr < 0.8 && rows[1].1.acmr > 2.0);
}

/// `bench frame --shuffle --index-order file|cache` through the binary: the record names the
/// draw order and its ACMR, and the GL timer reads a positive time.
#[test]
fn bench_frame_records_the_draw_order() {
    let dir = tempfile::tempdir().unwrap();
    let mut acmr = Vec::new();
    for order in ["file", "cache"] {
        let out = dir.path().join(order);
        let o = common::cli::pbrcl(&[
            "bench",
            "frame",
            "sphere:4",
            "--shuffle",
            "--index-order",
            order,
            "--frames",
            "3",
            "--warmup",
            "1",
            "--width",
            "64",
            "--height",
            "36",
            "--device",
            "pocl",
            "--out",
            out.to_str().unwrap(),
        ]);
        let stdout = common::cli::success_stdout(&o, order);
        assert!(stdout.contains("draw order: "), "{stdout}");
        let text = std::fs::read_to_string(out.join("frame.json")).unwrap();
        let r: serde_json::Value = serde_json::from_str(&text).unwrap();
        let r = &r[0];
        assert_eq!(r["shuffled"], true);
        assert_eq!(r["index_order"], order);
        assert!(
            r["gl_render_on_ms"]["median"].as_f64().unwrap() > 0.0,
            "{r}"
        );
        acmr.push(r["draw_order"]["acmr"].as_f64().unwrap());
    }
    assert!(
        acmr[0] > 2.0 && acmr[1] < 1.0,
        "file vs cache ACMR: {acmr:?}"
    );
}
