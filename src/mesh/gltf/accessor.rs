//! Accessors, read with every bound checked before anything is allocated: the element count ×
//! stride inside the buffer view, the view inside its buffer, sparse indices in range. Every
//! component type converts to f32 (normalized integers as the glTF spec's formulas), so
//! `KHR_mesh_quantization` files read as any other.

use gltf::accessor::{DataType, Dimensions};
use gltf::Accessor;

use super::super::MeshError;
use super::container::GltfFile;

/// An accessor without a buffer view is zeros (plus its sparse values): its count is not backed
/// by bytes in the file, so it is bounded here (2²², 64 MiB as VEC4 f32).
const MAX_UNBACKED: usize = 1 << 22;

/// Where an accessor is used, for messages (`/meshes/0/primitives/1/attributes/POSITION`).
pub struct Use<'a> {
    pub file: &'a GltfFile<'a>,
    pub pointer: String,
}

impl Use<'_> {
    pub fn error(&self, accessor: &Accessor, what: impl std::fmt::Display) -> MeshError {
        MeshError::new(
            &self.file.path,
            None,
            format!("{} (accessor {}): {what}", self.pointer, accessor.index()),
            "re-export the file, or check it with gltf-validator",
        )
    }
}

fn component_size(t: DataType) -> usize {
    match t {
        DataType::I8 | DataType::U8 => 1,
        DataType::I16 | DataType::U16 => 2,
        DataType::U32 | DataType::F32 => 4,
    }
}

fn dims(d: Dimensions) -> usize {
    match d {
        Dimensions::Scalar => 1,
        Dimensions::Vec2 => 2,
        Dimensions::Vec3 => 3,
        Dimensions::Vec4 => 4,
        Dimensions::Mat2 => 4,
        Dimensions::Mat3 => 9,
        Dimensions::Mat4 => 16,
    }
}

/// One component at `b[0..]` as f32 (normalized per glTF 2.0 §3.11 when asked).
#[inline]
fn component(b: &[u8], t: DataType, normalized: bool) -> f32 {
    match (t, normalized) {
        (DataType::F32, _) => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        (DataType::U8, false) => b[0] as f32,
        (DataType::U8, true) => b[0] as f32 / 255.0,
        (DataType::I8, false) => b[0] as i8 as f32,
        (DataType::I8, true) => (b[0] as i8 as f32 / 127.0).max(-1.0),
        (DataType::U16, false) => u16::from_le_bytes([b[0], b[1]]) as f32,
        (DataType::U16, true) => u16::from_le_bytes([b[0], b[1]]) as f32 / 65535.0,
        (DataType::I16, false) => i16::from_le_bytes([b[0], b[1]]) as f32,
        (DataType::I16, true) => (i16::from_le_bytes([b[0], b[1]]) as f32 / 32767.0).max(-1.0),
        (DataType::U32, _) => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32,
    }
}

/// The checked byte range of `count` elements of `elem` bytes at `offset` in a view.
/// Returns the slice from the first element on and the stride.
fn checked_elements<'b>(
    u: &Use<'_>,
    a: &Accessor,
    view: &gltf::buffer::View,
    buffers: &'b [std::borrow::Cow<'_, [u8]>],
    offset: usize,
    count: usize,
    elem: usize,
) -> Result<(&'b [u8], usize), MeshError> {
    let buffer = buffers.get(view.buffer().index()).ok_or_else(|| {
        u.error(
            a,
            format!("bufferView {} names a missing buffer", view.index()),
        )
    })?;
    let v_end = view.offset().checked_add(view.length());
    let Some(view_bytes) = v_end.and_then(|end| buffer.get(view.offset()..end)) else {
        return Err(u.error(
            a,
            format!(
                "bufferView {} (offset {}, length {}) runs past its buffer of {} bytes",
                view.index(),
                view.offset(),
                view.length(),
                buffer.len()
            ),
        ));
    };
    let stride = view.stride().unwrap_or(elem);
    if stride < elem {
        return Err(u.error(
            a,
            format!("byteStride {stride} is smaller than an element ({elem} bytes)"),
        ));
    }
    let needed = count
        .checked_sub(1)
        .map(|c| c.checked_mul(stride).and_then(|x| x.checked_add(elem)))
        .unwrap_or(Some(0))
        .and_then(|n| n.checked_add(offset));
    match needed {
        Some(n) if n <= view_bytes.len() => Ok((&view_bytes[offset.min(view_bytes.len())..], stride)),
        _ => Err(u.error(
            a,
            format!(
                "{count} elements of {elem} bytes (stride {stride}) from offset {offset} do not fit bufferView {} of {} bytes",
                view.index(),
                view_bytes.len()
            ),
        )),
    }
}

