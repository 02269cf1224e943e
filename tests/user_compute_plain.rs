//! The user kernels on plain CL buffers (`compute::user::plain`, what `pbrcl compute` runs)
//! on PoCL, and ABI 2's `smooth_weight`: a kernel steers the next Taubin steps, and a
//! weight outside [0, 1] stops it with its frame undone.

mod common;

use std::path::PathBuf;

use pbrcl::compute::user::plain::{self, PlainJob, PlainOutput, PlainSmoothing};
use pbrcl::compute::user::UserKernelSpec;
use pbrcl::compute::ClContext;
use pbrcl::mesh::{generate, Mesh};
use pbrcl::params::{Layout, SmoothingParams};

fn write_kernel(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pbrcl-plain-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Pins the even vertices from the first frame's kernel on (w = 0), the odd ones smooth.
const PIN_EVEN: &str = r#"#include "pbrcl_user.h"
__kernel void pin_even(__global float* smooth_weight, __global float* field, const uint vertex_count)
{
    const uint i = get_global_id(0);
    if (i >= vertex_count) return;
    smooth_weight[i] = (i % 2 == 0) ? 0.0f : 1.0f;
    field[i] = smooth_weight[i];
}
"#;

fn run(mesh: &Mesh, kernel: &PathBuf, smooth: usize, frames: usize) -> PlainOutput {
    let ctx = ClContext::new(&common::pocl()).expect("PoCL");
    plain::run(
        &ctx,
        mesh,
        &PlainJob {
            specs: &[UserKernelSpec::new(kernel)],
            smoothing: (smooth > 0).then_some(PlainSmoothing {
                params: SmoothingParams {
                    layout: Layout::Csr,
                    ..SmoothingParams::DEFAULT
                },
                frames: smooth,
            }),
            frames,
            weights: None,
        },
    )
    .expect("plain run")
}

#[test]
fn a_kernel_pins_vertices_through_smooth_weight() {
    let mesh = generate::noisy_sphere(3, 1.0, 0.05, 3);
    let k = write_kernel("pin_even.cl", PIN_EVEN);
    // Frame 0 smooths everything (the weights start at 1), then its kernel pins the evens:
    // after 12 frames they are where one frame left them, bit for bit.
    let one = run(&mesh, &k, 1, 1);
    let many = run(&mesh, &k, 12, 12);
    assert!(many.failures.is_empty(), "{:?}", many.failures);
    let mut odd_moved = 0;
    for i in 0..mesh.positions.len() {
        if i % 2 == 0 {
            assert_eq!(
                many.positions[i], one.positions[i],
                "pinned vertex {i} moved"
            );
        } else if many.positions[i] != one.positions[i] {
            odd_moved += 1;
        }
    }
    assert!(
        odd_moved > mesh.positions.len() / 3,
        "{odd_moved} free vertices moved"
    );
    let w = many.smooth_weight.expect("the weights are read back");
    assert!(w.iter().enumerate().all(|(i, &x)| x == (i % 2) as f32));
    assert_eq!(many.field.expect("a field"), w);
}

#[test]
fn a_weight_outside_the_unit_interval_stops_the_kernel_and_undoes_its_frame() {
    let mesh = generate::icosphere(2, 1.0);
    let k = write_kernel(
        "bad_weight.cl",
        r#"#include "pbrcl_user.h"
__kernel void bad_weight(__global float* smooth_weight, const uint vertex_count, const uint frame)
{
    const uint i = get_global_id(0);
    if (i >= vertex_count) return;
    smooth_weight[i] = (frame == 3 && i == 5) ? 2.0f : 0.5f;
}
"#,
    );
    let out = run(&mesh, &k, 6, 6);
    assert_eq!(out.failures.len(), 1, "{:?}", out.failures);
    let msg = &out.failures[0];
    assert!(
        msg.contains("vertex 5")
            && msg.contains("(frame 3)")
            && msg.contains("smooth_weight outside [0, 1]")
            && msg.contains("bad_weight.cl"),
        "{msg}"
    );
    let w = out.smooth_weight.expect("weights");
    assert!(
        w.iter().all(|&x| x == 0.5),
        "the bad weight was rolled back"
    );
}

#[test]
fn an_abi1_kernel_runs_unchanged_and_the_weights_stay_off() {
    let mesh = generate::icosphere(2, 1.0);
    let k = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("kernels/examples/heat.cl");
    let ctx = ClContext::new(&common::pocl()).expect("PoCL");
    let mut spec = UserKernelSpec::new(&k);
    spec.params
        .insert("seed".into(), pbrcl::compute::user::ParamValue::Int(0));
    spec.params
        .insert("rate".into(), pbrcl::compute::user::ParamValue::Float(0.5));
    let out = plain::run(
        &ctx,
        &mesh,
        &PlainJob {
            specs: &[spec],
            smoothing: None,
            frames: 20,
            weights: None,
        },
    )
    .expect("heat");
    assert!(
        out.smooth_weight.is_none(),
        "no weight buffer for an ABI 1 kernel"
    );
    let f = out.field.expect("a field");
    assert_eq!(f[0], 1.0);
    assert!(f.iter().filter(|&&x| x > 0.0).count() > 20, "heat spread");
    let d = common::max_deviation(&out.positions, &mesh.positions);
    assert!(
        d < 1e-6,
        "a field-only kernel leaves the mesh in place ({d:e})"
    );
}
