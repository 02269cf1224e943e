//! Putting [`UserCompute`]s on a scene's actors (from their [`ComputeRequest`]s and the
//! command line's `--kernel`), and reaching them afterwards (timeouts, field statistics,
//! the legends' field displays).

use std::rc::Rc;

use anyhow::{anyhow, bail, Context as _};

use super::{ComputeRequest, UserCompute};
use crate::compute::user::FieldRange;
use crate::compute::DeviceChoice;
use crate::engine::components::{MeshRenderer, SmoothingSettings};
use crate::engine::Actor;
use crate::interop::InteropChoice;
use crate::platform::GlContext;

/// Replaces every actor's [`ComputeRequest`] (plus `extra`, the --kernel ones, on every
/// mesh actor) by a running [`UserCompute`]. Returns how many were attached.
pub fn attach(
    gl_ctx: &dyn GlContext,
    actor: &mut Actor,
    extra: Option<&ComputeRequest>,
    interop: InteropChoice,
    device: DeviceChoice,
) -> anyhow::Result<usize> {
    attach_with(gl_ctx, actor, extra, None, interop, device)
}

/// Whether [`attach`] would give `actor` kernels: its own [`ComputeRequest`], or `extra`
/// (--kernel) on a mesh actor. For a caller that attaches smoothing elsewhere.
pub fn wants_kernels(actor: &Actor, extra: bool) -> bool {
    actor.component::<ComputeRequest>().is_some()
        || (extra && actor.component::<MeshRenderer>().is_some())
}

/// As [`attach`]; with `smoothing`, each of those meshes is smoothed before its kernels
/// every frame, on one chain ([`UserCompute::with_smoothing`]).
pub fn attach_with(
    gl_ctx: &dyn GlContext,
    actor: &mut Actor,
    extra: Option<&ComputeRequest>,
    smoothing: Option<SmoothingSettings>,
    interop: InteropChoice,
    device: DeviceChoice,
) -> anyhow::Result<usize> {
    let mut n = 0;
    let name = actor.name.clone();
    let scene_request = actor
        .components
        .iter()
        .position(|c| c.as_any().is::<ComputeRequest>())
        .map(|k| actor.components.remove(k))
        .and_then(|c| c.as_any().downcast_ref::<ComputeRequest>().cloned());
    let has_mesh = actor.component::<MeshRenderer>().is_some();
    let request = match (scene_request, extra.filter(|_| has_mesh)) {
        (None, None) => None,
        (Some(r), None) => Some(r),
        (None, Some(e)) => Some(e.clone()),
        (Some(mut r), Some(e)) => {
            r.specs.extend(e.specs.iter().cloned());
            if e.field_range != FieldRange::Auto {
                r.field_range = e.field_range;
            }
            Some(r)
        }
    };
    if let Some(request) = request {
        if actor
            .components
            .iter()
            .any(|c| c.as_any().is::<crate::engine::components::MeshSmoothing>())
        {
            bail!("actor \"{name}\" already has a smoothing component of its own: its kernels would need a second chain on the same buffers\n  fix: give the smoothing with the kernels (`--smooth` with `--kernel`), which runs both on one chain");
        }
        let mr = actor
            .component_mut::<MeshRenderer>()
            .ok_or_else(|| anyhow!("actor \"{name}\": user kernels need a mesh"))?;
        let gpu_mesh = Rc::get_mut(&mut mr.mesh).ok_or_else(|| {
            anyhow!("actor \"{name}\" shares its mesh with other actors: its kernels would run on theirs too\n  fix: give the actor its own mesh file")
        })?;
        let c = match smoothing {
            Some(s) => UserCompute::with_smoothing(gl_ctx, gpu_mesh, &request, s, interop, device),
            None => UserCompute::new(gl_ctx, gpu_mesh, &request, interop, device),
        }
        .with_context(|| format!("user kernels of actor \"{name}\""))?;
        log::info!(
            "actor \"{name}\": kernels {}{} on {} through {}",
            if c.smoothing().is_some() {
                "smoothing → "
            } else {
                ""
            },
            c.stages().entries().join(", "),
            c.device(),
            c.backend()
        );
        actor.components.push(Box::new(c));
        n += 1;
    }
    for child in &mut actor.children {
        n += attach_with(gl_ctx, child, extra, smoothing, interop, device)?;
    }
    Ok(n)
}

/// `--kernel-timeout` on every `[[actor.compute]]` table under `actor` (over its own
/// `timeout_s`): the command line's word is the last. Before [`attach`].
pub fn apply_timeout(actor: &mut Actor, timeout_s: Option<f64>) {
    let Some(t) = timeout_s else {
        return;
    };
    if let Some(r) = actor.component_mut::<ComputeRequest>() {
        for s in &mut r.specs {
            s.timeout_s = Some(t);
        }
    }
    for c in &mut actor.children {
        apply_timeout(c, Some(t));
    }
}

/// Every UserCompute under `actor`, depth first.
pub fn for_each(actor: &mut Actor, f: &mut dyn FnMut(&str, &mut UserCompute)) {
    let name = actor.name.clone();
    if let Some(c) = actor.component_mut::<UserCompute>() {
        f(&name, c);
    }
    for child in &mut actor.children {
        for_each(child, f);
    }
}

/// Statistics of each mesh's field (actor name, min/mean/max/sum), depth first: the numbers
/// the legend maps, for `render`'s and `view`'s summaries. A field that cannot be read is
/// left out (logged).
pub fn field_stats(actor: &mut Actor) -> Vec<(String, crate::compute::user::plain::FieldStats)> {
    let mut out = Vec::new();
    for_each(
        actor,
        &mut |name, c| match c.stages().read_field(c.chain()) {
            Ok(Some(f)) => out.push((
                name.to_string(),
                crate::compute::user::plain::FieldStats::of(&f),
            )),
            Ok(None) => {}
            Err(e) => log::warn!("reading the field of \"{name}\": {e}"),
        },
    );
    out
}

/// The field displays of the meshes that show one, depth first (for the legends).
pub fn fields(actor: &Actor) -> Vec<crate::render::legend::FieldDisplay> {
    let mut out = Vec::new();
    if let Some(mr) = actor.component::<MeshRenderer>() {
        out.extend(crate::render::legend::peek(&mr.mesh.field));
    }
    for c in &actor.children {
        out.extend(fields(c));
    }
    out
}

/// After a frame was given up on, points every mesh whose [`UserCompute`] kept its last good
/// buffers ([`UserCompute::keep_last_good`]) at them, so the next draw shows that state:
/// what `render` writes, and the viewer's due screenshot.
pub fn show_last_good(gl: &glow::Context, actor: &mut Actor) -> anyhow::Result<()> {
    let good = actor.component::<UserCompute>().and_then(|c| c.last_good());
    let name = actor.name.clone();
    if let (Some([p, n]), Some(mr)) = (good, actor.component_mut::<MeshRenderer>()) {
        Rc::get_mut(&mut mr.mesh)
            .ok_or_else(|| anyhow!("actor \"{name}\" shares its mesh"))?
            .set_vertex_buffers(gl, p, n);
    }
    actor
        .children
        .iter_mut()
        .try_for_each(|c| show_last_good(gl, c))
}
