//! Device buffers from host slices and back, through bytemuck's `Pod` (no hand-rolled byte
//! views). OpenCL has no zero-sized buffers: an empty upload gets one zeroed element.

use std::marker::PhantomData;
use std::ops::Deref;

use bytemuck::Pod;
use ocl::core::{self, CommandQueue, Context, Event, Mem, MemFlags, MemInfo, MemInfoResult};

use super::context::ClContext;
use super::error::ComputeError;
use crate::params::Precision;

/// `real4`: float4 or double4 by the program's precision (chosen at run time, so a marker,
/// not a host type).
#[derive(Clone, Copy, Debug)]
pub enum Real4 {}

/// A device buffer with its element type in its type: `u32`, `[u32; 2]` (`uint2`), `f32`,
/// or [`Real4`], so one kernel argument cannot be handed another's buffer. It dereferences
/// to the raw handle for the calls that take any buffer (reads, writes, copies).
pub struct DeviceBuffer<T> {
    mem: Mem,
    element: PhantomData<fn() -> T>,
}

impl<T> DeviceBuffer<T> {
    /// `mem` as a buffer of `T`, for memory made elsewhere (an interop backend's VBO: `vec4`
    /// float32, the [`Real4`] of a float32 chain), whose maker vouches for its layout.
    pub fn wrap(mem: Mem) -> DeviceBuffer<T> {
        DeviceBuffer {
            mem,
            element: PhantomData,
        }
    }

    /// The raw handle.
    pub fn mem(&self) -> &Mem {
        &self.mem
    }
}

impl<T: Pod + ocl::OclPrm> DeviceBuffer<T> {
    /// A buffer holding a copy of `data` ([`upload`]).
    pub fn upload(context: &Context, flags: MemFlags, data: &[T]) -> Result<Self, ComputeError> {
        upload(context, flags, data).map(DeviceBuffer::wrap)
    }
}

impl<T> Clone for DeviceBuffer<T> {
    fn clone(&self) -> Self {
        DeviceBuffer::wrap(self.mem.clone())
    }
}

impl<T> Deref for DeviceBuffer<T> {
    type Target = Mem;
    fn deref(&self) -> &Mem {
        &self.mem
    }
}

/// A device buffer holding a copy of `data` (`Pod`: any bit pattern is a valid value).
pub fn upload<T: Pod + ocl::OclPrm>(
    context: &Context,
    flags: MemFlags,
    data: &[T],
) -> Result<Mem, ComputeError> {
    let one = [T::zeroed()];
    let d = if data.is_empty() { &one[..] } else { data };
    if super::guard::enabled() {
        return super::guard::upload(context, flags, d);
    }
    // SAFETY: `copy_host_ptr` copies `d.len()` elements from a live slice during the call;
    // the buffer keeps no pointer to it.
    unsafe {
        Ok(core::create_buffer(
            context,
            flags | MemFlags::new().copy_host_ptr(),
            d.len(),
            Some(d),
        )?)
    }
}

/// A read-write buffer of `n` (≥ 1) elements the device fills (no host data, no guard:
/// the host's own scratch, never a user's upload).
pub fn empty<T: ocl::OclPrm>(context: &Context, n: usize) -> Result<DeviceBuffer<T>, ComputeError> {
    // SAFETY: no host pointer: the driver allocates `n.max(1)` elements.
    let m = unsafe {
        core::create_buffer::<_, T>(context, MemFlags::new().read_write(), n.max(1), None)?
    };
    Ok(DeviceBuffer::wrap(m))
}

/// A read-only index buffer.
pub fn upload_u32(context: &Context, data: &[u32]) -> Result<DeviceBuffer<u32>, ComputeError> {
    DeviceBuffer::upload(context, MemFlags::new().read_only(), data)
}

/// A read-only buffer of index pairs (`uint2`).
pub fn upload_pairs(
    context: &Context,
    data: &[[u32; 2]],
) -> Result<DeviceBuffer<[u32; 2]>, ComputeError> {
    let flat: &[u32] = bytemuck::cast_slice(data);
    upload(context, MemFlags::new().read_only(), flat).map(DeviceBuffer::wrap)
}

/// Float64 points minus `origin` as `real4` words (w = 0) of `precision`.
pub fn real4_words<R: Pod>(data: &[[f64; 3]], origin: [f64; 3], cast: fn(f64) -> R) -> Vec<R> {
    let zero = cast(0.0);
    data.iter()
        .flat_map(|p| {
            [
                cast(p[0] - origin[0]),
                cast(p[1] - origin[1]),
                cast(p[2] - origin[2]),
                zero,
            ]
        })
        .collect()
}

/// Float64 points as `real4` words of one precision, converted once for every buffer made
/// from them (a chain's ping-pong pair starts from the same positions).
pub enum Real4Words {
    F32(Vec<f32>),
    F64(Vec<f64>),
}

impl Real4Words {
    /// `data` minus `origin` (w = 0) in `precision`.
    pub fn of(precision: Precision, data: &[[f64; 3]], origin: [f64; 3]) -> Real4Words {
        match precision {
            Precision::F32 => Real4Words::F32(real4_words(data, origin, |x| x as f32)),
            Precision::F64 => Real4Words::F64(real4_words(data, origin, |x| x)),
        }
    }

