//! Output files that never lose what the user had (meshes and images alike).
//!
//! An [`Output`] is claimed before any work, so a bad path or an unknown format fails in
//! milliseconds rather than after a long run. What happens at [`Output::commit`] depends on
//! what the path names:
//!
//! - nothing, or a regular file: the data goes to a temporary beside the *target* and is
//!   renamed over it only once complete and synced; an existing file's mode (and, where
//!   allowed, owner) is carried over. A failed write leaves the old file untouched.
//! - a symlink: it is followed (to any depth) and its target is replaced as above; the link
//!   itself stays.
//! - a character/block device or a FIFO (`/dev/null`, `/dev/stdout`, a pipe): the data is
//!   written through, never replacing the node. A FIFO is opened only at commit, so a
//!   missing reader cannot stall the claim.
//!
//! On Linux the temporary is an unnamed `O_TMPFILE` in the target's folder: it has no name
//! while it is written, so SIGKILL or a crash leaves nothing visible (issue 24 item 4). Only
//! once complete and synced is it linked as `.NAME.PID.N.tmp` and renamed over the target.
//! Where the file system refuses `O_TMPFILE` the temporary is that named file from the
//! claim on. Named temporaries are removed on error, on drop, and on SIGINT, SIGTERM and
//! SIGHUP (the process then dies of the signal as it would have); one a SIGKILL left stays
//! (the target is still intact) until the next claim of the same target, which removes
//! those of dead processes.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, Once};

use crate::mesh::write::MeshToWrite;
use crate::mesh::{Mesh, MeshError, MeshFormat};

/// The error type of this module: names the path, what is wrong and the fix.
pub type OutputError = MeshError;

/// What `-o` accepts for images, for messages.
pub const IMAGE_CHOICES: &str = ".png, .jpg or .jpeg";

/// Image formats, chosen by the output's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFormat {
    Png,
    /// JPEG (quality 92; alpha dropped, the renders are opaque).
    Jpeg,
}

impl ImageFormat {
    /// The format `path`'s extension names (case-insensitive), or an error listing the choices.
    pub fn from_path(path: &Path) -> Result<ImageFormat, OutputError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "png" => Ok(ImageFormat::Png),
            "jpg" | "jpeg" => Ok(ImageFormat::Jpeg),
            _ => Err(MeshError::new(
                path,
                None,
                "unknown image output format",
                format!("name the output with one of {IMAGE_CHOICES}"),
            )),
        }
    }
}

enum Kind {
    /// Temporary beside the target, renamed over it at commit.
    Atomic {
        /// The temporary's name: from the claim on, or (`unnamed`) only once complete.
        temp: PathBuf,
        /// An `O_TMPFILE` with no name until [`Output::commit`] links it as `temp`.
        unnamed: bool,
        file: Option<File>,
        /// The replaced file's metadata, to keep its mode and owner (boxed: it is large).
        old: Option<Box<fs::Metadata>>,
    },
    /// A device node, opened at claim and written through.
    Device(Option<File>),
    /// A FIFO, opened at commit.
    Fifo,
}

/// A claimed output file (see the module docs for what each kind of path gets).
pub struct Output {
    /// The path as the user gave it (messages).
    path: PathBuf,
    /// Where the bytes go (the symlink's final target).
    target: PathBuf,
    kind: Kind,
}

fn err(path: &Path, msg: impl Into<String>, fix: impl Into<String>) -> OutputError {
    MeshError::new(path, None, msg, fix)
}

