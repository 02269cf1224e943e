//! What `bench frame` and its user-kernel phase (`bench::user_frame`) share: the options, the
//! GL_TIME_ELAPSED timer and the default scene with the timed mesh in it. A module of its own so
//! that frame.rs (which embeds the user-kernel record) and user_frame.rs don't import each other.

use std::path::PathBuf;
use std::rc::Rc;

use glow::HasContext;
use serde::Serialize;

use crate::compute::DeviceChoice;
use crate::engine::{scene_file, FrameInfo, FrameStages, MeshRenderer, Scene};
use crate::interop::InteropChoice;
use crate::params::{Layout, Weights};
use crate::platform::GlBackend;
use crate::render::{ColorFormat, Framebuffer, GpuMesh, PbrPass, RenderTarget};

#[derive(Clone, Debug)]
pub struct FrameOptions {
    /// Mesh to time (.obj, .ply, .ply.gz); `sphere:L` is a noisy sphere of icosphere level L
    /// (10·4^L + 2 vertices), `torus:RxS` a noisy torus of R×S vertices (`torus:2400x1500`:
    /// 3.6M, the thesis' size). Default: the 437k dragon if fetched, else `sphere:7` (164k).
    pub mesh: Option<String>,
    /// Midpoint-subdivide the mesh this many times in memory first (437k → 1.75M → 7M).
    pub subdivide: u32,
    /// Timed frames per phase.
    pub frames: usize,
    /// Untimed frames before each phase.
    pub warmup: usize,
    pub width: u32,
    pub height: u32,
    /// MSAA samples of the framebuffer (1 = off, as a plain window).
    pub samples: u32,
    /// Taubin iterations (λ + μ) per frame.
    pub iterations_per_frame: usize,
    pub weights: Weights,
    /// Device layout of both phases: ring (fan-ordered 1-ring, fused normals, the GL buffers
    /// renumbered in RCM order) or csr (the thesis' layout, file order, two-pass normals).
    pub layout: Layout,
    pub device: DeviceChoice,
    /// Interop backend for the with-rendering phase.
    pub interop: InteropChoice,
    pub gl: GlBackend,
    /// Kernels alone only (no GL).
    pub no_render: bool,
    /// Shuffle the mesh's vertices and faces first (a file nobody sorted).
    pub shuffle: bool,
    /// Triangle order of the draw: `cache` (meshoptimizer's vertex-cache order, the default
    /// everywhere) or `file` (the file's face order), to measure the difference.
    pub index_order: IndexOrder,
    /// Screen-space AO in the rendered frames (`--ao ssao`): the default scene's `[settings] ao`.
    pub ao: crate::render::passes::shadow::AoMode,
    /// Results folder: frame.json and frame.csv go there.
    pub out: Option<PathBuf>,
    /// Print the JSON record instead of the table.
    pub json: bool,
    /// User kernels (OpenCL C, docs/USER_KERNELS.md) timed in a fourth phase, on the mesh's
    /// GL buffers while rendering, without smoothing (`bench::user_frame`).
    pub kernel: Vec<PathBuf>,
    /// A parameter of the --kernel kernels, NAME=VALUE.
    pub kernel_params: Vec<String>,
    /// `--kernel-timeout`: seconds a frame of the kernels may run before the run is given up.
    pub kernel_timeout: Option<f64>,
}

/// The triangle order `bench frame` draws in.
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum IndexOrder {
    /// `gpu_mesh::cache_order` (what every command draws).
    #[default]
    Cache,
    /// The file's face order.
    File,
}

impl std::fmt::Display for IndexOrder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            IndexOrder::Cache => "cache",
            IndexOrder::File => "file",
        })
    }
}

/// A GL_TIME_ELAPSED query.
pub(crate) struct Timer(glow::Query);

