//! The GLSL sources in `glsl/`, embedded at build time, and a tiny `#include` that keeps the
//! driver's line numbers pointing at the right file.
//!
//! Each included file is given a GLSL source-string number with `#line 1 N`; the driver reports
//! errors as `N:line`, which [`SourceMap`] turns back into `file:line`.

pub use crate::render::defines::DEFINES;

/// Every file under `glsl/`, by name.
pub const FILES: &[(&str, &str)] = &[
    ("brdf.glsl", include_str!("../../../glsl/brdf.glsl")),
    ("tonemap.glsl", include_str!("../../../glsl/tonemap.glsl")),
    ("colormap.glsl", include_str!("../../../glsl/colormap.glsl")),
    (
        "gltf_material.glsl",
        include_str!("../../../glsl/gltf_material.glsl"),
    ),
    ("pbr.vert", include_str!("../../../glsl/pbr.vert")),
    ("pbr.frag", include_str!("../../../glsl/pbr.frag")),
    (
        "fullscreen.vert",
        include_str!("../../../glsl/fullscreen.vert"),
    ),
    (
        "brdf_probe.frag",
        include_str!("../../../glsl/brdf_probe.frag"),
    ),
    (
        "texture_probe.frag",
        include_str!("../../../glsl/texture_probe.frag"),
    ),
    (
        "ibl_common.glsl",
        include_str!("../../../glsl/ibl_common.glsl"),
    ),
    ("ibl_dfg.frag", include_str!("../../../glsl/ibl_dfg.frag")),
    (
        "ibl_prefilter.frag",
        include_str!("../../../glsl/ibl_prefilter.frag"),
    ),
    (
        "ibl_skybox.vert",
        include_str!("../../../glsl/ibl_skybox.vert"),
    ),
    (
        "ibl_skybox.frag",
        include_str!("../../../glsl/ibl_skybox.frag"),
    ),
    ("post.frag", include_str!("../../../glsl/post.frag")),
    (
        "material_inputs.glsl",
        include_str!("../../../glsl/material_inputs.glsl"),
    ),
    (
        "material_maps.glsl",
        include_str!("../../../glsl/material_maps.glsl"),
    ),
    ("shadow.glsl", include_str!("../../../glsl/shadow.glsl")),
    (
        "ssao_prepass.frag",
        include_str!("../../../glsl/ssao_prepass.frag"),
    ),
    ("ssao.frag", include_str!("../../../glsl/ssao.frag")),
    (
        "ssao_blur.frag",
        include_str!("../../../glsl/ssao_blur.frag"),
    ),
    (
        "shadow_depth.vert",
        include_str!("../../../glsl/shadow_depth.vert"),
    ),
    (
        "shadow_depth.frag",
        include_str!("../../../glsl/shadow_depth.frag"),
    ),
];

/// The embedded text of `glsl/<name>`.
pub fn embedded(name: &str) -> Option<&'static str> {
    FILES.iter().find(|(n, _)| *n == name).map(|(_, s)| *s)
}

/// A shader stage's source: a file name (for messages), its text, and the names of the
/// variant it is built as (each `#define NAME 1` after `#version`, see [`preprocess`]).
#[derive(Clone, Debug)]
pub struct ShaderSource {
    pub name: String,
    pub text: String,
    pub defines: Vec<String>,
}

impl ShaderSource {
    /// One of the embedded `glsl/` files.
    pub fn embedded(name: &str) -> Option<ShaderSource> {
        embedded(name).map(|t| ShaderSource::new(name, t))
    }

    /// A source given by the caller (tests, run-time overrides).
    pub fn new(name: impl Into<String>, text: impl Into<String>) -> ShaderSource {
        ShaderSource {
            name: name.into(),
            text: text.into(),
            defines: Vec::new(),
        }
    }

    /// The variant with `names` defined (as 1), for the file's `#ifdef`s.
    pub fn with_defines(mut self, names: &[&str]) -> ShaderSource {
        self.defines.extend(names.iter().map(|n| n.to_string()));
        self
    }
}

/// Source-string number → file name, for the driver's messages.
#[derive(Clone, Debug, Default)]
pub struct SourceMap {
    pub files: Vec<String>,
}

impl SourceMap {
    /// `file:line` for the driver's source-string number and line.
    pub fn locate(&self, string: usize, line: usize) -> String {
        let file = self.files.get(string).map(String::as_str).unwrap_or("?");
        format!("glsl/{file}:{line}")
    }
}

/// An `#include` that cannot be expanded, named by the including file and line.
#[derive(Debug, thiserror::Error)]
pub enum IncludeError {
    #[error("{file}: #include nested too deep")]
    TooDeep { file: String },
    #[error("glsl/{file}:{line}: #include \"{name}\": no such file in glsl/")]
    Missing {
        file: String,
        line: usize,
        name: String,
    },
    #[error(
        "glsl/{file}: no #version line, which the #defines go after\n  fix: start the stage \
         with `#version 450 core`"
    )]
    NoVersion { file: String },
}

