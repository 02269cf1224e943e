//! Every input file read up to a size cap (issue 24 item 3): a kernel, a scene, a texture or
//! a mesh that is really `/dev/zero`, a device or an endless stream ends at its cap with the
//! path and the fix, instead of filling memory. Reading is sequential, never `seek` or
//! `metadata().len()`, so FIFOs and process substitutions (`smooth <(zcat …)`) keep working.

use std::fs::File;
use std::io::{self, Read};
use std::path::{Path, PathBuf};

/// A user kernel (`.cl`): far above any hand-written file.
pub const KERNEL_CAP: u64 = 16 << 20;
/// A scene (`.toml`).
pub const SCENE_CAP: u64 = 16 << 20;
/// A texture or environment image (encoded).
pub const IMAGE_CAP: u64 = 1 << 30;
/// A mesh file: 7M-vertex OBJs are ~0.5 GB; this is beyond any mesh that fits in memory.
pub const MESH_CAP: u64 = 64 << 30;
/// A benchmark record (`chart`'s JSON).
pub const RECORD_CAP: u64 = 256 << 20;

/// What is wrong with an input, naming the path and the fix.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    #[error("{}: cannot read the {what}: {source}\n  fix: check the path and that the file is readable", path.display())]
    Read {
        path: PathBuf,
        what: &'static str,
        source: io::Error,
    },
    #[error("{}: the {what} is longer than {} (is it a device or an endless stream?)\n  fix: give a regular {what} file of at most that size", path.display(), mib(*cap))]
    TooLong {
        path: PathBuf,
        what: &'static str,
        cap: u64,
    },
}

fn mib(bytes: u64) -> String {
    if bytes >= 1 << 30 {
        format!("{} GiB", bytes >> 30)
    } else {
        format!("{} MiB", bytes >> 20)
    }
}

/// A reader that fails with [`InputError::TooLong`] (inside an `io::Error` of kind `Other`)
/// once more than `cap` bytes came through.
pub struct Bounded<R> {
    inner: R,
    left: u64,
    path: PathBuf,
    what: &'static str,
    cap: u64,
}

impl<R: Read> Bounded<R> {
    pub fn new(inner: R, path: &Path, what: &'static str, cap: u64) -> Bounded<R> {
        Bounded {
            inner,
            left: cap,
            path: path.to_path_buf(),
            what,
            cap,
        }
    }

    fn too_long(&self) -> InputError {
        InputError::TooLong {
            path: self.path.clone(),
            what: self.what,
            cap: self.cap,
        }
    }
}

impl<R: Read> Read for Bounded<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if buf.is_empty() {
            return Ok(0);
        }
        // One byte past the cap tells "exactly the cap" from "more".
        let want = buf
            .len()
            .min(self.left.saturating_add(1).min(usize::MAX as u64) as usize);
        let n = self.inner.read(&mut buf[..want])?;
        if n as u64 > self.left {
            return Err(io::Error::other(self.too_long()));
        }
        self.left -= n as u64;
        Ok(n)
    }
}

/// Opens `path` for a capped sequential read (the `what` names it in messages).
pub fn open_bounded(
    path: &Path,
    what: &'static str,
    cap: u64,
) -> Result<Bounded<File>, InputError> {
    let f = File::open(path).map_err(|source| InputError::Read {
        path: path.to_path_buf(),
        what,
        source,
    })?;
    Ok(Bounded::new(f, path, what, cap))
}

/// All of `path`, at most `cap` bytes.
pub fn read_bounded(path: &Path, what: &'static str, cap: u64) -> Result<Vec<u8>, InputError> {
    let mut r = open_bounded(path, what, cap)?;
    let mut bytes = Vec::new();
    r.read_to_end(&mut bytes)
        .map_err(|e| unwrap_io(e, path, what))?;
    Ok(bytes)
}

/// All of `path` as UTF-8 text, at most `cap` bytes.
pub fn read_text_bounded(path: &Path, what: &'static str, cap: u64) -> Result<String, InputError> {
    String::from_utf8(read_bounded(path, what, cap)?).map_err(|_| InputError::Read {
        path: path.to_path_buf(),
        what,
        source: io::Error::new(io::ErrorKind::InvalidData, "it is not UTF-8 text"),
    })
}

/// The [`InputError`] inside `e` (a [`Bounded`] read past its cap), else `e` as a read error.
pub fn unwrap_io(e: io::Error, path: &Path, what: &'static str) -> InputError {
    e.downcast::<InputError>()
        .unwrap_or_else(|source| InputError::Read {
            path: path.to_path_buf(),
            what,
            source,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stream_past_its_cap_is_refused_with_the_path_and_exactly_the_cap_is_read() {
        let e = read_bounded(Path::new("/dev/zero"), "kernel", 1 << 20).unwrap_err();
        let m = e.to_string();
        assert!(matches!(e, InputError::TooLong { .. }), "{m}");
        assert!(
            m.contains("/dev/zero: the kernel is longer than 1 MiB"),
            "{m}"
        );
        assert!(m.contains("fix:"), "{m}");
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("k.cl");
        std::fs::write(&p, vec![b'x'; 4096]).unwrap();
        assert_eq!(read_bounded(&p, "kernel", 4096).unwrap().len(), 4096);
        assert!(read_bounded(&p, "kernel", 4095).is_err());
        let e = read_bounded(&dir.path().join("none.cl"), "kernel", 10).unwrap_err();
        assert!(
            e.to_string().contains("none.cl: cannot read the kernel"),
            "{e}"
        );
    }
}
