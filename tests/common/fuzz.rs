//! What the mesh-reader fuzz tests share (fuzz_ply, fuzz_gltf): the runner's configuration and
//! the check every mutated file must pass — it loads to finite positions and in-range indices,
//! or it is refused with an error that names the file and gives a fix.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

use pbrcl::mesh::{Mesh, MeshError};

/// `PROPTEST_CASES` cases (default `default_cases`) from the fixed seed `seed`, no
/// persistence file: CI reruns the same cases.
pub fn runner(default_cases: u32, seed: u8) -> TestRunner {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default_cases);
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(
        config,
        TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]),
    )
}

/// A loaded mesh is finite with in-range triangles; a refusal starts with `name` and has a fix.
pub fn check_loaded(loaded: &Result<Mesh, MeshError>, name: &str) -> Result<(), TestCaseError> {
    match loaded {
        Ok(m) => {
            for p in &m.positions {
                prop_assert!(p.iter().all(|x| x.is_finite()), "{name}: {p:?}");
            }
            for t in &m.triangles {
                prop_assert!(t.iter().all(|&i| (i as usize) < m.positions.len()));
            }
        }
        Err(e) => {
            let s = e.to_string();
            prop_assert!(s.starts_with(name), "{s}");
            prop_assert!(s.contains("\n  fix: "), "{s}");
        }
    }
    Ok(())
}
