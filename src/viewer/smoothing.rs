//! The viewer's hook into live smoothing: attaches the engine's
//! [`MeshSmoothing`] component to the scene's first mesh actor and forwards the keys'
//! parameters to it. The only viewer file that knows that component's API.

use std::rc::Rc;

use anyhow::anyhow;

use super::controls::SmoothingControls;
use crate::compute::{DeviceChoice, Precision};
use crate::engine::components::{MeshSmoothing, SmoothingSettings, UserCompute};
use crate::engine::{Actor, MeshRenderer, Scene};
use crate::interop::InteropChoice;
use crate::params::SmoothingParams;
use crate::platform::window::WindowContext;

/// What the command line asked of the smoothing (besides the keys' parameters).
#[derive(Clone, Copy, Debug)]
pub struct SmoothingSetup {
    pub interop: InteropChoice,
    pub device: DeviceChoice,
    /// Weights, normals, precision, layout and pinning (the method comes from the keys'
    /// [`SmoothingControls`]).
    pub params: SmoothingParams,
}

/// Live smoothing on the scene's mesh, or the reason there is none.
pub struct SmoothingHook {
    /// Child indices from the root to the actor carrying the component.
    path: Vec<usize>,
    unavailable: Option<String>,
    backend: String,
    /// The parameters last handed over, so the component is only told about changes.
    applied: Option<SmoothingControls>,
    /// A safe upper end of k_max the component measured by Lanczos (uniform weights).
    k_max: Option<f64>,
    /// Mesh, device, interop backend and layout, for the summary at exit.
    description: String,
}

impl SmoothingHook {
    /// Creates the interop backend and the CL chain on the first mesh actor of `scene`
    /// (depth first) and puts the component on that actor.
    pub fn attach(
        scene: &mut Scene,
        ctx: &WindowContext,
        setup: &SmoothingSetup,
        controls: &SmoothingControls,
    ) -> anyhow::Result<SmoothingHook> {
        if setup.params.precision != Precision::F32 {
            return Err(crate::compute::ComputeError::SharedNeedsF32.into());
        }
        let path = mesh_actor_path(&scene.root)
            .ok_or_else(|| anyhow!("the scene has no mesh to smooth"))?;
        let actor = actor_at(&mut scene.root, &path).ok_or_else(|| anyhow!("mesh actor moved"))?;
        let renderer = actor
            .component_mut::<MeshRenderer>()
            .ok_or_else(|| anyhow!("mesh actor without a MeshRenderer"))?;
        let gpu_mesh = Rc::get_mut(&mut renderer.mesh).ok_or_else(|| {
            anyhow!(
                "the mesh is drawn by several actors; smoothing needs one that only this actor uses"
            )
        })?;
        let settings = SmoothingSettings {
            params: SmoothingParams {
                method: controls.method(),
                ..setup.params
            },
            iterations_per_frame: controls.iterations_per_frame,
            enabled: controls.running,
        };
        let mut smoothing =
            MeshSmoothing::from_gpu_mesh(ctx, gpu_mesh, settings, setup.interop, setup.device)?;
        // The device's name without its driver details: the title has little room.
        let device = smoothing.device();
        let short = device.split(" (").next().unwrap_or(&device);
        let backend = format!("{} on {short}", smoothing.backend());
        let k_max = smoothing.k_max();
        let description = format!(
            "{} vertices, {} triangles on {device}, interop {}, {} layout",
            gpu_mesh.welded_count,
            gpu_mesh.index_count / 3,
            smoothing.backend(),
            format!("{:?}", smoothing.layout()).to_lowercase()
        );
        log::info!("smoothing set-up stages: {}", smoothing.stages().line());
        actor.components.push(Box::new(smoothing));
        Ok(SmoothingHook {
            path,
            unavailable: None,
            backend,
            applied: Some(*controls),
            k_max,
            description,
        })
    }

    /// The smoothing that runs under user kernels on one chain (made with them by
    /// [`settings_for_kernels`] and `user_compute::attach_with`), on the first actor that has
    /// it; `None` when no kernels were given smoothing.
    pub fn adopt(scene: &mut Scene) -> Option<SmoothingHook> {
        let path = actor_path(&scene.root, &|a| {
            a.component::<UserCompute>()
                .is_some_and(|u| u.smoothing().is_some())
        })?;
        let actor = actor_at(&mut scene.root, &path)?;
        let (welded, triangles) = actor
            .component::<MeshRenderer>()
            .map(|m| (m.mesh.welded_count, m.mesh.index_count / 3))?;
        let smoothing = actor.component_mut::<UserCompute>()?.smoothing_mut()?;
        let device = smoothing.device();
        let short = device.split(" (").next().unwrap_or(&device);
        let backend = format!("{} on {short}, then the user kernels", smoothing.backend());
        let description = format!(
            "{welded} vertices, {triangles} triangles on {device}, interop {}, {} layout, user kernels after it",
            smoothing.backend(),
            format!("{:?}", smoothing.layout()).to_lowercase()
        );
        let k_max = smoothing.k_max();
        Some(SmoothingHook {
            path,
            unavailable: None,
            backend,
            // The component was made with the controls' settings; `apply` sends changes.
            applied: None,
            k_max,
            description,
        })
    }

