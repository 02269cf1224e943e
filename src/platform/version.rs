//! The GL version the driver gave, and the check against what the shaders need.

use std::fmt;

use glow::HasContext;

use super::PlatformError;

/// `glGetString(GL_VERSION)`'s major.minor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct GlVersion {
    pub major: u32,
    pub minor: u32,
}

/// GL 4.5 core: GLSL 450, direct state access; the most CI's llvmpipe offers.
pub const REQUIRED_GL: GlVersion = GlVersion { major: 4, minor: 5 };

impl fmt::Display for GlVersion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}", self.major, self.minor)
    }
}

impl GlVersion {
    /// Parses the leading `major.minor` of a `GL_VERSION` string (`"4.5 (Core Profile) Mesa 22.3.6"`,
    /// `"OpenGL ES 3.2 ..."`); `None` when it has none.
    pub fn parse(version: &str) -> Option<GlVersion> {
        let start = version.find(|c: char| c.is_ascii_digit())?;
        let mut parts = version[start..]
            .split(|c: char| !c.is_ascii_digit())
            .filter(|s| !s.is_empty());
        let major = parts.next()?.parse().ok()?;
        let minor = parts.next()?.parse().ok()?;
        Some(GlVersion { major, minor })
    }
}

/// What the driver says about itself.
#[derive(Clone, Debug)]
pub struct GlInfo {
    pub vendor: String,
    pub renderer: String,
    pub version_string: String,
    pub version: GlVersion,
}

impl GlInfo {
    /// Queries the current context.
    pub fn query(gl: &glow::Context) -> GlInfo {
        // SAFETY: the caller's context is current; GetString has no other precondition.
        let (vendor, renderer, version_string) = unsafe {
            (
                gl.get_parameter_string(glow::VENDOR),
                gl.get_parameter_string(glow::RENDERER),
                gl.get_parameter_string(glow::VERSION),
            )
        };
        let version = GlVersion::parse(&version_string).unwrap_or(GlVersion { major: 0, minor: 0 });
        GlInfo {
            vendor,
            renderer,
            version_string,
            version,
        }
    }
}

/// Fails with a message naming the version found and the one needed.
pub fn require(info: &GlInfo, needed: GlVersion) -> Result<(), PlatformError> {
    if info.version >= needed {
        Ok(())
    } else {
        Err(PlatformError::VersionTooLow {
            found: info.version,
            needed,
            renderer: info.renderer.clone(),
        })
    }
}
