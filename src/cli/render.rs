//! `pbrcl render`: a scene (TOML), a mesh (OBJ/PLY) or the embedded default scene, rendered
//! headless into a PNG. With `--smooth N`, every mesh first goes through N frames of the
//! MeshSmoothing component (the viewer's chain: acquire → λ|μ → normals → release on the
//! mesh's own GL buffers), so the picture shows what CL wrote into them.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use pbrcl::engine::components::{MeshRenderer, MeshSmoothing, SmoothingSettings};
use pbrcl::engine::{mesh_export, Actor, ComputeOnly, FrameInfo, FrameLoop};
use pbrcl::interop::InteropChoice;
use pbrcl::platform::{GlBackend, GlContext, HeadlessContext};
use pbrcl::render::PbrPass;

use super::smooth::{SmoothParams, MAX_ITERATIONS};

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// A scene (.toml) or a mesh (.obj, .ply, .ply.gz); none renders the embedded default scene.
    pub input: Option<PathBuf>,
    /// Output image: .png, or .jpg/.jpeg (written atomically; devices and FIFOs written through).
    #[arg(short, long, default_value = "render.png")]
    pub output: PathBuf,
    #[arg(long, default_value_t = 1920, allow_negative_numbers = true)]
    pub width: u32,
    #[arg(long, default_value_t = 1080, allow_negative_numbers = true)]
    pub height: u32,
    /// MSAA samples (1 = off).
    #[arg(long, default_value_t = 4, allow_negative_numbers = true)]
    pub samples: u32,
    /// Headless GL: EGL device platform, OSMesa, or the first that works.
    #[arg(long, value_enum, default_value_t = GlBackend::Auto)]
    pub gl: GlBackend,
    /// Smooth every mesh for N frames (one iteration each) before rendering; 0 = off.
    #[arg(
        long,
        default_value_t = 0,
        value_name = "N",
        allow_negative_numbers = true
    )]
    pub smooth: usize,
    /// How CL reaches the GL buffers: the first that works, or one backend (an error if it
    /// cannot work here).
    #[arg(long, value_enum, default_value_t = InteropChoice::Auto)]
    pub interop: InteropChoice,
    /// gl-sharing: ask the driver for a GL-shared CL context even where no device lists
    /// cl_khr_gl_sharing, and report its answer.
    #[arg(long)]
    pub try_unlisted: bool,
    #[command(flatten)]
    pub params: SmoothParams,
    #[command(flatten)]
    pub kernels: super::user_kernel::KernelArgs,
    /// Frames of the user kernels (--kernel, a scene's [[actor.compute]]) before the
    /// picture, at a fixed 60 Hz clock.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub frames: u32,
    /// Also write the mesh after the last frame from the GL buffers, as `pbrcl compute`
    /// writes it: binary .ply (or .ply.gz), positions and normals in the input's vertex order
    /// and frame, the kernels' field as float vertex properties `quality` and `field`.
    #[arg(long, value_name = "OUT.ply")]
    pub save_mesh: Option<PathBuf>,
    #[command(flatten)]
    pub ao: super::render_ao::AoArgs,
}

