//! `pbrcl render`: a scene (TOML), a mesh (OBJ/PLY) or the embedded default scene, rendered
//! headless into a PNG.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use pbrcl::engine::scene_file;
use pbrcl::platform::{GlBackend, GlContext, HeadlessContext};
use pbrcl::render::PbrPass;

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// A scene (.toml) or a mesh (.obj, .ply, .ply.gz); none renders the embedded default scene.
    pub input: Option<PathBuf>,
    /// Output PNG.
    #[arg(short, long, default_value = "render.png")]
    pub output: PathBuf,
    #[arg(long, default_value_t = 1920)]
    pub width: u32,
    #[arg(long, default_value_t = 1080)]
    pub height: u32,
    /// MSAA samples (1 = off).
    #[arg(long, default_value_t = 4)]
    pub samples: u32,
    /// Headless GL: EGL device platform, OSMesa, or the first that works.
    #[arg(long, value_enum, default_value_t = GlBackend::Auto)]
    pub gl: GlBackend,
}

pub fn run(args: RenderArgs) -> anyhow::Result<()> {
    if args.width == 0 || args.height == 0 {
        anyhow::bail!(
            "--width and --height must be at least 1 (got {}×{})",
            args.width,
            args.height
        );
    }
    let ctx = HeadlessContext::new(args.gl)?;
    let gl = ctx.gl();
    let pass = PbrPass::new(gl)?;
    let mut scene = match &args.input {
        None => scene_file::default_scene(gl)?,
        Some(p)
            if p.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("toml")) =>
        {
            scene_file::load_file(gl, p)?
        }
        Some(p) => scene_file::scene_for_mesh(gl, p)?,
    };
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    let start = std::time::Instant::now();
    let img = scene.render_to_image(gl, &pass, args.width, args.height, args.samples)?;
    log::info!(
        "rendered {}×{} in {:.0} ms",
        args.width,
        args.height,
        start.elapsed().as_secs_f64() * 1e3
    );
    img.save(&args.output)
        .with_context(|| format!("{}: cannot write the PNG", args.output.display()))?;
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
    Ok(())
}
