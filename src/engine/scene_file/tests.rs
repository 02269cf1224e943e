//! The scene file's schema and checks without GL: what [`super::parse`] and [`super::setup`]
//! accept and refuse.

use super::{parse, setup, ScaleDef};

/// The message of a scene that must be refused at parse time.
fn refused(text: &str) -> String {
    match parse(text, "s.toml") {
        Ok(def) => panic!("accepted: {def:?}"),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn a_three_element_position_is_the_actors_translation() {
    let def = parse("[[actor]]\nposition = [1.0, -2.5, 3.0]\n", "s.toml").unwrap();
    let s = setup(&def).unwrap();
    let t = s.actors[0].transform.translation;
    assert_eq!((t.x, t.y, t.z), (1.0, -2.5, 3.0));
}

#[test]
fn a_position_of_four_or_two_values_is_refused_naming_file_field_and_fix() {
    for (v, n) in [("[1.0, 2.0, 3.0, 4.0]", 4), ("[1.0, 2.0]", 2)] {
        let e = refused(&format!("[[actor]]\nposition = {v}\n"));
        assert!(e.starts_with("s.toml:"), "{e}");
        assert!(e.contains(&format!("position = {v}")), "{e}");
        assert!(
            e.contains(&format!("{n} values where this field takes exactly three")),
            "{e}"
        );
        assert!(e.contains("fix: give three numbers"), "{e}");
    }
}

#[test]
fn every_vec3_field_refuses_a_fourth_value() {
    let four = "[0.1, 0.2, 0.3, 0.4]";
    for scene in [
        format!("[settings]\nbackground = {four}\n"),
        format!("[settings]\nambient_sky = {four}\n"),
        format!("[settings]\nambient_ground = {four}\n"),
        format!("[[actor]]\nrotation_deg = {four}\n"),
        format!("[[actor]]\nlook_at = {four}\n"),
        format!("[[actor]]\norbit = {{ target = {four} }}\n"),
        format!("[[actor]]\nlight = {{ kind = \"point\", color = {four} }}\n"),
        format!(
            "[[actor]]\nmesh = {{ path = \"builtin:plane\" }}\nmaterial = {{ albedo = {four} }}\n"
        ),
        format!("[[gltf]]\npath = \"a.glb\"\nposition = {four}\n"),
    ] {
        let e = refused(&scene);
        assert!(
            e.contains("4 values where this field takes exactly three"),
            "{scene}: {e}"
        );
    }
}

#[test]
fn a_scale_takes_one_number_or_exactly_three() {
    let scale = |v: &str| parse(&format!("[[actor]]\nscale = {v}\n"), "s.toml");
    assert!(matches!(scale("2.0").unwrap().actor[0].scale, Some(ScaleDef::Uniform(s)) if s == 2.0));
    assert!(matches!(
        scale("[1.0, 2.0, 3.0]").unwrap().actor[0].scale,
        Some(ScaleDef::Axes([1.0, 2.0, 3.0]))
    ));
    assert!(scale("[1.0, 2.0, 3.0, 4.0]").is_err());
    assert!(scale("[1.0, 2.0]").is_err());
}

#[test]
fn a_point_or_spot_light_takes_a_range_and_a_directional_one_refuses_it() {
    for kind in ["point", "spot"] {
        let def = parse(
            &format!("[[actor]]\nlight = {{ kind = \"{kind}\", range = 2.5 }}\n"),
            "s.toml",
        )
        .unwrap();
        let s = setup(&def).unwrap();
        assert_eq!(
            s.actors[0].light.as_ref().unwrap().range,
            Some(2.5),
            "{kind}"
        );
    }
    let def = parse("[[actor]]\nlight = { kind = \"point\" }\n", "s.toml").unwrap();
    assert_eq!(
        setup(&def).unwrap().actors[0].light.as_ref().unwrap().range,
        None
    );
    for (light, words) in [
        (
            "{ kind = \"directional\", range = 2.0 }",
            "only point and spot lights",
        ),
        ("{ kind = \"point\", range = 0.0 }", "give a distance > 0"),
        ("{ kind = \"spot\", range = -1.0 }", "give a distance > 0"),
    ] {
        let def = parse(&format!("[[actor]]\nlight = {light}\n"), "s.toml").unwrap();
        let e = match setup(&def) {
            Ok(_) => panic!("accepted: {light}"),
            Err(e) => format!("{e:#}"),
        };
        assert!(
            e.contains("light.range") && e.contains(words),
            "{light}: {e}"
        );
    }
}