impl Output {
    /// Claims `path`: follows symlinks, refuses directories, and proves the target's folder
    /// writable by creating the temporary (or opens the device). Nothing the user has is
    /// touched until [`commit`](Output::commit).
    pub fn create(path: &Path) -> Result<Output, OutputError> {
        if path.file_name().is_none() {
            return Err(err(
                path,
                "not a file path",
                "name an output file, e.g. -o out.obj",
            ));
        }
        let target = resolve_links(path).map_err(|e| {
            err(
                path,
                format!("cannot follow the symlink: {e}"),
                "point -o at a file, or fix the link",
            )
        })?;
        let meta = fs::metadata(&target).ok();
        let kind = match &meta {
            Some(m) if m.is_dir() => {
                return Err(err(path, "is a directory", "name an output file inside it"))
            }
            Some(m) if m.file_type().is_fifo() => Kind::Fifo,
            Some(m) if m.file_type().is_char_device() || m.file_type().is_block_device() => {
                let f = OpenOptions::new().write(true).open(&target).map_err(|e| {
                    err(
                        path,
                        format!("cannot write to the device: {e}"),
                        "check its permissions, or choose a file for -o",
                    )
                })?;
                Kind::Device(Some(f))
            }
            Some(m) if m.file_type().is_socket() => {
                return Err(err(
                    path,
                    "is a socket",
                    "name a file, a device or a FIFO for -o",
                ))
            }
            _ => {
                remove_stale_temporaries(&target);
                let temp = temp_path(&target);
                let (file, unnamed) = match open_unnamed(dir_and_name(&target).0) {
                    Ok(f) => (f, true),
                    Err(_) => {
                        register(&temp);
                        let f = File::create(&temp).map_err(|e| {
                            unregister(&temp);
                            err(
                                path,
                                format!("cannot write here: {e}"),
                                "choose a writable folder for the output (-o), or create it first",
                            )
                        })?;
                        (f, false)
                    }
                };
                Kind::Atomic {
                    temp,
                    unnamed,
                    file: Some(file),
                    old: meta.map(Box::new),
                }
            }
        };
        Ok(Output {
            path: path.to_path_buf(),
            target,
            kind,
        })
    }

    /// The path as given.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Where the bytes will land: the symlink's target, or the path itself.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// The visible temporary being written, if this output is replaced atomically through a
    /// named file (`None` for an unnamed `O_TMPFILE`: nothing to see until commit).
    pub fn temp_path(&self) -> Option<&Path> {
        match &self.kind {
            Kind::Atomic {
                temp,
                unnamed: false,
                ..
            } => Some(temp),
            _ => None,
        }
    }

    /// Writes with `write` (buffered), flushes and syncs, then renames into place (keeping the
    /// old file's mode and owner) or finishes the write-through. On error the temporary is
    /// removed and the old file is untouched.
    pub fn commit(
        mut self,
        write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
    ) -> Result<(), OutputError> {
        let failed = |e: io::Error, path: &Path| {
            err(
                path,
                format!("write failed: {e}"),
                "check free disk space and permissions; nothing was left half-written",
            )
        };
        match &mut self.kind {
            Kind::Atomic {
                temp,
                unnamed,
                file,
                old,
            } => {
                let file = file.take().expect("committed once");
                let result = (|| {
                    let mut w = BufWriter::with_capacity(1 << 20, file);
                    write(&mut w)?;
                    let f = w.into_inner().map_err(|e| e.into_error())?;
                    if let Some(old) = old {
                        keep_mode_and_owner(&f, old)?;
                    }
                    f.sync_all()?;
                    if *unnamed {
                        register(temp);
                        link_unnamed(&f, temp)?;
                    }
                    drop(f);
                    fs::rename(&*temp, &self.target)
                })();
                let temp = temp.clone();
                if result.is_err() {
                    let _ = fs::remove_file(&temp);
                }
                unregister(&temp);
                result.map_err(|e| failed(e, &self.path))
            }
            Kind::Device(file) => {
                let file = file.take().expect("committed once");
                write_through(file, write).map_err(|e| failed(e, &self.path))
            }
            Kind::Fifo => {
                let file = OpenOptions::new()
                    .write(true)
                    .open(&self.target)
                    .map_err(|e| failed(e, &self.path))?;
                write_through(file, write).map_err(|e| failed(e, &self.path))
            }
        }
    }
}

impl Drop for Output {
    fn drop(&mut self) {
        if let Kind::Atomic {
            temp,
            unnamed: false,
            file: Some(_),
            ..
        } = &self.kind
        {
            let _ = fs::remove_file(temp);
            unregister(temp);
        }
    }
}

