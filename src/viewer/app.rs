//! The winit 0.30 application: creates the window on `resumed`, runs a frame of the engine's
//! loop on every `RedrawRequested` (update → compute → render into the default framebuffer →
//! present: screenshot, swap), turns input
//! into orbit gestures and smoothing parameters, and stops on a key, `--frames` or an error.

use std::path::PathBuf;
use std::time::Instant;

use winit::application::ApplicationHandler;
use winit::dpi::LogicalSize;
use winit::event::{ElementState, KeyEvent, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow};
use winit::window::{Window, WindowId};

use super::controls::{MethodKind, SmoothingControls};
use super::input::{self, Action, MouseState};
use super::smoothing::SmoothingHook;
use super::title::{self, FrameStats};
use super::{rig, screenshot, ViewerOptions};
use crate::engine::{input_scene, FrameInfo, FrameLoop, FrameStages, Scene};
use crate::platform::window::{WindowContext, WindowOptions};
use crate::platform::GlContext;
use crate::render::{PbrPass, RenderTarget};

/// The event-loop handler; `error` carries a failure out of `run_app`.
pub struct App {
    options: ViewerOptions,
    state: Option<Running>,
    pub error: Option<anyhow::Error>,
    /// Set once the window existed and was closed, so a second `resumed` doesn't reopen it.
    done: bool,
}

/// Everything that lives as long as the window.
struct Running {
    ctx: WindowContext,
    pass: PbrPass,
    scene: Scene,
    scene_name: String,
    smoothing: SmoothingHook,
    controls: SmoothingControls,
    mouse: MouseState,
    scale_factor: f64,
    stats: FrameStats,
    /// The engine's loop: its wall clock gives each frame's `dt`.
    frame_loop: FrameLoop,
    frames: u64,
    screenshot_request: Option<PathBuf>,
    /// The M key's mesh file, written after the next frame.
    mesh_request: Option<PathBuf>,
    /// Whether `--save-mesh` has been written (by the last of `--frames`).
    mesh_saved_final: bool,
    /// Where the M key writes: `--save-mesh`, else a fresh name.
    save_mesh_path: Option<PathBuf>,
    /// Whether `--screenshot` has been written (by the last of `--frames`).
    saved_final: bool,
    /// A message for the title (a refused key, a saved screenshot) and when it was shown.
    note: Option<(String, Instant)>,
    /// Every frame's wall time and every smoothing frame's kernel time (ms), for the summary.
    frame_samples: Vec<f64>,
    kernel_samples: Vec<f64>,
}

impl App {
    pub fn new(options: ViewerOptions) -> App {
        App {
            options,
            state: None,
            error: None,
            done: false,
        }
    }

    fn fail(&mut self, event_loop: &ActiveEventLoop, e: anyhow::Error) {
        if crate::compute::user::is_hung(&e) {
            // A kernel that never ends: the due screenshot of the last good state (as
            // `render` writes its image), then no shutdown (it would wait on its queue).
            let due = self.options.screenshot.clone();
            let note = self
                .state
                .as_mut()
                .zip(due)
                .map(|(s, p)| match s.last_good_to_png(&p) {
                    Ok(()) => format!("{} shows the last good state", p.display()),
                    Err(w) => format!("no screenshot written: {w:#}"),
                });
            match note {
                Some(n) => crate::exit::abandon(&anyhow::anyhow!("{e:#}\n({n})")),
                None => crate::exit::abandon(&e),
            }
        }
        self.error.get_or_insert(e);
        self.shutdown(event_loop);
    }

