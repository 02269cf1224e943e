//! The glTF container: `.glb` chunks or `.gltf` JSON, the required-extension check, and the
//! buffers, each loaded only after its URI and size were checked (`gltf::import` reads and
//! decodes everything first, so none of these checks could run before allocation).

use std::borrow::Cow;
use std::path::{Component, Path, PathBuf};

use base64::Engine as _;

use super::super::MeshError;

/// The largest `.gltf` JSON we parse; real scenes' JSON is a few MB (the arrays live in buffers).
const MAX_JSON_BYTES: u64 = 256 << 20;
/// The largest file we read at all (a `.glb` length field is a u32: 4 GiB).
const MAX_FILE_BYTES: u64 = 4 << 30;

/// Required extensions the reader implements: quantized attributes are ordinary (normalized)
/// integer accessors to [`super::accessor`], which reads every component type.
pub const READ_EXTENSIONS: &[&str] = &["KHR_mesh_quantization"];

/// A parsed and validated glTF file with its buffers in memory.
pub struct GltfFile<'a> {
    pub path: PathBuf,
    pub document: gltf::Document,
    /// Buffer `i`'s bytes, exactly `byteLength` long (a GLB's BIN chunk may be padded: cut).
    pub buffers: Vec<Cow<'a, [u8]>>,
}

/// Reads `path` whole after checking its size; `bytes` then outlives the [`GltfFile`].
pub fn read_file(path: &Path) -> Result<Vec<u8>, MeshError> {
    let meta = std::fs::metadata(path).map_err(|e| io_error(path, &e))?;
    if meta.len() > MAX_FILE_BYTES {
        return Err(MeshError::new(
            path,
            None,
            format!("{} bytes: larger than glTF's 4 GiB limit", meta.len()),
            "split the scene into several files",
        ));
    }
    std::fs::read(path).map_err(|e| io_error(path, &e))
}

fn io_error(path: &Path, e: &std::io::Error) -> MeshError {
    MeshError::new(
        path,
        None,
        format!("cannot read: {e}"),
        "check the path and its permissions",
    )
}

/// Parses `bytes` (a `.glb` or `.gltf`; `path` names it and its folder resolves relative URIs).
pub fn parse<'a>(bytes: &'a [u8], path: &Path) -> Result<GltfFile<'a>, MeshError> {
    let (json, bin): (Cow<'a, [u8]>, Option<Cow<'a, [u8]>>) = if bytes.starts_with(b"glTF") {
        let glb = gltf::binary::Glb::from_slice(bytes).map_err(|e| {
            MeshError::new(
                path,
                None,
                format!("not a valid GLB container: {e}"),
                "re-export the file, or check it with gltf-validator",
            )
        })?;
        (glb.json, glb.bin)
    } else {
        if bytes.len() as u64 > MAX_JSON_BYTES {
            return Err(MeshError::new(
                path,
                None,
                format!(
                    "{} bytes of glTF JSON (the limit is {MAX_JSON_BYTES})",
                    bytes.len()
                ),
                "store the arrays in a .bin buffer or write a .glb",
            ));
        }
        (Cow::Borrowed(bytes), None)
    };
    let mut root = gltf::json::Root::from_slice(&json).map_err(|e| {
        MeshError::new(
            path,
            Some(e.line()),
            format!("not glTF JSON: {e}"),
            "re-export the file, or check it with gltf-validator",
        )
    })?;
    check_required_extensions(&root, path)?;
    // Our own required extensions are not the crate's: keep its validation from refusing them.
    root.extensions_required
        .retain(|e| !READ_EXTENSIONS.contains(&e.as_str()));
    check_position_indices(&root, path)?;
    let document = gltf::Document::from_json(root).map_err(|e| validation_error(path, e))?;
    let buffers = load_buffers(&document, bin, path)?;
    Ok(GltfFile {
        path: path.to_path_buf(),
        document,
        buffers,
    })
}

