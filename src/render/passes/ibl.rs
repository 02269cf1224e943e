//! Image-based lighting from an equirectangular HDR environment map (issue 6), allocated only
//! when a scene names one:
//!
//! - diffuse: 9 spherical-harmonic coefficients of the irradiance, computed on the CPU at load
//!   (Ramamoorthi & Hanrahan 2001), passed as uniforms;
//! - specular: a cube map whose mip levels hold the map convolved with GGX lobes of rising
//!   roughness (`glsl/ibl_prefilter.frag`, importance sampled on the GPU);
//! - the split-sum DFG table (`glsl/ibl_dfg.frag`), RG16F, computed on the GPU the first time a
//!   process needs it and kept (as the texels read back) for every later environment;
//! - optionally the map itself as the background (`glsl/ibl_skybox.frag`).
//!
//! World is y up; the equirectangular mapping is Blender's (see `glsl/ibl_common.glsl`).

use std::cell::Cell;
use std::f64::consts::PI;
use std::path::Path;
use std::sync::OnceLock;

use glam::{Mat3, Mat4, Vec2, Vec3};
use glow::HasContext;

use crate::render::core::TextureError;
use crate::render::core::{draw_full_screen, Shader};
use crate::render::RenderError;

/// DFG table size (n·v × roughness) and the quadrature points per texel (64 rings × 16
/// azimuths, `dfg_integrate` in glsl/ibl_common.glsl).
pub const DFG_SIZE: u32 = 128;
pub const DFG_SAMPLES: u32 = 1024;
/// Prefiltered cube: levels (roughness = level / (levels − 1)) and samples per texel.
pub const PREFILTER_LEVELS: u32 = 6;
pub const PREFILTER_SAMPLES: u32 = 256;
pub use crate::render::defines::{UNIT_DFG, UNIT_PREFILTERED};
/// Largest f16 value: the source texture is RGBA16F.
const F16_MAX: f32 = 65_504.0;

thread_local! {
    static TEXTURES_CREATED: Cell<usize> = const { Cell::new(0) };
}

/// IBL textures this thread has created so far (the source map, the cube, the DFG table; the
/// one-off DFG render target included): tests check that a scene without an environment
/// creates none. Per thread, as GL contexts are current per thread.
pub fn textures_created() -> usize {
    TEXTURES_CREATED.with(|c| c.get())
}

fn create_texture(gl: &glow::Context) -> Result<glow::Texture, RenderError> {
    TEXTURES_CREATED.with(|c| c.set(c.get() + 1));
    // SAFETY: object creation on the current context.
    unsafe { gl.create_texture().map_err(RenderError::Gl) }
}

/// Fills `tex` (fresh, of this context) with the DFG `table` as RG16F, linear, clamped.
///
/// # Safety
/// `tex` must be a texture of the current context with no storage yet.
unsafe fn upload_dfg(gl: &glow::Context, tex: glow::Texture, table: &[[f32; 2]]) {
    let flat: Vec<f32> = table.iter().flat_map(|p| [p[0], p[1]]).collect();
    gl.bind_texture(glow::TEXTURE_2D, Some(tex));
    gl.tex_storage_2d(
        glow::TEXTURE_2D,
        1,
        glow::RG16F,
        DFG_SIZE as i32,
        DFG_SIZE as i32,
    );
    gl.tex_sub_image_2d(
        glow::TEXTURE_2D,
        0,
        0,
        0,
        DFG_SIZE as i32,
        DFG_SIZE as i32,
        glow::RG,
        glow::FLOAT,
        glow::PixelUnpackData::Slice(Some(f32_bytes(&flat))),
    );
    set_linear_clamp(gl, glow::TEXTURE_2D, false);
    gl.bind_texture(glow::TEXTURE_2D, None);
}

/// The DFG table alone, for energy compensation of direct lights in a scene without an
/// environment (src/render/passes/pbr.rs). Counted by [`textures_created`].
pub fn dfg_texture(gl: &glow::Context) -> Result<glow::Texture, RenderError> {
    let table = preserving_framebuffer(gl, || dfg_table(gl))?;
    let tex = create_texture(gl)?;
    // SAFETY: a texture just created on the current context.
    unsafe { upload_dfg(gl, tex, table) };
    Ok(tex)
}

