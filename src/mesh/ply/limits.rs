//! What a PLY load may reserve and grow to: arrays grow only as elements arrive, and a
//! growth past the memory available at the start fails cleanly instead of aborting.

use std::path::Path;

use super::super::MeshError;

/// What a load may reserve and grow to.
#[derive(Clone, Copy, Debug)]
pub(super) struct Limits {
    /// An upper bound on the elements the data can hold (a plain file's byte length).
    pub(super) elements_hint: Option<u64>,
    /// Bytes one array may grow to (the memory available when the load began).
    pub(super) memory: Option<u64>,
}

/// Reserved up front when the data's size is unknown (gzip): beyond it, arrays grow as the
/// elements arrive, so a header claiming 2³²−1 vertices costs nothing until they come.
pub(super) const INITIAL_RESERVE: usize = 1 << 20;

/// Pushes onto a body array, growing it (doubling, up to the declared count first) only as
/// elements arrive, and failing cleanly rather than aborting when the memory available at
/// the start would not hold the larger array.
pub(super) fn push_within<T>(
    v: &mut Vec<T>,
    x: T,
    limits: Limits,
    path: &Path,
    name: &str,
    declared: usize,
) -> Result<(), MeshError> {
    if v.len() == v.capacity() {
        grow_step(v, limits, path, name, declared)?;
    }
    v.push(x);
    Ok(())
}

/// Grows `v` to hold `target` elements by exactly the steps [`push_within`] takes one push
/// at a time, so the block readers fail where, and as, the per-element reader would. On
/// failure, also returns the element count at which that push would have failed.
pub(super) fn grow_within<T>(
    v: &mut Vec<T>,
    target: usize,
    limits: Limits,
    path: &Path,
    name: &str,
    declared: usize,
) -> Result<(), (usize, MeshError)> {
    while v.capacity() < target {
        let at = v.capacity();
        grow_step(v, limits, path, name, declared).map_err(|e| (at, e))?;
    }
    Ok(())
}

/// One growth of a full `v` (its capacity is the element count a push would fail at).
pub(super) fn grow_step<T>(
    v: &mut Vec<T>,
    limits: Limits,
    path: &Path,
    name: &str,
    declared: usize,
) -> Result<(), MeshError> {
    let cap = v.capacity();
    let mut want = (cap * 2).max(1024);
    if cap < declared {
        want = want.min(declared);
    }
    let bytes = (want as u64).saturating_mul(std::mem::size_of::<T>() as u64);
    let fail = |extra: String| {
        MeshError::new(
            path,
            None,
            format!(
                "the PLY declares {declared} `{name}` elements; after {cap} of them the mesh needs more memory than is available{extra}"
            ),
            "the header's count is probably corrupt (check the file, e.g. `gzip -t`), or free memory for a mesh this large",
        )
    };
    if let Some(limit) = limits.memory {
        if bytes > limit {
            return Err(fail(format!(
                " ({:.2} GiB needed, {:.2} GiB free)",
                bytes as f64 / (1u64 << 30) as f64,
                limit as f64 / (1u64 << 30) as f64
            )));
        }
    }
    v.try_reserve_exact(want - v.len())
        .map_err(|_| fail(String::new()))
}

/// `MemAvailable` from /proc/meminfo, where there is one.
pub(super) fn available_memory() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = s.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}

/// Reserves `count` where the allocator agrees (the vector otherwise grows as elements
/// actually arrive, through [`State::grow`]).
pub(super) fn reserve<T>(v: &mut Vec<T>, count: usize) {
    let _ = v.try_reserve_exact(count.min(u32::MAX as usize));
}
