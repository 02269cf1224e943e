//! `pbrcl render --vertex-ao RAYS`: per-vertex ambient occlusion traced by `kernels/ao.cl`
//! on each mesh's shared buffers after its smoothing frames (issue 25), darkening the
//! ambient/IBL term only; and `--ao ssao`, screen-space AO (src/render/passes/ssao.rs), the
//! scene's `[settings] ao` from the command line. Both off by default, so the default picture
//! is unchanged; on together, they multiply.

use anyhow::Context as _;
use clap::Args;

use pbrcl::compute::ao::MAX_RAYS;
use pbrcl::engine::components::{
    vertex_ao, MeshRenderer, MeshSmoothing, SmoothingSettings, VertexAo,
};
use pbrcl::engine::Actor;
use pbrcl::render::passes::shadow::settings::DEFAULT_AO_DISTANCE;
use pbrcl::render::passes::shadow::AoMode;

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
    /// How far AO reaches, as a fraction of the bounding-box diagonal: --vertex-ao's rays
    /// (of the mesh's box) and --ao ssao's radius (of the scene's box, in place of its
    /// `[settings] ao_distance`). Default 0.25.
    #[arg(long, value_name = "FRACTION", allow_negative_numbers = true)]
    pub ao_distance: Option<f64>,
    /// Screen-space ambient occlusion (GTAO from a depth/normal prepass, bilateral blur) on the
    /// ambient and image-based light only, in place of the scene's `[settings] ao`: `ssao` or
    /// `none`. Per-vertex AO is --vertex-ao.
    #[arg(long, value_name = "MODE", value_parser = parse_ao_mode)]
    pub ao: Option<AoMode>,
}

/// `--ao`'s value; the error names it, what is allowed and the fix.
fn parse_ao_mode(text: &str) -> Result<AoMode, String> {
    match text {
        "none" => Ok(AoMode::None),
        "ssao" => Ok(AoMode::Ssao),
        "vertex" => Err(
            "per-vertex AO is traced in OpenCL, not an --ao mode\n  fix: use \
                         --vertex-ao 64 (rays a vertex), or --ao ssao"
                .into(),
        ),
        t => Err(format!(
            "--ao {t:?}: allowed `none` or `ssao`\n  fix: use --ao ssao (screen-space AO), or \
             leave it out for the scene's [settings] ao"
        )),
    }
}

impl AoArgs {
    /// --ao-distance, or its default.
    pub fn distance(&self) -> f64 {
        self.ao_distance.unwrap_or(DEFAULT_AO_DISTANCE)
    }

    /// --ao and --ao-distance over the scene's `[settings] ao` and `ao_distance` (checked by
    /// [`AoArgs::rays`] first).
    pub fn apply_ssao(&self, settings: &mut pbrcl::render::passes::pbr::RenderSettings) {
        if let Some(mode) = self.ao {
            settings.shadow.ao.mode = mode;
        }
        if let Some(d) = self.ao_distance {
            settings.shadow.ao.distance = d;
        }
    }

    /// The rays a vertex, checked; `None`: off.
    pub fn rays(&self) -> anyhow::Result<Option<u32>> {
        if self.vertex_ao < 0 || self.vertex_ao > MAX_RAYS as i64 {
            anyhow::bail!(
                "--vertex-ao {}: give 0 (off) to {MAX_RAYS} rays a vertex\n  fix: e.g. --vertex-ao 64",
                self.vertex_ao
            );
        }
        let d = self.distance();
        if !(d.is_finite() && d > 0.0 && d <= 10.0) {
            anyhow::bail!(
                "--ao-distance {d}: give a fraction of the bounding-box diagonal in (0, 10]\n  fix: e.g. --ao-distance 0.25"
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
