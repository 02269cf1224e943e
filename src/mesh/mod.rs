//! Meshes: loading (OBJ, PLY, glTF), welded topology, generators, and the float64 CPU reference.
//!
//! What lives here: the [`Mesh`] type, one reader and writer per file format (`obj`, `gltf/`,
//! `ply/`) chosen by extension (or first bytes) only in `format` ([`MeshFormat`]), topology and render-vertex
//! maps, generators, subdivision, reordering and the float64 reference. It imports only
//! `params` (the reference's smoothing parameters): no GL, no CL, no `output`; everything
//! else may import it (`output` claims files and calls [`MeshFormat::save`]).
//!
//! A [`Mesh`] keeps the file's own positions (the OBJ `v` lines, the PLY `vertex` element) in
//! the file's order: smoothing runs on these welded positions so that a UV seam never tears,
//! and every command's output can be compared vertex by vertex with other tools.

pub mod format;
pub mod generate;
pub mod gltf;
pub mod obj;
pub mod ply;
pub mod reference;
pub mod render_vertices;
pub mod reorder;
pub mod subdivide;
pub mod topology;
pub mod write;

use std::path::{Path, PathBuf};

pub use format::MeshFormat;
pub use render_vertices::RenderVertices;
pub use topology::Topology;

/// A material as an OBJ's MTL file names it (only what the renderer can use).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MtlMaterial {
    pub name: String,
    /// `Kd`, linear RGB.
    pub diffuse: Option<[f32; 3]>,
    /// `map_Kd`, resolved against the MTL's folder.
    pub diffuse_texture: Option<PathBuf>,
    /// `norm` / `map_Bump` / `bump`, resolved against the MTL's folder.
    pub normal_texture: Option<PathBuf>,
    /// `Pr` / `map_Pr` (PBR extension of MTL).
    pub roughness: Option<f32>,
    pub roughness_texture: Option<PathBuf>,
    /// `Pm` / `map_Pm` (PBR extension of MTL).
    pub metallic: Option<f32>,
    pub metallic_texture: Option<PathBuf>,
}

/// A named per-vertex scalar the file carries beside the geometry, in file order.
///
/// Kept so that a field a tool wrote (MeshLab's `quality`, a scan's `confidence`, a mask)
/// survives a smoothing run and can steer it.
#[derive(Clone, Debug, PartialEq)]
pub struct VertexProperty {
    pub name: String,
    /// One value per vertex, in the file's vertex order (the file's number as f32).
    pub values: Vec<f32>,
    /// The type the PLY header declares, in PLY's own spelling (`uchar`, `float`, …;
    /// `uint8` reads as `uchar`).
    pub file_type: String,
}

/// A triangle mesh with welded positions in the input's order.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Where it came from (a path, or a generator's name), for messages.
    pub source: String,
    /// The welded positions, in the file's order, in the file's frame (float64: the reference
    /// and the writer must not lose what the file had).
    pub positions: Vec<[f64; 3]>,
    /// Triangles as indices into `positions` (polygons are fan-triangulated on load).
    pub triangles: Vec<[u32; 3]>,
    /// Texture coordinates (`vt`), if any.
    pub texcoords: Vec<[f32; 2]>,
    /// Per triangle corner, the index into `texcoords`; `None` when the file has no `vt`.
    pub triangle_texcoords: Option<Vec<[u32; 3]>>,
    /// The first material the file names, if any.
    pub material: Option<MtlMaterial>,
    /// Scalar per-vertex properties beside the geometry (PLY), in the file's order.
    pub vertex_properties: Vec<VertexProperty>,
}

impl Mesh {
    /// Loads a mesh in the format its extension names, or (no known ending: a pipe, a FIFO)
    /// its first bytes show ([`format::read_mesh`]).
    pub fn load(path: &Path) -> Result<Mesh, MeshError> {
        format::read_mesh(path)
    }

    /// The per-vertex property called `name`, if the file had one.
    pub fn vertex_property(&self, name: &str) -> Option<&VertexProperty> {
        self.vertex_properties.iter().find(|p| p.name == name)
    }

    /// Axis-aligned bounds `(min, max)`; `([0;3],[0;3])` for an empty mesh.
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        bounds(&self.positions)
    }

    /// Length of the bounding box diagonal, the unit every accuracy tolerance is given in.
    pub fn diagonal(&self) -> f64 {
        let (lo, hi) = self.bounds();
        norm(sub(hi, lo))
    }

    /// Centre of the bounding box. The GPU side stores positions relative to it so that float32
    /// keeps its digits for scans far from the origin; the model matrix carries it back.
    pub fn centre(&self) -> [f64; 3] {
        let (lo, hi) = self.bounds();
        [
            0.5 * (lo[0] + hi[0]),
            0.5 * (lo[1] + hi[1]),
            0.5 * (lo[2] + hi[2]),
        ]
    }

    /// Signed volume enclosed (divergence theorem); meaningful for closed meshes.
    pub fn volume(&self) -> f64 {
        volume(&self.positions, &self.triangles)
    }
}

/// Axis-aligned bounds of a point set.
pub fn bounds(p: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    if p.is_empty() {
        return ([0.0; 3], [0.0; 3]);
    }
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for v in p {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    (lo, hi)
}

/// Signed volume of a triangle soup, Σ a·(b×c)/6.
pub fn volume(p: &[[f64; 3]], tris: &[[u32; 3]]) -> f64 {
    tris.iter()
        .map(|t| {
            let (a, b, c) = (p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
            dot(a, cross(b, c))
        })
        .sum::<f64>()
        / 6.0
}

/// An error on user input: names the file, the line where known, what is wrong and the fix.
#[derive(Debug, thiserror::Error)]
#[error("{}{}: {message}\n  fix: {fix}", crate::params::printable(&path.display().to_string()), line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct MeshError {
    pub path: PathBuf,
    pub line: Option<usize>,
    pub message: String,
    pub fix: String,
}

impl MeshError {
    pub fn new(
        path: &Path,
        line: Option<usize>,
        message: impl Into<String>,
        fix: impl Into<String>,
    ) -> Self {
        MeshError {
            path: path.to_path_buf(),
            line,
            message: message.into(),
            fix: fix.into(),
        }
    }

    /// Opens a mesh file for reading, with its length for the progress bar (0 if unknown).
    pub(crate) fn open(path: &Path) -> Result<(std::fs::File, u64), MeshError> {
        let file = std::fs::File::open(path).map_err(|e| {
            MeshError::new(
                path,
                None,
                format!("cannot open: {e}"),
                "check the path and that the file is readable",
            )
        })?;
        let len = file.metadata().map(|m| m.len()).unwrap_or(0);
        Ok((file, len))
    }
}

// Small float64 vector helpers shared by the reference, the generators and the loaders.
#[inline]
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
pub fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline]
pub fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
#[inline]
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
#[inline]
pub fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// The embedded default mesh: the Stanford bunny (npm `bunny@1.0.1`, see `assets/README.md`),
/// so the main job needs no files.
pub fn default_mesh() -> Mesh {
    const BUNNY: &str = include_str!("../../assets/bunny.obj");
    let mut m = obj::parse(&mut BUNNY.as_bytes(), Path::new("assets/bunny.obj"), None)
        .expect("the embedded bunny is valid OBJ (tested)");
    m.source = "embedded:bunny.obj".into();
    m
}