fn write_through(
    file: File,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> io::Result<()> {
    let mut w = BufWriter::with_capacity(1 << 20, file);
    write(&mut w)?;
    w.flush()
}

/// The carried-over mode and (best effort: only root may give a file away) owner.
fn keep_mode_and_owner(f: &File, old: &fs::Metadata) -> io::Result<()> {
    f.set_permissions(old.permissions())?;
    let now = f.metadata()?;
    if now.uid() != old.uid() || now.gid() != old.gid() {
        let _ = std::os::unix::fs::fchown(f, Some(old.uid()), Some(old.gid()));
    }
    Ok(())
}

/// An unnamed file in `dir` (`O_TMPFILE`): it vanishes with the process unless linked.
fn open_unnamed(dir: &Path) -> io::Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    OpenOptions::new()
        .write(true)
        .custom_flags(libc::O_TMPFILE)
        .mode(0o666)
        .open(dir)
}

/// Gives the unnamed file `f` the name `to` (through `/proc/self/fd`, which needs no
/// privilege, unlike `AT_EMPTY_PATH`).
fn link_unnamed(f: &File, to: &Path) -> io::Result<()> {
    use std::ffi::CString;
    use std::os::unix::ffi::OsStrExt;
    use std::os::unix::io::AsRawFd;
    let from = CString::new(format!("/proc/self/fd/{}", f.as_raw_fd())).expect("no NUL");
    let to = CString::new(to.as_os_str().as_bytes())
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "a NUL in the path"))?;
    // SAFETY: both are NUL-terminated paths that outlive the call.
    let r = unsafe {
        libc::linkat(
            libc::AT_FDCWD,
            from.as_ptr(),
            libc::AT_FDCWD,
            to.as_ptr(),
            libc::AT_SYMLINK_FOLLOW,
        )
    };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// Follows `path` through symlinks (relative links resolve against their own folder).
fn resolve_links(path: &Path) -> io::Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = fs::read_link(&p)?;
                p = if link.is_absolute() {
                    link
                } else {
                    p.parent().unwrap_or(Path::new("")).join(link)
                };
            }
            _ => return Ok(p),
        }
    }
    Err(io::Error::other("too many levels of symbolic links"))
}

/// The target's folder and file name, as temporaries are named from them.
fn dir_and_name(target: &Path) -> (&Path, String) {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let dir = target
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    (dir, name)
}

/// Removes `.NAME.PID.N.tmp` beside `target` whose PID is no running process: what a
/// crash or a `kill -9` of an earlier run left (issue 24 item 4). Others' files and live
/// runs' temporaries are left alone.
fn remove_stale_temporaries(target: &Path) {
    let (dir, name) = dir_and_name(target);
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    let prefix = format!(".{name}.");
    for e in entries.flatten() {
        let file = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = file
            .strip_prefix(&prefix)
            .and_then(|r| r.strip_suffix(".tmp"))
        else {
            continue;
        };
        let mut parts = rest.split('.');
        let (Some(pid), Some(serial), None) = (parts.next(), parts.next(), parts.next()) else {
            continue;
        };
        let (Ok(pid), true) = (pid.parse::<i32>(), serial.parse::<u64>().is_ok()) else {
            continue;
        };
        if pid > 0 && !process_alive(pid) {
            let _ = fs::remove_file(e.path());
        }
    }
}

/// Whether a process `pid` exists (ours or another user's).
fn process_alive(pid: i32) -> bool {
    // SAFETY: signal 0 only checks that the process exists; nothing is sent.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
}

fn temp_path(target: &Path) -> PathBuf {
    static SERIAL: AtomicUsize = AtomicUsize::new(0);
    let (dir, name) = dir_and_name(target);
    dir.join(format!(
        ".{name}.{}.{}.tmp",
        std::process::id(),
        SERIAL.fetch_add(1, Ordering::Relaxed)
    ))
}

/// Temporaries to remove if the process is interrupted.
static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn pending() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    PENDING.lock().unwrap_or_else(|e| e.into_inner())
}

fn register(temp: &Path) {
    static INSTALL: Once = Once::new();
    INSTALL.call_once(install_signal_cleanup);
    pending().push(temp.to_path_buf());
}

fn unregister(temp: &Path) {
    pending().retain(|p| p != temp);
}