pub fn run(args: RenderArgs) -> anyhow::Result<()> {
    let mut stages = super::render_stages::RenderStages::start();
    pbrcl::interop::gl_sharing::set_try_unlisted(args.try_unlisted);
    // Claim the output (path and format) before any work.
    let output = pbrcl::output::ImageOutput::create(&args.output)?;
    let mesh_output = match &args.save_mesh {
        Some(p) => Some(mesh_export::claim(p)?),
        None => None,
    };
    if args.width == 0 || args.height == 0 {
        anyhow::bail!(
            "--width and --height must be at least 1 (got {}×{})\n  fix: e.g. --width 1920 --height 1080",
            args.width,
            args.height
        );
    }
    pbrcl::bench::check_frames("frames", args.frames as u64)?;
    if args.samples == 0 {
        anyhow::bail!("--samples 0: give 1 (no MSAA) or more\n  fix: e.g. --samples 4");
    }
    if args.smooth > MAX_ITERATIONS {
        anyhow::bail!(
            "--smooth {} is more than {MAX_ITERATIONS} frames",
            args.smooth
        );
    }
    let settings = if args.smooth > 0 {
        let job = args.params.job(args.smooth)?;
        if job.params.precision != pbrcl::compute::Precision::F32 {
            anyhow::bail!(
                "--smooth runs on the GL vertex buffers, which hold float32: drop --precision f64"
            );
        }
        if args.params.device == pbrcl::compute::DeviceChoice::Cpu {
            anyhow::bail!(
                "--smooth needs an OpenCL device (it writes the GL buffers from CL); \
                 --device cpu is the float64 reference, use `pbrcl smooth` for it"
            );
        }
        Some(SmoothingSettings {
            params: job.params,
            iterations_per_frame: 1,
            enabled: true,
        })
    } else {
        None
    };
    let ao_rays = args.ao.rays()?;
    if ao_rays.is_some() && !args.kernels.kernel.is_empty() {
        anyhow::bail!(
            "--vertex-ao writes normals.w, which --kernel's field also uses\n  fix: drop one of them"
        );
    }
    // AO traces on the smoothing's shared buffers, so it brings a (never stepped) smoothing.
    let chain_settings = match ao_rays {
        Some(_) => Some(super::render_ao::smoothing_for_ao(settings, &args.params)?),
        None => settings,
    };
    stages.mark("arguments");
    let ctx = HeadlessContext::new(args.gl)?;
    let gl = ctx.gl();
    check_frame_size(gl, &args)?;
    stages.mark("GL context");
    let pass = PbrPass::new(gl)?;
    stages.mark("shaders");
    // Unsmoothed and without kernels, a glTF file is drawn as its own scene (its normals,
    // materials, lights); smoothing needs the welded mesh, which tears nowhere.
    let welded = chain_settings.is_some() || !args.kernels.kernel.is_empty();
    let mut scene = pbrcl::engine::input_scene::scene_for_input(gl, args.input.as_deref(), welded)?;
    // Read, weld, draw order and upload of every mesh; textures; the environment.
    stages.mark("scene");
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    args.ao.apply_ssao(&mut scene.settings);
    let request = args.kernels.request()?;
    if let Some(settings) = chain_settings {
        // Meshes with user kernels are smoothed by their UserCompute (one chain); the rest here.
        let (n, with_kernels) =
            attach_smoothing(&ctx, &mut scene.root, settings, &args, request.is_some())?;
        if n + with_kernels == 0 {
            let flag = if args.smooth > 0 {
                "--smooth"
            } else {
                "--vertex-ao"
            };
            anyhow::bail!("{flag}: the scene has no mesh to smooth");
        }
        if let Some(rays) = ao_rays {
            super::render_ao::attach(gl, &mut scene.root, rays, args.ao.distance())?;
        }
        stages.mark("smoothing set-up");
        if n > 0 && args.smooth > 0 {
            let mut bar = pbrcl::progress::Bar::new(args.smooth as u64, "smoothing frames");
            let frames = smooth_frames(gl, &mut scene.root, args.smooth, &mut bar)?;
            bar.finish();
            stages.mark("smoothing");
            log::info!("smoothed {n} mesh(es) for {} frames", args.smooth);
            // The main job says what it did, without RUST_LOG: one line a smoothed mesh.
            for f in frames {
                log::info!("actor \"{}\" stages: {}", f.actor, f.stages.line());
                println!("{}", f.summary());
            }
        }
        if ao_rays.is_some() {
            super::render_ao::trace(gl, &mut scene.root, args.smooth > 0)?;
            stages.mark("vertex AO");
        }
    }
    let errors = match run_user_kernels(&ctx, &mut scene.root, &args, request, settings) {
        Ok(errors) => errors,
        // A frame that never ends: the last good image, then out without waiting on CL.
        Err(e) if pbrcl::compute::user::is_hung(&e) => {
            let note = match draw_last_good(&ctx, &pass, &mut scene, &args, output) {
                Ok(()) => format!("{} shows the last good state", args.output.display()),
                Err(w) => format!("no image written: {w:#}"),
            };
            pbrcl::exit::abandon(&anyhow::anyhow!("{e:#}\n({note})"))
        }
        Err(e) => return Err(e),
    };
    stages.mark("user kernels");
    if let Some(out) = mesh_output {
        save_mesh(gl, &scene.root, out, &args)?;
        stages.mark("save mesh");
    }
    let start = std::time::Instant::now();
    let mut img = scene.render_to_image(gl, &pass, args.width, args.height, args.samples)?;
    pbrcl::render::legend::draw_all(&mut img, &super::user_kernel::fields(&scene.root));
    log::info!(
        "rendered {}×{} in {:.0} ms",
        args.width,
        args.height,
        start.elapsed().as_secs_f64() * 1e3
    );
    stages.mark("render");
    output.commit(&img)?;
    stages.mark("write");
    println!(
        "{}: {}×{} ({}, {})",
        args.output.display(),
        args.width,
        args.height,
        ctx.info().renderer,
        ctx.backend()
    );
    scene.destroy(gl);
    pass.destroy(gl);
    stages.mark("teardown");
    // The whole command's time by stage (the smoothing set-up has its own line a mesh).
    println!("{}", stages.line());
    if !errors.is_empty() {
        anyhow::bail!(
            "{}\n(the image shows the last good state)",
            errors.join("\n")
        );
    }
    Ok(())
}