    /// A read-write buffer holding a copy of the words.
    pub fn upload(&self, context: &Context) -> Result<DeviceBuffer<Real4>, ComputeError> {
        let flags = MemFlags::new().read_write();
        match self {
            Real4Words::F32(w) => upload(context, flags, w),
            Real4Words::F64(w) => upload(context, flags, w),
        }
        .map(DeviceBuffer::wrap)
    }
}

/// A read-write buffer of `n` copies of the `real4` `value` in `precision`, filled on the
/// device: no host array of a constant (the fill is enqueued on the in-order queue, so every
/// later command sees it done).
pub fn filled_real4(
    ctx: &ClContext,
    precision: Precision,
    n: usize,
    value: [f64; 4],
) -> Result<DeviceBuffer<Real4>, ComputeError> {
    let n = n.max(1);
    let (c, q, flags) = (&ctx.context, &ctx.queue, MemFlags::new().read_write());
    let [x, y, z, w] = value;
    // SAFETY: no host pointer: the driver allocates the buffer, and the fill is ahead of
    // every command that reads it on the in-order queue.
    unsafe {
        match precision {
            Precision::F32 => {
                let m = core::create_buffer::<_, ocl::prm::Float4>(c, flags, n, None)?;
                let v = ocl::prm::Float4::new(x as f32, y as f32, z as f32, w as f32);
                core::enqueue_fill_buffer(q, &m, v, 0, n, None::<Event>, None::<&mut Event>, None)?;
                Ok(DeviceBuffer::wrap(m))
            }
            Precision::F64 => {
                let m = core::create_buffer::<_, ocl::prm::Double4>(c, flags, n, None)?;
                let v = ocl::prm::Double4::new(x, y, z, w);
                core::enqueue_fill_buffer(q, &m, v, 0, n, None::<Event>, None::<&mut Event>, None)?;
                Ok(DeviceBuffer::wrap(m))
            }
        }
    }
}

/// Blocking write of float64 points minus `origin` as `real4` into `mem` from its start.
pub fn write_real4(
    queue: &CommandQueue,
    mem: &Mem,
    precision: Precision,
    data: &[[f64; 3]],
    origin: [f64; 3],
) -> Result<(), ComputeError> {
    match precision {
        Precision::F32 => write(queue, mem, &real4_words(data, origin, |x| x as f32), None),
        Precision::F64 => write(queue, mem, &real4_words(data, origin, |x| x), None),
    }
}

/// Blocking write of `data` into `mem` from its start, after `wait`. `mem` must hold at
/// least `data.len()` elements (the callers size their buffers for it).
pub fn write<T: Pod + ocl::OclPrm>(
    queue: &CommandQueue,
    mem: &Mem,
    data: &[T],
    wait: Option<&Event>,
) -> Result<(), ComputeError> {
    if data.is_empty() {
        return Ok(());
    }
    // SAFETY: a blocking write from a live slice: the call returns after the copy; the
    // callers' buffers hold at least `data.len()` elements (checked by their constructors).
    unsafe {
        core::enqueue_write_buffer(queue, mem, true, 0, data, wait, None::<&mut Event>)?;
    }
    Ok(())
}

/// Blocking read of `len` elements of `mem` from its start.
pub fn read<T: Pod + ocl::OclPrm>(
    queue: &CommandQueue,
    mem: &Mem,
    len: usize,
) -> Result<Vec<T>, ComputeError> {
    let mut v = vec![T::zeroed(); len];
    if len == 0 {
        return Ok(v);
    }
    // SAFETY: a blocking read into a live, `len`-element vector: the call returns after the
    // copy; the callers read no more than their buffers hold.
    unsafe {
        core::enqueue_read_buffer(
            queue,
            mem,
            true,
            0,
            &mut v,
            None::<Event>,
            None::<&mut Event>,
        )?;
    }
    Ok(v)
}

/// Reads `n` `real4`s back as float64 triples.
pub fn read_real4(
    queue: &CommandQueue,
    mem: &Mem,
    precision: Precision,
    n: usize,
) -> Result<Vec<[f64; 3]>, ComputeError> {
    Ok(match precision {
        Precision::F32 => bytemuck::cast_slice::<f32, [f32; 4]>(&read(queue, mem, 4 * n)?)
            .iter()
            .map(|c| [c[0] as f64, c[1] as f64, c[2] as f64])
            .collect(),
        Precision::F64 => bytemuck::cast_slice::<f64, [f64; 4]>(&read(queue, mem, 4 * n)?)
            .iter()
            .map(|c| [c[0], c[1], c[2]])
            .collect(),
    })
}

/// The buffer's size as the driver reports it (`CL_MEM_SIZE`).
pub fn mem_size(m: &Mem) -> u64 {
    match core::get_mem_object_info(m, MemInfo::Size) {
        Ok(MemInfoResult::Size(s)) => s as u64,
        _ => 0,
    }
}
