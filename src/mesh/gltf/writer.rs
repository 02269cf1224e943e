//! Writing glTF (issue 21 item 4). From a glTF input the file is kept whole (nodes, materials,
//! textures, extensions, extras: its JSON is edited, not rebuilt) and only each placed mesh's
//! `POSITION` and `NORMAL` (and `TANGENT`, where it had one) are replaced by new accessors
//! holding the smoothed positions and recomputed normals and tangents, brought back into the
//! mesh's own frame. From an OBJ/PLY a one-mesh scene
//! is written. The output is self-contained: every buffer and image file merged into one buffer
//! (the GLB BIN chunk, or a base64 data URI in a `.gltf`), so it can be written anywhere.

use std::io::{self, Write};
use std::path::Path;

use base64::Engine as _;
use serde_json::{json, Value};

use super::super::write::MeshToWrite;
use super::super::{Mesh, MeshError, RenderVertices};
use gltf::Semantic;

use super::accessor::{read_indices, read_vec, Use};
use super::container::{parse, read_file, resolve_uri, GltfFile};
use super::geometry::{self, transform_point};

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;

/// Writes `mesh` with `positions`/`normals` as glTF (`glb` for the binary container).
/// A mesh read from a glTF file (its `source`) keeps everything else of that file.
pub fn write(w: &mut dyn Write, glb: bool, data: &MeshToWrite) -> io::Result<()> {
    let (mesh, positions, normals) = (data.mesh, data.positions, data.normals);
    let source = Path::new(&mesh.source);
    let kept = if super::is_gltf_path(source) && source.is_file() {
        keep_source(source, mesh, positions, normals).map_err(io::Error::other)?
    } else {
        None
    };
    let (doc, bin) = match kept {
        Some(k) => k,
        None => fresh(mesh, positions, normals),
    };
    write_container(w, glb, doc, bin)
}

/// Appends bufferViews/accessors to a glTF JSON, all in one merged buffer (index 0).
struct Out {
    doc: Value,
    bin: Vec<u8>,
}

impl Out {
    fn view(&mut self, data: &[u8], target: Option<u32>) -> usize {
        pad4(&mut self.bin, 0);
        let mut v = json!({"buffer": 0, "byteOffset": self.bin.len(), "byteLength": data.len()});
        if let Some(t) = target {
            v["target"] = t.into();
        }
        self.bin.extend_from_slice(data);
        push(&mut self.doc, "bufferViews", v)
    }

    fn vec3(&mut self, v: &[[f32; 3]], bounds: bool) -> usize {
        let data: Vec<u8> = v.iter().flatten().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.view(&data, Some(ARRAY_BUFFER));
        let mut a =
            json!({"bufferView": view, "componentType": FLOAT, "count": v.len(), "type": "VEC3"});
        if bounds && !v.is_empty() {
            let lo: Vec<f32> = (0..3)
                .map(|k| v.iter().map(|p| p[k]).fold(f32::INFINITY, f32::min))
                .collect();
            let hi: Vec<f32> = (0..3)
                .map(|k| v.iter().map(|p| p[k]).fold(f32::NEG_INFINITY, f32::max))
                .collect();
            a["min"] = json!(lo);
            a["max"] = json!(hi);
        }
        push(&mut self.doc, "accessors", a)
    }

    fn vec4(&mut self, v: &[[f32; 4]]) -> usize {
        let data: Vec<u8> = v.iter().flatten().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.view(&data, Some(ARRAY_BUFFER));
        let a =
            json!({"bufferView": view, "componentType": FLOAT, "count": v.len(), "type": "VEC4"});
        push(&mut self.doc, "accessors", a)
    }
}