/// How a scene uses its environment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvironmentSettings {
    /// Linear scale on the map's radiance.
    pub intensity: f32,
    /// Draw the map as the background (else the scene's background colour).
    pub skybox: bool,
    /// Filament's multiple-scattering compensation of the specular lobe, `1 + F0 (1/dfg.y − 1)`.
    pub energy_compensation: bool,
}

impl Default for EnvironmentSettings {
    fn default() -> Self {
        EnvironmentSettings {
            intensity: 1.0,
            skybox: true,
            energy_compensation: false,
        }
    }
}

/// Linear RGB radiance on a latitude-longitude grid, top row (up, +y) first.
#[derive(Clone, Debug, PartialEq)]
pub struct EquirectImage {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<[f32; 3]>,
}

impl EquirectImage {
    /// Reads an equirectangular image (Radiance .hdr; LDR files are decoded to linear floats).
    pub fn load(path: &Path) -> Result<EquirectImage, TextureError> {
        let img = crate::render::core::texture::decode_bounded(path)?;
        let rgb = img.to_rgb32f();
        let (width, height) = rgb.dimensions();
        let texels = rgb.pixels().map(|p| p.0).collect();
        Ok(EquirectImage {
            width,
            height,
            texels,
        })
    }

    /// The same radiance in every direction (the white furnace). 64 × 32 texels: the SH
    /// projection sums texel-centre directions, which leaves bands 1–2 of a uniform map at
    /// ~1e-4 here (5e-3 at 16 × 8).
    pub fn uniform(radiance: [f32; 3]) -> EquirectImage {
        EquirectImage {
            width: 64,
            height: 32,
            texels: vec![radiance; 64 * 32],
        }
    }

    /// Halves the resolution (2×2 box filter) until the width is at most `max_width`.
    pub fn downscaled(&self, max_width: u32) -> EquirectImage {
        let mut img = self.clone();
        while img.width > max_width && img.width >= 2 && img.height >= 2 {
            let (w, h) = (img.width / 2, img.height / 2);
            let mut t = Vec::with_capacity((w * h) as usize);
            for y in 0..h {
                for x in 0..w {
                    let mut s = [0f32; 3];
                    for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        let p = img.texels[((2 * y + dy) * img.width + 2 * x + dx) as usize];
                        for k in 0..3 {
                            s[k] += 0.25 * p[k];
                        }
                    }
                    t.push(s);
                }
            }
            img = EquirectImage {
                width: w,
                height: h,
                texels: t,
            };
        }
        img
    }

    /// The direction through the centre of texel (x, y), mirroring `equirect_uv` in
    /// `glsl/ibl_common.glsl`: u = 0.5 + atan2(z, x)/2π, v = 0.5 + asin(y)/π, row 0 at v = 1.
    pub fn direction(&self, x: u32, y: u32) -> [f64; 3] {
        let u = (x as f64 + 0.5) / self.width as f64;
        let v = 1.0 - (y as f64 + 0.5) / self.height as f64;
        let phi = (u - 0.5) * 2.0 * PI;
        let lat = (v - 0.5) * PI;
        [lat.cos() * phi.cos(), lat.sin(), lat.cos() * phi.sin()]
    }
}

/// The 9 real SH basis functions (bands 0–2) at unit direction `d`, in the order the shader
/// uses.
pub fn sh9_basis(d: [f64; 3]) -> [f64; 9] {
    let [x, y, z] = d;
    [
        0.282_095,
        0.488_603 * y,
        0.488_603 * z,
        0.488_603 * x,
        1.092_548 * x * y,
        1.092_548 * y * z,
        0.315_392 * (3.0 * z * z - 1.0),
        1.092_548 * x * z,
        0.546_274 * (x * x - y * y),
    ]
}

