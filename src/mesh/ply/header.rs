//! The PLY header: its lines read within bounds, then each element's properties mapped to
//! what they mean to the mesh ([`Role`]), refusing the shapes the mesh cannot use.

use std::io::{BufRead, Read};
use std::path::Path;

use ply_rs_bw::ply::{ElementDef, PropertyType, ScalarType};

use super::super::obj::MAX_LINE_BYTES;
use super::super::MeshError;

/// The header, read line by line with the same 16 MiB cap as OBJ lines (for each line and
/// for the whole header), so a header of endless bytes (/dev/zero, a 3 GB comment, a binary
/// body with no `end_header`) fails with a message instead of exhausting memory. Also
/// refuses an element, or a property of one element, declared twice (the parser keeps
/// one of them, and the data would then have more values than the header). Returns the header's bytes and its line count.
pub(super) fn read_header_bytes<R: BufRead>(
    r: &mut R,
    path: &Path,
) -> Result<(Vec<u8>, usize), MeshError> {
    let fix_end = "a PLY header is text lines ending with `end_header`; re-export the file";
    let magic = r.fill_buf().map_err(|e| {
        MeshError::new(
            path,
            None,
            format!("read failed: {e}"),
            "check the file (a .gz must be complete)",
        )
    })?;
    if !(magic.starts_with(b"ply\n") || magic.starts_with(b"ply\r\n") || magic == b"ply") {
        return Err(MeshError::new(
            path,
            Some(1),
            "not a readable PLY header: the file does not start with a `ply` line",
            "give an ASCII or binary PLY with `vertex` and `face` elements (gzip allowed)",
        ));
    }
    let mut bytes = Vec::with_capacity(1024);
    let mut elements: Vec<(String, usize)> = Vec::new();
    // The current element's properties: (name, line).
    let mut properties: Vec<(String, usize)> = Vec::new();
    let mut line = 0usize;
    loop {
        let start = bytes.len();
        let budget = MAX_LINE_BYTES + 1 - (start as u64).min(MAX_LINE_BYTES);
        let n = r
            .by_ref()
            .take(budget)
            .read_until(b'\n', &mut bytes)
            .map_err(|e| {
                MeshError::new(
                    path,
                    Some(line + 1),
                    format!("read failed: {e}"),
                    "check the file (a .gz must be complete)",
                )
            })?;
        if n == 0 {
            return Err(MeshError::new(
                path,
                Some(line),
                format!(
                    "the header has no `end_header` line (the file ends at header line {line})"
                ),
                fix_end,
            ));
        }
        line += 1;
        if bytes.len() as u64 > MAX_LINE_BYTES {
            return Err(MeshError::new(
                path,
                Some(line),
                format!("the header is longer than {} MiB", MAX_LINE_BYTES >> 20),
                "this is not a PLY header (or it is corrupt); re-export the file",
            ));
        }
        let text = match std::str::from_utf8(&bytes[start..]) {
            Ok(t) if !t.contains('\0') => t.trim(),
            _ => {
                return Err(MeshError::new(
                    path,
                    Some(line),
                    "binary data in the header: there is no `end_header` line before it",
                    fix_end,
                ))
            }
        };
        let mut words = text.split_ascii_whitespace();
        match words.next() {
            Some("end_header") => return Ok((bytes, line)),
            Some("element") => {
                let name = words.next().unwrap_or("").to_string();
                if let Some((_, first)) = elements.iter().find(|(n, _)| *n == name) {
                    return Err(MeshError::new(
                        path,
                        Some(line),
                        format!("element `{name}` is declared twice (lines {first} and {line})"),
                        "each element may appear once in a PLY header; fix or re-export the file",
                    ));
                }
                elements.push((name, line));
                properties.clear();
            }
            Some("property") => {
                let name = words.last().unwrap_or("").to_string();
                if let Some((_, first)) = properties.iter().find(|(n, _)| *n == name) {
                    let element = elements.last().map_or("", |(e, _)| e.as_str());
                    return Err(MeshError::new(
                        path,
                        Some(line),
                        format!(
                            "element `{element}` declares property `{name}` twice (lines {first} and {line})"
                        ),
                        "each property may appear once in an element; remove or rename the duplicate, or re-export the file",
                    ));
                }
                properties.push((name, line));
            }
            _ => {}
        }
    }
}

/// What a property of an element means to the mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Role {
    Coord(usize),
    U,
    V,
    Indices,
    /// A scalar vertex property kept as the mesh's `vertex_properties[k]`.
    Extra(usize),
    Ignore,
}