    /// Frees GL objects while the context is still current, then leaves the loop.
    fn shutdown(&mut self, event_loop: &ActiveEventLoop) {
        if let Some(mut s) = self.state.take() {
            // The main job says what it did, without RUST_LOG.
            println!("{}", s.summary());
            for (name, f) in crate::engine::components::user_compute::field_stats(&mut s.scene.root)
            {
                println!("pbrcl view: field of \"{name}\": {f}");
            }
            let gl = s.ctx.gl();
            s.scene.destroy(gl);
            s.pass.destroy(gl);
        }
        self.done = true;
        event_loop.exit();
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.state.is_some() || self.done {
            return;
        }
        match Running::new(event_loop, &self.options) {
            Ok(s) => {
                s.ctx.window().request_redraw();
                self.state = Some(s);
                event_loop.set_control_flow(ControlFlow::Poll);
            }
            Err(e) => self.fail(event_loop, e),
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(s) = self.state.as_mut() else {
            return;
        };
        let outcome = match event {
            WindowEvent::CloseRequested => Ok(Flow::Quit),
            WindowEvent::Resized(size) => {
                s.ctx.resize(size.width, size.height);
                s.ctx.window().request_redraw();
                Ok(Flow::Continue)
            }
            WindowEvent::ScaleFactorChanged { scale_factor, .. } => {
                // The physical size changes with the factor; winit sends `Resized` too, but the
                // surface must not lag a frame behind if it comes late.
                s.scale_factor = scale_factor;
                let size = s.ctx.window().inner_size();
                s.ctx.resize(size.width, size.height);
                Ok(Flow::Continue)
            }
            WindowEvent::KeyboardInput { event, .. } => Ok(s.key(&event)),
            WindowEvent::MouseInput { state, button, .. } => {
                match state {
                    ElementState::Pressed => s.mouse.pressed(button),
                    ElementState::Released => s.mouse.released(button),
                }
                Ok(Flow::Continue)
            }
            WindowEvent::CursorMoved { position, .. } => {
                if let Some((drag, dx, dy)) = s.mouse.moved(position.x, position.y) {
                    let (_, h) = s.ctx.size();
                    rig::drag(&mut s.scene, drag, dx, dy, h, s.scale_factor);
                }
                Ok(Flow::Continue)
            }
            WindowEvent::CursorLeft { .. } | WindowEvent::Focused(false) => {
                // A release outside the window never arrives: end any drag.
                s.mouse = MouseState::default();
                Ok(Flow::Continue)
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let notches = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y as f64,
                    MouseScrollDelta::PixelDelta(p) => p.y / 40.0,
                };
                rig::zoom(&mut s.scene, notches);
                Ok(Flow::Continue)
            }
            WindowEvent::RedrawRequested => s.frame(&self.options),
            _ => Ok(Flow::Continue),
        };
        match outcome {
            Ok(Flow::Continue) => {}
            Ok(Flow::Quit) => {
                // `--screenshot` without `--frames`: the frame on screen when the user quit.
                let pending = self.options.screenshot.clone().filter(|_| !s.saved_final);
                let mesh = self
                    .options
                    .save_mesh
                    .clone()
                    .filter(|_| !s.mesh_saved_final);
                let saved = mesh.map(|p| s.save_mesh(&p)).transpose();
                match saved.and_then(|_| pending.map(|p| s.redraw_to_png(&p)).transpose()) {
                    Ok(_) => self.shutdown(event_loop),
                    Err(e) => self.fail(event_loop, e),
                }
            }
            Err(e) => self.fail(event_loop, e),
        }
    }

    fn about_to_wait(&mut self, _event_loop: &ActiveEventLoop) {
        // Continuous rendering: smoothing changes the mesh every frame, and the title's frame
        // time should mean something.
        if let Some(s) = &self.state {
            s.ctx.window().request_redraw();
        }
    }
}

/// Whether the loop goes on after an event.
enum Flow {
    Continue,
    Quit,
}

