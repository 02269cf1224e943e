//! Fuzz (issue 5): OBJ text → `obj::parse` → `Topology` → one smoothing step (the float64
//! reference and PoCL float32), over generated near-OBJ text: valid lines mixed with NaN/Inf,
//! huge and malformed numbers, zero/negative/out-of-range indices, slashes, junk, NUL bytes,
//! BOMs and CRLF. Properties: no panic; a loaded mesh has finite coordinates and in-range
//! indices, and one step keeps every position and normal finite; a refusal names the file
//! and says how to fix it.
//!
//! CI runs `PROPTEST_CASES` cases (default 64) from a fixed seed. The long run:
//! `PBRCL_FUZZ_SECONDS=600 cargo test --release --test fuzz_obj -- --nocapture`
//! (random seeds, batches of `PROPTEST_CASES` until the time is up). The corpus is the seed
//! list below plus proptest's own regressions file, if a failure is ever found.

mod common;

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

static SMOOTHED: AtomicUsize = AtomicUsize::new(0);
static WITH_FACES: AtomicUsize = AtomicUsize::new(0);
static REFUSED: AtomicUsize = AtomicUsize::new(0);

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

use pbrcl::compute::chain::MeshInput;
use pbrcl::compute::{Chain, ChainConfig, ClContext, Precision};
use pbrcl::mesh::{obj, reference, Topology};
use pbrcl::params::Layout;
use pbrcl::params::{Method, NormalWeighting, Weights};

/// Hand-picked seeds: each once broke (or nearly broke) some OBJ reader.
const SEEDS: &[&[u8]] = &[
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    b"v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf -3 -2 -1",
    b"\xef\xbb\xbfv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2/2 3/3\n",
    b"v 1e18 0 0\nv -1e18 0 0\nv 0 1e18 0\nf 1 2 3\n",
    b"v 1.1e18 0 0\n",
    b"v 0 0 0\nf 1 1 1\n",
    b"f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n",
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 1 2 3 1 2 3\n",
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1//1 2//1 3//1\n",
    b"v\nf\nvt\nvn\n",
    b"v 0 0 0 1\nv 1 0 0 1\nv 0 1 0 1\nf 1 2 3\n",
    b"\xff\xfev\x00 \x000\x00",
    b"v 3.1+e2 0 0\n",
];

fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        200 => (-10.0f64..10.0).prop_map(|x| format!("{x}")),
        10 => (-1e6f64..1e6).prop_map(|x| format!("{x:e}")),
        3 => (-1e30f64..1e30).prop_map(|x| format!("{x:e}")),
        3 => prop::sample::select(vec![
            "0", "-0", "nan", "NaN", "inf", "-inf", "1e999", "1e18", "1.0000001e18", "1e-320",
            "3.1+e2", "+1.e+2", ".5", "5.", "0x10", "", "1,5", "abc", "١٢",
        ])
        .prop_map(str::to_owned),
    ]
}

fn index() -> impl Strategy<Value = String> {
    let i = prop_oneof![
        120 => (1i64..9).prop_map(|i| i.to_string()),
        30 => (-4i64..0).prop_map(|i| i.to_string()),
        4 => (9i64..40).prop_map(|i| i.to_string()),
        1 => Just("0".to_string()),
        2 => prop::sample::select(vec!["4294967296", "4294967295", "99999999999999999999", "x", "", "-0"])
            .prop_map(str::to_owned),
    ];
    (
        i,
        prop_oneof![20 => Just(None), 1 => (0u8..3).prop_map(Some)],
        1i64..6,
    )
        .prop_map(|(v, slash, t)| match slash {
            None => v,
            Some(0) => format!("{v}/{t}"),
            Some(1) => format!("{v}//{t}"),
            _ => format!("{v}/{t}/{t}"),
        })
}

