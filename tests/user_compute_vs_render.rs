//! The GL-free path (`compute::user::plain`, what `pbrcl compute` runs) against the
//! renderer's (`UserCompute` on the GL buffers, what `render --kernel` runs) on PoCL +
//! llvmpipe: the same kernels on the same frames leave the same field, bit for bit, with and
//! without Taubin before them.

mod common;

use std::path::PathBuf;

use pbrcl::compute::user::plain::{self, PlainJob, PlainSmoothing};
use pbrcl::compute::user::{Clock, ParamValue, UserKernelSpec};
use pbrcl::compute::{ClContext, DeviceChoice};
use pbrcl::engine::components::{ComputeRequest, SmoothingSettings, UserCompute};
use pbrcl::interop::InteropChoice;
use pbrcl::mesh::{generate, Mesh};
use pbrcl::params::{Layout, SmoothingParams};
use pbrcl::platform::GlContext;
use pbrcl::render::GpuMesh;

fn curvature() -> UserKernelSpec {
    let mut s = UserKernelSpec::new(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("kernels/examples/mean_curvature.cl"),
    );
    s.params.insert("cotangent".into(), ParamValue::Int(1));
    s
}

fn params() -> SmoothingParams {
    SmoothingParams {
        layout: Layout::Csr,
        ..SmoothingParams::DEFAULT
    }
}

/// The field after `frames` frames through the GL buffers (smoothed for `smooth` of them).
fn through_gl(mesh: &Mesh, smooth: usize, frames: u32) -> Vec<f32> {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let mut gpu = GpuMesh::upload(gl, mesh).unwrap();
    let request = ComputeRequest {
        specs: vec![curvature()],
        ..Default::default()
    };
    let mut c = if smooth > 0 {
        let settings = SmoothingSettings {
            params: params(),
            ..Default::default()
        };
        UserCompute::with_smoothing(
            &ctx,
            &mut gpu,
            &request,
            settings,
            InteropChoice::Auto,
            DeviceChoice::Pocl,
        )
        .unwrap()
    } else {
        UserCompute::new(
            &ctx,
            &mut gpu,
            &request,
            InteropChoice::Auto,
            DeviceChoice::Pocl,
        )
        .unwrap()
    };
    for frame in 0..frames {
        if frame as usize == smooth {
            if let Some(s) = c.smoothing_mut() {
                s.set_enabled(false);
            }
        }
        c.step(gl, Clock::fixed(frame)).unwrap();
    }
    assert!(c.take_errors().is_empty());
    let f = c.stages().read_field(c.chain()).unwrap().expect("a field");
    c.destroy(gl);
    f
}

fn plain_field(mesh: &Mesh, smooth: usize, frames: usize) -> Vec<f32> {
    let ctx = ClContext::new(&common::pocl()).expect("PoCL");
    plain::run(
        &ctx,
        mesh,
        &PlainJob {
            specs: &[curvature()],
            smoothing: (smooth > 0).then_some(PlainSmoothing {
                params: params(),
                frames: smooth,
            }),
            frames,
            weights: None,
        },
    )
    .expect("plain run")
    .field
    .expect("a field")
}

#[test]
fn compute_and_render_kernel_leave_the_same_field_bit_for_bit() {
    let mesh = generate::noisy_sphere(3, 1.0, 0.05, 21);
    for (smooth, frames) in [(0, 3), (6, 8)] {
        let a = through_gl(&mesh, smooth, frames as u32);
        let b = plain_field(&mesh, smooth, frames);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let diff: Vec<(usize, f32, f32)> = a
            .iter()
            .zip(&b)
            .enumerate()
            .filter(|(_, (x, y))| x.to_bits() != y.to_bits())
            .map(|(i, (x, y))| (i, *x, *y))
            .collect();
        eprintln!(
            "{} of {} differ: {:?}",
            diff.len(),
            a.len(),
            &diff[..diff.len().min(5)]
        );
        assert!(
            bits(&a) == bits(&b),
            "--smooth {smooth}, {frames} frames: the fields differ"
        );
    }
}