impl Running {
    fn new(event_loop: &ActiveEventLoop, o: &ViewerOptions) -> anyhow::Result<Running> {
        let attributes = Window::default_attributes()
            .with_title("pbrcl")
            .with_inner_size(LogicalSize::new(o.width, o.height));
        let ctx = WindowContext::new(
            event_loop,
            attributes,
            WindowOptions {
                samples: o.samples,
                vsync: o.vsync,
            },
        )?;
        let gl = ctx.gl();
        let pass = PbrPass::new(gl)?;
        // The same scene as `pbrcl render` of this input: a glTF file is drawn as its own
        // scene unless it starts smoothed (--smooth) or runs kernels (the welded mesh).
        let welded = o.controls.running || o.kernels.is_some();
        let drawn = input_scene::drawn(o.input.as_deref(), welded);
        let mut scene = input_scene::scene_for_input(gl, o.input.as_deref(), welded)?;
        let scene_name = match &o.input {
            None => "default scene".to_string(),
            Some(p) => p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| p.display().to_string()),
        };
        for w in &scene.warnings {
            eprintln!("warning: {w}");
        }
        rig::ensure_orbit(&mut scene)?;
        let mut controls = o.controls;
        // User kernels (hot-reloaded) take the mesh's buffers; with --smooth their meshes are
        // smoothed before them on the same chain (Space pauses it), else not at all.
        let smoothing_for_kernels = super::smoothing::settings_for_kernels(&o.setup, &controls);
        crate::engine::components::user_compute::apply_timeout(&mut scene.root, o.kernel_timeout);
        let kernels = crate::engine::components::user_compute::attach_with(
            &ctx,
            &mut scene.root,
            o.kernels.as_ref(),
            smoothing_for_kernels,
            o.setup.interop,
            o.setup.device,
        )?;
        if o.kernels.is_some() && kernels == 0 {
            anyhow::bail!("--kernel: the scene has no mesh to run it on");
        }
        let mut watch_result = Ok(());
        if o.screenshot.is_some() {
            // What a due screenshot shows if a frame never ends.
            crate::engine::components::user_compute::for_each(&mut scene.root, &mut |_, c| {
                if watch_result.is_ok() {
                    watch_result = c.keep_last_good(ctx.gl(), true);
                }
            });
        }
        crate::engine::components::user_compute::for_each(&mut scene.root, &mut |name, c| {
            if watch_result.is_ok() {
                watch_result = c.watch().map(|()| {
                    println!(
                        "kernels {} on \"{name}\" ({}, interop {}): watching for saves",
                        c.stages().entries().join(" → "),
                        c.device(),
                        c.backend()
                    )
                });
            }
        });
        watch_result?;
        let attached = if kernels > 0 {
            SmoothingHook::adopt(&mut scene).ok_or_else(|| {
                anyhow::anyhow!(
                    "the mesh runs user kernels (--kernel or [[actor.compute]]); --smooth smooths it before them"
                )
            })
        } else if drawn == input_scene::Drawn::GltfScene {
            // Its primitives are split at seams: smoothing one would tear it.
            Err(anyhow::anyhow!(
                "the glTF file is drawn as its own scene; start with --smooth to smooth its \
                 welded mesh"
            ))
        } else {
            SmoothingHook::attach(&mut scene, &ctx, &o.setup, &controls)
        };
        let smoothing = match attached {
            Ok(h) => h,
            Err(e) if controls.running => return Err(e.context("starting the smoothing")),
            Err(e) => {
                eprintln!("warning: smoothing unavailable: {e:#}");
                SmoothingHook::unavailable_because(format!("{e:#}"))
            }
        };
        if controls.running {
            if let Some(why) = smoothing.unavailable() {
                anyhow::bail!("--smooth: smoothing is unavailable: {why}");
            }
        }
        // The transfer function on this mesh: λ/μ that diverge are refused before the first
        // frame (with --force, a warning), and every later key step is checked the same way.
        controls.k_max = smoothing.k_max();
        match controls.stability() {
            Ok(Some(p)) => println!(
                "stability: k_max = {:.4}, f(k_max) = {:.4}, pass band k_PB = {}",
                p.k_max,
                p.f_at_k_max,
                p.k_pass_band
                    .map(|k| crate::params::fixed(k, 4))
                    .unwrap_or_else(|| "none".into())
            ),
            Ok(None) => {}
            Err(e) if controls.force => {
                eprintln!("{}: {}", controls.knobs.forced, e.explain(&controls.knobs))
            }
            Err(e) => anyhow::bail!("{}", e.explain(&controls.knobs)),
        }
        let info = ctx.info();
        let (w, h) = ctx.size();
        println!(
            "pbrcl view: {scene_name}, {w}×{h} px, {} ({}, {}, {} samples), {}",
            info.renderer,
            info.version_string,
            ctx.backend(),
            ctx.samples(),
            match smoothing.unavailable() {
                Some(why) => format!("no smoothing ({why})"),
                None => format!("smoothing via {}", smoothing.backend()),
            }
        );
        println!("keys: {}", input::HELP);
        let scale_factor = ctx.window().scale_factor();
        Ok(Running {
            ctx,
            pass,
            scene,
            scene_name,
            smoothing,
            controls,
            mouse: MouseState::default(),
            scale_factor,
            stats: FrameStats::new(Instant::now()),
            frame_loop: FrameLoop::windowed(),
            frames: 0,
            screenshot_request: None,
            mesh_request: None,
            mesh_saved_final: false,
            save_mesh_path: o.save_mesh.clone(),
            saved_final: false,
            note: None,
            frame_samples: Vec::new(),
            kernel_samples: Vec::new(),
        })
    }

    /// One line: scene, smoothing set-up, frames, median frame and kernel time.
    fn summary(&self) -> String {
        let med = |v: &[f64]| {
            if v.is_empty() {
                "n/a".to_string()
            } else {
                format!("{:.3} ms", crate::compute::median(v))
            }
        };
        format!(
            "pbrcl view: {}: {}; {} frames, median frame {}, median kernels {}",
            self.scene_name,
            self.smoothing.description(),
            self.frames,
            med(&self.frame_samples),
            med(&self.kernel_samples)
        )
    }

    /// Shows `msg` in the title for a few seconds and on the terminal.
    fn note(&mut self, msg: String) {
        eprintln!("{msg}");
        self.note = Some((msg, Instant::now()));
    }

    fn key(&mut self, event: &KeyEvent) -> Flow {
        if event.state != ElementState::Pressed {
            return Flow::Continue;
        }
        let Some(action) = input::action_for_key(&event.logical_key, event.physical_key) else {
            return Flow::Continue;
        };
        if event.repeat && !action.repeats() {
            return Flow::Continue;
        }
        let smoothing_action =
            !matches!(action, Action::Screenshot | Action::SaveMesh | Action::Quit);
        if smoothing_action {
            if let Some(why) = self.smoothing.unavailable() {
                let msg = format!("smoothing unavailable: {why}");
                self.note(msg);
                return Flow::Continue;
            }
        }
        let c = &mut self.controls;
        let knobs = c.knobs;
        // A refused step says its fix in the command line's words (`SmoothingControls::knobs`).
        let words = move |e: super::controls::ControlError| match e {
            super::controls::ControlError::Unstable(s) => s.explain(&knobs),
            e => e.to_string(),
        };
        let result = match action {
            Action::Quit => return Flow::Quit,
            Action::Screenshot => {
                self.screenshot_request = Some(screenshot::default_path());
                Ok(())
            }
            Action::SaveMesh => {
                self.mesh_request = Some(
                    self.save_mesh_path
                        .clone()
                        .unwrap_or_else(|| screenshot::default_path().with_extension("ply")),
                );
                Ok(())
            }
            Action::ToggleSmoothing => {
                c.running = !c.running;
                Ok(())
            }
            Action::Taubin => c.set_kind(MethodKind::Taubin).map_err(words),
            Action::Gaussian => c.set_kind(MethodKind::Gaussian).map_err(words),
            Action::MoreIterations => {
                c.step_iterations(true);
                Ok(())
            }
            Action::FewerIterations => {
                c.step_iterations(false);
                Ok(())
            }
            Action::LambdaDown => c.step_lambda(-1).map_err(words),
            Action::LambdaUp => c.step_lambda(1).map_err(words),
            Action::MuDown => c.step_mu(-1).map_err(words),
            Action::MuUp => c.step_mu(1).map_err(words),
            Action::ResetMesh => self
                .smoothing
                .reset(&mut self.scene)
                .map_err(|e| format!("{e:#}")),
        };
        match result {
            Ok(()) if smoothing_action => {
                let msg = self.controls.describe();
                self.note(msg);
            }
            Ok(()) => {}
            Err(e) => self.note(format!("refused: {e}")),
        }
        Flow::Continue
    }

    /// One frame through the engine's loop ([`WindowFrame`]), then the title's statistics.
    fn frame(&mut self, o: &ViewerOptions) -> anyhow::Result<Flow> {
        let now = Instant::now();
        let (width, height) = self.ctx.size();
        if width == 0 || height == 0 {
            self.frame_loop.skip();
            return Ok(Flow::Continue); // minimised
        }
        let mut frame_loop = self.frame_loop;
        let mut stages = WindowFrame {
            s: self,
            o,
            size: (width, height),
            dt: 0.0,
            last: false,
        };
        let ran = frame_loop.frame(&mut stages);
        let (dt, last) = (stages.dt, stages.last);
        self.frame_loop = frame_loop;
        ran?;
        let kernels = if self.controls.running {
            self.smoothing.last_kernel_ms(&mut self.scene)
        } else {
            None
        }
        .or_else(|| {
            // User kernels: their CL-event time, all meshes together.
            let mut total = None;
            crate::engine::components::user_compute::for_each(&mut self.scene.root, &mut |_, c| {
                *total.get_or_insert(0.0) += c.last_report().kernels_total_ms();
            });
            total
        });
        if self.frames > 1 {
            self.stats.add(dt * 1e3, kernels);
            self.frame_samples.push(dt * 1e3);
            self.kernel_samples.extend(kernels);
        }
        self.refresh_title(now);
        Ok(if last { Flow::Quit } else { Flow::Continue })
    }

    /// Writes the shown mesh (the GL buffers after this frame's kernels) to `path`.
    fn save_mesh(&mut self, path: &std::path::Path) -> anyhow::Result<()> {
        use crate::engine::mesh_export;
        use anyhow::Context;
        let out = mesh_export::claim(path)?;
        let header = format!(
            "saved by pbrcl {} view after {} frames",
            env!("CARGO_PKG_VERSION"),
            self.frames
        );
        let shown = mesh_export::save(self.ctx.gl(), &self.scene.root, out, &header)
            .with_context(|| format!("saving the mesh to {}", path.display()))?;
        let line = mesh_export::describe(&shown, &path.display().to_string());
        self.note(line);
        Ok(())
    }

    /// Writes the back buffer (the frame just rendered, not yet swapped) to `path`.
    fn save_back_buffer(&mut self, path: &std::path::Path) -> anyhow::Result<()> {
        let (w, h) = self.ctx.size();
        let mut img = screenshot::read_back_buffer(self.ctx.gl(), w, h);
        let fields = crate::engine::components::user_compute::fields(&self.scene.root);
        crate::render::legend::draw_all(&mut img, &fields);
        screenshot::save(&img, path)?;
        self.note(format!("screenshot: {} ({w}×{h})", path.display()));
        Ok(())
    }

    /// After a frame was given up on: the meshes' last good buffers drawn and saved.
    fn last_good_to_png(&mut self, path: &std::path::Path) -> anyhow::Result<()> {
        crate::engine::components::user_compute::show_last_good(
            self.ctx.gl(),
            &mut self.scene.root,
        )?;
        self.redraw_to_png(path)
    }

    /// Renders the current state once more (no update) and saves it: the back buffer is
    /// undefined after a swap, so the last shown frame can't be read back.
    fn redraw_to_png(&mut self, path: &std::path::Path) -> anyhow::Result<()> {
        let (w, h) = self.ctx.size();
        if w == 0 || h == 0 {
            anyhow::bail!(
                "{}: the window is minimised, no frame to save",
                path.display()
            );
        }
        self.scene.render(
            self.ctx.gl(),
            &self.pass,
            &RenderTarget::Default {
                width: w,
                height: h,
            },
        )?;
        self.save_back_buffer(path)
    }

    fn refresh_title(&mut self, now: Instant) {
        let Some(avg) = self.stats.take_if_due(now) else {
            return;
        };
        let smoothing = match self.smoothing.unavailable() {
            Some(_) => "smoothing unavailable".to_string(),
            None => self.controls.describe(),
        };
        let mut t =
            title::format_title(&self.scene_name, &avg, self.smoothing.backend(), &smoothing);
        if let Some((msg, at)) = &self.note {
            if now.duration_since(*at) < title::NOTE_DURATION {
                t = format!("{t} | {msg}");
            }
        }
        log::debug!("title: {t}");
        self.ctx.window().set_title(&t);
    }
}