/// Projects the map onto SH bands 0–2 and convolves with the clamped cosine (Â₀ = π,
/// Â₁ = 2π/3, Â₂ = π/4), divided by π: the shader's `sh_irradiance_over_pi` then gives E(n)/π.
/// Each texel weighs its exact solid angle, (2π/W)(sin φ_top − sin φ_bottom), so a uniform
/// map projects exactly.
pub fn sh9_irradiance(img: &EquirectImage) -> [Vec3; 9] {
    let mut c = [[0f64; 3]; 9];
    let dphi = 2.0 * PI / img.width as f64;
    for y in 0..img.height {
        let lat_top = PI * (0.5 - y as f64 / img.height as f64);
        let lat_bottom = PI * (0.5 - (y + 1) as f64 / img.height as f64);
        let d_omega = dphi * (lat_top.sin() - lat_bottom.sin());
        for x in 0..img.width {
            let l = img.texels[(y * img.width + x) as usize];
            let b = sh9_basis(img.direction(x, y));
            for (ci, bi) in c.iter_mut().zip(b) {
                for k in 0..3 {
                    ci[k] += l[k] as f64 * bi * d_omega;
                }
            }
        }
    }
    let band = [
        1.0,
        2.0 / 3.0,
        2.0 / 3.0,
        2.0 / 3.0,
        0.25,
        0.25,
        0.25,
        0.25,
        0.25,
    ];
    let mut out = [Vec3::ZERO; 9];
    for i in 0..9 {
        out[i] = Vec3::new(
            (c[i][0] * band[i]) as f32,
            (c[i][1] * band[i]) as f32,
            (c[i][2] * band[i]) as f32,
        );
    }
    out
}

/// E(n)/π from the coefficients of [`sh9_irradiance`] (the shader's formula).
pub fn sh9_eval(sh: &[Vec3; 9], n: [f64; 3]) -> Vec3 {
    sh9_basis(n)
        .iter()
        .zip(sh)
        .fold(Vec3::ZERO, |acc, (b, c)| acc + *c * *b as f32)
}

fn set_linear_clamp(gl: &glow::Context, target: u32, mipmapped: bool) {
    let min = if mipmapped {
        glow::LINEAR_MIPMAP_LINEAR
    } else {
        glow::LINEAR
    };
    // SAFETY: the texture is bound to `target` by the caller.
    unsafe {
        gl.tex_parameter_i32(target, glow::TEXTURE_MIN_FILTER, min as i32);
        gl.tex_parameter_i32(target, glow::TEXTURE_MAG_FILTER, glow::LINEAR as i32);
        gl.tex_parameter_i32(target, glow::TEXTURE_WRAP_S, glow::CLAMP_TO_EDGE as i32);
        gl.tex_parameter_i32(target, glow::TEXTURE_WRAP_T, glow::CLAMP_TO_EDGE as i32);
        gl.tex_parameter_i32(target, glow::TEXTURE_WRAP_R, glow::CLAMP_TO_EDGE as i32);
    }
}

/// Saves the bound framebuffer and viewport, runs `f`, restores them.
fn preserving_framebuffer<T>(gl: &glow::Context, f: impl FnOnce() -> T) -> T {
    // SAFETY: state queries and restores on the current context.
    unsafe {
        let fbo = gl.get_parameter_framebuffer(glow::DRAW_FRAMEBUFFER_BINDING);
        let mut vp = [0i32; 4];
        gl.get_parameter_i32_slice(glow::VIEWPORT, &mut vp);
        let r = f();
        gl.bind_framebuffer(glow::FRAMEBUFFER, fbo);
        gl.viewport(vp[0], vp[1], vp[2], vp[3]);
        r
    }
}

