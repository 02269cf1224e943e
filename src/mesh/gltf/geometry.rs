//! Primitives → one welded [`Mesh`]: triangles from lists, strips and fans; every mesh
//! instance (a node naming a mesh, under its world transform) welded by exact f32 position
//! across its primitives (glTF splits vertices at UV and normal seams; a seam must never tear)
//! and never across meshes, so each instance is its own connected part of the Taubin chain.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use gltf::mesh::Mode;
use gltf::Semantic;

use super::super::{Mesh, MeshError};
use super::accessor::{read_indices, read_vec, Use};
use super::container::GltfFile;

/// A multiply-xor hasher for the weld's exact position keys: they are float bits, not
/// attacker-chosen strings worth SipHash (a hostile file can only make its own load slower,
/// and its size bounds that), and the weld is the reader's hot loop.
#[derive(Default)]
struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for c in bytes.chunks(8) {
            let mut w = [0u8; 8];
            w[..c.len()].copy_from_slice(c);
            self.0 = (self.0.rotate_left(26) ^ u64::from_le_bytes(w))
                .wrapping_mul(0x9E37_79B9_7F4A_7C15);
        }
    }
}

/// Where one glTF mesh instance's vertices went in the welded [`Mesh`].
#[derive(Clone, Debug)]
pub struct Instance {
    /// The node that places it (`None` when the file has no scene and meshes are read as-is).
    pub node: Option<usize>,
    pub mesh: usize,
    /// Column-major world matrix (node hierarchy), in float64.
    pub matrix: [[f64; 4]; 4],
    /// Its first welded position in [`Mesh::positions`].
    pub first_position: u32,
    /// Per primitive (by index in the glTF mesh), each glTF vertex's welded position
    /// (global index); empty for primitives that are not triangles.
    pub welded: Vec<Vec<u32>>,
}

/// The welded mesh and how the file's vertices map onto it.
pub struct Geometry {
    pub mesh: Mesh,
    pub instances: Vec<Instance>,
    /// Primitives skipped (points and lines), as JSON pointers.
    pub skipped: Vec<String>,
}

const IDENTITY: [[f64; 4]; 4] = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

/// `a · b` for column-major 4×4 matrices.
fn mul(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut m = [[0.0; 4]; 4];
    for (c, col) in m.iter_mut().enumerate() {
        for (r, v) in col.iter_mut().enumerate() {
            *v = (0..4).map(|k| a[k][r] * b[c][k]).sum();
        }
    }
    m
}

/// The point `p` under the column-major matrix `m`.
pub fn transform_point(m: &[[f64; 4]; 4], p: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|r| m[0][r] * p[0] + m[1][r] * p[1] + m[2][r] * p[2] + m[3][r])
}

/// The mesh instances of the default scene (or the first), depth first; every mesh once with
/// the identity when the file has no scene.
/// A node (if any) placing mesh `.1` under the world matrix `.2`.
type Placement = (Option<usize>, usize, [[f64; 4]; 4]);

fn instances(file: &GltfFile<'_>) -> Result<Vec<Placement>, MeshError> {
    let doc = &file.document;
    let Some(scene) = doc.default_scene().or_else(|| doc.scenes().next()) else {
        return Ok(doc.meshes().map(|m| (None, m.index(), IDENTITY)).collect());
    };
    let mut seen = vec![false; doc.nodes().len()];
    let mut out = Vec::new();
    let mut stack: Vec<(gltf::Node, [[f64; 4]; 4])> =
        scene.nodes().map(|n| (n, IDENTITY)).collect();
    while let Some((node, parent)) = stack.pop() {
        if std::mem::replace(&mut seen[node.index()], true) {
            return Err(MeshError::new(
                &file.path,
                None,
                format!(
                    "/nodes/{}: appears twice in scene {}'s hierarchy (a cycle or two parents)",
                    node.index(),
                    scene.index()
                ),
                "give every node one parent (glTF 2.0 §3.5.3); re-export the file",
            ));
        }
        let local = node.transform().matrix().map(|c| c.map(f64::from));
        let world = mul(&parent, &local);
        if let Some(m) = node.mesh() {
            out.push((Some(node.index()), m.index(), world));
        }
        // Push children reversed so they come out in file order.
        let children: Vec<_> = node.children().collect();
        stack.extend(children.into_iter().rev().map(|c| (c, world)));
    }
    Ok(out)
}