/// The viewer's frame, the phases of the engine's [`FrameLoop`]: update applies the controls,
/// compute is the scene's update (its MeshSmoothing and UserCompute components run their
/// chains there, the orbit moves with them), render draws into the window's default
/// framebuffer, present writes any due screenshot or mesh and swaps.
struct WindowFrame<'a> {
    s: &'a mut Running,
    o: &'a ViewerOptions,
    size: (u32, u32),
    /// The frame's `dt` (s), for the title.
    dt: f64,
    /// Whether this was the last of `--frames`.
    last: bool,
}

impl FrameStages for WindowFrame<'_> {
    fn update(&mut self, frame: &FrameInfo) -> anyhow::Result<()> {
        self.dt = frame.dt;
        self.s.smoothing.apply(&mut self.s.scene, &self.s.controls);
        Ok(())
    }

    fn compute(&mut self, frame: &FrameInfo) -> anyhow::Result<()> {
        self.s.scene.update(self.s.ctx.gl(), frame.dt)
    }

    fn render(&mut self, _frame: &FrameInfo) -> anyhow::Result<()> {
        let (width, height) = self.size;
        let s = &mut *self.s;
        s.scene.render(
            s.ctx.gl(),
            &s.pass,
            &RenderTarget::Default { width, height },
        )?;
        s.frames += 1;
        self.last = self.o.frames.is_some_and(|n| s.frames >= n);
        Ok(())
    }

    fn present(&mut self, _frame: &FrameInfo) -> anyhow::Result<()> {
        let (s, o, last) = (&mut *self.s, self.o, self.last);
        let path = if last {
            o.screenshot.clone().or(s.screenshot_request.take())
        } else {
            s.screenshot_request.take()
        };
        if let Some(path) = path {
            s.save_back_buffer(&path)?;
            s.saved_final |= last;
        }
        match (last, o.save_mesh.clone(), s.mesh_request.take()) {
            // The last of `--frames`: a failure is the run's.
            (true, Some(p), _) => {
                s.save_mesh(&p)?;
                s.mesh_saved_final = true;
            }
            // The M key: a refusal goes to the title, the window stays.
            (_, _, Some(p)) => {
                if let Err(e) = s.save_mesh(&p) {
                    s.note(format!("refused: {e:#}"));
                }
            }
            _ => {}
        }
        Ok(s.ctx.swap_buffers()?)
    }
}
