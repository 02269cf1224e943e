//! The user-kernel ABI, version [`ABI_VERSION`]: what the host binds to a kernel argument
//! of each name (docs/USER_KERNELS.md says the same for users; `kernels/pbrcl_user.h` too).
//! ABI 2 adds `smooth_weight`; every ABI 1 name keeps its meaning, so ABI 1 kernels run as
//! they are.

use std::fmt::Write as _;

/// `PBRCL_ABI`, defined for every user build; bump on any change of a name's meaning.
pub const ABI_VERSION: u32 = 2;
/// The oldest version whose kernels still run unchanged (`pbrcl_user.h` accepts both).
pub const ABI_OLDEST: u32 = 1;

/// What an ABI name is bound to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Slot {
    Positions,
    Normals,
    Field,
    PositionsPrev,
    NormalsPrev,
    FieldPrev,
    RestPositions,
    RestNormals,
    RingOffsets,
    RingNeighbours,
    VfOffsets,
    VfFaces,
    Faces,
    VertexCount,
    FaceCount,
    Frame,
    Time,
    Dt,
    /// ABI 2: the per-vertex step weight of the next Taubin sub-steps.
    SmoothWeight,
}

/// How an argument is passed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    /// A `__global` buffer the kernel may write (or declare `const` and only read).
    Writable,
    /// A `__global const` buffer: the host refuses a non-const declaration, so a kernel
    /// cannot scribble on state the host keeps for it.
    ReadOnly,
    /// A by-value scalar.
    Value,
}

/// One row of the ABI.
pub struct AbiEntry {
    pub name: &'static str,
    pub slot: Slot,
    /// The OpenCL type as `clGetKernelArgInfo` names it (pointers with `*`).
    pub type_name: &'static str,
    pub access: Access,
    pub doc: &'static str,
}

/// Every name the host binds.
pub const ABI: &[AbiEntry] = &[
    e(
        "positions",
        Slot::Positions,
        "float4*",
        Access::Writable,
        "welded positions, xyz relative to the mesh centre, w = 1",
    ),
    e(
        "normals",
        Slot::Normals,
        "float4*",
        Access::Writable,
        "unit vertex normals (xyz)",
    ),
    e(
        "field",
        Slot::Field,
        "float*",
        Access::Writable,
        "the scalar the renderer colours, 0 at the start",
    ),
    e(
        "positions_prev",
        Slot::PositionsPrev,
        "float4*",
        Access::ReadOnly,
        "positions at the start of this frame",
    ),
    e(
        "normals_prev",
        Slot::NormalsPrev,
        "float4*",
        Access::ReadOnly,
        "normals at the start of this frame",
    ),
    e(
        "field_prev",
        Slot::FieldPrev,
        "float*",
        Access::ReadOnly,
        "field at the start of this frame",
    ),
    e(
        "rest_positions",
        Slot::RestPositions,
        "float4*",
        Access::ReadOnly,
        "positions when the kernels were attached",
    ),
    e(
        "rest_normals",
        Slot::RestNormals,
        "float4*",
        Access::ReadOnly,
        "normals when the kernels were attached",
    ),
    e(
        "ring_offsets",
        Slot::RingOffsets,
        "uint*",
        Access::ReadOnly,
        "1-ring CSR offsets, vertex_count + 1",
    ),
    e(
        "ring_neighbours",
        Slot::RingNeighbours,
        "uint*",
        Access::ReadOnly,
        "1-ring CSR neighbours, ascending in each row",
    ),
    e(
        "vf_offsets",
        Slot::VfOffsets,
        "uint*",
        Access::ReadOnly,
        "vertex→face CSR offsets, vertex_count + 1",
    ),
    e(
        "vf_faces",
        Slot::VfFaces,
        "uint*",
        Access::ReadOnly,
        "vertex→face CSR faces, ascending in each row",
    ),
    e(
        "faces",
        Slot::Faces,
        "uint*",
        Access::ReadOnly,
        "3 welded vertex indices a triangle",
    ),
    e(
        "vertex_count",
        Slot::VertexCount,
        "uint",
        Access::Value,
        "welded vertices (the global size)",
    ),
    e(
        "face_count",
        Slot::FaceCount,
        "uint",
        Access::Value,
        "triangles",
    ),
    e(
        "frame",
        Slot::Frame,
        "uint",
        Access::Value,
        "frames run since start or reset, 0 first",
    ),
    e(
        "time",
        Slot::Time,
        "float",
        Access::Value,
        "seconds since start (headless: frame / 60)",
    ),
    e(
        "dt",
        Slot::Dt,
        "float",
        Access::Value,
        "seconds since the previous frame",
    ),
    e(
        "smooth_weight",
        Slot::SmoothWeight,
        "float*",
        Access::Writable,
        "ABI 2: the next Taubin step moves vertex i by w_i·λ·Δp_i (w in [0, 1], 1 at the start)",
    ),
];

