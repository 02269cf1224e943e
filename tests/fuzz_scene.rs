//! Fuzz (issue 14): scene TOML → `scene_file::parse` → `scene_file::setup`, over generated
//! scenes whose keys and values are random: every known field, unknown keys, wrong types,
//! NaN/±inf, huge, tiny, zero and negative numbers, nested children. Properties: no panic;
//! either an error that names a field (or the TOML line), or a setup whose every matrix,
//! light, colour and material value is finite (what the renderer would upload). No GL: a
//! case is microseconds, so CI runs `PROPTEST_CASES` (default 512) from a fixed seed.

use std::sync::atomic::{AtomicUsize, Ordering};

use glam::DMat4;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

use pbrcl::engine::scene_file::{self, ActorSetup, SceneSetup};

/// Every key the format knows: an error must name one of them (or quote its TOML line).
const FIELDS: &[&str] = &[
    "settings",
    "exposure",
    "background",
    "ambient_sky",
    "ambient_ground",
    "metallic_blend",
    "diffuse",
    "environment",
    "path",
    "intensity",
    "skybox",
    "energy_compensation",
    "post",
    "bloom",
    "bloom_strength",
    "white_balance_k",
    "actor",
    "name",
    "position",
    "rotation_deg",
    "look_at",
    "scale",
    "camera",
    "projection",
    "fov_deg",
    "height",
    "near",
    "far",
    "orbit",
    "target",
    "yaw_speed_deg",
    "light",
    "kind",
    "color",
    "mesh",
    "fit",
    "material",
    "albedo",
    "metallic",
    "roughness",
    "ao",
    "children",
    "bogus",
];

fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        100 => (0.0f64..1.0).prop_map(|x| format!("{x:?}")),
        10 => (-5.0f64..5.0).prop_map(|x| format!("{x:?}")),
        3 => (-1e12f64..1e12).prop_map(|x| format!("{x:e}")),
        6 => prop::sample::select(vec![
            "0.0", "-0.0", "nan", "-nan", "inf", "+inf", "-inf", "1e300", "-1e300", "1e-300",
            "1e30", "1e-30", "1e9", "1e10", "179.9999", "180.0", "360.0", "1", "-1", "3.4e38",
            "1e39", "1e-45",
        ])
        .prop_map(str::to_owned),
    ]
}

fn vec3() -> impl Strategy<Value = String> {
    prop_oneof![
        40 => (number(), number(), number()).prop_map(|(a, b, c)| format!("[{a}, {b}, {c}]")),
        1 => prop::collection::vec(number(), 0..5).prop_map(|v| format!("[{}]", v.join(", "))),
        1 => Just("\"up\"".to_string()),
    ]
}

/// A value of the wrong type, now and then.
fn junk() -> impl Strategy<Value = String> {
    prop::sample::select(vec![
        "\"x\"",
        "true",
        "[]",
        "{}",
        "[1.0, \"a\"]",
        "-9223372036854775808",
    ])
    .prop_map(str::to_owned)
}

fn scalar() -> impl Strategy<Value = String> {
    prop_oneof![40 => number(), 1 => junk()]
}