/// Renders the DFG table on the GPU into an RG16F texture of `size`² texels with `samples`
/// Hammersley points each, and reads it back: texel (i, j) at index `j·size + i` holds
/// (x, y) of n·v = (i + ½)/size, roughness = (j + ½)/size. Always computes; see [`dfg_table`].
pub fn compute_dfg_gpu(
    gl: &glow::Context,
    size: u32,
    samples: u32,
) -> Result<Vec<[f32; 2]>, RenderError> {
    let shader = Shader::from_embedded(gl, "fullscreen.vert", "ibl_dfg.frag")?;
    let texture = create_texture(gl)?;
    let result = preserving_framebuffer(gl, || -> Result<Vec<[f32; 2]>, RenderError> {
        // SAFETY: a texture and framebuffer created here; the read buffer holds size² RG floats.
        unsafe {
            gl.bind_texture(glow::TEXTURE_2D, Some(texture));
            gl.tex_storage_2d(glow::TEXTURE_2D, 1, glow::RG16F, size as i32, size as i32);
            set_linear_clamp(gl, glow::TEXTURE_2D, false);
            let fbo = gl.create_framebuffer().map_err(RenderError::Gl)?;
            gl.bind_framebuffer(glow::FRAMEBUFFER, Some(fbo));
            gl.framebuffer_texture_2d(
                glow::FRAMEBUFFER,
                glow::COLOR_ATTACHMENT0,
                glow::TEXTURE_2D,
                Some(texture),
                0,
            );
            gl.draw_buffers(&[glow::COLOR_ATTACHMENT0]);
            let status = gl.check_framebuffer_status(glow::FRAMEBUFFER);
            if status != glow::FRAMEBUFFER_COMPLETE {
                gl.delete_framebuffer(fbo);
                return Err(RenderError::Gl(format!(
                    "DFG framebuffer incomplete (0x{status:x})"
                )));
            }
            gl.viewport(0, 0, size as i32, size as i32);
            shader.bind(gl);
            shader.set_vec2(gl, "u_size", Vec2::splat(size as f32));
            shader.set_i32(gl, "u_samples", samples as i32);
            draw_full_screen(gl)?;
            let mut px = vec![0f32; (size * size * 2) as usize];
            gl.pixel_store_i32(glow::PACK_ALIGNMENT, 4);
            let bytes = std::slice::from_raw_parts_mut(px.as_mut_ptr().cast::<u8>(), px.len() * 4);
            gl.bind_texture(glow::TEXTURE_2D, Some(texture));
            gl.get_tex_image(
                glow::TEXTURE_2D,
                0,
                glow::RG,
                glow::FLOAT,
                glow::PixelPackData::Slice(Some(bytes)),
            );
            gl.bind_texture(glow::TEXTURE_2D, None);
            gl.delete_framebuffer(fbo);
            Ok(px.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
        }
    });
    // SAFETY: the texture was created above on the current context and is not used again.
    unsafe { gl.delete_texture(texture) };
    shader.destroy(gl);
    result
}

static DFG_TABLE: OnceLock<Vec<[f32; 2]>> = OnceLock::new();

/// The DFG table ([`DFG_SIZE`]², [`DFG_SAMPLES`] samples), computed on the GPU by the first
/// caller in the process and cached: every later environment (any context) uploads these texels.
pub fn dfg_table(gl: &glow::Context) -> Result<&'static [[f32; 2]], RenderError> {
    if let Some(t) = DFG_TABLE.get() {
        return Ok(t);
    }
    let t = compute_dfg_gpu(gl, DFG_SIZE, DFG_SAMPLES)?;
    Ok(DFG_TABLE.get_or_init(|| t))
}

/// An environment's GL objects.
pub struct Environment {
    pub settings: EnvironmentSettings,
    /// Irradiance / π (before `intensity`), see [`sh9_irradiance`].
    pub sh: [Vec3; 9],
    /// The equirectangular map, RGBA16F, mipmapped (skybox and prefilter source).
    pub source: glow::Texture,
    pub source_size: (u32, u32),
    /// The GGX-prefiltered cube, RGBA16F, [`PREFILTER_LEVELS`] levels.
    pub prefiltered: glow::Texture,
    pub cube_size: u32,
    /// The DFG table, RG16F.
    pub dfg: glow::Texture,
    skybox: Shader,
}

impl Environment {
    /// Loads an equirectangular HDR file (downscaled to at most 2048 texels wide first).
    pub fn load(
        gl: &glow::Context,
        path: &Path,
        settings: EnvironmentSettings,
    ) -> Result<Environment, RenderError> {
        let img = EquirectImage::load(path)?.downscaled(2048);
        log::debug!(
            "environment {} {}×{}",
            path.display(),
            img.width,
            img.height
        );
        Environment::new(gl, &img, settings)
    }