    /// A hook that only says why there is no smoothing.
    pub fn unavailable_because(reason: String) -> SmoothingHook {
        SmoothingHook {
            path: Vec::new(),
            unavailable: Some(reason),
            backend: "no smoothing".into(),
            applied: None,
            k_max: None,
            description: "no smoothing".into(),
        }
    }

    /// The mesh's top Laplacian frequency, when the component could measure it.
    pub fn k_max(&self) -> Option<f64> {
        self.k_max
    }

    /// Why smoothing can't run, if it can't.
    pub fn unavailable(&self) -> Option<&str> {
        self.unavailable.as_deref()
    }

    fn component<'a>(&self, scene: &'a mut Scene) -> Option<&'a mut MeshSmoothing> {
        let actor = actor_at(&mut scene.root, &self.path)?;
        if actor.component::<MeshSmoothing>().is_some() {
            return actor.component_mut::<MeshSmoothing>();
        }
        actor.component_mut::<UserCompute>()?.smoothing_mut()
    }

    /// Hands the current parameters to the component (before `Scene::update`). The controls
    /// only hold valid methods, so `set_method` refusing would be a bug: it is logged.
    pub fn apply(&mut self, scene: &mut Scene, controls: &SmoothingControls) {
        if self.unavailable.is_some() || self.applied == Some(*controls) {
            return;
        }
        let Some(s) = self.component(scene) else {
            return;
        };
        s.set_enabled(controls.running);
        s.set_iterations_per_frame(controls.iterations_per_frame);
        if let Err(e) = s.set_method(controls.method()) {
            log::warn!("smoothing refused {}: {e}", controls.method());
        }
        self.applied = Some(*controls);
    }

    /// Puts the mesh back as loaded (at the next update).
    pub fn reset(&mut self, scene: &mut Scene) -> anyhow::Result<()> {
        self.component(scene)
            .ok_or_else(|| anyhow!("no smoothing on this scene"))?
            .reset();
        Ok(())
    }

    /// The kernels' time (CL events: Laplacian steps, normals, publish) of the last frame
    /// that ran them, in ms.
    pub fn last_kernel_ms(&self, scene: &mut Scene) -> Option<f64> {
        let s = self.component(scene)?;
        (s.last_timings().sub_steps > 0).then(|| s.last_timings().kernels_ms())
    }

    /// Mesh, device, interop backend and layout (or "no smoothing"), for the exit summary.
    pub fn description(&self) -> &str {
        &self.description
    }

    /// The interop backend and CL device, for the title.
    pub fn backend(&self) -> &str {
        &self.backend
    }
}

/// The smoothing the user kernels' meshes get with `--smooth` (the keys' method and pace,
/// running), or `None` without it: their kernels then run alone.
pub fn settings_for_kernels(
    setup: &SmoothingSetup,
    controls: &SmoothingControls,
) -> Option<SmoothingSettings> {
    controls.running.then(|| SmoothingSettings {
        params: SmoothingParams {
            method: controls.method(),
            ..setup.params
        },
        iterations_per_frame: controls.iterations_per_frame,
        enabled: true,
    })
}

/// Child indices to the first actor (depth first) with a MeshRenderer.
fn mesh_actor_path(actor: &Actor) -> Option<Vec<usize>> {
    actor_path(actor, &|a| a.component::<MeshRenderer>().is_some())
}

/// Child indices to the first actor (depth first) that `pred` accepts.
fn actor_path(actor: &Actor, pred: &dyn Fn(&Actor) -> bool) -> Option<Vec<usize>> {
    if pred(actor) {
        return Some(Vec::new());
    }
    actor.children.iter().enumerate().find_map(|(i, c)| {
        actor_path(c, pred).map(|mut p| {
            p.insert(0, i);
            p
        })
    })
}

fn actor_at<'a>(root: &'a mut Actor, path: &[usize]) -> Option<&'a mut Actor> {
    path.iter().try_fold(root, |a, &i| a.children.get_mut(i))
}
