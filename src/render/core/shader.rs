//! A linked GL program from `glsl/` files; compile and link errors name the file, the line
//! and the driver's log.

use std::collections::{HashMap, HashSet};

use glam::{Mat3, Mat4, Vec2, Vec3};
use glow::HasContext;

use super::glsl::{annotate_log, preprocess, ShaderSource};

/// Why a shader could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ShaderError {
    #[error("{}: shader compile error in the {stage} stage\n{log}", location.as_deref().unwrap_or(file))]
    Compile {
        file: String,
        stage: &'static str,
        /// `glsl/file:line` of the first message, when the driver gave one.
        location: Option<String>,
        log: String,
    },
    #[error("shader link error ({files}):\n{log}")]
    Link { files: String, log: String },
    #[error("{0}")]
    Include(String),
    #[error("GL: {0}")]
    Gl(String),
}

/// A linked program and the locations of its uniforms, looked up once at link time.
///
/// Setting a uniform the program does not declare panics naming the name and the files (a
/// misspelling is a bug in the caller, caught by the first test that draws with it), as
/// three-d's `Program` does. A uniform declared in the source but removed by the driver's
/// compiler (unused) is a no-op: drivers differ in what they remove.
pub struct Shader {
    pub program: glow::Program,
    pub name: String,
    /// Active uniforms by name; array elements as `name[i]` (and `name` for element 0).
    locations: HashMap<String, glow::UniformLocation>,
    /// Names declared by a `uniform` line in either stage (struct members under their base).
    declared: HashSet<String>,
}

impl Shader {
    /// Compiles the embedded `glsl/<vertex>` and `glsl/<fragment>` and links them.
    pub fn from_embedded(
        gl: &glow::Context,
        vertex: &str,
        fragment: &str,
    ) -> Result<Shader, ShaderError> {
        Shader::embedded_variant(gl, vertex, fragment, &[])
    }

    /// [`Shader::from_embedded`] with `defines` set in both stages (`#define NAME 1` after
    /// `#version`), for the files' `#ifdef` variants.
    pub fn embedded_variant(
        gl: &glow::Context,
        vertex: &str,
        fragment: &str,
        defines: &[&str],
    ) -> Result<Shader, ShaderError> {
        let stage = |name: &str| {
            ShaderSource::embedded(name)
                .map(|s| s.with_defines(defines))
                .ok_or_else(|| ShaderError::Include(format!("no glsl/{name}")))
        };
        Shader::new(gl, &stage(vertex)?, &stage(fragment)?)
    }

    /// Compiles and links two stages.
    pub fn new(
        gl: &glow::Context,
        vertex: &ShaderSource,
        fragment: &ShaderSource,
    ) -> Result<Shader, ShaderError> {
        let mut declared = HashSet::new();
        // SAFETY: object creation, compilation and queries on the caller's current context;
        // every object created here is deleted on each error path, and `program` is only
        // used after `create_program` returned it.
        unsafe {
            let program = gl.create_program().map_err(ShaderError::Gl)?;
            let mut stages = Vec::new();
            for (src, kind, stage) in [
                (vertex, glow::VERTEX_SHADER, "vertex"),
                (fragment, glow::FRAGMENT_SHADER, "fragment"),
            ] {
                match compile(gl, src, kind, stage) {
                    Ok((s, text)) => {
                        gl.attach_shader(program, s);
                        stages.push(s);
                        declared.extend(declared_uniforms(&text));
                    }
                    Err(e) => {
                        for s in stages {
                            gl.delete_shader(s);
                        }
                        gl.delete_program(program);
                        return Err(e);
                    }
                }
            }
            gl.link_program(program);
            for s in stages {
                gl.detach_shader(program, s);
                gl.delete_shader(s);
            }
            let files = format!("glsl/{} + glsl/{}", vertex.name, fragment.name);
            if !gl.get_program_link_status(program) {
                let log = gl.get_program_info_log(program);
                gl.delete_program(program);
                return Err(ShaderError::Link { files, log });
            }
            let locations = active_uniforms(gl, program);
            Ok(Shader {
                program,
                name: files,
                locations,
                declared,
            })
        }
    }

    pub fn bind(&self, gl: &glow::Context) {
        // SAFETY: `self.program` was linked successfully on this context and not yet deleted.
        unsafe { gl.use_program(Some(self.program)) }
    }

    /// Whether the linked program has `name` active (the driver kept it).
    pub fn has_uniform(&self, name: &str) -> bool {
        self.locations.contains_key(name)
    }

    /// The cached location of `name`; `None` for a declared uniform the driver removed.
    ///
    /// # Panics
    /// When neither stage declares `name` (its part before `[` or `.`): a misspelled name.
    pub fn location(&self, name: &str) -> Option<&glow::UniformLocation> {
        if let Some(l) = self.locations.get(name) {
            return Some(l);
        }
        let base = name.split(['[', '.']).next().unwrap_or(name);
        if self.declared.contains(base) {
            return None;
        }
        let mut known: Vec<&str> = self.declared.iter().map(String::as_str).collect();
        known.sort_unstable();
        panic!(
            "{}: no uniform {name:?} in the shader (declared: {})",
            self.name,
            known.join(", ")
        );
    }

