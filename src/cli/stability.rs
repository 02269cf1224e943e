//! `pbrcl stability`: k_max and the transfer function's prediction for one mesh and λ/μ, or
//! (`--grid`) the (λ, μ) grid on a noisy sphere and a dragon, predicted vs measured, as a
//! table, JSON and a chart (PNG + SVG).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::Args;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use pbrcl::compute::DeviceChoice;
use pbrcl::mesh::{self, Mesh};
use pbrcl::stability::{self, Class, Grid, GRID_ITERATIONS, GRID_LAMBDAS, GRID_MUS, GRID_TAU};

use super::smooth::{choose_device, k_max_for};

#[derive(Args)]
pub struct StabilityArgs {
    /// A mesh to analyse (.obj, .ply, .ply.gz); the embedded bunny when omitted.
    pub input: Option<PathBuf>,
    /// λ of the method to predict.
    #[arg(long, default_value_t = pbrcl::params::DEFAULT_LAMBDA, allow_hyphen_values = true)]
    pub lambda: f64,
    /// μ (0 for Gaussian).
    #[arg(long, default_value_t = pbrcl::params::DEFAULT_MU, allow_hyphen_values = true)]
    pub mu: f64,
    #[arg(
        long,
        short = 'n',
        default_value_t = 100,
        allow_negative_numbers = true
    )]
    pub iterations: usize,
    /// OpenCL device for k_max (and the grid's runs); cpu = the float64 reference.
    #[arg(long, value_enum, default_value_t = DeviceChoice::Auto)]
    pub device: DeviceChoice,
    /// Run the (λ, μ) grid on a noisy sphere and on assets/dragon_23k.obj instead.
    #[arg(long)]
    pub grid: bool,
    /// Where the grid's chart goes (`.png` and `.svg` are appended).
    #[arg(long, default_value = "docs/img/stability_grid")]
    pub chart: PathBuf,
    /// Also write the grid as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

pub fn run(args: StabilityArgs) -> anyhow::Result<()> {
    if args.grid {
        return run_grid(&args);
    }
    let method = stability::grid_method(args.lambda, args.mu);
    if !(args.lambda.is_finite() && args.mu.is_finite() && args.lambda > 0.0 && args.mu <= 0.0) {
        bail!(
            "λ = {}, μ = {} cannot be predicted\n  fix: give a finite --lambda > 0 and --mu ≤ 0 (0 for Gaussian)",
            args.lambda,
            args.mu
        );
    }
    let mesh = match &args.input {
        Some(p) => Mesh::load(p)?,
        None => mesh::default_mesh(),
    };
    let topology = mesh::Topology::build(mesh.positions.len(), &mesh.triangles);
    // The verdict as every command that smooths reaches it: bound first, Lanczos if needed.
    let check = stability::assess(method, Some(args.iterations), None, || &topology);
    // Then k_max itself by the fast method, for the report.
    let t0 = std::time::Instant::now();
    let bounds = k_max_for(&topology);
    let lanczos_ms = t0.elapsed().as_secs_f64() * 1e3;
    let k_max = bounds.lower;
    let p = stability::predict(method, k_max, args.iterations);
    println!(
        "mesh        {} ({} vertices)",
        mesh.source,
        mesh.positions.len()
    );
    println!(
        "k_max       {k_max:.6} ({bounds}, {lanczos_ms:.0} ms); f(k) = −1 at k = {}",
        pbrcl::params::fixed(stability::divergence_frequency(method), 6)
    );
    println!("method      {method} × {} iterations", args.iterations);
    println!(
        "k_PB        {}",
        p.k_pass_band
            .map(|v| pbrcl::params::fixed(v, 5))
            .unwrap_or_else(|| "none (shrinks every frequency)".into())
    );
    println!(
        "f(k_max)    {} → ×{:.3e} after N ({})",
        pbrcl::params::fixed(p.f_at_k_max, 5),
        p.gain_at_k_max,
        if p.diverges { "DIVERGES" } else { "decays" }
    );
    println!(
        "low band    peak f = {} at k = {} → ×{:.4e} after N",
        pbrcl::params::fixed(p.low_frequency_gain, 6),
        pbrcl::params::fixed(p.k_peak, 4),
        p.low_frequency_growth
    );
    let ks = stability::shape_frequency(&topology, &mesh.positions);
    println!(
        "shape       k_s = {ks:.4e}: (f(k_s))^N = {:.6}{}",
        p.growth_at(ks),
        match method {
            pbrcl::params::Method::Gaussian { lambda } => format!(
                ", Gaussian shrink (1 − λk_s)^N = {:.6}",
                stability::gaussian_shrink(lambda, ks, args.iterations)
            ),
            _ => String::new(),
        }
    );
    match &check.result {
        Ok(_) => println!(
            "verdict     runs (no divergence, growth ≤ ×{:.0}): proven by {}",
            stability::MAX_GROWTH,
            check.bounds
        ),
        Err(e) => println!(
            "verdict     refused by `pbrcl smooth` ({}): {e}",
            check.bounds
        ),
    }
    Ok(())
}