/// `key = value` pairs, each key at most once (TOML refuses duplicates; that is tested too,
/// rarely, through `dup`).
fn table(fields: Vec<(&'static str, BoxedStrategy<String>)>) -> BoxedStrategy<Vec<String>> {
    let each: Vec<_> = fields
        .into_iter()
        .map(|(k, v)| {
            let p = if k == "bogus" { 0.01 } else { 0.35 };
            prop::option::weighted(p, v.prop_map(move |v| format!("{k} = {v}")))
        })
        .collect();
    (each, prop::bool::weighted(0.01))
        .prop_map(|(pairs, dup)| {
            let mut out: Vec<String> = pairs.into_iter().flatten().collect();
            if dup {
                if let Some(first) = out.first().cloned() {
                    out.push(first);
                }
            }
            out
        })
        .boxed()
}

fn inline(fields: Vec<(&'static str, BoxedStrategy<String>)>) -> BoxedStrategy<String> {
    table(fields)
        .prop_map(|kv| format!("{{ {} }}", kv.join(", ")))
        .boxed()
}

fn s<T: Strategy<Value = String> + 'static>(t: T) -> BoxedStrategy<String> {
    t.boxed()
}

fn actor_fields(depth: u32) -> Vec<(&'static str, BoxedStrategy<String>)> {
    let mut f = vec![
        ("name", s(Just("\"a\"".to_string()))),
        ("position", s(vec3())),
        ("rotation_deg", s(vec3())),
        ("look_at", s(vec3())),
        ("scale", s(prop_oneof![number(), vec3()])),
        (
            "camera",
            inline(vec![
                (
                    "projection",
                    s(prop::sample::select(vec![
                        "\"perspective\"",
                        "\"orthographic\"",
                        "\"fisheye\"",
                    ])
                    .prop_map(str::to_owned)),
                ),
                ("fov_deg", s(scalar())),
                ("height", s(scalar())),
                ("near", s(scalar())),
                ("far", s(scalar())),
                ("exposure", s(scalar())),
            ]),
        ),
        (
            "orbit",
            inline(vec![("target", s(vec3())), ("yaw_speed_deg", s(scalar()))]),
        ),
        (
            "light",
            inline(vec![
                (
                    "kind",
                    s(
                        prop::sample::select(vec!["\"directional\"", "\"point\"", "\"spot\""])
                            .prop_map(str::to_owned),
                    ),
                ),
                ("color", s(vec3())),
                ("intensity", s(scalar())),
            ]),
        ),
        (
            "mesh",
            inline(vec![
                ("path", s(Just("\"builtin:plane\"".to_string()))),
                ("fit", s(scalar())),
            ]),
        ),
        (
            "material",
            inline(vec![
                ("albedo", s(vec3())),
                ("metallic", s(scalar())),
                ("roughness", s(scalar())),
                ("ao", s(scalar())),
            ]),
        ),
        ("bogus", s(Just("1".to_string()))),
    ];
    if depth == 0 {
        f.push((
            "children",
            s(prop::collection::vec(inline(actor_fields(1)), 0..3)
                .prop_map(|c| format!("[{}]", c.join(", ")))),
        ));
    }
    f
}

/// A boolean, or junk of another type.
fn flag() -> impl Strategy<Value = String> {
    prop_oneof![Just("true".to_string()), Just("false".to_string()), junk()]
}

fn scene_text() -> impl Strategy<Value = String> {
    let settings = table(vec![
        ("exposure", s(scalar())),
        ("background", s(vec3())),
        ("ambient_sky", s(vec3())),
        ("ambient_ground", s(vec3())),
        ("energy_compensation", s(flag())),
        (
            "metallic_blend",
            s(
                prop::sample::select(vec!["\"thesis\"", "\"gltf\"", "\"disney\"", "1"])
                    .prop_map(str::to_owned),
            ),
        ),
        (
            "diffuse",
            s(
                prop::sample::select(vec!["\"lambert\"", "\"burley\"", "\"oren\"", "true"])
                    .prop_map(str::to_owned),
            ),
        ),
    ]);
    let environment = table(vec![
        ("path", s(Just("\"builtin:uniform\"".to_string()))),
        ("intensity", s(scalar())),
        ("skybox", s(Just("true".to_string()))),
        ("energy_compensation", s(flag())),
    ]);
    let post = table(vec![
        ("bloom", s(prop_oneof![Just("true".to_string()), junk()])),
        ("bloom_strength", s(scalar())),
        (
            "white_balance_k",
            s(prop_oneof![number(), Just("6504.0".to_string())]),
        ),
    ]);
    let actors = prop::collection::vec(table(actor_fields(0)), 0..4);
    (settings, environment, post, actors).prop_map(|(st, env, post, actors)| {
        let mut t = String::new();
        for (name, kv) in [("settings", st), ("post", post)] {
            if !kv.is_empty() {
                t += &format!("[{name}]\n{}\n", kv.join("\n"));
            }
        }
        // The environment table needs its path; leave it out unless it has one.
        if env.iter().any(|l| l.starts_with("path")) {
            t += &format!("[environment]\n{}\n", env.join("\n"));
        }
        for a in actors {
            t += &format!("[[actor]]\n{}\n", a.join("\n"));
        }
        t
    })
}

fn finite_mat(m: DMat4) -> bool {
    m.to_cols_array().iter().all(|x| x.is_finite())
}

/// Every number the renderer would take from an accepted scene is finite and in range.
fn assert_finite_setup(s: &SceneSetup, text: &str) {
    let r = &s.settings;
    assert!(r.exposure.is_finite() && r.exposure > 0.0, "{text}");
    for v in [r.background, r.ambient_sky, r.ambient_ground] {
        assert!(v.is_finite() && v.min_element() >= 0.0, "{text}");
    }
    if let Some(e) = &s.environment {
        assert!(e.intensity.is_finite() && e.intensity >= 0.0, "{text}");
    }
    assert!(s.post.bloom_strength.is_finite(), "{text}");
    fn walk(a: &ActorSetup, parent: DMat4, text: &str) {
        let world = parent * a.transform.matrix();
        assert!(finite_mat(world), "{} world {world:?}\n{text}", a.name);
        // The shader gets float32.
        let w32 = world.as_mat4().to_cols_array();
        assert!(
            w32.iter().all(|x| x.is_finite()),
            "{} world in f32\n{text}",
            a.name
        );
        if let Some(c) = &a.camera {
            for aspect in [1.0, 16.0 / 9.0, 1e-3, 1e3] {
                let p = c.projection.matrix(aspect);
                assert!(finite_mat(p), "{} projection {p:?}\n{text}", a.name);
                assert!(
                    p.determinant() != 0.0,
                    "{} singular projection\n{text}",
                    a.name
                );
                let p32 = p.as_mat4().to_cols_array();
                assert!(
                    p32.iter().all(|x| x.is_finite()),
                    "{} f32 projection\n{text}",
                    a.name
                );
            }
            let view = world.inverse();
            assert!(finite_mat(view), "{} view {view:?}\n{text}", a.name);
            assert!(c.exposure.is_finite() && c.exposure > 0.0, "{text}");
        }
        if let Some(l) = &a.light {
            let d = l.data(world);
            assert!(
                d.vector.is_finite() && d.radiance.is_finite(),
                "{d:?}\n{text}"
            );
            assert!(d.radiance.min_element() >= 0.0, "{d:?}\n{text}");
        }
        if let Some(o) = &a.orbit {
            assert!(o.target.is_finite() && o.distance.is_finite() && o.yaw.is_finite());
            assert!(o.pitch.is_finite() && o.yaw_speed.is_finite(), "{text}");
        }
        if let Some(Some(fit)) = a.fit {
            assert!(fit.is_finite() && fit > 0.0, "{text}");
        }
        if let Some(m) = &a.material {
            for v in [m.metallic, m.roughness, m.ao] {
                assert!((0.0..=1.0).contains(&v), "{m:?}\n{text}");
            }
            assert!(
                m.albedo.is_finite() && m.albedo.max_element() <= 1.0,
                "{m:?}\n{text}"
            );
        }
        for c in &a.children {
            walk(c, world, text);
        }
    }
    for a in &s.actors {
        walk(a, DMat4::IDENTITY, text);
    }
}

/// `Ok(true)`: accepted and finite; `Ok(false)`: refused, naming a field.
fn check(text: &str) -> Result<bool, TestCaseError> {
    match scene_file::parse(text, "fuzz.toml").and_then(|d| scene_file::setup(&d)) {
        Ok(s) => {
            assert_finite_setup(&s, text);
            Ok(true)
        }
        Err(e) => {
            let msg = format!("{e:#}");
            prop_assert!(
                FIELDS.iter().any(|f| msg.contains(f)),
                "an error must name a field: {msg}\n{text}"
            );
            prop_assert!(
                msg.contains("fuzz.toml") || msg.contains("fix:"),
                "{msg}\n{text}"
            );
            Ok(false)
        }
    }
}

#[test]
fn scene_toml_never_panics_and_is_refused_by_field_or_finite() {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(512);
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[14; 32]),
    );
    let (accepted, refused) = (AtomicUsize::new(0), AtomicUsize::new(0));
    runner
        .run(&scene_text(), |text| {
            let counter = if check(&text)? { &accepted } else { &refused };
            counter.fetch_add(1, Ordering::Relaxed);
            Ok(())
        })
        .unwrap();
    let (a, r) = (accepted.into_inner(), refused.into_inner());
    println!("{a} accepted, {r} refused");
    // Both branches must be exercised, or the generator has drifted to one side.
    assert!(
        a >= cases as usize / 20,
        "only {a} of {cases} scenes were accepted"
    );
    assert!(
        r >= cases as usize / 20,
        "only {r} of {cases} scenes were refused"
    );
}

