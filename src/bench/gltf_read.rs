//! `pbrcl bench read FILE.glb`: issue 21's read targets, timed in one run. glTF buffers are
//! already arrays, so reading + welding a `.glb` should cost little more than copying its BIN
//! chunk (goal ≤ 3× a plain memcpy of it), and the load's peak RSS should stay within the file
//! size + the [`Mesh`] arrays + 10 %. Beside them, the `Mesh::load` of the file (the read stage
//! of `pbrcl smooth --json`) and of a PLY of the same mesh when one is given.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use super::record::{self, Stat};
use crate::mesh::Mesh;

#[derive(Clone, Debug)]
pub struct ReadOptions {
    pub glb: PathBuf,
    /// The same mesh as PLY, for the read stage beside it.
    pub ply: Option<PathBuf>,
    /// Timed repetitions of each step (after one warm-up).
    pub repeat: usize,
    pub out: Option<PathBuf>,
    pub json: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct ReadRecord {
    pub commit: String,
    pub host_cpu: String,
    pub file: String,
    pub file_bytes: u64,
    pub bin_bytes: u64,
    pub vertices: usize,
    pub triangles: usize,
    /// `bin.to_vec()`: a fresh allocation and the copy (as a reader must allocate its arrays).
    pub memcpy_fresh_ms: Stat,
    /// `copy_from_slice` into a buffer already touched: the copy alone.
    pub memcpy_warm_ms: Stat,
    /// `mesh::gltf::from_bytes` on the bytes in memory: parse, accessors, weld, material.
    pub read_weld_ms: Stat,
    /// read + weld over the fresh memcpy (goal ≤ 3), and over the warm one.
    pub ratio_fresh: f64,
    pub ratio_warm: f64,
    /// `Mesh::load` of the file (disk → Mesh: the read stage of `smooth --json`).
    pub load_glb_ms: Stat,
    pub ply: Option<String>,
    pub load_ply_ms: Option<Stat>,
    /// Peak RSS of the first `Mesh::load` of the file above the RSS before it (VmHWM reset
    /// first), against the file size + the Mesh arrays (goal ≤ 1.10).
    pub peak_load_bytes: u64,
    pub mesh_array_bytes: u64,
    pub peak_over_file_and_arrays: f64,
    pub hwm_reset: bool,
}

/// Bytes of the [`Mesh`] arrays a load must end with.
pub fn mesh_array_bytes(m: &Mesh) -> u64 {
    (24 * m.positions.len()
        + 12 * m.triangles.len()
        + 8 * m.texcoords.len()
        + 12 * m.triangle_texcoords.as_ref().map_or(0, Vec::len)) as u64
}

/// The GLB's BIN chunk (the bytes after the JSON chunk), or the reason there is none.
pub fn bin_chunk(bytes: &[u8], path: &Path) -> anyhow::Result<Vec<u8>> {
    let glb = gltf::binary::Glb::from_slice(bytes).map_err(|e| {
        anyhow::anyhow!(
            "{}: not a binary glTF ({e})\n  fix: give a .glb (e.g. `pbrcl mesh convert x.ply -o x.glb`)",
            path.display()
        )
    })?;
    match glb.bin {
        Some(b) => Ok(b.into_owned()),
        None => anyhow::bail!(
            "{}: the .glb has no BIN chunk (its buffers are elsewhere)\n  fix: give a .glb whose mesh is in its BIN chunk",
            path.display()
        ),
    }
}

fn times(repeat: usize, mut f: impl FnMut() -> anyhow::Result<()>) -> anyhow::Result<Stat> {
    f()?; // warm-up
    let mut ms = Vec::with_capacity(repeat);
    for _ in 0..repeat {
        let t = Instant::now();
        f()?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    Ok(Stat::of(&ms))
}

pub fn run(o: &ReadOptions) -> anyhow::Result<()> {
    if o.repeat == 0 || o.repeat > 1000 {
        anyhow::bail!(
            "--repeat {}: give 1 to 1000\n  fix: e.g. --repeat 5",
            o.repeat
        );
    }
    record::claim_results_dir(o.out.as_deref())?;
    // The peak first, before this process has freed memory the allocator could reuse.
    let hwm_reset = record::reset_peak_rss();
    let (_, rss_before) = record::rss();
    let mesh = Mesh::load(&o.glb)?;
    let peak_load_bytes = record::rss().0.saturating_sub(rss_before);
    let file_bytes = std::fs::metadata(&o.glb)?.len();
    let arrays = mesh_array_bytes(&mesh);
    let (vertices, triangles) = (mesh.positions.len(), mesh.triangles.len());
    drop(mesh);

    let bytes = std::fs::read(&o.glb)?;
    let bin = bin_chunk(&bytes, &o.glb)?;
    let memcpy_fresh_ms = times(o.repeat, || {
        std::hint::black_box(std::hint::black_box(&bin[..]).to_vec());
        Ok(())
    })?;
    let mut dst = vec![1u8; bin.len()];
    let memcpy_warm_ms = times(o.repeat, || {
        dst.copy_from_slice(std::hint::black_box(&bin[..]));
        std::hint::black_box(&dst);
        Ok(())
    })?;
    drop(dst);
    let read_weld_ms = times(o.repeat, || {
        std::hint::black_box(crate::mesh::gltf::from_bytes(&bytes, &o.glb)?);
        Ok(())
    })?;
    let load_glb_ms = times(o.repeat, || {
        std::hint::black_box(Mesh::load(&o.glb)?);
        Ok(())
    })?;
    let load_ply_ms = match &o.ply {
        Some(p) => Some(times(o.repeat, || {
            std::hint::black_box(Mesh::load(p)?);
            Ok(())
        })?),
        None => None,
    };
    let rec = ReadRecord {
        commit: record::commit(),
        host_cpu: record::host_cpu(),
        file: o.glb.display().to_string(),
        file_bytes,
        bin_bytes: bin.len() as u64,
        vertices,
        triangles,
        ratio_fresh: read_weld_ms.median / memcpy_fresh_ms.median.max(1e-9),
        ratio_warm: read_weld_ms.median / memcpy_warm_ms.median.max(1e-9),
        memcpy_fresh_ms,
        memcpy_warm_ms,
        read_weld_ms,
        load_glb_ms,
        ply: o.ply.as_ref().map(|p| p.display().to_string()),
        load_ply_ms,
        peak_load_bytes,
        mesh_array_bytes: arrays,
        peak_over_file_and_arrays: peak_load_bytes as f64 / (file_bytes + arrays).max(1) as f64,
        hwm_reset,
    };
    record::publish(o.out.as_deref(), "gltf_read", std::slice::from_ref(&rec))?;
    if o.json {
        return record::print_json(&rec);
    }
    let mb = |b: u64| b as f64 / 1e6;
    println!(
        "read — {} ({} v / {} t), {:.1} MB file, BIN {:.1} MB",
        rec.file,
        vertices,
        triangles,
        mb(file_bytes),
        mb(rec.bin_bytes)
    );
    println!(
        "memcpy of BIN: {:.2} ms fresh, {:.2} ms warm | read + weld {:.2} ms: {:.2}× fresh (goal ≤ 3), {:.2}× warm",
        rec.memcpy_fresh_ms.median,
        rec.memcpy_warm_ms.median,
        rec.read_weld_ms.median,
        rec.ratio_fresh,
        rec.ratio_warm
    );
    print!(
        "Mesh::load (smooth's read stage): .glb {:.2} ms",
        rec.load_glb_ms.median
    );
    match &rec.load_ply_ms {
        Some(s) => println!(", .ply {:.2} ms", s.median),
        None => println!(),
    }
    println!(
        "peak RSS of the load {:.1} MB vs file + Mesh arrays {:.1} MB: {:.3} (goal ≤ 1.10){}",
        mb(peak_load_bytes),
        mb(file_bytes + arrays),
        rec.peak_over_file_and_arrays,
        if hwm_reset { "" } else { " (VmHWM not reset)" }
    );
    Ok(())
}