/// `assets/NAME` of a checkout: under `PBRCL_ROOT` where set, else the working directory's,
/// else the tree the binary was built in (a binary carried to another machine has no such
/// tree, so the first two come first).
fn checkout_asset(name: &str) -> Option<PathBuf> {
    let roots = [
        std::env::var_os("PBRCL_ROOT").map(PathBuf::from),
        Some(PathBuf::from(".")),
        Some(PathBuf::from(env!("CARGO_MANIFEST_DIR"))),
    ];
    roots
        .into_iter()
        .flatten()
        .map(|r| r.join("assets").join(name))
        .find(|p| p.is_file())
}

fn run_grid(args: &StabilityArgs) -> anyhow::Result<()> {
    let device = choose_device(args.device)?.context(
        "the grid runs on an OpenCL device\n  fix: install pocl-opencl-icd, or pass --device pocl/gpu",
    )?;
    let dragon = checkout_asset("dragon_23k.obj").context(
        "the grid's second mesh is assets/dragon_23k.obj of a pbrcl checkout\n  fix: run from \
         the checkout, or set PBRCL_ROOT to it",
    )?;
    let meshes = [stability::grid_sphere(), Mesh::load(&dragon)?];
    let mut grids = Vec::new();
    for m in &meshes {
        let g = pbrcl::bench::stability_grid::run_grid(
            m,
            &device,
            &GRID_LAMBDAS,
            &GRID_MUS,
            GRID_ITERATIONS,
            GRID_TAU,
        )?;
        println!("{}", g.table());
        println!(
            "{} of {} cells agree (predicted/measured; ! marks a disagreement)\n",
            g.agreeing(),
            g.cells.len()
        );
        grids.push(g);
    }
    if let Some(j) = &args.json {
        std::fs::write(j, serde_json::to_string_pretty(&grids)?)
            .with_context(|| format!("writing {}", j.display()))?;
    }
    write_chart(&args.chart, &grids)?;
    println!(
        "chart       {}.png, {}.svg",
        args.chart.display(),
        args.chart.display()
    );
    Ok(())
}

/// Writes `<base>.png` and `<base>.svg`.
pub fn write_chart(base: &Path, grids: &[Grid]) -> anyhow::Result<()> {
    pbrcl::chart::init_fonts();
    if let Some(dir) = base.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let size = (700 * grids.len().max(1) as u32, 790);
    let png = base.with_extension("png");
    let svg = base.with_extension("svg");
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        draw(&root, grids).map_err(|e| anyhow::anyhow!("drawing {}: {e}", png.display()))?;
        root.present()
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", png.display()))?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw(&root, grids).map_err(|e| anyhow::anyhow!("drawing {}: {e}", svg.display()))?;
        root.present()
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", svg.display()))?;
    }
    Ok(())
}

fn class_colour(c: Class) -> RGBColor {
    match c {
        Class::Shrinks => RGBColor(66, 133, 244),
        Class::Stable => RGBColor(52, 168, 83),
        Class::Inflates => RGBColor(251, 140, 0),
        Class::Diverges => RGBColor(219, 68, 55),
    }
}

