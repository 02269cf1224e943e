//! The chain's seam for clients (user kernels, the benchmarks' fan layout), on PoCL: an
//! external kernel on the chain's queue, profiled under its name; `recompute_normals` on its
//! own; the topology uploaded on demand, only what is missing; and one chain for both layouts
//! giving the results `smoothing::run` gives.

mod common;

use pbrcl::compute::chain::MeshInput;
use pbrcl::compute::{program, Chain, ChainConfig, ClContext, ComputeError, Strategy};
use pbrcl::mesh::{generate, Topology};
use pbrcl::params::{Layout, Method, NormalWeighting, Precision, SmoothingParams, Weights};
use pbrcl::smoothing::{self, SmoothJob};

/// Doubles every position: reads the current buffer, writes the other.
const SCALE: &str =
    "__kernel void scale2(__global const real4* in, __global real4* out, const uint n)
{ const uint i = get_global_id(0); if (i < n) out[i] = (real)2 * in[i]; }";

fn config(layout: Layout) -> ChainConfig {
    ChainConfig {
        precision: Precision::F32,
        weights: Weights::Uniform,
        normal_weighting: NormalWeighting::Area,
        strategy: Strategy {
            order: pbrcl::mesh::reorder::Order::None,
            ..Strategy::of(layout)
        },
    }
}

#[test]
fn an_external_kernel_runs_on_the_chains_state_and_is_profiled_by_name() {
    let ctx = ClContext::new(&common::pocl()).unwrap();
    let m = generate::icosphere(3, 1.0);
    let topo = Topology::build(m.positions.len(), &m.triangles);
    let input = MeshInput {
        positions: &m.positions,
        centre: [0.0; 3],
        triangles: &m.triangles,
        topology: &topo,
        pinned: None,
    };
    for layout in [Layout::Csr, Layout::Ring] {
        let mut c = Chain::new(&ctx, input, config(layout)).unwrap();
        let text = program::join(&[program::COMMON]) + SCALE;
        let p =
            program::build_text(c.cl(), &text, &program::build_options(Precision::F32)).unwrap();
        let k = program::kernel(&p, "scale2").unwrap();
        let (cur, other) = c
            .positions_buffers()
            .expect("a smoothing chain has its pong");
        ocl::core::set_kernel_arg(&k, 0, ocl::core::ArgVal::mem(cur)).unwrap();
        ocl::core::set_kernel_arg(&k, 1, ocl::core::ArgVal::mem(other)).unwrap();
        ocl::core::set_kernel_arg(
            &k,
            2,
            ocl::core::ArgVal::scalar(&(m.positions.len() as u32)),
        )
        .unwrap();
        c.enqueue_external("scale", &k, m.positions.len()).unwrap();
        c.advance();
        // Normals on their own, after the client moved the positions.
        c.recompute_normals().unwrap();
        c.finish().unwrap();
        let t = c.timings();
        assert_eq!(t.external("scale").len(), 1, "{layout:?}");
        assert!(t.external("other").is_empty());
        assert!(t.laplacian_ms.is_empty());
        assert_eq!(t.normals_ms().len(), 1);
        let p = c.read_positions().unwrap();
        for (q, r) in p.iter().zip(&m.positions) {
            for k in 0..3 {
                assert!(
                    (q[k] - 2.0 * r[k]).abs() < 1e-6,
                    "{layout:?}: {q:?} vs {r:?}"
                );
            }
        }
        // Normals of a doubled sphere still point outwards.
        let n = c.read_normals().unwrap();
        assert!(n
            .iter()
            .zip(&m.positions)
            .all(|(a, b)| a[0] * b[0] + a[1] * b[1] + a[2] * b[2] > 0.9));
    }
}

#[test]
fn the_topology_is_uploaded_on_demand_and_only_what_is_missing() {
    let ctx = ClContext::new(&common::pocl()).unwrap();
    let m = generate::icosphere(2, 1.0);
    let topo = Topology::build(m.positions.len(), &m.triangles);
    let input = MeshInput {
        positions: &m.positions,
        centre: [0.0; 3],
        triangles: &m.triangles,
        topology: &topo,
        pinned: None,
    };
    // csr holds every CSR already: nothing is added.
    let mut csr = Chain::new(&ctx, input, config(Layout::Csr)).unwrap();
    let before = csr.buffers().len();
    let t = csr.upload_topology(&topo, &m.triangles).unwrap();
    assert!(t.csr().is_some() && t.faces().is_some() && t.triangles().is_some());
    assert_eq!(csr.buffers().len(), before);
    // The ring holds only its rows: the 1-ring, vertex→face CSR and faces are added once.
    let mut ring = Chain::new(&ctx, input, config(Layout::Ring)).unwrap();
    assert!(ring.topology().csr().is_none() && ring.topology().faces().is_none());
    let before = ring.device_bytes();
    ring.upload_topology(&topo, &m.triangles).unwrap();
    let added = ring.device_bytes() - before;
    let expected = 4
        * (topo.neighbour_offsets.len()
            + topo.neighbours.len()
            + topo.face_offsets.len()
            + topo.faces.len()
            + 3 * m.triangles.len()) as u64;
    assert_eq!(added, expected);
    ring.upload_topology(&topo, &m.triangles).unwrap();
    assert_eq!(ring.device_bytes() - before, expected, "uploaded twice");
    // Another mesh's topology is refused.
    let other = Topology::build(3, &[[0, 1, 2]]);
    assert!(matches!(
        ring.upload_topology(&other, &[[0, 1, 2]]),
        Err(ComputeError::NotAvailable { .. })
    ));
    // A ring chain cannot take pinned rows.
    let pinned = Chain::new(
        &ctx,
        MeshInput {
            pinned: Some(&topo),
            ..input
        },
        config(Layout::Ring),
    );
    assert!(matches!(pinned, Err(ComputeError::RingCannotPin)));
}

#[test]
fn one_chain_type_gives_what_smoothing_run_gives_in_both_layouts() {
    let dev = common::pocl();
    let ctx = ClContext::new(&dev).unwrap();
    let m = generate::noisy_sphere(3, 1.0, 0.01, 5);
    for layout in [Layout::Csr, Layout::Ring] {
        let job = SmoothJob::new(
            SmoothingParams {
                layout,
                ..Default::default()
            },
            7,
        );
        let out = smoothing::run(&m, &job, Some(&dev)).unwrap();
        let mut c = smoothing::chain_for_job(&ctx, &m, &job).unwrap();
        assert_eq!(c.layout(), layout);
        c.iterate(Method::DEFAULT, 7).unwrap();
        c.recompute_normals().unwrap();
        assert_eq!(c.read_positions().unwrap(), out.positions, "{layout:?}");
        assert_eq!(c.read_normals().unwrap(), out.normals, "{layout:?}");
        assert_eq!(c.timings().laplacian_ms.len(), 14);
    }
}
