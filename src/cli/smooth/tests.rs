//! Unit tests of `pbrcl smooth`'s helpers: fix lines and the summary's relative change.

use super::fix_lines;

#[test]
fn a_zero_volume_has_no_relative_change() {
    let b = ([0.0; 3], [1.0; 3]);
    assert!(super::relative_percent(0.0, 2.9e-5, b).is_nan());
    assert_eq!(super::relative_percent(2.0, 3.0, b), 50.0);
}
use pbrcl::platform::{version, GlInfo, GlVersion, REQUIRED_GL};

/// The library's refusal names no flag; the CLI adds the fix users always saw.
#[test]
fn a_too_old_gl_gets_its_fix_from_the_cli() {
    let old = GlInfo {
        vendor: "Mesa".into(),
        renderer: "softpipe".into(),
        version_string: "3.3 (Core Profile) Mesa 20.0".into(),
        version: GlVersion { major: 3, minor: 3 },
    };
    let e = anyhow::Error::from(version::require(&old, REQUIRED_GL).unwrap_err());
    assert!(!e.to_string().contains("--gl"), "{e}");
    assert_eq!(
        format!("{e}{}", fix_lines(&e)),
        "OpenGL 3.3 (softpipe) is too old: pbrcl needs OpenGL 4.5 core (GLSL 450)\n  \
         fix: use a driver with GL 4.5 (Mesa ≥ 20 llvmpipe has it), or pick another one with --gl"
    );
}

/// An incomplete framebuffer, typed all the way up (bare, or inside a `RenderError`),
/// still gets the flags users always saw, once.
#[test]
fn an_incomplete_framebuffer_gets_its_fix_from_the_cli() {
    use pbrcl::render::{core::target::TargetError, RenderError};
    let t = || TargetError::Incomplete {
        what: "the HDR framebuffer".into(),
        width: 40000,
        height: 40000,
        samples: 4,
        status: 0x8cd6,
        out_of_memory: true,
        bytes: 12 << 30,
    };
    let fix = "\n  fix: render smaller (--width, --height) or with fewer --samples";
    let bare = anyhow::Error::from(t());
    assert!(!bare.to_string().contains("--width"), "{bare}");
    assert_eq!(fix_lines(&bare), fix);
    let wrapped = anyhow::Error::from(RenderError::Target(t())).context("rendering");
    assert_eq!(
        format!("{wrapped:#}{}", fix_lines(&wrapped)),
        format!(
            "rendering: GL: the HDR framebuffer of 40000×40000 px with 4 sample(s) is \
             incomplete (status 0x8cd6, GL_OUT_OF_MEMORY): it needs about 12.0 GiB, more \
             than the driver gives one buffer or has free{fix}"
        )
    );
}
