//! `pbrcl mesh`: convert, midpoint-subdivide, and generate test surfaces.

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};

use pbrcl::mesh::reference;
use pbrcl::mesh::{self, generate, subdivide, Mesh};

#[derive(Args)]
pub struct MeshArgs {
    #[command(subcommand)]
    pub command: MeshCommand,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Surface {
    /// Icosphere of radius 1 with radial Gaussian noise.
    NoisySphere,
    /// Torus R = 1, r = 0.3 with radial noise.
    Torus,
    /// Open height field on [−1, 1]² with noise.
    HeightField,
    /// The cube [−1, 1]³, 2^level quads an edge of each face, noise σ relative to the edge.
    NoisyCube,
}

#[derive(Subcommand)]
pub enum MeshCommand {
    /// Read any supported mesh and write it in the format `-o`'s extension names (.obj, .ply
    /// binary, .ply.gz), vertex order kept.
    Convert {
        input: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Midpoint-subdivide (each triangle into four) `levels` times.
    Subdivide {
        input: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
        levels: u32,
    },
    /// Write a deterministic test surface.
    Generate {
        #[arg(value_enum)]
        surface: Surface,
        #[arg(short, long)]
        output: PathBuf,
        /// Icosphere level (10·4^level + 2 vertices) or grid resolution.
        #[arg(long, default_value_t = 6, allow_negative_numbers = true)]
        level: u32,
        /// Noise σ relative to the radius.
        #[arg(long, default_value_t = 0.01, allow_hyphen_values = true)]
        sigma: f64,
        #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
        seed: u64,
    },
}

/// The finest `--level` of each surface (sphere: 2.6M vertices; torus: 1024×512; height
/// field: 2048²): one step finer no longer fits a float32 GL buffer comfortably.
fn max_level(surface: Surface) -> u32 {
    match surface {
        Surface::NoisySphere => 9,
        Surface::Torus => 6,
        Surface::HeightField => 8,
        Surface::NoisyCube => 9,
    }
}

/// Refuses generator parameters that would write NaN, coordinates pbrcl itself refuses, or
/// silently a different mesh (levels used to be clamped without a word).
fn check_generate(surface: Surface, level: u32, sigma: f64) -> anyhow::Result<()> {
    let max = max_level(surface);
    if level > max {
        anyhow::bail!(
            "--level {level} is too fine for {}\n  fix: use 0 to {max}",
            surface
                .to_possible_value()
                .map(|v| v.get_name().to_string())
                .unwrap_or_default()
        );
    }
    if !(sigma.is_finite() && (0.0..=generate::MAX_SIGMA).contains(&sigma)) {
        anyhow::bail!(
            "--sigma {}: the noise σ must be a finite number from 0 to {} (relative to the \
             surface's size; beyond it the surface folds through itself)\n  fix: e.g. --sigma 0.01",
            pbrcl::params::num(sigma),
            generate::MAX_SIGMA
        );
    }
    Ok(())
}

pub fn run(args: MeshArgs) -> anyhow::Result<()> {
    let (mesh, output) = match args.command {
        MeshCommand::Convert { input, output } => {
            let out = pbrcl::output::MeshOutput::create(&output)?;
            (Mesh::load(&input)?, (out, output))
        }
        MeshCommand::Subdivide {
            input,
            output,
            levels,
        } => {
            if levels > 4 {
                anyhow::bail!(
                    "--levels {levels} multiplies the faces by {}\n  fix: use 1 to 4 levels",
                    4u64.pow(levels)
                );
            }
            let out = pbrcl::output::MeshOutput::create(&output)?;
            let mut m = Mesh::load(&input)?;
            for _ in 0..levels {
                let (p, t) = subdivide::midpoint(&m.positions, &m.triangles);
                m.positions = p;
                m.triangles = t;
            }
            // UVs are not subdivided: the copy is for benchmarks, without a texture.
            m.texcoords.clear();
            m.triangle_texcoords = None;
            // Nor are the per-vertex properties (the new vertices have none).
            m.vertex_properties.clear();
            (m, (out, output))
        }
        MeshCommand::Generate {
            surface,
            output,
            level,
            sigma,
            seed,
        } => {
            check_generate(surface, level, sigma)?;
            let out = pbrcl::output::MeshOutput::create(&output)?;
            let m = match surface {
                Surface::NoisySphere => generate::noisy_sphere(level, 1.0, sigma, seed),
                Surface::Torus => generate::torus(16 << level, 8 << level, 1.0, 0.3, sigma, seed),
                Surface::HeightField => generate::height_field(8u32 << level, sigma, seed),
                Surface::NoisyCube => generate::noisy_cube(1 << level, sigma, seed),
            };
            (m, (out, output))
        }
    };
    let normals = reference::area_normals(&mesh);
    let (out, path) = output;
    out.commit(
        &mesh,
        &mesh.positions,
        &normals,
        &format!("pbrcl mesh: {}", mesh.source),
    )?;
    println!(
        "wrote {}: {} vertices, {} faces, volume {:.6e}",
        path.display(),
        mesh.positions.len(),
        mesh.triangles.len(),
        mesh::volume(&mesh.positions, &mesh.triangles)
    );
    Ok(())
}