/// Expands `#include "x.glsl"` (one level deep is all the shaders need, but nesting works)
/// from the embedded files, and puts [`DEFINES`] and then the source's variant `defines` after
/// the top file's `#version` line (a `#line` directive keeps the driver's line numbers those
/// of the file). An unknown include, or a stage without `#version`, is an error naming the
/// file (and the including line).
pub fn preprocess(source: &ShaderSource) -> Result<(String, SourceMap), IncludeError> {
    let mut map = SourceMap {
        files: vec![source.name.clone()],
    };
    let mut out = String::with_capacity(source.text.len() * 2);
    if !expand(&source.text, 0, &mut map, &mut out, 0, &source.defines)? {
        return Err(IncludeError::NoVersion {
            file: source.name.clone(),
        });
    }
    Ok((out, map))
}

/// Writes `text` expanded into `out`; whether a top-level `#version` line was met (and the
/// defines written after it).
fn expand(
    text: &str,
    index: usize,
    map: &mut SourceMap,
    out: &mut String,
    depth: usize,
    variant: &[String],
) -> Result<bool, IncludeError> {
    if depth > 8 {
        return Err(IncludeError::TooDeep {
            file: map.files[index].clone(),
        });
    }
    let mut versioned = false;
    for (i, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        if let Some(rest) = trimmed.strip_prefix("#include") {
            let name = rest.trim().trim_matches('"');
            let body = embedded(name).ok_or_else(|| IncludeError::Missing {
                file: map.files[index].clone(),
                line: i + 1,
                name: name.to_string(),
            })?;
            let child = map.files.len();
            map.files.push(name.to_string());
            out.push_str(&format!("#line 1 {child}\n"));
            expand(body, child, map, out, depth + 1, &[])?;
            // Back in the includer, at the line after the #include.
            out.push_str(&format!("#line {} {index}\n", i + 2));
        } else {
            out.push_str(line);
            out.push('\n');
            if depth == 0 && trimmed.starts_with("#version") && !versioned {
                versioned = true;
                for (name, value) in DEFINES {
                    out.push_str(&format!("#define {name} {value}\n"));
                }
                for name in variant {
                    out.push_str(&format!("#define {name} 1\n"));
                }
                out.push_str(&format!("#line {} {index}\n", i + 2));
            }
        }
    }
    Ok(versioned)
}

/// Rewrites a driver log's `N:L(C)` (Mesa) and `N(L)` (NVIDIA) prefixes as `glsl/file:L`, and
/// returns the first location found.
pub fn annotate_log(log: &str, map: &SourceMap) -> (String, Option<String>) {
    let mut first = None;
    let mut out = String::new();
    for line in log.lines() {
        let t = line.trim_start();
        let loc = parse_location(t);
        match loc {
            Some((string, l, rest)) => {
                let at = map.locate(string, l);
                if first.is_none() {
                    first = Some(at.clone());
                }
                out.push_str(&format!("{at}: {}\n", rest.trim_start_matches([':', ' '])));
            }
            None => {
                out.push_str(line);
                out.push('\n');
            }
        }
    }
    (out.trim_end().to_string(), first)
}

/// `0:12(5): error...` → (0, 12, rest); `0(12) : error...` → (0, 12, rest).
fn parse_location(t: &str) -> Option<(usize, usize, &str)> {
    let digits = |s: &str| s.find(|c: char| !c.is_ascii_digit()).unwrap_or(s.len());
    let n = digits(t);
    if n == 0 {
        return None;
    }
    let string: usize = t[..n].parse().ok()?;
    let rest = &t[n..];
    if let Some(r) = rest.strip_prefix(':') {
        let m = digits(r);
        let line: usize = r[..m].parse().ok()?;
        let mut after = &r[m..];
        if after.starts_with('(') {
            after = &after[after.find(')')? + 1..];
        }
        Some((string, line, after))
    } else if let Some(r) = rest.strip_prefix('(') {
        let m = digits(r);
        let line: usize = r[..m].parse().ok()?;
        let after = r[m..].strip_prefix(')')?;
        Some((string, line, after))
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unknown_include_names_the_including_file_and_line() {
        let src = ShaderSource::new(
            "probe.frag",
            "#version 450 core\n\n#include \"nope.glsl\"\n",
        );
        let e = preprocess(&src).unwrap_err();
        assert!(
            matches!(&e, IncludeError::Missing { file, line: 3, name } if file == "probe.frag" && name == "nope.glsl"),
            "{e:?}"
        );
        assert_eq!(
            e.to_string(),
            "glsl/probe.frag:3: #include \"nope.glsl\": no such file in glsl/"
        );
    }

    #[test]
    fn a_variant_defines_its_names_after_the_table_and_keeps_line_numbers() {
        let src = ShaderSource::new("v.frag", "#version 450 core\n#ifdef X\nint x;\n#endif\n")
            .with_defines(&["X", "Y"]);
        let (text, _) = preprocess(&src).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let n = DEFINES.len();
        assert_eq!(lines[0], "#version 450 core");
        assert_eq!(lines[1 + n], "#define X 1");
        assert_eq!(lines[2 + n], "#define Y 1");
        assert_eq!(lines[3 + n], "#line 2 0");
        assert_eq!(lines[4 + n], "#ifdef X");
    }

    #[test]
    fn a_stage_without_version_is_refused_by_name() {
        let e = preprocess(&ShaderSource::new("bare.frag", "void main() {}\n")).unwrap_err();
        assert!(
            matches!(&e, IncludeError::NoVersion { file } if file == "bare.frag"),
            "{e:?}"
        );
        assert!(
            e.to_string()
                .starts_with("glsl/bare.frag: no #version line"),
            "{e}"
        );
    }
}
