//! A linked GL program from `glsl/` files; compile and link errors name the file, the line
//! and the driver's log.

use glam::{Mat3, Mat4, Vec3};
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

/// A linked program. Uniform setters look names up each call: few uniforms, few draws.
pub struct Shader {
    pub program: glow::Program,
    pub name: String,
}

impl Shader {
    /// Compiles the embedded `glsl/<vertex>` and `glsl/<fragment>` and links them.
    pub fn from_embedded(
        gl: &glow::Context,
        vertex: &str,
        fragment: &str,
    ) -> Result<Shader, ShaderError> {
        let v = ShaderSource::embedded(vertex)
            .ok_or_else(|| ShaderError::Include(format!("no glsl/{vertex}")))?;
        let f = ShaderSource::embedded(fragment)
            .ok_or_else(|| ShaderError::Include(format!("no glsl/{fragment}")))?;
        Shader::new(gl, &v, &f)
    }

    /// Compiles and links two stages.
    pub fn new(
        gl: &glow::Context,
        vertex: &ShaderSource,
        fragment: &ShaderSource,
    ) -> Result<Shader, ShaderError> {
        // SAFETY: plain object creation and queries on the current context.
        unsafe {
            let program = gl.create_program().map_err(ShaderError::Gl)?;
            let mut stages = Vec::new();
            for (src, kind, stage) in [
                (vertex, glow::VERTEX_SHADER, "vertex"),
                (fragment, glow::FRAGMENT_SHADER, "fragment"),
            ] {
                match compile(gl, src, kind, stage) {
                    Ok(s) => {
                        gl.attach_shader(program, s);
                        stages.push(s);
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
            Ok(Shader {
                program,
                name: files,
            })
        }
    }

    pub fn bind(&self, gl: &glow::Context) {
        // SAFETY: a linked program of this context.
        unsafe { gl.use_program(Some(self.program)) }
    }

    fn location(&self, gl: &glow::Context, name: &str) -> Option<glow::UniformLocation> {
        // SAFETY: query on a linked program.
        unsafe { gl.get_uniform_location(self.program, name) }
    }

    pub fn set_f32(&self, gl: &glow::Context, name: &str, v: f32) {
        // SAFETY: the program is bound by the caller; a missing uniform is a no-op (None).
        unsafe { gl.uniform_1_f32(self.location(gl, name).as_ref(), v) }
    }
    pub fn set_i32(&self, gl: &glow::Context, name: &str, v: i32) {
        // SAFETY: as above.
        unsafe { gl.uniform_1_i32(self.location(gl, name).as_ref(), v) }
    }
    pub fn set_bool(&self, gl: &glow::Context, name: &str, v: bool) {
        self.set_i32(gl, name, v as i32)
    }
    pub fn set_vec3(&self, gl: &glow::Context, name: &str, v: Vec3) {
        // SAFETY: as above.
        unsafe { gl.uniform_3_f32(self.location(gl, name).as_ref(), v.x, v.y, v.z) }
    }
    pub fn set_mat3(&self, gl: &glow::Context, name: &str, m: Mat3) {
        // SAFETY: as above.
        unsafe {
            gl.uniform_matrix_3_f32_slice(
                self.location(gl, name).as_ref(),
                false,
                &m.to_cols_array(),
            )
        }
    }
    pub fn set_mat4(&self, gl: &glow::Context, name: &str, m: Mat4) {
        // SAFETY: as above.
        unsafe {
            gl.uniform_matrix_4_f32_slice(
                self.location(gl, name).as_ref(),
                false,
                &m.to_cols_array(),
            )
        }
    }

    /// Frees the program.
    pub fn destroy(&self, gl: &glow::Context) {
        // SAFETY: the program belongs to this context.
        unsafe { gl.delete_program(self.program) }
    }
}

unsafe fn compile(
    gl: &glow::Context,
    src: &ShaderSource,
    kind: u32,
    stage: &'static str,
) -> Result<glow::Shader, ShaderError> {
    let (text, map) = preprocess(src).map_err(ShaderError::Include)?;
    let shader = gl.create_shader(kind).map_err(ShaderError::Gl)?;
    gl.shader_source(shader, &text);
    gl.compile_shader(shader);
    if gl.get_shader_compile_status(shader) {
        let log = gl.get_shader_info_log(shader);
        if !log.trim().is_empty() {
            log::debug!("glsl/{}: {}", src.name, annotate_log(&log, &map).0);
        }
        return Ok(shader);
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