/// Tangents for a primitive that had a `TANGENT`, recomputed for its new positions and
/// normals (`None` when it had none: nothing is added). MikkTSpace on the UV set of the
/// material's normal map (glTF 2.0 §3.7.2.1), as the reader computes them for a file without
/// tangents; where that gives none (no such UV set, a vertex no triangle uses, no tangent
/// space) the file's tangent made perpendicular to the new normal, keeping its sign.
fn new_tangents(
    file: &GltfFile<'_>,
    mesh_index: usize,
    prim: &gltf::Primitive<'_>,
    local: &[[f32; 3]],
    normals: &[[f32; 3]],
) -> Result<Option<Vec<[f32; 4]>>, MeshError> {
    let Some(ta) = prim.get(&Semantic::Tangents) else {
        return Ok(None);
    };
    let at = format!("/meshes/{mesh_index}/primitives/{}", prim.index());
    let use_at = |what: &str| Use {
        file,
        pointer: format!("{at}/{what}"),
    };
    let old = read_vec::<4>(&use_at("attributes/TANGENT"), &ta)?;
    let set = prim
        .material()
        .normal_texture()
        .map_or(0, |t| t.tex_coord());
    let uv = match prim.get(&Semantic::TexCoords(set)) {
        Some(a) => Some(read_vec::<2>(
            &use_at(&format!("attributes/TEXCOORD_{set}")),
            &a,
        )?),
        None => None,
    };
    let list = match prim.indices() {
        Some(a) => read_indices(&use_at("indices"), &a, local.len())?,
        None => (0..local.len() as u32).collect(),
    };
    let tris: Vec<[u32; 3]> = geometry::triangles(prim.mode(), &list)
        .into_iter()
        .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
        .collect();
    let n64: Vec<[f64; 3]> = normals.iter().map(|n| n.map(f64::from)).collect();
    let mut t = match &uv {
        Some(uv) if uv.len() == local.len() && old.len() == local.len() => {
            super::mikk::tangents(local, &n64, uv, &tris)
        }
        _ => {
            log::info!(
                "{}{at}: no TEXCOORD_{set} for the normal map; its TANGENTs are only made \
                 perpendicular to the new normals",
                file.path.display()
            );
            vec![[0.0; 4]; local.len()]
        }
    };
    for (k, t) in t.iter_mut().enumerate() {
        let n = normals[k];
        let keep = |v: [f32; 3]| {
            let d = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
            let v = std::array::from_fn(|c| v[c] - d * n[c]);
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            (l > 1e-6 && l.is_finite()).then(|| v.map(|c| c / l))
        };
        if let Some([x, y, z]) = keep([t[0], t[1], t[2]]) {
            *t = [x, y, z, if t[3] < 0.0 { -1.0 } else { 1.0 }];
            continue;
        }
        let o = old.get(k).copied().unwrap_or([1.0, 0.0, 0.0, 1.0]);
        let w = if o[3] < 0.0 { -1.0 } else { 1.0 };
        // The file's tangent, else any direction perpendicular to the normal.
        let xyz = keep([o[0], o[1], o[2]])
            .or_else(|| keep([1.0, 0.0, 0.0]))
            .or_else(|| keep([0.0, 1.0, 0.0]))
            .unwrap_or([1.0, 0.0, 0.0]);
        *t = [xyz[0], xyz[1], xyz[2], w];
    }
    Ok(Some(t))
}

/// Appends `v` to the array `doc[key]` (made if missing); returns its index.
fn push(doc: &mut Value, key: &str, v: Value) -> usize {
    let arr = doc
        .as_object_mut()
        .expect("a glTF document is a JSON object")
        .entry(key)
        .or_insert_with(|| Value::Array(Vec::new()));
    let a = arr.as_array_mut().expect("glTF top-level lists are arrays");
    a.push(v);
    a.len() - 1
}

/// Unit `n` as f32, `[0, 0, 1]` where it has no direction (a vertex with no usable face).
fn unit(n: [f64; 3]) -> [f32; 3] {
    let l = super::super::norm(n);
    if l > 0.0 && l.is_finite() {
        n.map(|c| (c / l) as f32)
    } else {
        [0.0, 0.0, 1.0]
    }
}

/// Inverse of a column-major 4×4 matrix, `None` if singular (a zero scale).
fn inverse_affine(m: &[[f64; 4]; 4]) -> Option<[[f64; 4]; 4]> {
    let m = glam::DMat4::from_cols_array_2d(m);
    let det = m.determinant();
    (det.abs() > 1e-300 && det.is_finite()).then(|| m.inverse().to_cols_array_2d())
}

/// `with` bytes up to a multiple of 4 (glTF aligns every view and chunk).
fn pad4(b: &mut Vec<u8>, with: u8) {
    while !b.len().is_multiple_of(4) {
        b.push(with);
    }
}