fn line() -> impl Strategy<Value = Vec<u8>> {
    let text = prop_oneof![
        60 => prop::collection::vec(number(), 3..=3).prop_map(|n| format!("v {}", n.join(" "))),
        1 => prop::collection::vec(number(), 0..6).prop_map(|n| format!("v {}", n.join(" "))),
        2 => prop::collection::vec(number(), 2..=2).prop_map(|n| format!("vt {}", n.join(" "))),
        2 => prop::collection::vec(number(), 3..=3).prop_map(|n| format!("vn {}", n.join(" "))),
        50 => prop::collection::vec(index(), 3..6).prop_map(|c| format!("f {}", c.join(" "))),
        1 => prop::collection::vec(index(), 0..9).prop_map(|c| format!("f {}", c.join(" "))),
        4 => prop::sample::select(vec![
            "", "# comment", "o thing", "g a b", "s 1", "s off", "l 1 2", "p 1", "usemtl m",
            "mtllib none.mtl", "curv 0 1 1 2", "\t", "   v 0 0 0   ", "f", "vp 0.5",
        ])
        .prop_map(str::to_owned),
    ];
    let junk = prop::collection::vec(any::<u8>(), 0..12);
    let ending = prop_oneof![
        30 => Just("\n"),
        5 => Just("\r\n"),
        1 => Just("\r"),
        1 => Just(""),
    ];
    prop_oneof![
        300 => (text, ending).prop_map(|(t, e)| format!("{t}{e}").into_bytes()),
        1 => junk,
    ]
}

/// A line that is valid on its own (its indices may still point past the last `v`).
fn clean_line() -> impl Strategy<Value = Vec<u8>> {
    let n = || (-10.0f64..10.0).prop_map(|x| format!("{x}"));
    let i = || prop_oneof![4 => (1i64..9).prop_map(|i| i.to_string()), 1 => (-4i64..0).prop_map(|i| i.to_string())];
    prop_oneof![
        3 => (n(), n(), n()).prop_map(|(x, y, z)| format!("v {x} {y} {z}\n").into_bytes()),
        2 => prop::collection::vec(i(), 3..6).prop_map(|c| format!("f {}\n", c.join(" ")).into_bytes()),
        1 => Just(b"# comment\n".to_vec()),
    ]
}

fn obj_bytes() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        1 => dirty_obj_bytes().boxed(),
        1 => (
            prop::collection::vec(clean_line(), 0..60),
            prop::collection::vec((-10.0f64..10.0, -10.0f64..10.0, -10.0f64..10.0), 8..12),
            prop::collection::vec((any::<prop::sample::Index>(), line()), 0..3),
        )
            .prop_map(|(mut lines, head, dirt)| {
                // Enough `v` lines up front that relative indices resolve.
                let mut all: Vec<Vec<u8>> = head
                    .into_iter()
                    .map(|(x, y, z)| format!("v {x} {y} {z}\n").into_bytes())
                    .collect();
                all.append(&mut lines);
                let mut lines = all;
                for (at, l) in dirt {
                    let k = at.index(lines.len() + 1);
                    lines.insert(k, l);
                }
                lines.concat()
            })
            .boxed(),
    ]
}

fn dirty_obj_bytes() -> impl Strategy<Value = Vec<u8>> {
    (
        prop_oneof![
            30 => Just(None),
            1 => prop::sample::select(vec![
                &b"\xef\xbb\xbf"[..],
                &b"\xff\xfe"[..],
                &b"\xfe\xff"[..],
            ])
            .prop_map(Some),
        ],
        prop::collection::vec(line(), 0..60),
    )
        .prop_map(|(bom, lines)| {
            let mut v = bom.map(<[u8]>::to_vec).unwrap_or_default();
            for l in lines {
                v.extend(l);
            }
            v
        })
}