/// Attaches the user kernels (the scene's and --kernel's), runs `--frames` frames of them,
/// pauses them for the render, prints one line each. Returns the errors of stopped kernels.
/// With `smoothing` (--smooth N), those meshes are smoothed before their kernels on one
/// chain: N frames smooth, and max(N, --frames) frames run.
fn run_user_kernels(
    ctx: &HeadlessContext,
    root: &mut Actor,
    args: &RenderArgs,
    request: Option<pbrcl::engine::components::ComputeRequest>,
    smoothing: Option<SmoothingSettings>,
) -> anyhow::Result<Vec<String>> {
    use super::user_kernel;
    user_kernel::apply_timeout(
        root,
        user_kernel::kernel_timeout(args.kernels.kernel_timeout)?,
    );
    let n = user_kernel::attach_with(
        ctx,
        root,
        request.as_ref(),
        smoothing,
        args.interop,
        args.params.device,
    )?;
    if request.is_some() && n == 0 {
        anyhow::bail!("--kernel: the scene has no mesh to run it on");
    }
    if n == 0 {
        return Ok(Vec::new());
    }
    let gl = ctx.gl();
    let mut result = Ok(());
    let mut errors = Vec::new();
    let smooth_frames = if smoothing.is_some() { args.smooth } else { 0 };
    let frames = args.frames.max(smooth_frames as u32);
    user_kernel::for_each(root, &mut |name, c| {
        if result.is_err() {
            return;
        }
        if let Some(s) = c.smoothing_mut() {
            // The same check, message and --force as `pbrcl smooth` (issue 14 item 10).
            if let Err(e) = args
                .params
                .check_stability(Some(args.smooth), |m, n| s.stability(m, n))
            {
                result = Err(e.context(format!("checking λ/μ on actor \"{name}\"")));
                return;
            }
        }
        // What the picture shows if a frame never ends.
        if let Err(e) = c.keep_last_good(gl, true) {
            result = Err(e.context(format!("user kernels of actor \"{name}\"")));
            return;
        }
        let mut kernels = Vec::new();
        let mut laplacian = Vec::with_capacity(smooth_frames);
        let mut wall = Vec::new();
        let mut stages = ComputeOnly(|f: &FrameInfo| {
            if f.index as usize == smooth_frames {
                if let Some(s) = c.smoothing_mut() {
                    s.set_enabled(false);
                }
            }
            let r = c.step(gl, pbrcl::compute::user::Clock::fixed(f.index))?;
            kernels.push(r.kernels_total_ms());
            if r.sub_steps > 0 {
                laplacian.push(r.laplacian_ms + r.normals_ms);
            }
            wall.push(c.last_wall_ms());
            Ok(())
        });
        let ran = FrameLoop::compute_only().run(&mut stages, frames as usize, |_, _, _| Ok(()));
        if let Err(e) = ran {
            result = Err(e.context(format!("user kernels of actor \"{name}\"")));
            return;
        }
        c.set_paused(true);
        if let Some(s) = c.smoothing_mut() {
            s.set_enabled(false);
            println!(
                "smoothed \"{name}\" before its kernels on one chain ({} layout): {} frames, median Laplacian + normals {:.3} ms",
                format!("{:?}", s.layout()).to_lowercase(),
                laplacian.len(),
                pbrcl::compute::median(&laplacian),
            );
        }
        println!(
            "kernels {} on \"{name}\" on {}, interop {}: {} frames, median kernels {:.3} ms, frame {:.3} ms",
            c.stages().entries().join(" → "),
            c.device(),
            c.backend(),
            frames,
            pbrcl::compute::median(&kernels),
            pbrcl::compute::median(&wall),
        );
        errors.extend(c.take_errors());
    });
    result?;
    // The numbers the legend maps.
    for (name, f) in pbrcl::engine::components::user_compute::field_stats(root) {
        println!("field of \"{name}\": {f}");
    }
    Ok(errors)
}

