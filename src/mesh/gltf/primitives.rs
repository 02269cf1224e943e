//! One glTF mesh's primitives as the renderer draws them unsmoothed (issue 21 item 2): each
//! primitive its own [`Mesh`] in the mesh's frame, vertices not welded, with the file's
//! `NORMAL`, `TANGENT` (else MikkTSpace when its material has a normal map), `TEXCOORD_0/1`
//! and `COLOR_0`. UVs stay in glTF's convention (v down the image): glTF textures are
//! uploaded unflipped, so `KHR_texture_transform` applies to them as its spec says.

use gltf::accessor::Dimensions;
use gltf::mesh::Mode;
use gltf::Semantic;

use super::super::{reference, Mesh, MeshError};
use super::accessor::{read_indices, read_vec, Use};
use super::container::GltfFile;
use super::geometry::triangles;

/// A triangle primitive ready for upload.
pub struct Primitive {
    /// `/meshes/M/primitives/P`, for messages.
    pub at: String,
    /// Positions in the glTF mesh's frame, triangles, `TEXCOORD_0` (one per vertex).
    pub mesh: Mesh,
    /// One per vertex: the file's, or computed from the triangles (area-weighted).
    pub normals: Vec<[f64; 3]>,
    /// Whether `normals` are the file's.
    pub file_normals: bool,
    /// xyz and the bitangent's sign, for `cross(n, t) · w` towards the image's top.
    pub tangents: Option<Vec<[f32; 4]>>,
    pub uv1: Option<Vec<[f32; 2]>>,
    /// Linear RGBA (`VEC3` read with alpha 1).
    pub colors: Option<Vec<[f32; 4]>>,
    pub material: Option<usize>,
}

/// Every triangle primitive of glTF mesh `index` (points and lines are skipped).
pub fn read(file: &GltfFile<'_>, index: usize) -> Result<Vec<Primitive>, MeshError> {
    let Some(gm) = file.document.meshes().nth(index) else {
        return Err(MeshError::new(
            &file.path,
            None,
            format!("/meshes/{index}: no such mesh"),
            "name a mesh the file has",
        ));
    };
    let mut out = Vec::new();
    for prim in gm.primitives() {
        if !matches!(
            prim.mode(),
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
        ) {
            continue;
        }
        out.push(primitive(file, index, &prim)?);
    }
    Ok(out)
}

fn primitive(
    file: &GltfFile<'_>,
    mesh_index: usize,
    prim: &gltf::Primitive<'_>,
) -> Result<Primitive, MeshError> {
    let at = format!("/meshes/{mesh_index}/primitives/{}", prim.index());
    let attr = |s: Semantic| {
        let name = s.to_string();
        prim.get(&s).map(|a| {
            (
                a,
                Use {
                    file,
                    pointer: format!("{at}/attributes/{name}"),
                },
            )
        })
    };
    let Some((pa, pu)) = attr(Semantic::Positions) else {
        return Err(MeshError::new(
            &file.path,
            None,
            format!("{at}/attributes: has no POSITION"),
            "re-export the file: every triangle primitive needs POSITION",
        ));
    };
    let positions = read_vec::<3>(&pu, &pa)?;
    let n = positions.len();
    if let Some(k) = positions
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))
    {
        return Err(pu.error(
            &pa,
            format!("vertex {k} is {:?}, not a finite position", positions[k]),
        ));
    }
    // Every other attribute: one finite element a vertex, or the file is refused there.
    fn per_vertex<const N: usize>(
        (a, u): (gltf::Accessor<'_>, Use<'_>),
        n: usize,
    ) -> Result<Vec<[f32; N]>, MeshError> {
        let v = read_vec::<N>(&u, &a)?;
        if v.len() != n {
            return Err(u.error(&a, format!("{} elements but POSITION has {n}", v.len())));
        }
        if let Some(k) = v.iter().position(|e| !e.iter().all(|c| c.is_finite())) {
            return Err(u.error(&a, format!("element {k} is not finite")));
        }
        Ok(v)
    }
    let normals = attr(Semantic::Normals)
        .map(|a| per_vertex::<3>(a, n))
        .transpose()?;
    let file_tangents = attr(Semantic::Tangents)
        .map(|a| per_vertex::<4>(a, n))
        .transpose()?;
    let uv0 = attr(Semantic::TexCoords(0))
        .map(|a| per_vertex::<2>(a, n))
        .transpose()?;
    let uv1 = attr(Semantic::TexCoords(1))
        .map(|a| per_vertex::<2>(a, n))
        .transpose()?;
    let colors = match attr(Semantic::Colors(0)) {
        Some(a) if a.0.dimensions() == Dimensions::Vec3 => Some(
            per_vertex::<3>(a, n)?
                .into_iter()
                .map(|[r, g, b]| [r, g, b, 1.0])
                .collect(),
        ),
        Some(a) => Some(per_vertex::<4>(a, n)?),
        None => None,
    };
    let list = match prim.indices() {
        Some(a) => {
            let u = Use {
                file,
                pointer: format!("{at}/indices"),
            };
            read_indices(&u, &a, n)?
        }
        None => (0..n as u32).collect(),
    };
    // Strip restarts and index-degenerate triangles have no area to shade.
    let tris: Vec<[u32; 3]> = triangles(prim.mode(), &list)
        .into_iter()
        .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
        .collect();
    let mut mesh = Mesh {
        source: format!("{}{at}", file.path.display()),
        positions: positions.iter().map(|p| p.map(f64::from)).collect(),
        triangle_texcoords: uv0.as_ref().map(|_| tris.clone()),
        texcoords: Vec::new(),
        triangles: tris,
        ..Mesh::default()
    };
    let file_normals = normals.is_some();
    let normals: Vec<[f64; 3]> = match normals {
        Some(v) => v.iter().map(|c| unit(*c).map(f64::from)).collect(),
        None => reference::area_normals(&mesh),
    };
    let normal_mapped = prim.material().normal_texture().is_some();
    let tangents = match (file_tangents, &uv0) {
        (Some(t), _) => Some(t),
        (None, Some(uv)) if normal_mapped => Some(super::mikk::tangents(
            &positions,
            &normals,
            uv,
            &mesh.triangles,
        )),
        _ => None,
    };
    mesh.texcoords = uv0.unwrap_or_default();
    Ok(Primitive {
        at,
        mesh,
        normals,
        file_normals,
        tangents,
        uv1,
        colors,
        material: prim.material().index(),
    })
}

/// `v` normalized (exporters write slightly off-unit normals); a zero vector stays zero.
fn unit(v: [f32; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if l > 0.0 {
        v.map(|c| c / l)
    } else {
        v
    }
}
