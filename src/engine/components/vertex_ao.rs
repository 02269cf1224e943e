//! VertexAo: per-vertex ambient occlusion of a smoothed mesh, traced by `kernels/ao.cl` on
//! the very buffers GL draws (issue 25). It sits beside the actor's [`MeshSmoothing`] and
//! runs in its own acquire → (refit →) trace → release bracket on the same interop backend,
//! writing 1 − AO into `normals.w`, which `pbr.frag` multiplies into the ambient/IBL term.
//!
//! The BVH is built once on the host from the buffers' positions when the component is made;
//! after the mesh moves, [`VertexAo::trace`] with `refit` refits its boxes on the device
//! (same tree, no rebuild). The smoothing's normals kernels write w = 0 ("no AO"), so a
//! trace belongs after the last smoothing frame of the picture.

use super::MeshSmoothing;
use crate::compute::ao::{self, AoSettings, AoTimings};
use crate::engine::Actor;
use crate::render::GpuMesh;

/// The device's BVH and the rays to cast, for one actor's mesh.
pub struct VertexAo {
    ao: ao::VertexAo,
    settings: AoSettings,
}

/// What one trace did, for the summary line.
#[derive(Clone, Debug)]
pub struct AoReport {
    pub actor: String,
    pub vertices: usize,
    pub triangles: usize,
    pub nodes: usize,
    pub settings: AoSettings,
    pub timings: AoTimings,
    /// Whether the BVH was refit to moved positions first.
    pub refit: bool,
    /// Mean and least AO over the welded vertices.
    pub mean: f64,
    pub min: f64,
}

impl AoReport {
    pub fn summary(&self) -> String {
        let refit = match self.refit {
            true => format!(", device refit {:.3} ms", self.timings.refit_ms),
            false => String::new(),
        };
        format!(
            "vertex AO of \"{}\" ({} vertices, {} triangles, {} BVH nodes): {} rays a vertex to {:.4}, host BVH build {:.1} ms{refit}, device trace {:.1} ms; AO mean {:.3}, min {:.3}",
            self.actor,
            self.vertices,
            self.triangles,
            self.nodes,
            self.settings.rays,
            self.settings.distance,
            self.timings.build_ms,
            self.timings.trace_ms,
            self.mean,
            self.min,
        )
    }
}

impl super::super::Component for VertexAo {}

impl VertexAo {
    /// Builds the BVH of what `gpu_mesh`'s buffers hold now (after `smoothing` was made on
    /// them, so in its vertex order), on `smoothing`'s CL context. `fraction`: the ray length
    /// as a fraction of the mesh's bounding-box diagonal.
    pub fn new(
        gl: &glow::Context,
        gpu_mesh: &GpuMesh,
        smoothing: &MeshSmoothing,
        rays: u32,
        fraction: f64,
    ) -> anyhow::Result<VertexAo> {
        let settings = AoSettings::for_diagonal(rays, fraction, gpu_mesh.diagonal);
        settings.check()?;
        let state = gpu_mesh.read_welded_state(gl)?;
        let seams = &gpu_mesh.position_of[gpu_mesh.welded_count..];
        let ao = ao::VertexAo::new(smoothing.cl(), &state.positions, &state.triangles, seams)?;
        Ok(VertexAo { ao, settings })
    }

    /// One bracket on `smoothing`'s buffers: a device refit (when the mesh moved since the
    /// build or the last trace), then the trace into `normals.w`.
    pub fn trace(
        &mut self,
        gl: &glow::Context,
        smoothing: &mut MeshSmoothing,
        refit: bool,
    ) -> anyhow::Result<AoTimings> {
        // The AO kernels go on the chain's own in-order queue, after the bracket's acquire.
        let mut frame = smoothing.bracket(gl)?;
        let chain = frame.chain();
        let positions = chain.current_positions().mem().clone();
        let normals = chain.normals_buffer().mem().clone();
        let run = match refit {
            true => self.ao.refit(&positions),
            false => Ok(()),
        }
        .and_then(|()| self.ao.trace(&positions, &normals, &self.settings));
        // Released even when the trace failed, so GL gets its buffers back (`trace` waited
        // for the queue, so there is nothing left to wait on).
        let released = frame.release();
        run?;
        released?;
        Ok(self.ao.timings())
    }

    /// The last trace's AO of each welded vertex.
    pub fn values(&self) -> anyhow::Result<Vec<f32>> {
        Ok(self.ao.read()?)
    }

    pub fn settings(&self) -> AoSettings {
        self.settings
    }
}

/// Traces every actor below `actor` that has both a [`MeshSmoothing`] and a [`VertexAo`];
/// `refit`: the meshes moved since their BVH was built.
pub fn trace_all(
    gl: &glow::Context,
    actor: &mut Actor,
    refit: bool,
) -> anyhow::Result<Vec<AoReport>> {
    let mut out = Vec::new();
    let at = actor
        .components
        .iter()
        .position(|c| c.as_any().is::<VertexAo>());
    if let Some(at) = at {
        // Out of the list while it runs, so the MeshSmoothing beside it can be borrowed too.
        let mut c = actor.components.remove(at);
        let result = match (
            c.as_any_mut().downcast_mut::<VertexAo>(),
            actor.component_mut::<MeshSmoothing>(),
        ) {
            (Some(ao), Some(s)) => ao.trace(gl, s, refit).and_then(|timings| {
                let v = ao.values()?;
                Ok(Some(AoReport {
                    actor: actor.name.clone(),
                    vertices: ao.ao.vertex_count(),
                    triangles: ao.ao.triangle_count(),
                    nodes: ao.ao.node_count(),
                    settings: ao.settings,
                    timings,
                    refit,
                    mean: v.iter().map(|&x| x as f64).sum::<f64>() / v.len().max(1) as f64,
                    min: v.iter().fold(1.0f32, |m, &x| m.min(x)) as f64,
                }))
            }),
            _ => Ok(None),
        };
        actor.components.insert(at, c);
        out.extend(result?);
    }
    for child in &mut actor.children {
        out.extend(trace_all(gl, child, refit)?);
    }
    Ok(out)
}
