//! `[settings] ground` (Polyscope's modes): a plane under the scene's bounds that receives
//! shadows. `"shadow"` draws only the shadow, as black over the background with the share of
//! light the shadows take (a shadow catcher); `"tile"` is a lit floor of light-grey tiles.
//! Only a scene that asks for one allocates its plane and texture.

use glam::{DMat4, DVec3, Vec3};

use super::Bounds;
use crate::render::core::{ColorSpace, Texture};
use crate::render::material::{Input, Material, MaterialConstants};
use crate::render::GpuMesh;

/// How the ground shows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GroundMode {
    #[default]
    None,
    /// Only the shadows, composited over the background.
    Shadow,
    /// A tiled floor, shaded like any surface.
    Tile,
}

impl GroundMode {
    pub fn parse(s: &str) -> Option<GroundMode> {
        match s {
            "none" => Some(GroundMode::None),
            "shadow" => Some(GroundMode::Shadow),
            "tile" => Some(GroundMode::Tile),
            _ => None,
        }
    }
}

/// The plane's half size in units of the scene's bounding radius: far enough that its edge
/// is rarely in view of a camera framing the scene.
pub const HALF_SIZE_RADII: f64 = 12.0;
/// Tiles along the plane's side (each about half the scene's radius).
const TILES: f32 = 48.0;
/// Texels of the tile texture's side; the grout line is 2 of them.
const TILE_TEXELS: u32 = 64;

/// The ground's plane and material.
pub struct Ground {
    pub mode: GroundMode,
    pub mesh: GpuMesh,
    pub material: Material,
}

impl Ground {
    /// The ground `mode` asks for (`None` for `GroundMode::None`).
    pub fn new(gl: &glow::Context, mode: GroundMode) -> anyhow::Result<Option<Ground>> {
        if mode == GroundMode::None {
            return Ok(None);
        }
        let mut plane = crate::mesh::generate::plane();
        if mode == GroundMode::Tile {
            for t in &mut plane.texcoords {
                *t = [t[0] * TILES, t[1] * TILES];
            }
        }
        plane.source = "ground".into();
        let mesh = GpuMesh::upload(gl, &plane)?;
        let material = match mode {
            GroundMode::Tile => {
                let mut m = Material::constant(MaterialConstants {
                    albedo: Vec3::splat(0.5),
                    metallic: 0.0,
                    roughness: 0.7,
                    ao: 1.0,
                });
                m.albedo = Input::Map(Texture::from_rgba8(
                    gl,
                    TILE_TEXELS,
                    TILE_TEXELS,
                    &tile_texels(),
                    ColorSpace::Srgb,
                )?);
                m
            }
            _ => Material::constant(MaterialConstants::default()),
        };
        Ok(Some(Ground {
            mode,
            mesh,
            material,
        }))
    }

    /// World-from-plane: centred under `b` on its lowest y (world up), [`HALF_SIZE_RADII`]
    /// radii to each side.
    pub fn model(b: &Bounds) -> DMat4 {
        let c = b.centre();
        let s = HALF_SIZE_RADII * b.radius();
        DMat4::from_translation(DVec3::new(c.x, b.min.y, c.z))
            * DMat4::from_scale(DVec3::new(s, 1.0, s))
    }

    pub fn destroy(&self, gl: &glow::Context) {
        self.mesh.destroy(gl);
        self.material.destroy(gl);
    }
}

/// Light-grey tiles with darker grout (sRGB RGBA8).
fn tile_texels() -> Vec<u8> {
    let n = TILE_TEXELS;
    let mut px = Vec::with_capacity((n * n * 4) as usize);
    for y in 0..n {
        for x in 0..n {
            let grout = x < 2 || y < 2;
            let v = if grout { 150 } else { 200 };
            px.extend_from_slice(&[v, v, v, 255]);
        }
    }
    px
}