#[derive(Clone, Debug)]
pub(super) struct Prop {
    pub(super) name: String,
    /// `None` for a scalar, else the list's count type.
    pub(super) count: Option<ScalarType>,
    pub(super) item: ScalarType,
    pub(super) role: Role,
}

/// Vertex properties the mesh reads as geometry, UVs or colour (or drops), never as
/// [`Role::Extra`].
pub(super) const STANDARD_VERTEX: [&str; 16] = [
    "x",
    "y",
    "z",
    "nx",
    "ny",
    "nz",
    "s",
    "t",
    "u",
    "v",
    "texture_u",
    "texture_v",
    "red",
    "green",
    "blue",
    "alpha",
];

/// PLY's own name of a scalar type (what a writer of the header would write).
pub(super) fn type_name(t: &ScalarType) -> &'static str {
    match t {
        ScalarType::Char => "char",
        ScalarType::UChar => "uchar",
        ScalarType::Short => "short",
        ScalarType::UShort => "ushort",
        ScalarType::Int => "int",
        ScalarType::UInt => "uint",
        ScalarType::Float => "float",
        ScalarType::Double => "double",
    }
}

/// Maps an element's properties to their roles, refusing the shapes the mesh cannot use.
pub(super) fn plan(
    path: &Path,
    element: &str,
    def: &ElementDef,
    has_uv: bool,
) -> Result<Vec<Prop>, MeshError> {
    let mut props = Vec::with_capacity(def.properties.len());
    let mut extras = 0;
    for (pname, p) in &def.properties {
        let (count, item) = match &p.data_type {
            PropertyType::Scalar(t) => (None, t.clone()),
            PropertyType::List(c, t) => (Some(c.clone()), t.clone()),
        };
        let role = match (element, pname.as_str()) {
            ("vertex", "x") => Role::Coord(0),
            ("vertex", "y") => Role::Coord(1),
            ("vertex", "z") => Role::Coord(2),
            ("vertex", "s") if has_uv => Role::U,
            ("vertex", "u") if has_uv && !def.properties.contains_key("s") => Role::U,
            ("vertex", "t") if has_uv => Role::V,
            ("vertex", "v") if has_uv && !def.properties.contains_key("t") => Role::V,
            ("vertex", name) if count.is_none() && !STANDARD_VERTEX.contains(&name) => {
                extras += 1;
                Role::Extra(extras - 1)
            }
            ("face", "vertex_indices") => Role::Indices,
            ("face", "vertex_index") if !def.properties.contains_key("vertex_indices") => {
                Role::Indices
            }
            _ => Role::Ignore,
        };
        if let Some(c) = &count {
            if matches!(c, ScalarType::Float | ScalarType::Double) {
                return Err(MeshError::new(
                    path,
                    None,
                    format!("`{element}` property `{pname}` is a list counted by a float"),
                    "a PLY list's count type must be an integer type (uchar, int, …); fix the header",
                ));
            }
        }
        match role {
            Role::Coord(_) | Role::U | Role::V if count.is_some() => {
                return Err(MeshError::new(
                    path,
                    None,
                    format!("vertex property `{pname}` is a list, not a number"),
                    "a PLY vertex needs scalar x, y and z; fix the header",
                ));
            }
            Role::Indices
                if count.is_none() || matches!(item, ScalarType::Float | ScalarType::Double) =>
            {
                return Err(MeshError::new(
                    path,
                    None,
                    format!("face property `{pname}` is not a list of integers"),
                    "a PLY face needs a `vertex_indices` list of non-negative integers",
                ));
            }
            _ => {}
        }
        props.push(Prop {
            name: pname.clone(),
            count,
            item,
            role,
        });
    }
    if element == "vertex" {
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            if !props.iter().any(|p| p.role == Role::Coord(k)) && def.count > 0 {
                return Err(MeshError::new(
                    path,
                    None,
                    format!("the `vertex` element has no numeric `{axis}` property"),
                    "a PLY vertex needs x, y and z",
                ));
            }
        }
    }
    if element == "face" && def.count > 0 && !props.iter().any(|p| p.role == Role::Indices) {
        return Err(MeshError::new(
            path,
            None,
            "the `face` element has no integer `vertex_indices` list",
            "a PLY face needs a `vertex_indices` list of non-negative integers",
        ));
    }
    Ok(props)
}

pub(super) fn scalar_size(t: &ScalarType) -> usize {
    match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}