/// The input glTF with each placed mesh's POSITION/NORMAL replaced; one merged buffer.
/// `None` when `mesh` is no longer the file's geometry (subdivided, say): it is then written
/// as a new one-mesh file.
fn keep_source(
    source: &Path,
    mesh: &Mesh,
    positions: &[[f64; 3]],
    normals: &[[f64; 3]],
) -> Result<Option<(Value, Vec<u8>)>, MeshError> {
    let bytes = read_file(source)?;
    let file = parse(&bytes, source)?;
    let g = geometry::build(&file)?;
    if g.mesh.positions.len() != positions.len()
        || normals.len() != positions.len()
        || g.mesh.triangles != mesh.triangles
    {
        log::info!(
            "{}: the mesh to write is not this file's geometry any more; writing a new glTF",
            source.display()
        );
        return Ok(None);
    }
    let json_bytes: Vec<u8> = if bytes.starts_with(b"glTF") {
        gltf::binary::Glb::from_slice(&bytes)
            .map(|g| g.json.into_owned())
            .map_err(|e| MeshError::new(source, None, e.to_string(), "re-export the file"))?
    } else {
        bytes.clone()
    };
    let doc: Value = serde_json::from_slice(&json_bytes)
        .map_err(|e| MeshError::new(source, None, e.to_string(), "re-export the file"))?;
    let mut out = Out {
        doc,
        bin: Vec::new(),
    };
    // Merge every buffer into buffer 0, moving the views with them.
    let mut base = Vec::new();
    for b in &file.buffers {
        pad4(&mut out.bin, 0);
        base.push(out.bin.len());
        out.bin.extend_from_slice(b);
    }
    if let Some(views) = out.doc.get_mut("bufferViews").and_then(Value::as_array_mut) {
        for v in views {
            let b = v["buffer"].as_u64().unwrap_or(0) as usize;
            let off = v["byteOffset"].as_u64().unwrap_or(0) as usize;
            v["byteOffset"] = (off + base.get(b).copied().unwrap_or(0)).into();
            v["buffer"] = 0.into();
        }
    }
    embed_images(&mut out, source)?;
    let mut done = vec![false; file.document.meshes().len()];
    for inst in &g.instances {
        if std::mem::replace(&mut done[inst.mesh], true) {
            continue; // a mesh placed twice is written once, from its first placement
        }
        let inv = inverse_affine(&inst.matrix).ok_or_else(|| {
            MeshError::new(
                source,
                None,
                format!(
                    "/nodes/{}: its world matrix is singular",
                    inst.node.unwrap_or(0)
                ),
                "give the node an invertible transform (no zero scale)",
            )
        })?;
        for (p, welded) in inst.welded.iter().enumerate() {
            if welded.is_empty() {
                continue;
            }
            let local: Vec<[f32; 3]> = welded
                .iter()
                .map(|&i| transform_point(&inv, positions[i as usize]).map(|c| c as f32))
                .collect();
            // A normal goes back by the transpose of the world matrix's linear part.
            let m = &inst.matrix;
            let local_n: Vec<[f32; 3]> = welded
                .iter()
                .map(|&i| {
                    let n = normals[i as usize];
                    unit(std::array::from_fn(|c| {
                        (0..3).map(|r| m[c][r] * n[r]).sum()
                    }))
                })
                .collect();
            let tangents = match file.document.meshes().nth(inst.mesh) {
                Some(gm) => match gm.primitives().nth(p) {
                    Some(prim) => new_tangents(&file, inst.mesh, &prim, &local, &local_n)?,
                    None => None,
                },
                None => None,
            };
            let pa = out.vec3(&local, true);
            let na = out.vec3(&local_n, false);
            let ta = tangents.map(|t| out.vec4(&t));
            let attrs = &mut out.doc["meshes"][inst.mesh]["primitives"][p]["attributes"];
            attrs["POSITION"] = pa.into();
            attrs["NORMAL"] = na.into();
            if let Some(ta) = ta {
                attrs["TANGENT"] = ta.into();
            }
        }
    }
    Ok(Some((out.doc, out.bin)))
}

/// Image files beside the input become bufferViews of the merged buffer (data URIs stay).
fn embed_images(out: &mut Out, source: &Path) -> Result<(), MeshError> {
    let n = out
        .doc
        .get("images")
        .and_then(Value::as_array)
        .map_or(0, Vec::len);
    for i in 0..n {
        let Some(uri) = out.doc["images"][i]["uri"].as_str().map(str::to_string) else {
            continue;
        };
        if uri.starts_with("data:") {
            continue;
        }
        let file = resolve_uri(&uri, &format!("/images/{i}"), source)?;
        let data = std::fs::read(&file).map_err(|e| {
            MeshError::new(
                source,
                None,
                format!("/images/{i}: cannot read {}: {e}", file.display()),
                "put the image beside the glTF file",
            )
        })?;
        let mime = if data.starts_with(b"\x89PNG") {
            "image/png"
        } else {
            "image/jpeg"
        };
        let view = out.view(&data, None);
        let img = out.doc["images"][i]
            .as_object_mut()
            .expect("an image is an object");
        img.remove("uri");
        img.insert("bufferView".into(), view.into());
        img.insert("mimeType".into(), mime.into());
    }
    Ok(())
}

