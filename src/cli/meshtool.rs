//! `pbrcl mesh`: convert, midpoint-subdivide, and generate test surfaces.

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};

use pbrcl::mesh::reference;
use pbrcl::mesh::{self, generate, subdivide, write, Mesh, Topology};
use pbrcl::params::NormalWeighting;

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
        #[arg(long, default_value_t = 1)]
        levels: u32,
    },
    /// Write a deterministic test surface.
    Generate {
        #[arg(value_enum)]
        surface: Surface,
        #[arg(short, long)]
        output: PathBuf,
        /// Icosphere level (10·4^level + 2 vertices) or grid resolution.
        #[arg(long, default_value_t = 6)]
        level: u32,
        /// Noise σ relative to the radius.
        #[arg(long, default_value_t = 0.01)]
        sigma: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

pub fn run(args: MeshArgs) -> anyhow::Result<()> {
    let (mesh, output) = match args.command {
        MeshCommand::Convert { input, output } => {
            let out = write::MeshOutput::create(&output)?;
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
            let out = write::MeshOutput::create(&output)?;
            let mut m = Mesh::load(&input)?;
            for _ in 0..levels {
                let (p, t) = subdivide::midpoint(&m.positions, &m.triangles);
                m.positions = p;
                m.triangles = t;
            }
            // UVs are not subdivided: the copy is for benchmarks, without a texture.
            m.texcoords.clear();
            m.triangle_texcoords = None;
            (m, (out, output))
        }
        MeshCommand::Generate {
            surface,
            output,
            level,
            sigma,
            seed,
        } => {
            let out = write::MeshOutput::create(&output)?;
            let m = match surface {
                Surface::NoisySphere => {
                    if level > 9 {
                        anyhow::bail!("--level {level} is too fine\n  fix: use 0 to 9 (level 9 = 2.6M vertices)");
                    }
                    generate::noisy_sphere(level, 1.0, sigma, seed)
                }
                Surface::Torus => {
                    generate::torus(16 << level.min(6), 8 << level.min(6), 1.0, 0.3, sigma, seed)
                }
                Surface::HeightField => {
                    generate::height_field((8u32 << level.min(8)).max(2), sigma, seed)
                }
            };
            (m, (out, output))
        }
    };
    let topo = Topology::build(mesh.positions.len(), &mesh.triangles);
    let normals = reference::vertex_normals(
        &mesh.positions,
        &mesh.triangles,
        &topo,
        NormalWeighting::Area,
    );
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
