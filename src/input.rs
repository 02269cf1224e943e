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
/// A mesh file, by default: about three times our largest input, the 7M-vertex dragon OBJ
/// that `scripts/fetch-assets.sh` writes (~1.4 GB with its `vn` lines); a stream fed forever
/// ends here in seconds, not at 64 GiB. [`MESH_CAP_VAR`] overrides it.
pub const MESH_CAP: u64 = 4 << 30;
/// The environment variable that overrides [`MESH_CAP`] (bytes, or with K, M, G: binary).
pub const MESH_CAP_VAR: &str = "PBRCL_MESH_CAP";
/// A benchmark record (`chart`'s JSON).
pub const RECORD_CAP: u64 = 256 << 20;

/// What is wrong with an input, naming the path and the fix.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    #[error("{}: cannot read the {what}: {source}\n  fix: check the path and that the file is readable", crate::params::printable(&path.display().to_string()))]
    Read {
        path: PathBuf,
        what: &'static str,
        source: io::Error,
    },
    #[error("{}: the {what} is longer than {} (is it a device or an endless stream?)\n  fix: give a regular {what} file of at most that size{}", crate::params::printable(&path.display().to_string()), mib(*cap), raise_hint(what))]
    TooLong {
        path: PathBuf,
        what: &'static str,
        cap: u64,
    },
}

fn mib(bytes: u64) -> String {
    if bytes >= 1 << 30 && bytes.is_multiple_of(1 << 30) {
        format!("{} GiB", bytes >> 30)
    } else if bytes >= 1 << 20 && bytes.is_multiple_of(1 << 20) {
        format!("{} MiB", bytes >> 20)
    } else if bytes >= 1 << 10 && bytes.is_multiple_of(1 << 10) {
        format!("{} KiB", bytes >> 10)
    } else {
        format!("{bytes} bytes")
    }
}

/// How to raise a cap that can be raised (the mesh's), for the fix.
fn raise_hint(what: &str) -> String {
    if what == "mesh" {
        format!(", or raise the cap: {MESH_CAP_VAR}=8G")
    } else {
        String::new()
    }
}

/// The mesh cap: [`MESH_CAP_VAR`] when set (a number of bytes, or with a K, M or G
/// suffix, binary), else [`MESH_CAP`]; a value that is none of these is refused with the fix.
pub fn mesh_cap() -> Result<u64, String> {
    match std::env::var_os(MESH_CAP_VAR) {
        None => Ok(MESH_CAP),
        Some(v) => parse_cap(&v.to_string_lossy()),
    }
}

/// `v` as [`mesh_cap`] reads it.
fn parse_cap(v: &str) -> Result<u64, String> {
    let t = v.trim();
    let (digits, shift) = match t.char_indices().last() {
        Some((i, c)) if "kK".contains(c) => (&t[..i], 10),
        Some((i, c)) if "mM".contains(c) => (&t[..i], 20),
        Some((i, c)) if "gG".contains(c) => (&t[..i], 30),
        _ => (t, 0),
    };
    match digits.trim().parse::<u64>() {
        Ok(n) if n > 0 && n.checked_shl(shift).is_some_and(|b| b >> shift == n) => Ok(n << shift),
        _ => Err(format!(
            "{MESH_CAP_VAR}={}: not a size\n  fix: give bytes, or a number with K, M or G, e.g. {MESH_CAP_VAR}=8G",
            crate::params::printable(v)
        )),
    }
}

/// A reader that fails with [`InputError::TooLong`] (inside an `io::Error` of kind `Other`)
/// once more than `cap` bytes came through.
pub struct Bounded<R> {
    inner: R,
    left: u64,
    /// Set once a read went past the cap (a caller whose parser words read errors its own
    /// way can still tell this one).
    tripped: std::sync::Arc<std::sync::atomic::AtomicBool>,
    path: PathBuf,
    what: &'static str,
    cap: u64,
}

impl<R: Read> Bounded<R> {
    pub fn new(inner: R, path: &Path, what: &'static str, cap: u64) -> Bounded<R> {
        Bounded {
            inner,
            left: cap,
            tripped: Default::default(),
            path: path.to_path_buf(),
            what,
            cap,
        }
    }

    /// A flag that turns true once a read went past the cap.
    pub fn tripped(&self) -> std::sync::Arc<std::sync::atomic::AtomicBool> {
        self.tripped.clone()
    }

    /// The error of a read past the cap.
    pub fn too_long(&self) -> InputError {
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
            self.tripped
                .store(true, std::sync::atomic::Ordering::Relaxed);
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
        let e = read_bounded(Path::new("/dev/zero"), "mesh", 3 << 10).unwrap_err();
        assert!(
            e.to_string().contains("longer than 3 KiB")
                && e.to_string().contains("PBRCL_MESH_CAP=8G"),
            "{e}"
        );
    }

    #[test]
    fn mesh_caps_parse_with_binary_suffixes_and_bad_ones_name_the_variable() {
        assert_eq!(parse_cap("1048576"), Ok(1 << 20));
        assert_eq!(parse_cap(" 64k"), Ok(64 << 10));
        assert_eq!(parse_cap("2M"), Ok(2 << 20));
        assert_eq!(parse_cap("8G"), Ok(8 << 30));
        for bad in ["", "0", "-1", "1.5G", "lots", "99999999999G"] {
            let e = parse_cap(bad).unwrap_err();
            assert!(
                e.starts_with("PBRCL_MESH_CAP=") && e.contains("fix:"),
                "{bad}: {e}"
            );
        }
    }
}
