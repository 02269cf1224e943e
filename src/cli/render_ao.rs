//! `pbrcl render --vertex-ao RAYS`: per-vertex ambient occlusion traced by `kernels/ao.cl`
//! on each mesh's shared buffers after its smoothing frames (issue 25), darkening the
//! ambient/IBL term only. Off by default, so the default picture is unchanged.

use anyhow::Context as _;
use clap::Args;

use pbrcl::compute::ao::MAX_RAYS;
use pbrcl::engine::components::{
    vertex_ao, MeshRenderer, MeshSmoothing, SmoothingSettings, VertexAo,
};
use pbrcl::engine::Actor;

#[derive(Args, Debug, Clone, Copy)]
pub struct AoArgs {
    /// Per-vertex ambient occlusion: RAYS cosine-weighted rays a vertex against the mesh
    /// itself, traced in OpenCL on the GL buffers after the smoothing; it darkens the ambient
    /// and image-based light only. 0 = off.
    #[arg(
        long,
        default_value_t = 0,
        value_name = "RAYS",
        allow_negative_numbers = true
    )]
    pub vertex_ao: i64,
    /// How far --vertex-ao's rays reach, as a fraction of the mesh's bounding-box diagonal.
    #[arg(
        long,
        default_value_t = 0.25,
        value_name = "FRACTION",
        allow_negative_numbers = true
    )]
    pub ao_distance: f64,
}

impl AoArgs {
    /// The rays a vertex, checked; `None`: off.
    pub fn rays(&self) -> anyhow::Result<Option<u32>> {
        if self.vertex_ao < 0 || self.vertex_ao > MAX_RAYS as i64 {
            anyhow::bail!(
                "--vertex-ao {}: give 0 (off) to {MAX_RAYS} rays a vertex\n  fix: e.g. --vertex-ao 64",
                self.vertex_ao
            );
        }
        if !(self.ao_distance.is_finite() && self.ao_distance > 0.0 && self.ao_distance <= 10.0) {
            anyhow::bail!(
                "--ao-distance {}: give a fraction of the mesh's diagonal in (0, 10]\n  fix: e.g. --ao-distance 0.25",
                self.ao_distance
            );
        }
        Ok((self.vertex_ao > 0).then_some(self.vertex_ao as u32))
    }
}

/// The smoothing component AO needs for its shared buffers when --smooth is 0: made, never
/// stepped (the parameters only have to pass their checks).
pub fn smoothing_for_ao(
    smooth: Option<SmoothingSettings>,
    params: &super::smooth::SmoothParams,
) -> anyhow::Result<SmoothingSettings> {
    match smooth {
        Some(s) => Ok(s),
        None => Ok(SmoothingSettings {
            params: params.job(1)?.params,
            iterations_per_frame: 1,
            enabled: false,
        }),
    }
}

/// Gives every actor with a MeshSmoothing a VertexAo: its BVH built on the host now, from
/// the buffers before any smoothing frame. Returns how many.
pub fn attach(
    gl: &glow::Context,
    actor: &mut Actor,
    rays: u32,
    fraction: f64,
) -> anyhow::Result<usize> {
    let mut n = 0;
    let made = match (
        actor.component::<MeshRenderer>(),
        actor.component::<MeshSmoothing>(),
    ) {
        (Some(mr), Some(s)) => Some(
            VertexAo::new(gl, &mr.mesh, s, rays, fraction)
                .with_context(|| format!("vertex AO of actor \"{}\"", actor.name))?,
        ),
        _ => None,
    };
    if let Some(c) = made {
        actor.components.push(Box::new(c));
        n += 1;
    }
    for child in &mut actor.children {
        n += attach(gl, child, rays, fraction)?;
    }
    Ok(n)
}

/// Traces every mesh (refitting its BVH first when it was smoothed) and prints one line a
/// mesh: rays, vertices, the build, refit and trace times.
pub fn trace(gl: &glow::Context, root: &mut Actor, smoothed: bool) -> anyhow::Result<()> {
    for r in vertex_ao::trace_all(gl, root, smoothed)? {
        println!("{}", r.summary());
    }
    Ok(())
}