    /// Uploads the map, projects it on SH, prefilters the cube on the GPU and uploads the DFG
    /// table.
    pub fn new(
        gl: &glow::Context,
        img: &EquirectImage,
        settings: EnvironmentSettings,
    ) -> Result<Environment, RenderError> {
        if img.width < 2 || img.height < 1 || img.texels.len() != (img.width * img.height) as usize
        {
            return Err(RenderError::Gl(format!(
                "environment map of {}×{} with {} texels",
                img.width,
                img.height,
                img.texels.len()
            )));
        }
        let sh = sh9_irradiance(img);
        let table = dfg_table(gl)?;
        let skybox = Shader::from_embedded(gl, "ibl_skybox.vert", "ibl_skybox.frag")?;
        let prefilter = Shader::from_embedded(gl, "fullscreen.vert", "ibl_prefilter.frag")?;
        let source = create_texture(gl)?;
        let dfg = create_texture(gl)?;
        let prefiltered = create_texture(gl)?;
        let cube_size = (img.width / 4).clamp(32, 256).next_power_of_two();
        let result = preserving_framebuffer(gl, || -> Result<(), RenderError> {
            // SAFETY: textures created above, filled with slices of the checked sizes.
            unsafe {
                // Source: bottom row first for GL, clamped to what f16 holds.
                let mut rgba = Vec::with_capacity(img.texels.len() * 4);
                for y in (0..img.height).rev() {
                    for x in 0..img.width {
                        let p = img.texels[(y * img.width + x) as usize];
                        rgba.extend(p.iter().map(|c| c.clamp(0.0, F16_MAX)));
                        rgba.push(1.0);
                    }
                }
                let levels = 32 - img.width.max(img.height).leading_zeros();
                gl.bind_texture(glow::TEXTURE_2D, Some(source));
                gl.tex_storage_2d(
                    glow::TEXTURE_2D,
                    levels as i32,
                    glow::RGBA16F,
                    img.width as i32,
                    img.height as i32,
                );
                gl.pixel_store_i32(glow::UNPACK_ALIGNMENT, 4);
                gl.tex_sub_image_2d(
                    glow::TEXTURE_2D,
                    0,
                    0,
                    0,
                    img.width as i32,
                    img.height as i32,
                    glow::RGBA,
                    glow::FLOAT,
                    glow::PixelUnpackData::Slice(Some(f32_bytes(&rgba))),
                );
                gl.generate_mipmap(glow::TEXTURE_2D);
                set_linear_clamp(gl, glow::TEXTURE_2D, true);
                // Longitude wraps.
                gl.tex_parameter_i32(glow::TEXTURE_2D, glow::TEXTURE_WRAP_S, glow::REPEAT as i32);

                // DFG table, from the process cache.
                upload_dfg(gl, dfg, table);

                // Prefiltered cube, one pass per face and level.
                gl.bind_texture(glow::TEXTURE_CUBE_MAP, Some(prefiltered));
                gl.tex_storage_2d(
                    glow::TEXTURE_CUBE_MAP,
                    PREFILTER_LEVELS as i32,
                    glow::RGBA16F,
                    cube_size as i32,
                    cube_size as i32,
                );
                set_linear_clamp(gl, glow::TEXTURE_CUBE_MAP, true);
                gl.tex_parameter_i32(
                    glow::TEXTURE_CUBE_MAP,
                    glow::TEXTURE_MAX_LEVEL,
                    PREFILTER_LEVELS as i32 - 1,
                );
                gl.bind_texture(glow::TEXTURE_CUBE_MAP, None);
                let fbo = gl.create_framebuffer().map_err(RenderError::Gl)?;
                gl.bind_framebuffer(glow::FRAMEBUFFER, Some(fbo));
                prefilter.bind(gl);
                gl.active_texture(glow::TEXTURE0);
                gl.bind_texture(glow::TEXTURE_2D, Some(source));
                prefilter.set_i32(gl, "u_samples", PREFILTER_SAMPLES as i32);
                prefilter.set_f32(
                    gl,
                    "u_source_texel_solid_angle",
                    (4.0 * PI / (img.width * img.height) as f64) as f32,
                );
                for level in 0..PREFILTER_LEVELS {
                    let s = (cube_size >> level).max(1);
                    gl.viewport(0, 0, s as i32, s as i32);
                    prefilter.set_f32(gl, "u_size", s as f32);
                    prefilter.set_f32(
                        gl,
                        "u_roughness",
                        level as f32 / (PREFILTER_LEVELS - 1) as f32,
                    );
                    for face in 0..6u32 {
                        gl.framebuffer_texture_2d(
                            glow::FRAMEBUFFER,
                            glow::COLOR_ATTACHMENT0,
                            glow::TEXTURE_CUBE_MAP_POSITIVE_X + face,
                            Some(prefiltered),
                            level as i32,
                        );
                        let status = gl.check_framebuffer_status(glow::FRAMEBUFFER);
                        if status != glow::FRAMEBUFFER_COMPLETE {
                            gl.delete_framebuffer(fbo);
                            return Err(RenderError::Gl(format!(
                                "prefilter framebuffer incomplete (0x{status:x})"
                            )));
                        }
                        prefilter.set_i32(gl, "u_face", face as i32);
                        draw_full_screen(gl)?;
                    }
                }
                gl.bind_texture(glow::TEXTURE_2D, None);
                gl.delete_framebuffer(fbo);
            }
            Ok(())
        });
        prefilter.destroy(gl);
        let env = Environment {
            settings,
            sh,
            source,
            source_size: (img.width, img.height),
            prefiltered,
            cube_size,
            dfg,
            skybox,
        };
        match result {
            Ok(()) => Ok(env),
            Err(e) => {
                env.destroy(gl);
                Err(e)
            }
        }
    }