/// After a frame was given up on: every hung mesh drawn from the copy of its buffers from
/// before that frame ([`UserCompute::last_good`]), the picture rendered and committed.
///
/// [`UserCompute::last_good`]: pbrcl::engine::components::UserCompute::last_good
fn draw_last_good(
    ctx: &HeadlessContext,
    pass: &PbrPass,
    scene: &mut pbrcl::engine::Scene,
    args: &RenderArgs,
    output: pbrcl::output::ImageOutput,
) -> anyhow::Result<()> {
    let gl = ctx.gl();
    pbrcl::engine::components::user_compute::show_last_good(gl, &mut scene.root)?;
    let mut img = scene.render_to_image(gl, pass, args.width, args.height, args.samples)?;
    pbrcl::render::legend::draw_all(&mut img, &super::user_kernel::fields(&scene.root));
    output.commit(&img)?;
    Ok(())
}

/// `--save-mesh`: the shown mesh after the last frame, with one summary line.
fn save_mesh(
    gl: &glow::Context,
    root: &Actor,
    out: pbrcl::output::MeshOutput,
    args: &RenderArgs,
) -> anyhow::Result<()> {
    let path = out.path().display().to_string();
    let header = format!(
        "saved by pbrcl {} render ({} kernel frames, {} smoothing frames)",
        env!("CARGO_PKG_VERSION"),
        args.frames,
        args.smooth
    );
    let shown =
        mesh_export::save(gl, root, out, &header).with_context(|| format!("--save-mesh {path}"))?;
    println!("{}", mesh_export::describe(&shown, &path));
    Ok(())
}

/// Refuses a size or sample count this GL cannot give, before any scene is loaded (the
/// driver's own answer is an opaque "framebuffer incomplete" after the work).
fn check_frame_size(gl: &glow::Context, args: &RenderArgs) -> anyhow::Result<()> {
    let limits = pbrcl::render::core::target::SizeLimits::query(gl);
    let (mw, mh) = limits.max_size();
    limits.check_size(args.width, args.height).map_err(|e| {
        anyhow::anyhow!(
            "--width {} --height {}: {e}\n  fix: give --width 1 to {mw} and --height 1 to {mh}",
            args.width,
            args.height
        )
    })?;
    limits.check_samples(args.samples).map_err(|e| {
        anyhow::anyhow!(
            "--samples {}: {e}\n  fix: give --samples 1 to {}",
            args.samples,
            limits.max_samples
        )
    })
}