fn light(c: RGBColor) -> RGBColor {
    let m = |v: u8| (v as u16 + 2 * 255).div_ceil(3) as u8;
    RGBColor(m(c.0), m(c.1), m(c.2))
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, grids: &[Grid]) -> DrawResult<DB> {
    use pbrcl::chart::FONT;
    root.fill(&WHITE)?;
    let centre = Pos::new(HPos::Center, VPos::Center);
    let text = |size: u32| TextStyle::from((FONT, size).into_font()).pos(centre);
    let panels = root.split_evenly((1, grids.len().max(1)));
    for (g, area) in grids.iter().zip(panels.iter()) {
        let (cols, rows) = (g.mus.len() as i32, g.lambdas.len() as i32);
        let (x0, y0, cell) = (100, 110, 92);
        let name = Path::new(&g.mesh)
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| g.mesh.clone());
        area.draw(&Text::new(
            format!("{name}: {} vertices", g.vertices),
            (x0 + cols * cell / 2, 24),
            text(20),
        ))?;
        area.draw(&Text::new(
            format!(
                "k_max = {:.3}, N = {}, τ = {}; agree {}/{}",
                g.k_max,
                g.iterations,
                g.tau,
                g.agreeing(),
                g.cells.len()
            ),
            (x0 + cols * cell / 2, 50),
            text(15),
        ))?;
        area.draw(&Text::new(
            "μ  (0 = Gaussian)",
            (x0 + cols * cell / 2, 78),
            text(15),
        ))?;
        area.draw(&Text::new("λ", (30, y0 + rows * cell / 2), text(18)))?;
        for (j, mu) in g.mus.iter().enumerate() {
            area.draw(&Text::new(
                format!("{mu}"),
                (x0 + j as i32 * cell + cell / 2, y0 - 14),
                text(14),
            ))?;
        }
        for (i, l) in g.lambdas.iter().enumerate() {
            area.draw(&Text::new(
                format!("{l}"),
                (x0 - 28, y0 + i as i32 * cell + cell / 2),
                text(14),
            ))?;
        }
        for (idx, c) in g.cells.iter().enumerate() {
            let (i, j) = ((idx / g.mus.len()) as i32, (idx % g.mus.len()) as i32);
            let (cx, cy) = (x0 + j * cell, y0 + i * cell);
            area.draw(&Rectangle::new(
                [(cx + 1, cy + 1), (cx + cell - 1, cy + cell - 1)],
                light(class_colour(c.predicted)).filled(),
            ))?;
            area.draw(&Circle::new(
                (cx + cell / 2, cy + cell / 2 - 10),
                20,
                class_colour(c.measured).filled(),
            ))?;
            if c.predicted != c.measured {
                area.draw(&Rectangle::new(
                    [(cx + 2, cy + 2), (cx + cell - 2, cy + cell - 2)],
                    BLACK.stroke_width(3),
                ))?;
            }
            let rho = c.measured_radius_ratio;
            let label = if rho.is_finite() && (0.01..10.0).contains(&rho) {
                format!("ρ {rho:.4}")
            } else {
                format!("ρ {rho:.0e}")
            };
            area.draw(&Text::new(label, (cx + cell / 2, cy + cell - 18), text(12)))?;
        }
        // Legend.
        let ly = y0 + rows * cell + 30;
        area.draw(&Text::new(
            "square: predicted (transfer function)   disc: measured (run)",
            (x0 + cols * cell / 2, ly),
            text(14),
        ))?;
        for (k, c) in [
            Class::Shrinks,
            Class::Stable,
            Class::Inflates,
            Class::Diverges,
        ]
        .into_iter()
        .enumerate()
        {
            let lx = x0 + k as i32 * 140;
            area.draw(&Rectangle::new(
                [(lx, ly + 22), (lx + 22, ly + 44)],
                class_colour(c).filled(),
            ))?;
            area.draw(&Text::new(
                c.to_string(),
                (lx + 28, ly + 33),
                TextStyle::from((FONT, 14).into_font()).pos(Pos::new(HPos::Left, VPos::Center)),
            ))?;
        }
        area.draw(&Text::new(
            "ρ = D-weighted RMS radius after / before",
            (x0 + cols * cell / 2, ly + 66),
            text(13),
        ))?;
    }
    Ok(())
}