/// Builds the welded [`Mesh`] of every mesh instance of the file's scene.
pub fn build(file: &GltfFile<'_>) -> Result<Geometry, MeshError> {
    let doc = &file.document;
    let mut mesh = Mesh {
        source: file.path.display().to_string(),
        ..Mesh::default()
    };
    let mut corner_uv: Vec<[u32; 3]> = Vec::new();
    let mut any_uv = false;
    let mut skipped = Vec::new();
    let mut out = Vec::new();
    // Instancing multiplies a mesh without more bytes in the file: the vertices read over all
    // instances are bounded by what the buffers could hold 64 times over (memory stays bounded).
    let buffer_bytes: usize = file.buffers.iter().map(|b| b.len()).sum();
    let budget = 64 * (buffer_bytes / 12) + (1 << 20);
    let mut read = 0usize;
    let placements = instances(file)?;
    // Corner UVs only when some placed triangle primitive has TEXCOORD_0: a mesh without UVs
    // then holds no per-corner arrays while it loads (the peak RSS of a big file).
    let want_uv = placements.iter().any(|(_, m, _)| {
        doc.meshes().nth(*m).is_some_and(|gm| {
            gm.primitives().any(|p| {
                matches!(
                    p.mode(),
                    Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
                ) && p.get(&Semantic::TexCoords(0)).is_some()
            })
        })
    });
    for (node, mesh_index, matrix) in placements {
        let Some(gm) = doc.meshes().nth(mesh_index) else {
            continue;
        };
        let first_position = mesh.positions.len() as u32;
        // Exact f32 bits of the local position (−0 as +0) → welded global index.
        let mut weld: HashMap<[u32; 3], u32, BuildHasherDefault<KeyHasher>> = HashMap::default();
        let mut welded_per_prim = Vec::new();
        for prim in gm.primitives() {
            let at = format!("/meshes/{mesh_index}/primitives/{}", prim.index());
            let mode = prim.mode();
            if !matches!(
                mode,
                Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
            ) {
                skipped.push(at);
                welded_per_prim.push(Vec::new());
                continue;
            }
            let Some(pos_acc) = prim.get(&Semantic::Positions) else {
                return Err(MeshError::new(
                    &file.path,
                    None,
                    format!("{at}/attributes: has no POSITION"),
                    "re-export the file: every triangle primitive needs POSITION",
                ));
            };
            let u = Use {
                file,
                pointer: format!("{at}/attributes/POSITION"),
            };
            let local = read_vec::<3>(&u, &pos_acc)?;
            read = read.saturating_add(pos_acc.count());
            if read > budget {
                return Err(MeshError::new(
                    &file.path,
                    None,
                    format!("{at}: the scene's instances read over {budget} vertices from {buffer_bytes} bytes of buffers"),
                    "instance fewer copies of the mesh (each node placing a mesh is read as its own copy)",
                ));
            }
            let uv = match prim.get(&Semantic::TexCoords(0)) {
                Some(a) => {
                    let u = Use {
                        file,
                        pointer: format!("{at}/attributes/TEXCOORD_0"),
                    };
                    let v = read_vec::<2>(&u, &a)?;
                    if v.len() != local.len() {
                        return Err(u.error(
                            &a,
                            format!("{} elements but POSITION has {}", v.len(), local.len()),
                        ));
                    }
                    Some(v)
                }
                None => None,
            };
            weld.reserve(local.len());
            mesh.positions.reserve(local.len());
            let mut welded = Vec::with_capacity(local.len());
            for (k, p) in local.iter().enumerate() {
                if !p.iter().all(|c| c.is_finite()) {
                    return Err(u.error(
                        &pos_acc,
                        format!("vertex {k} is {p:?}, not a finite position"),
                    ));
                }
                let key = p.map(|c| (c + 0.0).to_bits());
                let id = *weld.entry(key).or_insert_with(|| {
                    mesh.positions
                        .push(transform_point(&matrix, p.map(f64::from)));
                    (mesh.positions.len() - 1) as u32
                });
                welded.push(id);
            }
            let uv_base = mesh.texcoords.len() as u32;
            match &uv {
                _ if !want_uv => {}
                Some(v) => {
                    any_uv = true;
                    // glTF's v runs down the image, the renderer's (OBJ's `vt`) up it.
                    mesh.texcoords.extend(v.iter().map(|t| {
                        if t.iter().all(|c| c.is_finite()) {
                            [t[0], 1.0 - t[1]]
                        } else {
                            [0.0, 0.0]
                        }
                    }));
                }
                None => mesh
                    .texcoords
                    .extend(std::iter::repeat_n([0.0f32; 2], local.len())),
            }
            let list = match prim.indices() {
                Some(a) => {
                    let u = Use {
                        file,
                        pointer: format!("{at}/indices"),
                    };
                    read_indices(&u, &a, local.len())?
                }
                None => (0..local.len() as u32).collect(),
            };
            // A list's triangles are read in place; strips and fans are converted first.
            let listed = matches!(mode, Mode::Triangles);
            let tris: Box<dyn Iterator<Item = [u32; 3]> + '_> = if listed {
                Box::new(list.chunks_exact(3).map(|t| [t[0], t[1], t[2]]))
            } else {
                Box::new(triangles(mode, &list).into_iter())
            };
            mesh.triangles.reserve(list.len() / 3);
            if want_uv {
                corner_uv.reserve(list.len() / 3);
            }
            for t in tris {
                let w = t.map(|i| welded[i as usize]);
                // A triangle that welds onto itself (strip restarts, zero-area by index) has no
                // edges to smooth along; it is dropped, as the PLY/OBJ readers drop them.
                if w[0] == w[1] || w[1] == w[2] || w[0] == w[2] {
                    continue;
                }
                mesh.triangles.push(w);
                if want_uv {
                    corner_uv.push(t.map(|i| uv_base + i));
                }
            }
            welded_per_prim.push(welded);
        }
        out.push(Instance {
            node,
            mesh: mesh_index,
            matrix,
            first_position,
            welded: welded_per_prim,
        });
    }
    if mesh.triangles.is_empty() {
        return Err(MeshError::new(
            &file.path,
            None,
            "the scene has no triangles (no mesh, or only points and lines)",
            "give a glTF file whose scene places at least one triangle mesh",
        ));
    }
    if any_uv {
        mesh.triangle_texcoords = Some(corner_uv);
    } else {
        mesh.texcoords.clear();
    }
    Ok(Geometry {
        mesh,
        instances: out,
        skipped,
    })
}

/// Triangles of a list, strip or fan (glTF 2.0 §3.7.2.1), as vertex triples.
pub fn triangles(mode: Mode, v: &[u32]) -> Vec<[u32; 3]> {
    match mode {
        Mode::TriangleStrip => (0..v.len().saturating_sub(2))
            .map(|i| {
                if i % 2 == 0 {
                    [v[i], v[i + 1], v[i + 2]]
                } else {
                    [v[i], v[i + 2], v[i + 1]]
                }
            })
            .collect(),
        Mode::TriangleFan => (1..v.len().saturating_sub(1))
            .map(|i| [v[i], v[i + 1], v[0]])
            .collect(),
        _ => v.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
    }
}