    /// Sets the PBR shader's environment uniforms and binds the cube and the table.
    pub fn apply(&self, gl: &glow::Context, s: &Shader, world_from_view: Mat3) {
        s.set_bool(gl, "u_env.present", true);
        s.set_f32(gl, "u_env.intensity", self.settings.intensity);
        s.set_bool(
            gl,
            "u_env.energy_compensation",
            self.settings.energy_compensation,
        );
        s.set_f32(gl, "u_env.max_lod", (PREFILTER_LEVELS - 1) as f32);
        s.set_mat3(gl, "u_env.world_from_view", world_from_view);
        for (i, c) in self.sh.iter().enumerate() {
            s.set_vec3(gl, &format!("u_env.sh[{i}]"), *c);
        }
        // SAFETY: textures of this context, on units the PBR shader declares for them.
        unsafe {
            gl.active_texture(glow::TEXTURE0 + UNIT_PREFILTERED);
            gl.bind_texture(glow::TEXTURE_CUBE_MAP, Some(self.prefiltered));
            gl.active_texture(glow::TEXTURE0 + UNIT_DFG);
            gl.bind_texture(glow::TEXTURE_2D, Some(self.dfg));
            gl.active_texture(glow::TEXTURE0);
        }
    }

    /// Draws the map as the background into the bound framebuffer (no depth test or write).
    pub fn draw_skybox(
        &self,
        gl: &glow::Context,
        view_from_clip: Mat4,
        world_from_view: Mat3,
        exposure: f32,
        output_linear: bool,
    ) -> Result<(), RenderError> {
        let s = &self.skybox;
        s.bind(gl);
        s.set_mat4(gl, "u_view_from_clip", view_from_clip);
        s.set_mat3(gl, "u_world_from_view", world_from_view);
        s.set_f32(gl, "u_intensity", self.settings.intensity);
        s.set_f32(gl, "u_exposure", exposure);
        s.set_bool(gl, "u_output_linear", output_linear);
        // SAFETY: a texture of this context, on the unit the skybox shader reads.
        unsafe {
            gl.active_texture(glow::TEXTURE0);
            gl.bind_texture(glow::TEXTURE_2D, Some(self.source));
            draw_full_screen(gl)?;
            gl.bind_texture(glow::TEXTURE_2D, None);
        }
        Ok(())
    }

    pub fn destroy(&self, gl: &glow::Context) {
        // SAFETY: names this value created on the current context; nothing draws with them after.
        unsafe {
            gl.delete_texture(self.source);
            gl.delete_texture(self.prefiltered);
            gl.delete_texture(self.dfg);
        }
        self.skybox.destroy(gl);
    }
}

fn f32_bytes(v: &[f32]) -> &[u8] {
    // SAFETY: f32 has no padding and u8 has alignment 1.
    unsafe { std::slice::from_raw_parts(v.as_ptr().cast::<u8>(), std::mem::size_of_val(v)) }
}
