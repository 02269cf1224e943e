//! The command line's names and per-value help for the library's enums (see
//! [`super::value_enum`]); the library itself knows nothing of clap.

use pbrcl::bench::frame::IndexOrder;
use pbrcl::interop::InteropChoice;
use pbrcl::platform::GlBackend;

use super::value_enum::cli_value_enum;

cli_value_enum!(GlBackend {
    /// EGL device platform first, then OSMesa.
    Auto => "auto",
    /// EGL device platform (`EGL_EXT_platform_device`) with a surfaceless context.
    Egl => "egl",
    /// Mesa's off-screen library, `libOSMesa.so.8`, loaded at run time.
    Osmesa => "osmesa",
});

cli_value_enum!(InteropChoice {
    /// gl-sharing, then external-memory, then mapped, then host-copy: the first that works.
    Auto => "auto",
    /// `cl_khr_gl_sharing` (the thesis' path).
    GlSharing => "gl-sharing",
    /// Vulkan-exported memory imported by GL and CL.
    ExternalMemory => "external-memory",
    /// Persistently mapped GL buffers used in place by a CPU OpenCL device (PoCL).
    Mapped => "mapped",
    /// Plain CL buffers copied into the GL buffers through the host.
    HostCopy => "host-copy",
});

cli_value_enum!(IndexOrder {
    /// `gpu_mesh::cache_order` (what every command draws).
    Cache => "cache",
    /// The file's face order.
    File => "file",
});

#[cfg(test)]
mod tests {
    use pbrcl::interop::InteropKind;

    use super::super::value_enum::CliValueEnum;
    use super::*;

    /// The CLI names are the names the library prints (`Display`), so `default_value_t`
    /// round-trips and records, logs and flags agree.
    #[test]
    fn cli_names_are_the_display_names() {
        for (v, name, _) in GlBackend::VALUES {
            assert_eq!(v.to_string(), *name);
        }
        for (v, name, _) in InteropChoice::VALUES {
            assert_eq!(v.to_string(), *name);
        }
        for (v, name, _) in IndexOrder::VALUES {
            assert_eq!(v.to_string(), *name);
        }
        let offered = |b: GlBackend| GlBackend::VALUES.iter().any(|(v, _, _)| *v == b);
        assert!(!offered(GlBackend::Glx), "GLX is not a headless choice");
    }

    #[test]
    fn interop_names_match_the_backends() {
        for (kind, choice) in [
            (InteropKind::GlSharing, InteropChoice::GlSharing),
            (InteropKind::ExternalMemory, InteropChoice::ExternalMemory),
            (InteropKind::Mapped, InteropChoice::Mapped),
            (InteropKind::HostCopy, InteropChoice::HostCopy),
        ] {
            let name = InteropChoice::VALUES.iter().find(|(v, _, _)| *v == choice);
            assert_eq!(name.map(|(_, n, _)| n.to_string()), Some(kind.to_string()));
        }
    }
}
