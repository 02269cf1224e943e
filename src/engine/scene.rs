//! The scene: the root actor, frame settings, and the per-frame loop (update, then render).

use std::rc::Rc;

use glam::DMat4;

use super::actor::Actor;
use super::component::UpdateContext;
use super::components::{Camera, Light, MeshRenderer};
use crate::render::passes::pbr::{
    DrawItem, FrameOptions, LightData, PbrPass, PointOfView, RenderSettings,
};
use crate::render::{Environment, PostSettings, RenderTarget};

/// A scene: the root actor is the scene itself (§5.1).
pub struct Scene {
    pub root: Actor,
    pub settings: RenderSettings,
    /// Image-based lighting, when the scene file has an `[environment]` table.
    pub environment: Option<Rc<Environment>>,
    /// Bloom / white balance (`[post]`), off by default.
    pub post: PostSettings,
    /// `[settings] ground`, when not "none".
    pub ground: Option<crate::render::passes::shadow::Ground>,
    /// Problems met while loading that did not stop it (a missing texture, …).
    pub warnings: Vec<String>,
    started: bool,
    time: f64,
}

impl Scene {
    pub fn new(root: Actor, settings: RenderSettings) -> Scene {
        Scene {
            root,
            settings,
            environment: None,
            post: PostSettings::default(),
            ground: None,
            warnings: Vec::new(),
            started: false,
            time: 0.0,
        }
    }

    /// Runs `start` (first call only) and then `update` on every component, depth first.
    pub fn update(&mut self, gl: &glow::Context, dt: f64) -> anyhow::Result<()> {
        let first = !self.started;
        self.started = true;
        self.time += dt;
        update_actor(&mut self.root, gl, dt, self.time, first)
    }

    /// The first camera found depth first, with its actor's world transform.
    pub fn camera(&self) -> Option<(&Camera, DMat4)> {
        let mut found = None;
        self.root.visit(DMat4::IDENTITY, &mut |a, world| {
            if found.is_none() {
                if let Some(c) = a.component::<Camera>() {
                    found = Some((c, world));
                }
            }
        });
        found
    }

    /// Renders into `target` through the first camera; an error if the scene has none.
    pub fn render(
        &self,
        gl: &glow::Context,
        pass: &PbrPass,
        target: &RenderTarget,
    ) -> anyhow::Result<()> {
        let (camera, camera_world) = self.camera().ok_or_else(|| {
            anyhow::anyhow!("the scene has no camera: add an actor with a [actor.camera] table")
        })?;
        let pov = PointOfView {
            view: crate::render::camera::view_matrix(camera_world),
            projection: camera.projection,
        };
        let mut settings = self.settings;
        settings.exposure *= camera.exposure;
        let mut lights: Vec<LightData> = Vec::new();
        let mut items: Vec<DrawItem> = Vec::new();
        self.root.visit(DMat4::IDENTITY, &mut |a, world| {
            for c in &a.components {
                if let Some(l) = c.as_any().downcast_ref::<Light>() {
                    lights.push(l.data(world));
                }
                if let Some(m) = c.as_any().downcast_ref::<MeshRenderer>() {
                    items.push(DrawItem {
                        mesh: &m.mesh,
                        material: &m.material,
                        model: world * m.local,
                    });
                }
            }
        });
        let frame = FrameOptions {
            environment: self.environment.as_deref(),
            post: self.post,
            output_linear: false,
            ground: self.ground.as_ref(),
        };
        pass.render_with(gl, target, &pov, &settings, &lights, &items, &frame)?;
        Ok(())
    }

    /// Frees every component's GL objects.
    pub fn destroy(&mut self, gl: &glow::Context) {
        fn walk(a: &mut Actor, gl: &glow::Context) {
            for c in &mut a.components {
                c.destroy(gl);
            }
            for ch in &mut a.children {
                walk(ch, gl);
            }
        }
        walk(&mut self.root, gl);
        if let Some(env) = self.environment.take() {
            env.destroy(gl);
        }
        if let Some(g) = self.ground.take() {
            g.destroy(gl);
        }
    }
}

fn update_actor(
    actor: &mut Actor,
    gl: &glow::Context,
    dt: f64,
    time: f64,
    first: bool,
) -> anyhow::Result<()> {
    let mut ctx = UpdateContext {
        gl,
        transform: &mut actor.transform,
        dt,
        time,
    };
    for c in &mut actor.components {
        if first {
            c.start(&mut ctx)?;
        }
        c.update(&mut ctx)?;
    }
    for child in &mut actor.children {
        update_actor(child, gl, dt, time, first)?;
    }
    Ok(())
}

impl Scene {
    /// Headless convenience: one update at t = 0, then a frame into a new offscreen
    /// framebuffer (`samples`-fold MSAA), read back top row first.
    pub fn render_to_image(
        &mut self,
        gl: &glow::Context,
        pass: &PbrPass,
        width: u32,
        height: u32,
        samples: u32,
    ) -> anyhow::Result<image::RgbaImage> {
        use crate::render::{ColorFormat, Framebuffer};
        self.update(gl, 0.0)?;
        let fb = Framebuffer::new(gl, width, height, samples, ColorFormat::Rgba8, 1)?;
        let result = self
            .render(gl, pass, &RenderTarget::Offscreen(&fb))
            .map(|_| fb.read_rgba8(gl));
        fb.destroy(gl);
        result
    }
}
