//! Per-vertex ambient occlusion on the device (issue 25): `rays` cosine-weighted rays from
//! each vertex against the mesh's own triangles (`kernels/ao.cl`), through a BVH built once on
//! the host ([`bvh`]) and refit on the device after the positions move. The result goes into
//! `normals.w` of the buffers it reads (1 − AO, so the normals kernels' 0 means "none"),
//! where `pbr.frag` multiplies AO into the ambient/IBL term only.
//!
//! For static or slowly smoothed meshes: a trace costs `rays` BVH walks a vertex, far more
//! than a smoothing step (`docs/results/pocl/vertex-ao/` has the numbers), so the caller
//! decides when to run it again. [`mirror`] is the float64 CPU reference of the same rays.

pub mod bvh;
pub mod mirror;

use ocl::core::{self, Event, Kernel, Mem, MemFlags, ProfilingInfo, Program};

use super::bind::{Arg, NamedKernel};
use super::buffers::{self, DeviceBuffer};
use super::context::ClContext;
use super::error::ComputeError;
use super::program::{self, Source};
use crate::params::Precision;
pub use bvh::Bvh;

/// `kernels/ao.cl`.
pub const SOURCE: Source = Source {
    name: "kernels/ao.cl",
    text: include_str!("../../../kernels/ao.cl"),
};

/// Most rays a vertex (a trace of more is minutes on a CPU device for a scan).
pub const MAX_RAYS: u32 = 4096;

/// Deepest BVH the kernel's traversal stack holds (`AO_STACK` / 2 levels to spare).
const MAX_DEPTH: usize = 40;

/// What a trace casts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AoSettings {
    /// Rays a vertex; 0 gives AO 1 everywhere.
    pub rays: u32,
    /// Farthest hit that occludes, in the mesh's units.
    pub distance: f32,
    /// How far along its normal a ray starts (against hitting its own surface).
    pub bias: f32,
}

impl AoSettings {
    /// `rays` rays reaching `fraction` of the mesh's bounding-box diagonal, starting 1e-4
    /// diagonals off the surface.
    pub fn for_diagonal(rays: u32, fraction: f64, diagonal: f64) -> AoSettings {
        AoSettings {
            rays,
            distance: (fraction * diagonal) as f32,
            bias: (1e-4 * diagonal) as f32,
        }
    }

    /// Refuses what the kernel cannot do, naming the value.
    pub fn check(&self) -> Result<(), ComputeError> {
        if self.rays > MAX_RAYS {
            return Err(ComputeError::NotAvailable {
                call: "vertex AO",
                why: "more than 4096 rays a vertex",
            });
        }
        if !(self.distance.is_finite() && self.distance > 0.0 && self.bias.is_finite()) {
            return Err(ComputeError::NotAvailable {
                call: "vertex AO",
                why: "the ray distance must be finite and positive",
            });
        }
        Ok(())
    }
}

/// Device milliseconds of the last refit and trace (CL profiling), and the host build.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AoTimings {
    pub build_ms: f64,
    pub refit_ms: f64,
    pub trace_ms: f64,
}

/// The BVH on the device and the three kernels, for one mesh of `n` vertices.
pub struct VertexAo {
    _program: Program,
    trace: NamedKernel,
    seams: NamedKernel,
    refit: NamedKernel,
    cl: ClContext,
    tris: Mem,
    lo: Mem,
    hi: Mem,
    link: DeviceBuffer<[u32; 2]>,
    ao: Mem,
    seam_sources: DeviceBuffer<u32>,
    levels: Vec<(u32, u32)>,
    n: usize,
    seam_count: usize,
    nodes: usize,
    triangles: usize,
    timings: AoTimings,
}

impl VertexAo {
    /// Builds the BVH of `triangles` over `positions` (`n` vertices, float4 as the buffers
    /// hold them) on the host and uploads it. `seam_sources[e]` is the vertex whose AO render
    /// vertex `n + e` shows (empty for plain buffers).
    pub fn new(
        cl: &ClContext,
        positions: &[[f32; 4]],
        triangles: &[[u32; 3]],
        seam_sources: &[u32],
    ) -> Result<VertexAo, ComputeError> {
        let n = positions.len();
        if triangles
            .iter()
            .flatten()
            .chain(seam_sources)
            .any(|&v| v as usize >= n)
        {
            return Err(ComputeError::NotAvailable {
                call: "vertex AO",
                why: "a triangle or seam copy names a vertex past the positions",
            });
        }
        let t0 = std::time::Instant::now();
        let bvh = Bvh::build(positions, triangles);
        let build_ms = super::context::ms_since(t0);
        if bvh.depth() > MAX_DEPTH {
            return Err(ComputeError::NotAvailable {
                call: "vertex AO",
                why: "the BVH is deeper than the kernel's traversal stack",
            });
        }
        let program = program::build(cl, &[SOURCE], Precision::F32)?;
        let ctx = &cl.context;
        let rw = MemFlags::new().read_write();
        let lo = buffers::upload(ctx, rw, bvh.lo.as_flattened())?;
        let hi = buffers::upload(ctx, rw, bvh.hi.as_flattened())?;
        Ok(VertexAo {
            trace: NamedKernel::with_args(&program, "vertex_ao", &TRACE_ARGS)?,
            seams: NamedKernel::with_args(&program, "ao_seams", &SEAM_ARGS)?,
            refit: NamedKernel::with_args(&program, "bvh_refit", &REFIT_ARGS)?,
            _program: program,
            cl: cl.clone(),
            tris: buffers::upload(ctx, MemFlags::new().read_only(), bvh.tris.as_flattened())?,
            lo,
            hi,
            link: buffers::upload_pairs(ctx, &bvh.link)?,
            ao: buffers::upload(ctx, rw, &vec![1.0f32; n])?,
            seam_sources: buffers::upload_u32(ctx, seam_sources)?,
            levels: bvh.levels.clone(),
            n,
            seam_count: seam_sources.len(),
            nodes: bvh.node_count(),
            triangles: triangles.len(),
            timings: AoTimings {
                build_ms,
                ..AoTimings::default()
            },
        })
    }