/// The crate's validation indexes `accessors[POSITION]` unchecked (gltf-json 1.4.1,
/// `primitive_validate_hook`): a dangling POSITION index would panic there, so it is checked
/// here first.
fn check_position_indices(root: &gltf::json::Root, path: &Path) -> Result<(), MeshError> {
    use gltf::json::validation::Checked;
    let n = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let pos = prim
                .attributes
                .get(&Checked::Valid(gltf::json::mesh::Semantic::Positions));
            if let Some(i) = pos.filter(|i| i.value() >= n) {
                return Err(MeshError::new(
                    path,
                    None,
                    format!(
                        "/meshes/{m}/primitives/{p}/attributes/POSITION: accessor {} does not exist (the file has {n})",
                        i.value()
                    ),
                    "re-export the file, or check it with gltf-validator",
                ));
            }
        }
    }
    Ok(())
}

/// Refuses a required extension the reader does not implement, by name, with the fix.
fn check_required_extensions(root: &gltf::json::Root, path: &Path) -> Result<(), MeshError> {
    for (i, ext) in root.extensions_required.iter().enumerate() {
        if READ_EXTENSIONS.contains(&ext.as_str()) {
            continue;
        }
        let fix = match ext.as_str() {
            "KHR_draco_mesh_compression" | "EXT_meshopt_compression" => {
                "decompress it: `gltf-transform copy in.glb out.glb` (npm @gltf-transform/cli) or `gltfpack -i in.glb -o out.glb -noq`"
            }
            "KHR_texture_basisu" | "EXT_texture_webp" | "EXT_texture_avif" => {
                "convert its textures to PNG/JPEG: `gltf-transform png in.glb out.glb`"
            }
            _ => "re-export the file without it, or convert it with gltf-transform (npm @gltf-transform/cli)",
        };
        return Err(MeshError::new(
            path,
            None,
            format!("/extensionsRequired/{i}: the file requires {ext}, which pbrcl does not read"),
            fix,
        ));
    }
    Ok(())
}

/// The crate's schema errors, as JSON pointers (`meshes[0].primitives[1]` →
/// `/meshes/0/primitives/1`).
fn validation_error(path: &Path, e: gltf::Error) -> MeshError {
    let message = match e {
        gltf::Error::Validation(errors) => {
            let shown: Vec<String> = errors
                .iter()
                .take(5)
                .map(|(p, err)| format!("{}: {err}", json_pointer(&p.to_string())))
                .collect();
            let more = errors.len().saturating_sub(5);
            let more = if more > 0 {
                format!(" (and {more} more)")
            } else {
                String::new()
            };
            format!("breaks the glTF 2.0 schema: {}{more}", shown.join("; "))
        }
        other => format!("not valid glTF: {other}"),
    };
    MeshError::new(
        path,
        None,
        message,
        "re-export the file, or check it with gltf-validator",
    )
}

/// `meshes[0].primitives[1].attributes["POSITION"]` → `/meshes/0/primitives/1/attributes/POSITION`.
pub fn json_pointer(crate_path: &str) -> String {
    let mut out = String::from("/");
    for c in crate_path.chars() {
        match c {
            '.' | '[' => out.push('/'),
            ']' | '"' => {}
            c => out.push(c),
        }
    }
    out.replace("//", "/")
}