/// A one-mesh glTF of an OBJ/PLY mesh: render vertices (UV seams split), u32 indices, and
/// the MTL's factors as a metal/roughness material.
fn fresh(mesh: &Mesh, positions: &[[f64; 3]], normals: &[[f64; 3]]) -> (Value, Vec<u8>) {
    let rv = RenderVertices::build(mesh);
    let mut out = Out {
        doc: json!({"asset": {"version": "2.0", "generator": "pbrcl"}}),
        bin: Vec::new(),
    };
    let p: Vec<[f32; 3]> = rv
        .position_of
        .iter()
        .map(|&i| positions[i as usize].map(|c| c as f32))
        .collect();
    let n: Vec<[f32; 3]> = rv
        .position_of
        .iter()
        .map(|&i| unit(normals[i as usize]))
        .collect();
    let mut attrs = json!({"POSITION": out.vec3(&p, true), "NORMAL": out.vec3(&n, false)});
    if !rv.texcoords.is_empty() {
        let data: Vec<u8> = rv
            .texcoords
            .iter()
            .flat_map(|t| [t[0], 1.0 - t[1]])
            .flat_map(f32::to_le_bytes)
            .collect();
        let view = out.view(&data, Some(ARRAY_BUFFER));
        let a = json!({"bufferView": view, "componentType": FLOAT, "count": rv.texcoords.len(), "type": "VEC2"});
        attrs["TEXCOORD_0"] = push(&mut out.doc, "accessors", a).into();
    }
    let idx: Vec<u8> = rv.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
    let view = out.view(&idx, Some(ELEMENT_ARRAY_BUFFER));
    let ia = json!({"bufferView": view, "componentType": UNSIGNED_INT, "count": rv.indices.len(), "type": "SCALAR"});
    let indices = push(&mut out.doc, "accessors", ia);
    let mut prim = json!({"attributes": attrs, "indices": indices, "mode": 4});
    if let Some(m) = &mesh.material {
        let [r, g, b] = m.diffuse.unwrap_or([1.0; 3]).map(|c| c.clamp(0.0, 1.0));
        let mut pbr = json!({"baseColorFactor": [r, g, b, 1.0]});
        if let Some(v) = m.metallic {
            pbr["metallicFactor"] = v.clamp(0.0, 1.0).into();
        }
        if let Some(v) = m.roughness {
            pbr["roughnessFactor"] = v.clamp(0.0, 1.0).into();
        }
        prim["material"] = push(
            &mut out.doc,
            "materials",
            json!({"name": m.name, "pbrMetallicRoughness": pbr}),
        )
        .into();
    }
    let name = Path::new(&mesh.source)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "mesh".into());
    let m = push(
        &mut out.doc,
        "meshes",
        json!({"name": name, "primitives": [prim]}),
    );
    let node = push(&mut out.doc, "nodes", json!({"name": name, "mesh": m}));
    out.doc["scenes"] = json!([{"nodes": [node]}]);
    out.doc["scene"] = 0.into();
    (out.doc, out.bin)
}

/// The JSON and its one buffer as a GLB (JSON + BIN chunks) or a `.gltf` with a data URI.
fn write_container(
    w: &mut dyn Write,
    glb: bool,
    mut doc: Value,
    mut bin: Vec<u8>,
) -> io::Result<()> {
    pad4(&mut bin, 0);
    let mut buffer = json!({"byteLength": bin.len()});
    if !glb {
        let b64 = base64::engine::general_purpose::STANDARD.encode(&bin);
        buffer["uri"] = format!("data:application/octet-stream;base64,{b64}").into();
    }
    doc["buffers"] = json!([buffer]);
    let mut text = serde_json::to_vec(&doc).map_err(io::Error::other)?;
    if !glb {
        return w.write_all(&text);
    }
    pad4(&mut text, b' ');
    let total = 12 + 8 + text.len() + 8 + bin.len();
    let total = u32::try_from(total).map_err(|_| io::Error::other("a GLB holds at most 4 GiB"))?;
    w.write_all(b"glTF")?;
    w.write_all(&2u32.to_le_bytes())?;
    w.write_all(&total.to_le_bytes())?;
    w.write_all(&(text.len() as u32).to_le_bytes())?;
    w.write_all(b"JSON")?;
    w.write_all(&text)?;
    w.write_all(&(bin.len() as u32).to_le_bytes())?;
    w.write_all(b"BIN\0")?;
    w.write_all(&bin)
}
