//! `pbrcl view`: the scene in a window with live smoothing (see `pbrcl::viewer`).

use std::path::PathBuf;

use anyhow::bail;
use clap::Args;

use pbrcl::interop::InteropChoice;
use pbrcl::platform::PlatformError;
use pbrcl::viewer::{self, SmoothingControls, SmoothingSetup, ViewerOptions};

use super::smooth::SmoothParams;

#[derive(Args, Debug)]
pub struct ViewArgs {
    /// A scene (.toml), a mesh (.obj, .ply, .ply.gz) or a glTF file (.glb, .gltf: its own
    /// scene as `render` draws it; with --smooth or --kernel its welded mesh); none shows the
    /// embedded default scene.
    pub input: Option<PathBuf>,
    /// Window width in logical pixels (HiDPI screens get more physical ones).
    #[arg(long, default_value_t = 1280, allow_negative_numbers = true)]
    pub width: u32,
    #[arg(long, default_value_t = 720, allow_negative_numbers = true)]
    pub height: u32,
    /// MSAA samples of the window (the closest the driver offers at or below; 1 = off).
    #[arg(long, default_value_t = 4, allow_negative_numbers = true)]
    pub samples: u8,
    /// Don't wait for vertical blank (frame times then show the real cost).
    #[arg(long)]
    pub no_vsync: bool,
    /// Exit after this many frames (for tests and scripted screenshots).
    #[arg(long, allow_negative_numbers = true)]
    pub frames: Option<u64>,
    /// Save the last frame (with --frames) or the frame at exit as this PNG.
    #[arg(long)]
    pub screenshot: Option<PathBuf>,
    /// Write the shown mesh here after the last frame (with --frames) or at exit, and on
    /// the M key (without it, M writes pbrcl-<ms>.ply): binary .ply from the GL buffers in
    /// the input's vertex order and frame, the kernels' field as `quality` and `field`.
    #[arg(long, value_name = "OUT.ply")]
    pub save_mesh: Option<PathBuf>,
    /// Start with smoothing running (Space toggles it).
    #[arg(long)]
    pub smooth: bool,
    /// CL↔GL interop backend.
    #[arg(long, value_enum, default_value_t = InteropChoice::Auto)]
    pub interop: InteropChoice,
    /// gl-sharing: ask the driver for a GL-shared CL context even where no device lists
    /// cl_khr_gl_sharing, and report its answer.
    #[arg(long)]
    pub try_unlisted: bool,
    /// Smoothing iterations per frame (+/− double and halve it).
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    pub iterations_per_frame: usize,
    #[command(flatten)]
    pub params: SmoothParams,
    #[command(flatten)]
    pub kernels: super::user_kernel::KernelArgs,
}

pub fn run(args: ViewArgs) -> anyhow::Result<()> {
    pbrcl::interop::gl_sharing::set_try_unlisted(args.try_unlisted);
    // The screenshot's path and format are checked before any window opens.
    if let Some(p) = &args.screenshot {
        pbrcl::output::check_image_path(p)?;
    }
    if let Some(p) = &args.save_mesh {
        pbrcl::engine::mesh_export::check_path(p)?;
    }
    let max = pbrcl::platform::window::MAX_WINDOW_SIDE;
    if !(1..=max).contains(&args.width) || !(1..=max).contains(&args.height) {
        bail!(
            "--width {} --height {}: a window may be 1 to {max} px a side (X11's limit; the \
             GL limit is checked once the window is open)\n  fix: e.g. --width 1280 --height 720",
            args.width,
            args.height
        );
    }
    if let Some(n) = args.frames {
        pbrcl::bench::check_frames("frames", n)?;
    }
    let max = viewer::controls::MAX_ITERATIONS_PER_FRAME;
    if args.iterations_per_frame == 0 || args.iterations_per_frame > max {
        bail!(
            "--iterations-per-frame {} is out of range\n  fix: give 1 to {max}",
            args.iterations_per_frame
        );
    }
    // Through job(): the same message and "fix:" line as smooth and render.
    args.params.job(1)?;
    let p = &args.params;
    let kind = p.method;
    let kernels = args.kernels.request()?;
    viewer::run(ViewerOptions {
        kernels,
        kernel_timeout: super::user_kernel::kernel_timeout(args.kernels.kernel_timeout)?,
        input: args.input,
        width: args.width,
        height: args.height,
        samples: args.samples.max(1),
        vsync: !args.no_vsync,
        frames: args.frames,
        screenshot: args.screenshot,
        save_mesh: args.save_mesh,
        controls: SmoothingControls {
            force: p.force,
            knobs: super::smooth::CLI_KNOBS,
            ..SmoothingControls::new(kind, p.lambda, p.mu, args.iterations_per_frame, args.smooth)
        },
        setup: SmoothingSetup {
            interop: args.interop,
            device: p.device,
            params: p.params()?,
        },
    })
    .map_err(window_fix)
}

/// The fix, in this command's flags, for a window the platform refused for its size.
fn window_fix(e: anyhow::Error) -> anyhow::Error {
    let fix = match e.downcast_ref::<PlatformError>() {
        Some(PlatformError::WindowTooLarge { .. }) => "a smaller --width and --height".to_string(),
        Some(PlatformError::DrawableTooLarge {
            max: (mw, mh),
            scale,
            ..
        }) => format!(
            "a window within {mw}×{mh} physical px (--width and --height are logical px: \
             divide by the scale factor {scale})"
        ),
        _ => return e,
    };
    anyhow::anyhow!("{e:#}\n  fix: {fix}")
}