/// Adds a MeshSmoothing next to every MeshRenderer whose GpuMesh no other actor draws,
/// except on actors that will run user kernels (`kernels`: --kernel given), which their
/// UserCompute smooths. Returns (attached, left to the kernels).
fn attach_smoothing(
    gl_ctx: &HeadlessContext,
    actor: &mut Actor,
    settings: SmoothingSettings,
    args: &RenderArgs,
    kernels: bool,
) -> anyhow::Result<(usize, usize)> {
    let (mut n, mut left) = (0, 0);
    let name = actor.name.clone();
    if super::user_kernel::wants_kernels(actor, kernels) {
        left += 1;
    } else if let Some(mr) = actor.component_mut::<MeshRenderer>() {
        match std::rc::Rc::get_mut(&mut mr.mesh) {
            Some(gpu_mesh) => {
                let c = MeshSmoothing::from_gpu_mesh(
                    gl_ctx,
                    gpu_mesh,
                    settings,
                    args.interop,
                    args.params.device,
                )
                .with_context(|| format!("smoothing actor \"{name}\""))?;
                // The same check, message and --force as `pbrcl smooth` (issue 14 item 10).
                let mut c = c;
                args.params
                    .check_stability(Some(args.smooth), |m, n| c.stability(m, n))
                    .with_context(|| format!("checking λ/μ on actor \"{name}\""))?;
                log::info!("actor \"{name}\": {} on {}", c.backend(), c.device());
                actor.components.push(Box::new(c));
                n += 1;
            }
            None => eprintln!(
                "warning: actor \"{name}\" shares its mesh with other actors; not smoothed"
            ),
        }
    }
    for child in &mut actor.children {
        let (a, l) = attach_smoothing(gl_ctx, child, settings, args, kernels)?;
        n += a;
        left += l;
    }
    Ok((n, left))
}

/// What one MeshSmoothing did over the frames: the summary line's facts.
struct SmoothedMesh {
    actor: String,
    vertices: usize,
    triangles: usize,
    device: String,
    backend: String,
    layout: String,
    frames: usize,
    kernels_ms: f64,
    frame_ms: f64,
    stages: pbrcl::smoothing::StageTimes,
}

impl SmoothedMesh {
    fn summary(&self) -> String {
        format!(
            "smoothed \"{}\" ({} vertices, {} triangles) on {}, interop {}, {} layout: {} frames, median kernels {:.3} ms, frame {:.3} ms; set-up {}",
            self.actor,
            self.vertices,
            self.triangles,
            self.device,
            self.backend,
            self.layout,
            self.frames,
            self.kernels_ms,
            self.frame_ms,
            pbrcl::smoothing::fmt_ms(self.stages.named().iter().map(|(_, v)| v).sum()),
        )
    }
}

/// Steps every MeshSmoothing `frames` times, then disables it (so the render's own update
/// adds nothing); returns what each did. The bar counts the frames of all meshes.
fn smooth_frames(
    gl: &glow::Context,
    actor: &mut Actor,
    frames: usize,
    bar: &mut pbrcl::progress::Bar,
) -> anyhow::Result<Vec<SmoothedMesh>> {
    let mut out = Vec::new();
    let name = actor.name.clone();
    let counts = actor
        .component::<MeshRenderer>()
        .map(|mr| (mr.mesh.welded_count, mr.mesh.index_count / 3));
    if let Some(c) = actor.component_mut::<MeshSmoothing>() {
        let mut kernels = Vec::with_capacity(frames);
        let mut wall = Vec::with_capacity(frames);
        let mut stages = ComputeOnly(|_: &FrameInfo| {
            let t = c.step(gl)?;
            kernels.push(t.kernels_ms());
            wall.push(t.wall_ms);
            Ok(())
        });
        FrameLoop::compute_only().run(&mut stages, frames, |_, k, _| {
            bar.set(k as u64 + 1);
            Ok(())
        })?;
        c.set_enabled(false);
        let (vertices, triangles) = counts.unwrap_or_default();
        out.push(SmoothedMesh {
            actor: name,
            vertices,
            triangles,
            device: c.device(),
            backend: c.backend().to_string(),
            layout: format!("{:?}", c.layout()).to_lowercase(),
            frames,
            kernels_ms: pbrcl::compute::median(&kernels),
            frame_ms: pbrcl::compute::median(&wall),
            stages: c.stages(),
        });
    }
    for child in &mut actor.children {
        out.extend(smooth_frames(gl, child, frames, bar)?);
    }
    Ok(out)
}
