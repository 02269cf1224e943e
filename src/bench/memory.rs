//! `pbrcl bench memory`: host peak RSS while loading and preparing a mesh (VmHWM, reset
//! first through /proc/self/clear_refs) against the size of the final arrays, and the device
//! bytes per vertex of each layout's smoothing + normals state (CL_MEM_SIZE of every buffer).

use std::path::PathBuf;

use serde::Serialize;

use super::record::{self, Provenance};
use super::variant_chain::{NormalsLayout, Variant, VariantChain};
use crate::compute::chain::RingLayout;
use crate::compute::ClContext;
use crate::compute::{device, DeviceChoice};
use crate::mesh::reorder::{self, Order};
use crate::mesh::Topology;

#[derive(Clone, Debug)]
pub struct MemoryOptions {
    /// Mesh (path or `sphere:L`); default the 437k dragon subdivided twice (7M vertices).
    pub mesh: Option<String>,
    /// Midpoint subdivisions (default 2 for the default mesh, else 0).
    pub subdivide: Option<u32>,
    pub device: DeviceChoice,
    pub out: Option<PathBuf>,
    pub json: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct LayoutMemory {
    pub layout: NormalsLayout,
    pub device_bytes: u64,
    pub device_bytes_per_vertex: f64,
    /// Beyond the render attributes (current positions + normals).
    pub state_bytes_per_vertex: f64,
    pub buffers: Vec<(String, u64)>,
}

#[derive(Clone, Debug, Serialize)]
pub struct MemoryRecord {
    #[serde(flatten)]
    pub provenance: Provenance,
    pub mesh: String,
    pub vertices: usize,
    pub faces: usize,
    /// RSS before loading.
    pub rss_before: u64,
    /// Peak RSS above `rss_before`: after the load, after subdividing, after preparing.
    pub peak_load: u64,
    pub peak_subdivide: u64,
    pub peak_prepare: u64,
    /// The arrays the load itself returns (positions f64, triangles, UVs).
    pub loaded_array_bytes: u64,
    /// peak_load / loaded_array_bytes: what parsing costs beyond its result.
    pub peak_load_over_loaded: f64,
    /// Positions (f64), triangles, both CSRs, RCM permutation and ring layout.
    pub final_array_bytes: u64,
    /// peak_prepare / final_array_bytes (goal ≤ 2).
    pub peak_over_final: f64,
    /// Whether VmHWM could be reset (else the peaks include anything earlier).
    pub hwm_reset: bool,
    pub layouts: Vec<LayoutMemory>,
}

pub fn run(args: &MemoryOptions) -> anyhow::Result<()> {
    super::record::claim_results_dir(args.out.as_deref())?;
    let levels = args
        .subdivide
        .unwrap_or(if args.mesh.is_none() { 2 } else { 0 });
    let spec = args
        .mesh
        .clone()
        .unwrap_or_else(|| "assets/big/dragon_vrip.ply.gz".into());
    let hwm_reset = record::reset_peak_rss();
    let (_, rss_before) = record::rss();
    let peak = || record::rss().0.saturating_sub(rss_before);
    let mut mesh = super::frame::load_mesh(Some(&spec), 0)?;
    let peak_load = peak();
    let loaded_array_bytes = (24 * mesh.positions.len()
        + 12 * mesh.triangles.len()
        + 8 * mesh.texcoords.len()
        + 12 * mesh.triangle_texcoords.as_ref().map_or(0, Vec::len))
        as u64;
    let base = mesh.source.clone();
    for l in 1..=levels {
        let (p, t) = crate::mesh::subdivide::midpoint(&mesh.positions, &mesh.triangles);
        mesh.positions = p;
        mesh.triangles = t;
        mesh.triangle_texcoords = None;
        mesh.source = format!("{base} ÷{l}");
    }
    let peak_subdivide = peak();
    let n = mesh.positions.len();
    let topo = Topology::build(n, &mesh.triangles);
    let perm = reorder::permutation(Order::Rcm, &mesh.positions, &topo);
    let ring = RingLayout::build(&topo, &mesh.triangles);
    let peak_prepare = peak();
    let final_array_bytes = (24 * n + 12 * mesh.triangles.len()) as u64
        + topo.bytes() as u64
        + 8 * perm.len() as u64
        + 4 * (ring.offsets.len() + ring.ring.len() + ring.list.len() + ring.list_offsets.len())
            as u64
        + 8 * ring.list_fan.len() as u64;
    drop((topo, perm, ring));
    let Some(dev) = device::choose(args.device)? else {
        anyhow::bail!("the memory benchmark needs an OpenCL device for the device bytes");
    };
    let ctx = ClContext::new(&dev)?;
    let mut layouts = Vec::new();
    for layout in [
        NormalsLayout::TwoPass,
        NormalsLayout::Fan,
        NormalsLayout::Ring,
    ] {
        let v = Variant {
            layout,
            ..Default::default()
        };
        let s = VariantChain::new(&ctx, &mesh, v)?;
        layouts.push(LayoutMemory {
            layout,
            device_bytes: s.device_bytes(),
            device_bytes_per_vertex: s.device_bytes() as f64 / n as f64,
            state_bytes_per_vertex: s.state_bytes_per_vertex(),
            buffers: s
                .buffers()
                .iter()
                .map(|(k, b)| (k.to_string(), *b))
                .collect(),
        });
    }
    let rec = MemoryRecord {
        provenance: Provenance::new(&dev, "kernels"),
        mesh: mesh.source.clone(),
        vertices: n,
        faces: mesh.triangles.len(),
        rss_before,
        peak_load,
        peak_subdivide,
        peak_prepare,
        loaded_array_bytes,
        peak_load_over_loaded: peak_load as f64 / loaded_array_bytes.max(1) as f64,
        final_array_bytes,
        peak_over_final: peak_prepare as f64 / final_array_bytes as f64,
        hwm_reset,
        layouts,
    };
    record::publish(args.out.as_deref(), "memory", std::slice::from_ref(&rec))?;
    if args.json {
        return record::print_json(&rec);
    }
    let mb = |b: u64| b as f64 / 1e6;
    println!("memory — {} ({} v / {} t)", rec.mesh, n, rec.faces);
    println!(
        "host peak RSS above start: load {:.0} MB, subdivide {:.0} MB, prepare {:.0} MB | final arrays {:.0} MB | peak / final {:.2} (goal ≤ 2){}",
        mb(peak_load),
        mb(peak_subdivide),
        mb(peak_prepare),
        mb(final_array_bytes),
        rec.peak_over_final,
        if hwm_reset { "" } else { " (VmHWM not reset)" }
    );
    println!(
        "load alone: peak {:.0} MB for {:.0} MB of loaded arrays ({:.2}×)",
        mb(peak_load),
        mb(loaded_array_bytes),
        rec.peak_load_over_loaded
    );
    println!(
        "{:<10} {:>12} {:>10} {:>22}",
        "layout", "device MB", "B/vertex", "beyond pos+normals B/v"
    );
    for l in &rec.layouts {
        println!(
            "{:<10} {:>12.1} {:>10.1} {:>22.1}",
            format!("{:?}", l.layout),
            mb(l.device_bytes),
            l.device_bytes_per_vertex,
            l.state_bytes_per_vertex
        );
    }
    Ok(())
}
