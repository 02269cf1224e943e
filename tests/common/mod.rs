//! Shared test helpers.
#![allow(dead_code)]

pub mod golden;

use pbrcl::compute::{device, DeviceChoice, DeviceInfoSummary};

/// The PoCL device the test command installs (`make test` installs `pocl-opencl-icd`).
/// A missing device fails the test with the fix, rather than skipping silently.
pub fn pocl() -> DeviceInfoSummary {
    match device::choose(DeviceChoice::Pocl) {
        Ok(Some(d)) => d,
        other => panic!(
            "these tests need PoCL (`apt-get install pocl-opencl-icd`, or run `make test`, which installs it): {:?}",
            other.err().map(|e| e.to_string())
        ),
    }
}

/// Largest per-vertex distance between two point sets.
pub fn max_deviation(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

/// Largest angle (radians) between corresponding unit vectors.
pub fn max_angle(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| {
            let d = (p[0] * q[0] + p[1] * q[1] + p[2] * q[2]).clamp(-1.0, 1.0);
            let c = [
                p[1] * q[2] - p[2] * q[1],
                p[2] * q[0] - p[0] * q[2],
                p[0] * q[1] - p[1] * q[0],
            ];
            (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt().atan2(d)
        })
        .fold(0.0, f64::max)
}

/// `assets/NAME` of the checkout: `PBRCL_ROOT` where the test binary runs away from the tree it
/// was built in (scripts/device/ignored-tests.sh on the GPU machine), else the build's own.
pub fn asset(name: &str) -> std::path::PathBuf {
    std::env::var_os("PBRCL_ROOT")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into())
        .join("assets")
        .join(name)
}