/// The path under test: parse → topology → one Taubin iteration on the reference and on
/// the device, plus normals.
fn check(ctx: &ClContext, bytes: &[u8]) -> Result<(), TestCaseError> {
    let path = Path::new("fuzz.obj");
    let mesh = match obj::parse(&mut &bytes[..], path, None) {
        Ok(m) => {
            SMOOTHED.fetch_add(1, Ordering::Relaxed);
            if !m.triangles.is_empty() {
                WITH_FACES.fetch_add(1, Ordering::Relaxed);
            }
            m
        }
        Err(e) => {
            REFUSED.fetch_add(1, Ordering::Relaxed);
            let msg = e.to_string();
            prop_assert!(msg.starts_with("fuzz.obj"), "{msg}");
            prop_assert!(msg.contains("fix: ") && !e.fix.trim().is_empty(), "{msg}");
            return Ok(());
        }
    };
    let n = mesh.positions.len();
    prop_assert!(mesh.positions.iter().flatten().all(|x| x.is_finite()));
    prop_assert!(mesh.triangles.iter().flatten().all(|&i| (i as usize) < n));
    let t = Topology::build(n, &mesh.triangles);
    let c = mesh.centre();
    let p: Vec<[f64; 3]> = mesh
        .positions
        .iter()
        .map(|&q| pbrcl::mesh::sub(q, c))
        .collect();
    for weights in [Weights::Uniform, Weights::Distance] {
        let mut out = p.clone();
        reference::smooth(
            &t,
            weights,
            Method::Taubin {
                lambda: 0.5,
                mu: -0.53,
            },
            1,
            &mut out,
        );
        prop_assert!(out.iter().flatten().all(|x| x.is_finite()), "{weights:?}");
        let normals = reference::vertex_normals(&out, &mesh.triangles, &t, NormalWeighting::Angle);
        prop_assert!(normals.iter().flatten().all(|x| x.is_finite()));
    }
    let mut s = Chain::new(
        ctx,
        MeshInput {
            positions: &mesh.positions,
            centre: c,
            triangles: &mesh.triangles,
            topology: &t,
            pinned: None,
        },
        ChainConfig {
            precision: Precision::F32,
            weights: Weights::Uniform,
            normal_weighting: NormalWeighting::Area,
            strategy: pbrcl::compute::Strategy::of(Layout::Csr),
        },
    )
    .map_err(|e| TestCaseError::fail(e.to_string()))?;
    s.iterate(
        Method::Taubin {
            lambda: 0.5,
            mu: -0.53,
        },
        1,
    )
    .map_err(|e| TestCaseError::fail(e.to_string()))?;
    s.recompute_normals()
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let (pos, nrm) = s
        .read_raw_f32()
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert!(pos.iter().chain(&nrm).all(|x| x.is_finite()));
    Ok(())
}

#[test]
fn fuzz_obj_to_topology_to_one_smoothing_step() {
    let dev = common::pocl();
    let ctx = ClContext::new(&dev).unwrap();
    for seed in SEEDS {
        check(&ctx, seed)
            .unwrap_or_else(|e| panic!("seed {:?}: {e}", String::from_utf8_lossy(seed)));
    }
    let cases: u32 = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(64);
    let seconds: Option<u64> = std::env::var("PBRCL_FUZZ_SECONDS")
        .ok()
        .and_then(|v| v.parse().ok());
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    let start = Instant::now();
    let (mut total, mut batches) = (0u64, 0u64);
    loop {
        let mut runner = match seconds {
            // The long run: fresh random seeds per batch.
            Some(_) => TestRunner::new(config.clone()),
            // CI: one fixed seed, the same cases every time.
            None => TestRunner::new_with_rng(
                config.clone(),
                TestRng::deterministic_rng(RngAlgorithm::ChaCha),
            ),
        };
        if let Err(e) = runner.run(&obj_bytes(), |bytes| check(&ctx, &bytes)) {
            panic!("after {total} cases: {e}");
        }
        total += cases as u64;
        batches += 1;
        match seconds {
            Some(s) if start.elapsed() < Duration::from_secs(s) => continue,
            _ => break,
        }
    }
    let (ok, faces, refused) = (
        SMOOTHED.load(Ordering::Relaxed),
        WITH_FACES.load(Ordering::Relaxed),
        REFUSED.load(Ordering::Relaxed),
    );
    println!(
        "fuzz: {total} cases in {batches} batches, {:.1} s, no failure; {ok} loaded and smoothed ({faces} with faces), {refused} refused cleanly",
        start.elapsed().as_secs_f64()
    );
    // The generator must reach both sides of the loader, or it tests nothing.
    assert!(
        ok * 10 >= (ok + refused) && refused * 10 >= (ok + refused),
        "{ok} ok, {refused} refused"
    );
}