/// Removes every temporary still pending (for a process about to end without unwinding:
/// [`crate::exit::abandon`]); the claims that made them then commit nothing.
pub fn remove_pending_temporaries() {
    for p in pending().drain(..) {
        let _ = fs::remove_file(p);
    }
}

/// A thread that, on SIGINT/SIGTERM/SIGHUP, removes the pending temporaries and then lets
/// the signal do what it would have done (terminate the process with that signal).
fn install_signal_cleanup() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else {
        log::warn!("cannot install signal handlers: an interrupted write may leave a .tmp file");
        return;
    };
    let spawned = std::thread::Builder::new()
        .name("pbrcl-output-signals".into())
        .spawn(move || {
            if let Some(sig) = signals.forever().next() {
                remove_pending_temporaries();
                let _ = signal_hook::low_level::emulate_default_handler(sig);
                std::process::exit(128 + sig);
            }
        });
    if spawned.is_err() {
        log::warn!("cannot start the signal thread: an interrupted write may leave a .tmp file");
    }
}

/// A format an output's extension names.
pub trait OutputFormat: Copy {
    fn of_path(path: &Path) -> Result<Self, OutputError>;
}

impl OutputFormat for MeshFormat {
    /// [`MeshFormat::from_path`].
    fn of_path(path: &Path) -> Result<Self, OutputError> {
        MeshFormat::from_path(path)
    }
}

impl OutputFormat for ImageFormat {
    /// PNG or JPEG ([`ImageFormat::from_path`]).
    fn of_path(path: &Path) -> Result<Self, OutputError> {
        ImageFormat::from_path(path)
    }
}

/// A claimed output whose format is known (from the extension) before any work.
pub struct FormattedOutput<F> {
    out: Output,
    format: F,
}

/// A claimed mesh output.
pub type MeshOutput = FormattedOutput<MeshFormat>;

/// A claimed image output: the format is checked at claim, before any rendering.
pub type ImageOutput = FormattedOutput<ImageFormat>;

impl<F: OutputFormat> FormattedOutput<F> {
    /// Checks the extension ([`OutputFormat::of_path`]) and claims the path (see
    /// [`Output::create`]).
    pub fn create(path: &Path) -> Result<FormattedOutput<F>, OutputError> {
        let format = F::of_path(path)?;
        Ok(FormattedOutput {
            out: Output::create(path)?,
            format,
        })
    }

    pub fn format(&self) -> F {
        self.format
    }

    pub fn path(&self) -> &Path {
        self.out.path()
    }
}

impl MeshOutput {
    /// Writes `mesh`'s faces (and UVs) with `positions` and `normals` in the claimed format.
    pub fn commit(
        self,
        mesh: &Mesh,
        positions: &[[f64; 3]],
        normals: &[[f64; 3]],
        header: &str,
    ) -> Result<(), OutputError> {
        let format = self.format;
        let data = MeshToWrite {
            mesh,
            positions,
            normals,
            header,
        };
        self.out.commit(|w| format.save(w, &data))
    }
}

impl ImageOutput {
    /// Encodes `img` and commits it.
    pub fn commit(self, img: &image::RgbaImage) -> Result<(), OutputError> {
        let format = self.format;
        self.out.commit(|w| encode_image(w, img, format))
    }
}

/// Encodes `img` as `format` into `w` (no seeking needed, so devices and pipes work).
pub fn encode_image(
    w: &mut dyn Write,
    img: &image::RgbaImage,
    format: ImageFormat,
) -> io::Result<()> {
    use image::ImageEncoder;
    let r = match format {
        ImageFormat::Png => image::codecs::png::PngEncoder::new(w).write_image(
            img.as_raw(),
            img.width(),
            img.height(),
            image::ExtendedColorType::Rgba8,
        ),
        ImageFormat::Jpeg => {
            let rgb = image::DynamicImage::ImageRgba8(img.clone()).into_rgb8();
            image::codecs::jpeg::JpegEncoder::new_with_quality(w, 92).write_image(
                rgb.as_raw(),
                rgb.width(),
                rgb.height(),
                image::ExtendedColorType::Rgb8,
            )
        }
    };
    r.map_err(|e| match e {
        image::ImageError::IoError(e) => e,
        other => io::Error::other(other),
    })
}