impl Timer {
    pub(crate) fn new(gl: &glow::Context) -> anyhow::Result<Timer> {
        // SAFETY: a query object of the current context.
        unsafe { Ok(Timer(gl.create_query().map_err(anyhow::Error::msg)?)) }
    }
    pub(crate) fn begin(&self, gl: &glow::Context) {
        // SAFETY: `self.0` is a live query of `gl` (made by `new`, deleted only by
        // `destroy`), and this pass opens no other TIME_ELAPSED query.
        unsafe { gl.begin_query(glow::TIME_ELAPSED, self.0) }
    }
    pub(crate) fn end(&self, gl: &glow::Context) {
        // SAFETY: closes the TIME_ELAPSED query `begin` opened on the same context.
        unsafe { gl.end_query(glow::TIME_ELAPSED) }
    }
    /// The elapsed time in ms (waits for the result).
    pub(crate) fn ms(&self, gl: &glow::Context) -> f64 {
        // 64 bits: a u32 of nanoseconds caps at 4.29 s, which llvmpipe frames reach.
        let mut ns: u64 = 0;
        // SAFETY: with no query buffer bound, the "offset" is the address the result is
        // written to: a live u64.
        unsafe {
            gl.get_query_parameter_u64_with_offset(
                self.0,
                glow::QUERY_RESULT,
                &mut ns as *mut u64 as usize,
            )
        };
        ns as f64 * 1e-6
    }
    pub(crate) fn destroy(&self, gl: &glow::Context) {
        // SAFETY: `self.0` is a query of `gl`; the timer is not used after this.
        unsafe { gl.delete_query(self.0) }
    }
}

/// The default scene with `mesh` in place of its bunny.
pub(crate) fn scene_with(gl: &glow::Context, gpu: Rc<GpuMesh>) -> anyhow::Result<Scene> {
    let mut scene = scene_file::default_scene(gl)?;
    let mut placed = false;
    fn walk(a: &mut crate::engine::Actor, gpu: &Rc<GpuMesh>, placed: &mut bool) {
        if !*placed {
            if let Some(i) = a
                .components
                .iter()
                .position(|c| c.as_any().downcast_ref::<MeshRenderer>().is_some())
            {
                let material = a.components[i]
                    .as_any()
                    .downcast_ref::<MeshRenderer>()
                    .map(|m| m.material.clone())
                    .expect("checked");
                a.components[i] = Box::new(MeshRenderer::fitted(gpu.clone(), material, 2.0));
                *placed = true;
            }
        }
        for c in &mut a.children {
            walk(c, gpu, placed);
        }
    }
    walk(&mut scene.root, &gpu, &mut placed);
    anyhow::ensure!(placed, "the default scene has no mesh actor to replace");
    Ok(scene)
}

/// The offscreen framebuffer every timed phase draws into: the options' size and samples,
/// RGBA8 (what a window's default framebuffer holds).
pub(crate) fn offscreen(gl: &glow::Context, args: &FrameOptions) -> anyhow::Result<Framebuffer> {
    Ok(Framebuffer::new(
        gl,
        args.width,
        args.height,
        args.samples,
        ColorFormat::Rgba8,
        1,
    )?)
}

/// A timed frame of the default scene, the phases of [`crate::engine::FrameLoop`]: the scene
/// updates at the loop's step, `compute` is the phase's own (a smoothing step, the user
/// kernels) and keeps what it returns for the samples, the render goes into the offscreen
/// target inside a GL_TIME_ELAPSED query, and present is `glFinish`, so the loop's wall time
/// is the whole frame's.
pub(crate) struct TimedFrame<'a, T, C> {
    pub gl: &'a glow::Context,
    pub scene: &'a mut Scene,
    pub pass: &'a PbrPass,
    pub target: &'a RenderTarget<'a>,
    pub timer: &'a Timer,
    pub compute: C,
    /// What the last `compute` returned.
    pub last: Option<T>,
}

impl<'a, T, C: FnMut(&FrameInfo) -> anyhow::Result<T>> TimedFrame<'a, T, C> {
    pub fn new(
        gl: &'a glow::Context,
        scene: &'a mut Scene,
        pass: &'a PbrPass,
        target: &'a RenderTarget<'a>,
        timer: &'a Timer,
        compute: C,
    ) -> Self {
        TimedFrame {
            gl,
            scene,
            pass,
            target,
            timer,
            compute,
            last: None,
        }
    }
}

impl<T, C: FnMut(&FrameInfo) -> anyhow::Result<T>> FrameStages for TimedFrame<'_, T, C> {
    fn update(&mut self, frame: &FrameInfo) -> anyhow::Result<()> {
        self.scene.update(self.gl, frame.dt)
    }
    fn compute(&mut self, frame: &FrameInfo) -> anyhow::Result<()> {
        self.last = Some((self.compute)(frame)?);
        Ok(())
    }
    fn render(&mut self, _frame: &FrameInfo) -> anyhow::Result<()> {
        self.timer.begin(self.gl);
        self.scene.render(self.gl, self.pass, self.target)?;
        self.target.finish(self.gl);
        self.timer.end(self.gl);
        Ok(())
    }
    fn present(&mut self, _frame: &FrameInfo) -> anyhow::Result<()> {
        // SAFETY: glFinish takes no pointers; `gl` is the current context.
        unsafe { self.gl.finish() };
        Ok(())
    }
}