/// Loads every buffer: the GLB BIN chunk, a data URI or a file beside the glTF; its size is
/// checked against `byteLength` before anything is read or decoded.
fn load_buffers<'a>(
    doc: &gltf::Document,
    mut bin: Option<Cow<'a, [u8]>>,
    path: &Path,
) -> Result<Vec<Cow<'a, [u8]>>, MeshError> {
    let mut out = Vec::new();
    for buffer in doc.buffers() {
        let i = buffer.index();
        let want = buffer.length();
        let at = format!("/buffers/{i}");
        let short = |have: usize| {
            MeshError::new(
                path,
                None,
                format!("{at}: byteLength is {want} but the data holds {have} bytes"),
                "re-export the file: its buffer was cut or its byteLength is wrong",
            )
        };
        let data: Cow<'a, [u8]> = match buffer.source() {
            gltf::buffer::Source::Bin => {
                let Some(chunk) = bin.take() else {
                    return Err(MeshError::new(
                        path,
                        None,
                        format!("{at}: names the GLB BIN chunk, which the file does not have"),
                        "re-export the file as .glb with its binary chunk, or give the buffer a uri",
                    ));
                };
                if chunk.len() < want {
                    return Err(short(chunk.len()));
                }
                match chunk {
                    Cow::Borrowed(b) => Cow::Borrowed(&b[..want]),
                    Cow::Owned(mut v) => {
                        v.truncate(want);
                        Cow::Owned(v)
                    }
                }
            }
            gltf::buffer::Source::Uri(uri) => {
                let data = if let Some(rest) = uri.strip_prefix("data:") {
                    decode_data_uri(rest, want, &at, path)?
                } else {
                    let file = resolve_uri(uri, &at, path)?;
                    let len = std::fs::metadata(&file)
                        .map_err(|e| missing(&file, &at, uri, &e, path))?
                        .len();
                    if len < want as u64 {
                        return Err(short(len as usize));
                    }
                    let mut v =
                        std::fs::read(&file).map_err(|e| missing(&file, &at, uri, &e, path))?;
                    v.truncate(want);
                    v
                };
                if data.len() < want {
                    return Err(short(data.len()));
                }
                Cow::Owned(data)
            }
        };
        out.push(data);
    }
    Ok(out)
}

fn missing(file: &Path, at: &str, uri: &str, e: &std::io::Error, path: &Path) -> MeshError {
    MeshError::new(
        path,
        None,
        format!(
            "{at}: cannot read its uri {uri:?} ({}): {e}",
            file.display()
        ),
        "put the buffer file beside the .gltf, or write a self-contained .glb",
    )
}

/// Decodes `data:[mime][;base64],payload` after checking the decoded size can hold `want`.
pub fn decode_data_uri(
    rest: &str,
    want: usize,
    at: &str,
    path: &Path,
) -> Result<Vec<u8>, MeshError> {
    let bad = |what: &str| {
        MeshError::new(
            path,
            None,
            format!("{at}: data URI {what}"),
            "write the buffer as base64 (`data:application/octet-stream;base64,...`) or as a .bin file",
        )
    };
    let Some((head, payload)) = rest.split_once(',') else {
        return Err(bad("has no ',' before its payload"));
    };
    if !head.ends_with(";base64") {
        return Err(bad("is not base64"));
    }
    // base64 holds 3 bytes per 4 characters: refuse before decoding when it cannot be enough.
    if payload.len() / 4 * 3 + 3 < want {
        return Err(bad(&format!(
            "holds at most {} bytes, byteLength is {want}",
            payload.len() / 4 * 3
        )));
    }
    base64::engine::general_purpose::STANDARD
        .decode(payload)
        .map_err(|e| bad(&format!("is not valid base64: {e}")))
}

/// Resolves a relative URI against the glTF's folder; refuses absolute paths, schemes and any
/// path that climbs out of the folder (`../../etc/passwd`).
pub fn resolve_uri(uri: &str, at: &str, path: &Path) -> Result<PathBuf, MeshError> {
    let refuse = |why: &str| {
        MeshError::new(
            path,
            None,
            format!("{at}: uri {uri:?} {why}"),
            "keep the file's buffers and images in its folder (or below it), named relatively",
        )
    };
    if uri.contains("://") || uri.contains(':') {
        return Err(refuse("is not a relative file name"));
    }
    let decoded = percent_decode(uri).ok_or_else(|| refuse("has a bad %-escape"))?;
    let rel = Path::new(&decoded);
    if rel.is_absolute() || decoded.starts_with('\\') {
        return Err(refuse("is an absolute path"));
    }
    if rel
        .components()
        .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(refuse("leaves the file's folder"));
    }
    Ok(path.parent().unwrap_or(Path::new(".")).join(rel))
}

/// `%20` → ` `; `None` on a cut or non-hex escape or non-UTF-8 result.
fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}