#[test]
fn seeds_of_the_corpus() {
    for text in [
        scene_file::DEFAULT_SCENE,
        scene_file::MATERIAL_GRID_SCENE,
        "",
        "[[actor]]\ncamera = { near = 1e-30, far = 1e30 }\n",
        "[[actor]]\nscale = [1e-300, 1.0, 1.0]\ncamera = {}\n",
        "[[actor]]\ncamera = { near = 1e-300, far = 1e-299 }\n",
        "[[actor]]\nscale = 1e9\nchildren = [{ scale = 1e9, children = [{ scale = 1e9 }] }]\n",
        "[[actor]]\nposition = [1e9, 1e9, 1e9]\nlook_at = [-1e9, -1e9, -1e9]\ncamera = { fov_deg = 179.999, near = 1e3, far = 1e9 }\n",
        "[[actor]]\nchildren = [{ scale = 1e9, children = [] }]\n",
        "[[actor]]\nscale = 1e9\nchildren = [{ scale = 1e9, position = [1e9, 0.0, 0.0], light = { kind = \"point\", intensity = 1e6, color = [1e6, 1e6, 1e6] } }]\n",
    ] {
        check(text).unwrap();
    }
    // The shipped scenes are accepted, not merely refused cleanly.
    for text in [scene_file::DEFAULT_SCENE, scene_file::MATERIAL_GRID_SCENE] {
        assert!(check(text).unwrap());
    }
}
