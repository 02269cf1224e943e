//! Uniform locations cached at link time: a misspelled name fails loudly, a declared uniform
//! the driver removed is a quiet no-op, arrays and struct members are found by element; and
//! the Rust constants table reaches the GLSL without moving the driver's line numbers.

mod common;

use pbrcl::platform::GlContext;
use pbrcl::render::core::glsl::{preprocess, ShaderSource, DEFINES};
use pbrcl::render::core::shader::declared_uniforms;
use pbrcl::render::passes::pbr::{LightKind, MAX_LIGHTS};
use pbrcl::render::Shader;

fn probe(gl: &glow::Context, fragment: &str) -> Shader {
    let vs = ShaderSource::embedded("fullscreen.vert").unwrap();
    let fs = ShaderSource::new("probe.frag", fragment);
    Shader::new(gl, &vs, &fs).expect("probe shader")
}

const PROBE: &str = "#version 450 core
struct S { vec3 a; float b[2]; };
uniform S u_s;
uniform vec3 u_v[4];   // an array of a basic type
uniform float u_unused;
out vec4 o;
void main() { o = vec4(u_s.a + u_v[3], u_s.b[1]); }
";

#[test]
fn declared_names_are_read_from_uniform_lines_only() {
    let text = "layout(binding = 0) uniform sampler2D u_map;  // a uniform step\n\
                uniform vec3 u_x[MAX_LIGHTS];\nuniform S u_s;\n// uniform float u_comment;\n\
                float uniform_like;\n";
    assert_eq!(declared_uniforms(text), ["u_map", "u_x", "u_s"]);
}

#[test]
fn struct_members_and_array_elements_have_cached_locations() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let s = probe(gl, PROBE);
    for name in ["u_s.a", "u_s.b[1]", "u_v[0]", "u_v[3]", "u_v"] {
        assert!(s.has_uniform(name), "{name} not cached");
    }
    // Declared but unused: the driver removes it; setting it is a no-op, not an error.
    assert!(!s.has_uniform("u_unused"));
    assert!(s.location("u_unused").is_none());
    s.bind(gl);
    s.set_f32(gl, "u_unused", 1.0);
    s.set_vec3(gl, "u_v[3]", glam::Vec3::ONE);
    s.destroy(gl);
}

#[test]
#[should_panic(expected = "no uniform \"u_vv[3]\"")]
fn a_misspelled_uniform_name_panics_naming_it() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let s = probe(gl, PROBE);
    s.bind(gl);
    s.set_vec3(gl, "u_vv[3]", glam::Vec3::ONE);
}

#[test]
#[should_panic(expected = "no uniform \"u_has_albedo_map\"")]
fn the_pbr_pass_refuses_its_old_loose_uniform_names() {
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let pass = pbrcl::render::PbrPass::new(gl).expect("pbr shader");
    assert!(pass.shader.has_uniform("u_material.has_albedo_map"));
    assert!(pass.shader.has_uniform("u_lights[7].kind"));
    pass.shader.set_bool(gl, "u_has_albedo_map", true);
}

#[test]
fn defines_come_from_the_rust_table_and_keep_line_numbers() {
    let src = ShaderSource::embedded("pbr.frag").unwrap();
    let (text, _) = preprocess(&src).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("#version 450 core"));
    for (name, value) in DEFINES {
        assert_eq!(
            lines.next(),
            Some(format!("#define {name} {value}").as_str())
        );
    }
    assert_eq!(lines.next(), Some("#line 2 0"));
    assert!(text.contains(&format!("#define MAX_LIGHTS {MAX_LIGHTS}\n")));
    assert!(text.contains(&format!(
        "#define LIGHT_POINT {}\n",
        LightKind::Point.glsl()
    )));
    assert_ne!(LightKind::Point.glsl(), LightKind::Directional.glsl());

    // An error on line 3 of a file is still reported at line 3.
    let ctx = common::gl_context();
    let gl = ctx.gl();
    let vs = ShaderSource::embedded("fullscreen.vert").unwrap();
    let bad = ShaderSource::new(
        "line3.frag",
        "#version 450 core\nout vec4 o;\nvoid main() { o = vec4(missing_name); }\n",
    );
    let msg = Shader::new(gl, &vs, &bad)
        .err()
        .expect("broken shader")
        .to_string();
    assert!(msg.contains("glsl/line3.frag:3"), "{msg}");
}
