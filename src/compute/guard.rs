//! Guarded buffers for a user kernel's trial frame (issue 24 item 2): in the trial process
//! only ([`enable`]), every [`crate::compute::buffers::upload`] makes a buffer of
//! [`GUARD_BYTES`] of canary, the data, then canary again, and hands out the middle as a
//! sub-buffer. CPU OpenCL has no memory protection: a write a little past a buffer's end
//! lands in the guard, where [`first_violation`] finds it after the launch, instead of in
//! the heap (a crash later, far from its cause). A write far beyond (`positions[i + 1e8]`)
//! crashes the trial process, which is what it is for.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use ocl::core::{self, BufferRegion, CommandQueue, Context, Event, Mem, MemFlags};

use super::error::ComputeError;

/// Canary bytes before and after each buffer (a multiple of any sub-buffer alignment).
pub const GUARD_BYTES: usize = 1 << 20;
/// The canary byte (0xA5A5A5A5 is a tiny negative float no kernel is likely to write).
const CANARY: u8 = 0xA5;

static ON: AtomicBool = AtomicBool::new(false);

/// One guarded allocation: the whole buffer and where its data starts and ends.
struct Guarded {
    whole: Mem,
    /// The sub-buffer handed out (identifies the buffer, see [`Violation::buffer`]).
    data: usize,
    data_bytes: usize,
}

static ALL: Mutex<Vec<Guarded>> = Mutex::new(Vec::new());

/// Turns guarded uploads on for this process (the trial process; never the main one).
pub fn enable() {
    ON.store(true, Ordering::SeqCst);
}

/// Whether uploads are guarded.
pub fn enabled() -> bool {
    ON.load(Ordering::SeqCst)
}

/// A write found in a guard.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Violation {
    /// The data sub-buffer's handle (`Mem::as_ptr` as an address).
    pub buffer: usize,
    /// Bytes from the data's end (≥ 0: past the end) or, negative, before its start.
    pub offset: i64,
    /// The data's size.
    pub data_bytes: usize,
}

/// `data` in a guarded buffer: the canary, `data`, the canary; the data as a sub-buffer.
pub fn upload<T: bytemuck::Pod + ocl::OclPrm>(
    context: &Context,
    flags: MemFlags,
    data: &[T],
) -> Result<Mem, ComputeError> {
    let bytes: &[u8] = bytemuck::cast_slice(data);
    let mut host = vec![CANARY; 2 * GUARD_BYTES + bytes.len()];
    host[GUARD_BYTES..GUARD_BYTES + bytes.len()].copy_from_slice(bytes);
    // SAFETY: `copy_host_ptr` copies `host.len()` bytes from a live vector during the call.
    let whole = unsafe {
        core::create_buffer(
            context,
            core::MEM_READ_WRITE | MemFlags::new().copy_host_ptr(),
            host.len(),
            Some(&host),
        )?
    };
    let sub_flags = flags & !(MemFlags::new().copy_host_ptr());
    let sub = core::create_sub_buffer::<u8>(
        &whole,
        sub_flags,
        &BufferRegion::new(GUARD_BYTES, bytes.len()),
    )?;
    ALL.lock().unwrap_or_else(|e| e.into_inner()).push(Guarded {
        whole,
        data: sub.as_ptr() as usize,
        data_bytes: bytes.len(),
    });
    Ok(sub)
}

/// The first guard (in allocation order) that is not all canary, after the queue finished.
pub fn first_violation(queue: &CommandQueue) -> Result<Option<Violation>, ComputeError> {
    core::finish(queue)?;
    let all = ALL.lock().unwrap_or_else(|e| e.into_inner());
    let mut guard = vec![0u8; GUARD_BYTES];
    for g in all.iter() {
        for (start, before) in [(0, true), (GUARD_BYTES + g.data_bytes, false)] {
            // SAFETY: a blocking read of GUARD_BYTES bytes inside the whole buffer (its size
            // is 2 × GUARD_BYTES + data_bytes) into a live vector of that length.
            unsafe {
                core::enqueue_read_buffer(
                    queue,
                    &g.whole,
                    true,
                    start,
                    &mut guard,
                    None::<Event>,
                    None::<&mut Event>,
                )?;
            }
            let hit = if before {
                guard
                    .iter()
                    .rposition(|&b| b != CANARY)
                    .map(|p| p as i64 - GUARD_BYTES as i64)
            } else {
                guard.iter().position(|&b| b != CANARY).map(|p| p as i64)
            };
            if let Some(offset) = hit {
                return Ok(Some(Violation {
                    buffer: g.data,
                    offset,
                    data_bytes: g.data_bytes,
                }));
            }
        }
    }
    Ok(None)
}