const fn e(
    name: &'static str,
    slot: Slot,
    type_name: &'static str,
    access: Access,
    doc: &'static str,
) -> AbiEntry {
    AbiEntry {
        name,
        slot,
        type_name,
        access,
        doc,
    }
}

/// The ABI entry named `name`.
pub fn lookup(name: &str) -> Option<&'static AbiEntry> {
    ABI.iter().find(|a| a.name == name)
}

/// The type of a parameter from the scene's `params`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamType {
    Float,
    Int,
    Uint,
    Float4,
}

impl ParamType {
    /// From `clGetKernelArgInfo`'s type name (already [`normalise_type`]d).
    pub fn from_type_name(t: &str) -> Option<ParamType> {
        Some(match t {
            "float" => ParamType::Float,
            "int" => ParamType::Int,
            "uint" => ParamType::Uint,
            "float4" => ParamType::Float4,
            _ => return None,
        })
    }
}

/// A type name as drivers spell it, in one spelling: no spaces, `unsigned int` → `uint`.
pub fn normalise_type(t: &str) -> String {
    let t = t.trim_end_matches('\0').trim();
    let t = t
        .replace("unsigned int", "uint")
        .replace("unsignedint", "uint");
    t.split_whitespace().collect::<String>()
}

/// The ABI as a table, for error messages: every name, its declaration and meaning.
pub fn listing() -> String {
    let mut s = format!("the pbrcl user-kernel ABI {ABI_VERSION} (docs/USER_KERNELS.md):\n");
    for a in ABI {
        let decl = match a.access {
            Access::Writable => format!("__global {}", a.type_name),
            Access::ReadOnly => format!("__global const {}", a.type_name),
            Access::Value => format!("const {}", a.type_name),
        };
        let _ = writeln!(s, "    {decl} {:<16} {}", a.name, a.doc);
    }
    s.push_str("    any other name: a scene parameter (params = { name = value }), by value: float, int, uint or float4");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_listed() {
        for (k, a) in ABI.iter().enumerate() {
            assert!(
                ABI[k + 1..].iter().all(|b| b.name != a.name),
                "{} twice",
                a.name
            );
            assert!(listing().contains(a.name));
            assert_eq!(lookup(a.name).map(|x| x.slot), Some(a.slot));
        }
        assert!(lookup("nope").is_none());
    }

    #[test]
    fn type_names_normalise() {
        assert_eq!(normalise_type("unsigned int*"), "uint*");
        assert_eq!(normalise_type("float4 *\0"), "float4*");
        assert_eq!(ParamType::from_type_name("uint"), Some(ParamType::Uint));
        assert_eq!(ParamType::from_type_name("double"), None);
    }

    #[test]
    fn the_header_speaks_this_version() {
        let h = include_str!("../../../kernels/pbrcl_user.h");
        assert!(h.contains(&format!("#define PBRCL_ABI {ABI_VERSION}")));
        assert!(h.contains(&format!(
            "#if PBRCL_ABI < {ABI_OLDEST} || PBRCL_ABI > {ABI_VERSION}"
        )));
        for a in ABI {
            assert!(
                h.contains(a.name),
                "pbrcl_user.h does not document {}",
                a.name
            );
        }
    }
}