    pub fn set_f32(&self, gl: &glow::Context, name: &str, v: f32) {
        // SAFETY: a location of this program (or None, a no-op); the caller has it bound.
        unsafe { gl.uniform_1_f32(self.location(name), v) }
    }
    pub fn set_i32(&self, gl: &glow::Context, name: &str, v: i32) {
        // SAFETY: as in `set_f32`.
        unsafe { gl.uniform_1_i32(self.location(name), v) }
    }
    pub fn set_bool(&self, gl: &glow::Context, name: &str, v: bool) {
        self.set_i32(gl, name, v as i32)
    }
    pub fn set_vec2(&self, gl: &glow::Context, name: &str, v: Vec2) {
        // SAFETY: as in `set_f32`.
        unsafe { gl.uniform_2_f32(self.location(name), v.x, v.y) }
    }
    pub fn set_vec3(&self, gl: &glow::Context, name: &str, v: Vec3) {
        // SAFETY: as in `set_f32`.
        unsafe { gl.uniform_3_f32(self.location(name), v.x, v.y, v.z) }
    }
    pub fn set_mat3(&self, gl: &glow::Context, name: &str, m: Mat3) {
        // SAFETY: as in `set_f32`; the slice holds the 9 floats a mat3 takes.
        unsafe { gl.uniform_matrix_3_f32_slice(self.location(name), false, &m.to_cols_array()) }
    }
    pub fn set_mat4(&self, gl: &glow::Context, name: &str, m: Mat4) {
        // SAFETY: as in `set_f32`; the slice holds the 16 floats a mat4 takes.
        unsafe { gl.uniform_matrix_4_f32_slice(self.location(name), false, &m.to_cols_array()) }
    }

    /// Frees the program.
    pub fn destroy(&self, gl: &glow::Context) {
        // SAFETY: the program belongs to this context; the caller drops `self` after this.
        unsafe { gl.delete_program(self.program) }
    }
}

/// Every active uniform of a linked program by name. The driver lists an array of basic type
/// once, as `name[0]` with its size; each element is entered as `name[i]`, element 0 also as
/// `name`.
///
/// # Safety
/// `program` must be a successfully linked program of `gl`'s current context.
unsafe fn active_uniforms(
    gl: &glow::Context,
    program: glow::Program,
) -> HashMap<String, glow::UniformLocation> {
    let mut out = HashMap::new();
    for index in 0..gl.get_active_uniforms(program) {
        let Some(u) = gl.get_active_uniform(program, index) else {
            continue;
        };
        let names: Vec<String> = match u.name.strip_suffix("[0]") {
            Some(base) => {
                let mut v: Vec<String> =
                    (0..u.size.max(1)).map(|i| format!("{base}[{i}]")).collect();
                v.push(base.to_string());
                v
            }
            None => vec![u.name.clone()],
        };
        for name in names {
            if let Some(l) = gl.get_uniform_location(program, &name) {
                out.insert(name, l);
            }
        }
    }
    out
}

/// The names a GLSL text declares with `uniform` at file scope: for
/// `layout(binding = 0) uniform sampler2D u_map;` or `uniform vec3 u_x[9];`, `u_map` and
/// `u_x`. Comments are skipped; a uniform block's instance or block name is taken likewise.
pub fn declared_uniforms(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("");
        let mut words = code
            .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '[' || c == ';'))
            .filter(|w| !w.is_empty());
        if !words.any(|w| w == "uniform") {
            continue;
        }
        // `uniform TYPE NAME[...];`: the word after the type.
        let rest: Vec<&str> = words.collect();
        if let Some(name) = rest.get(1) {
            let name = name.split(['[', ';']).next().unwrap_or("");
            if !name.is_empty() {
                out.push(name.to_string());
            }
        }
    }
    out
}

/// Compiles one stage; returns the shader and its preprocessed text.
///
/// # Safety
/// `gl` must be the current context.
unsafe fn compile(
    gl: &glow::Context,
    src: &ShaderSource,
    kind: u32,
    stage: &'static str,
) -> Result<(glow::Shader, String), ShaderError> {
    let (text, map) = preprocess(src).map_err(|e| ShaderError::Include(e.to_string()))?;
    let shader = gl.create_shader(kind).map_err(ShaderError::Gl)?;
    gl.shader_source(shader, &text);
    gl.compile_shader(shader);
    if gl.get_shader_compile_status(shader) {
        let log = gl.get_shader_info_log(shader);
        if !log.trim().is_empty() {
            log::debug!("glsl/{}: {}", src.name, annotate_log(&log, &map).0);
        }
        return Ok((shader, text));
    }
    let raw = gl.get_shader_info_log(shader);
    gl.delete_shader(shader);
    let (log, location) = annotate_log(&raw, &map);
    Err(ShaderError::Compile {
        file: format!("glsl/{}", src.name),
        stage,
        location,
        log,
    })
}