    /// Refits every box to `positions` (the same vertices, moved), deepest level first.
    pub fn refit(&mut self, positions: &Mem) -> Result<(), ComputeError> {
        let k = &self.refit;
        k.set("pos", positions)?;
        k.set("tris", &self.tris)?;
        k.set("node_lo", &self.lo)?;
        k.set("node_hi", &self.hi)?;
        k.set("node_link", &self.link)?;
        let mut events = Vec::with_capacity(self.levels.len());
        for &(first, count) in self.levels.iter().rev() {
            k.set("first", first)?;
            k.set("count", count)?;
            self.launch(k.kernel(), count as usize, &mut events)?;
        }
        self.timings.refit_ms = device_ms(&self.cl, &events)?;
        Ok(())
    }

    /// Traces `settings.rays` rays a vertex from `positions` along `normals` (float4, the
    /// first `n` vertices, then the seam copies) and writes 1 − AO into `normals.w`.
    pub fn trace(
        &mut self,
        positions: &Mem,
        normals: &Mem,
        settings: &AoSettings,
    ) -> Result<(), ComputeError> {
        settings.check()?;
        let k = &self.trace;
        let n = self.n as u32;
        k.set("pos", positions)?;
        k.set("normals", normals)?;
        k.set("tris", &self.tris)?;
        k.set("node_lo", &self.lo)?;
        k.set("node_hi", &self.hi)?;
        k.set("node_link", &self.link)?;
        k.set("n", n)?;
        k.set("rays", settings.rays)?;
        k.set("reach", Arg::Float2([settings.distance, settings.bias]))?;
        k.set("ao", &self.ao)?;
        let mut events = Vec::with_capacity(2);
        self.launch(k.kernel(), self.n, &mut events)?;
        if self.seam_count > 0 {
            let s = &self.seams;
            s.set("normals", normals)?;
            s.set("source", &self.seam_sources)?;
            s.set("welded", n)?;
            s.set("seams", self.seam_count as u32)?;
            self.launch(s.kernel(), self.seam_count, &mut events)?;
        }
        self.timings.trace_ms = device_ms(&self.cl, &events)?;
        Ok(())
    }

    /// The last trace's AO of each of the `n` vertices.
    pub fn read(&self) -> Result<Vec<f32>, ComputeError> {
        buffers::read(&self.cl.queue, &self.ao, self.n)
    }

    /// The boxes as the device holds them (lo, hi), for the refit tests.
    pub fn read_boxes(&self) -> Result<(Vec<f32>, Vec<f32>), ComputeError> {
        let q = &self.cl.queue;
        Ok((
            buffers::read(q, &self.lo, 4 * self.nodes)?,
            buffers::read(q, &self.hi, 4 * self.nodes)?,
        ))
    }

    pub fn timings(&self) -> AoTimings {
        self.timings
    }

    pub fn vertex_count(&self) -> usize {
        self.n
    }

    pub fn triangle_count(&self) -> usize {
        self.triangles
    }

    pub fn node_count(&self) -> usize {
        self.nodes
    }

    /// One launch of `items` work-items after the queue's last command (in order), its
    /// event kept in `events` for [`device_ms`].
    fn launch(
        &self,
        kernel: &Kernel,
        items: usize,
        events: &mut Vec<Event>,
    ) -> Result<(), ComputeError> {
        const GROUP: usize = 64;
        let global = [items.div_ceil(GROUP).max(1) * GROUP, 1, 1];
        events.push(Event::null());
        let (queue, last) = (&self.cl.queue, events.last_mut());
        // SAFETY: every argument was just set to a live buffer of this context sized for
        // `items`, and each kernel checks its index against the item count.
        unsafe {
            core::enqueue_kernel(queue, kernel, 1, None, &global, None, None::<Event>, last)?
        };
        Ok(())
    }
}

/// The arguments of kernels/ao.cl's entry points, checked against its signatures when the
/// program is built.
const TRACE_ARGS: [&str; 10] = [
    "pos",
    "normals",
    "tris",
    "node_lo",
    "node_hi",
    "node_link",
    "n",
    "rays",
    "reach",
    "ao",
];
const SEAM_ARGS: [&str; 4] = ["normals", "source", "welded", "seams"];
const REFIT_ARGS: [&str; 7] = [
    "pos",
    "tris",
    "node_lo",
    "node_hi",
    "node_link",
    "first",
    "count",
];

/// Waits for the queue, then sums the events' device time.
fn device_ms(cl: &ClContext, events: &[Event]) -> Result<f64, ComputeError> {
    core::finish(&cl.queue)?;
    let mut ms = 0.0;
    for e in events {
        let t0 = core::get_event_profiling_info(e, ProfilingInfo::Start)?.time()?;
        let t1 = core::get_event_profiling_info(e, ProfilingInfo::End)?.time()?;
        ms += t1.saturating_sub(t0) as f64 * 1e-6;
    }
    Ok(ms)
}

#[cfg(test)]
mod tests;