/// Reads a float-convertible accessor of `N` components per element.
pub fn read_vec<const N: usize>(u: &Use<'_>, a: &Accessor) -> Result<Vec<[f32; N]>, MeshError> {
    let t = a.data_type();
    if dims(a.dimensions()) != N {
        return Err(u.error(
            a,
            format!(
                "has {} components an element, {N} expected",
                dims(a.dimensions())
            ),
        ));
    }
    let csize = component_size(t);
    let elem = csize * N;
    let count = a.count();
    let mut out: Vec<[f32; N]> = match a.view() {
        Some(view) => {
            let (bytes, stride) = checked_elements(u, a, &view, &u.file.buffers, a.offset(), count, elem)?;
            let mut out = Vec::with_capacity(count);
            for i in 0..count {
                let e = &bytes[i * stride..i * stride + elem];
                out.push(std::array::from_fn(|k| component(&e[k * csize..], t, a.normalized())));
            }
            out
        }
        None if a.sparse().is_some() && count <= MAX_UNBACKED => vec![[0.0; N]; count],
        None => {
            return Err(u.error(
                a,
                format!("{count} elements with no bufferView (at most {MAX_UNBACKED}, and only as a sparse accessor)"),
            ))
        }
    };
    if let Some(sparse) = a.sparse() {
        let n = sparse.count();
        let idx = read_sparse_indices(u, a, &sparse, count)?;
        let values = sparse.values();
        let (bytes, _) = checked_elements(
            u,
            a,
            &values.view(),
            &u.file.buffers,
            values.offset(),
            n,
            elem,
        )?;
        for (k, &i) in idx.iter().enumerate() {
            let e = &bytes[k * elem..(k + 1) * elem];
            out[i as usize] =
                std::array::from_fn(|c| component(&e[c * csize..], t, a.normalized()));
        }
    }
    Ok(out)
}

fn read_sparse_indices(
    u: &Use<'_>,
    a: &Accessor,
    sparse: &gltf::accessor::sparse::Sparse,
    count: usize,
) -> Result<Vec<u32>, MeshError> {
    use gltf::accessor::sparse::IndexType;
    let ind = sparse.indices();
    let size = match ind.index_type() {
        IndexType::U8 => 1,
        IndexType::U16 => 2,
        IndexType::U32 => 4,
    };
    let n = sparse.count();
    let (bytes, _) = checked_elements(u, a, &ind.view(), &u.file.buffers, ind.offset(), n, size)?;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let b = &bytes[k * size..];
        let i = match size {
            1 => b[0] as u32,
            2 => u16::from_le_bytes([b[0], b[1]]) as u32,
            _ => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        };
        if i as usize >= count {
            return Err(u.error(
                a,
                format!("sparse index {k} is {i}, past the accessor's {count} elements"),
            ));
        }
        out.push(i);
    }
    Ok(out)
}

/// Reads an index accessor (u8/u16/u32 scalars), each checked `< vertices`.
pub fn read_indices(u: &Use<'_>, a: &Accessor, vertices: usize) -> Result<Vec<u32>, MeshError> {
    let t = a.data_type();
    if !matches!(t, DataType::U8 | DataType::U16 | DataType::U32) || dims(a.dimensions()) != 1 {
        return Err(u.error(a, "indices must be unsigned byte/short/int scalars"));
    }
    if a.sparse().is_some() || a.view().is_none() {
        // Rare but legal; read through the general path (values are exact integers in f32 up to
        // 2²⁴, so only for small counts).
        let v = read_vec::<1>(u, a)?;
        return v
            .iter()
            .enumerate()
            .map(|(k, x)| check_index(u, a, k, x[0] as u32, vertices))
            .collect();
    }
    let size = component_size(t);
    let view = a.view().expect("checked above");
    let (bytes, stride) =
        checked_elements(u, a, &view, &u.file.buffers, a.offset(), a.count(), size)?;
    let mut out = Vec::with_capacity(a.count());
    for k in 0..a.count() {
        let b = &bytes[k * stride..];
        let i = match size {
            1 => b[0] as u32,
            2 => u16::from_le_bytes([b[0], b[1]]) as u32,
            _ => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        };
        out.push(check_index(u, a, k, i, vertices)?);
    }
    Ok(out)
}

#[inline]
fn check_index(
    u: &Use<'_>,
    a: &Accessor,
    k: usize,
    i: u32,
    vertices: usize,
) -> Result<u32, MeshError> {
    if (i as usize) < vertices {
        Ok(i)
    } else {
        Err(u.error(
            a,
            format!("index {k} is {i}, but the primitive has {vertices} vertices"),
        ))
    }
}