/// Checks `path` as an image output now (format and a writable folder, by claiming and
/// releasing it), for commands that write it much later (the viewer's `--screenshot`).
pub fn check_image_path(path: &Path) -> Result<ImageFormat, OutputError> {
    Ok(ImageOutput::create(path)?.format())
}

/// Claims `path` and writes `img` to it (for one-shot callers such as the viewer's
/// screenshot; commands that work first should claim with [`ImageOutput::create`] up front).
pub fn save_image(path: &Path, img: &image::RgbaImage) -> Result<(), OutputError> {
    ImageOutput::create(path)?.commit(img)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_formats_from_extensions() {
        assert_eq!(
            ImageFormat::from_path(Path::new("a.JPG")).unwrap(),
            ImageFormat::Jpeg
        );
        let e = ImageFormat::from_path(Path::new("a.bmp")).unwrap_err();
        assert!(e.fix.contains(".png"), "{e}");
    }

    #[test]
    fn failed_write_leaves_old_file_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("m.obj");
        fs::write(&out, b"old").unwrap();
        let o = Output::create(&out).unwrap();
        assert!(o.temp_path().is_none(), "an unnamed temporary on Linux");
        assert_eq!(
            fs::read_dir(dir.path()).unwrap().count(),
            1,
            "nothing visible"
        );
        let r = o.commit(|w| {
            w.write_all(b"v 0 0 0\n")?;
            Err(io::Error::other("disk full"))
        });
        assert!(r.is_err());
        assert_eq!(fs::read(&out).unwrap(), b"old");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
        assert!(pending().is_empty() || !pending().iter().any(|p| p.starts_with(dir.path())));
        assert!(Output::create(Path::new("/nonexistent-dir/x.obj")).is_err());
        assert!(Output::create(dir.path()).is_err());
    }

    #[test]
    fn a_claim_removes_temporaries_of_dead_processes_only() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("x.png");
        // PID 2^22 + 1 is above Linux's pid_max limit: no such process.
        let dead = dir.path().join(".x.png.4194305.0.tmp");
        let live = dir
            .path()
            .join(format!(".x.png.{}.99.tmp", std::process::id()));
        let other = dir.path().join(".y.png.4194305.0.tmp");
        for p in [&dead, &live, &other] {
            fs::write(p, b"").unwrap();
        }
        let o = Output::create(&target).unwrap();
        assert!(!dead.exists(), "a dead run's temporary is removed");
        assert!(
            live.exists() && other.exists(),
            "a live run's and another target's stay"
        );
        drop(o);
    }

    #[test]
    fn unwritable_mesh_path_fails_at_create_and_leaves_nothing() {
        assert!(MeshOutput::create(Path::new("/nonexistent-dir/x.obj")).is_err());
        let dir = tempfile::tempdir().unwrap();
        let e = MeshOutput::create(&dir.path().join("m.stl")).err().unwrap();
        assert!(e.fix.contains(".ply.gz"), "{e}");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn a_claim_shows_no_temporary_and_its_commit_leaves_only_the_target() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("x.png");
        fs::write(&out, b"old").unwrap();
        use std::os::unix::fs::PermissionsExt;
        fs::set_permissions(&out, fs::Permissions::from_mode(0o640)).unwrap();
        let o = Output::create(&out).unwrap();
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
        o.commit(|w| w.write_all(b"new")).unwrap();
        assert_eq!(fs::read(&out).unwrap(), b"new");
        let mode = fs::metadata(&out).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o640, "the old file's mode is kept");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
        assert!(!pending().iter().any(|p| p.starts_with(dir.path())));
        drop(Output::create(&dir.path().join("y.png")).unwrap());
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_named_temporary_is_removed_when_its_claim_is_dropped() {
        // The fallback where O_TMPFILE is refused: a named temporary from the claim on.
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("x.png");
        let t = temp_path(&target);
        register(&t);
        let o = Output {
            path: target.clone(),
            target,
            kind: Kind::Atomic {
                file: Some(File::create(&t).unwrap()),
                temp: t.clone(),
                unnamed: false,
                old: None,
            },
        };
        assert_eq!(o.temp_path(), Some(t.as_path()));
        drop(o);
        assert!(!t.exists());
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
