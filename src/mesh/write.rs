//! Writing meshes: OBJ with recomputed normals, atomically.
//!
//! An output path is claimed before any work (an unwritable path fails in milliseconds, not
//! after a long smoothing run), written to a temporary beside it, and renamed into place only
//! when complete, so a failed write never leaves a truncated file.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::{Mesh, MeshError};

/// A claimed output: the temporary file exists from `create` until `commit` renames it.
pub struct AtomicOutput {
    path: PathBuf,
    temp: PathBuf,
    file: Option<File>,
}

impl AtomicOutput {
    /// Creates the temporary beside `path`, proving the folder is writable.
    pub fn create(path: &Path) -> Result<AtomicOutput, MeshError> {
        let name = path.file_name().ok_or_else(|| {
            MeshError::new(
                path,
                None,
                "not a file path",
                "name an output file, e.g. -o out.obj",
            )
        })?;
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        if path.is_dir() {
            return Err(MeshError::new(
                path,
                None,
                "is a directory",
                "name an output file inside it",
            ));
        }
        let temp = dir.join(format!(
            ".{}.{}.tmp",
            name.to_string_lossy(),
            std::process::id()
        ));
        let file = File::create(&temp).map_err(|e| {
            MeshError::new(
                path,
                None,
                format!("cannot write here: {e}"),
                "choose a writable folder for the output (-o), or create it first",
            )
        })?;
        Ok(AtomicOutput {
            path: path.to_path_buf(),
            temp,
            file: Some(file),
        })
    }

    /// Writes with `write`, flushes, syncs and renames into place; removes the temporary on error.
    pub fn commit(
        mut self,
        write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    ) -> Result<(), MeshError> {
        let file = self.file.take().expect("committed once");
        let result = (|| {
            let mut w = BufWriter::with_capacity(1 << 20, file);
            write(&mut w)?;
            let f = w.into_inner().map_err(|e| e.into_error())?;
            f.sync_all()?;
            fs::rename(&self.temp, &self.path)
        })();
        result.map_err(|e| {
            let _ = fs::remove_file(&self.temp);
            MeshError::new(
                &self.path,
                None,
                format!("write failed: {e}"),
                "check free disk space and permissions; nothing was left half-written",
            )
        })
    }
}

impl Drop for AtomicOutput {
    fn drop(&mut self) {
        if self.file.is_some() {
            let _ = fs::remove_file(&self.temp);
        }
    }
}

/// Writes `mesh` as OBJ with `positions` (file frame) and one `vn` per position, in the
/// input's vertex order; UVs are kept when the mesh has them.
pub fn write_obj(
    w: &mut dyn Write,
    mesh: &Mesh,
    positions: &[[f64; 3]],
    normals: &[[f64; 3]],
    header: &str,
) -> std::io::Result<()> {
    for line in header.lines() {
        writeln!(w, "# {line}")?;
    }
    for p in positions {
        writeln!(w, "v {} {} {}", p[0], p[1], p[2])?;
    }
    for t in &mesh.texcoords {
        writeln!(w, "vt {} {}", t[0], t[1])?;
    }
    for n in normals {
        writeln!(w, "vn {} {} {}", n[0] as f32, n[1] as f32, n[2] as f32)?;
    }
    match &mesh.triangle_texcoords {
        Some(uv) => {
            for (t, u) in mesh.triangles.iter().zip(uv) {
                write!(w, "f")?;
                for k in 0..3 {
                    if u[k] == u32::MAX {
                        write!(w, " {}//{}", t[k] + 1, t[k] + 1)?;
                    } else {
                        write!(w, " {}/{}/{}", t[k] + 1, u[k] + 1, t[k] + 1)?;
                    }
                }
                writeln!(w)?;
            }
        }
        None => {
            for t in &mesh.triangles {
                writeln!(
                    w,
                    "f {}//{} {}//{} {}//{}",
                    t[0] + 1,
                    t[0] + 1,
                    t[1] + 1,
                    t[1] + 1,
                    t[2] + 1,
                    t[2] + 1
                )?;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unwritable_path_fails_at_create_and_failed_write_leaves_nothing() {
        assert!(AtomicOutput::create(Path::new("/nonexistent-dir/x.obj")).is_err());
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("m.obj");
        let o = AtomicOutput::create(&out).unwrap();
        let r = o.commit(|w| {
            w.write_all(b"v 0 0 0\n")?;
            Err(std::io::Error::other("disk full"))
        });
        assert!(r.is_err());
        assert!(!out.exists());
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
