//! `[settings] shadow_resolution`, `ground`, `ao` and `ao_distance`, checked before anything is loaded
//! (engine/scene_file/validation.rs calls [`parse`], and checks a light's `shadows` itself); errors name the table, the key,
//! the value, what is allowed and the fix (the loader adds the file).

use super::GroundMode;

/// The default map size: 2048² (16 MiB a light), a texel of 1/1000 of the scene's size.
pub const DEFAULT_RESOLUTION: u32 = 2048;
/// Map sizes a scene may ask for; the GL's own GL_MAX_TEXTURE_SIZE is checked when the map
/// is made.
pub const MIN_RESOLUTION: i64 = 16;
pub const MAX_RESOLUTION: i64 = 16384;

/// The frame-wide shadow settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShadowSettings {
    /// Texels along each side of a light's map.
    pub resolution: u32,
    pub ground: GroundMode,
    /// `[settings] ao` and `ao_distance`: screen-space AO (src/render/passes/ssao.rs).
    pub ao: AoSettings,
}

/// Screen-space ambient occlusion, on the ambient/IBL term only. Vertex AO is no mode of it:
/// it is traced in OpenCL by `pbrcl render --vertex-ao RAYS` (src/compute/ao/), and the two
/// multiply when both are on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum AoMode {
    /// No screen-space AO: nothing is allocated and the frame is what it was without it.
    #[default]
    None,
    /// Ground-truth AO (GTAO, Jimenez et al. 2016) from a depth/normal prepass, bilateral blur.
    Ssao,
}

impl AoMode {
    /// The mode `text` names (`[settings] ao`, `render --ao`); the error names the value, what
    /// is allowed and the fix.
    pub fn parse(text: &str) -> anyhow::Result<AoMode> {
        match text {
            "none" => Ok(AoMode::None),
            "ssao" => Ok(AoMode::Ssao),
            "vertex" => anyhow::bail!(
                "ao = \"vertex\": per-vertex AO is traced in OpenCL, not chosen here\n  fix: \
                 use `pbrcl render --vertex-ao 64` (rays a vertex), or ao = \"ssao\""
            ),
            t => anyhow::bail!(
                "ao = {t:?}: allowed \"none\" or \"ssao\"\n  fix: use ao = \"ssao\" \
                 (screen-space AO on the ambient light) or leave it out"
            ),
        }
    }
}

/// The AO radius when a scene gives none: as `--vertex-ao`'s rays, a quarter of the scene
/// bounds' diagonal.
pub const DEFAULT_AO_DISTANCE: f64 = 0.25;

/// Screen-space AO's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AoSettings {
    pub mode: AoMode,
    /// How far occluders count, as a fraction of the diagonal of the drawn items' bounds
    /// (the ground excluded), in (0, 10].
    pub distance: f64,
}

impl Default for AoSettings {
    fn default() -> Self {
        AoSettings {
            mode: AoMode::None,
            distance: DEFAULT_AO_DISTANCE,
        }
    }
}

// `f64` distance: equal only when bit-equal, which is what a settings comparison means.
impl Eq for AoSettings {}

/// `ao_distance` (or `--ao-distance`) checked: finite, in (0, 10].
pub fn check_ao_distance(d: f64) -> anyhow::Result<f64> {
    if d.is_finite() && d > 0.0 && d <= 10.0 {
        Ok(d)
    } else {
        anyhow::bail!(
            "ao_distance = {d}: give a fraction of the scene's bounding-box diagonal in (0, 10]\n  \
             fix: use ao_distance = {DEFAULT_AO_DISTANCE} (the default) or leave it out"
        )
    }
}

impl Default for ShadowSettings {
    fn default() -> Self {
        ShadowSettings {
            resolution: DEFAULT_RESOLUTION,
            ground: GroundMode::None,
            ao: AoSettings::default(),
        }
    }
}

/// `[settings] ao` and `ao_distance` as written (`None`: absent).
#[derive(Clone, Copy, Debug, Default)]
pub struct AoInput<'a> {
    pub mode: Option<&'a str>,
    pub distance: Option<f64>,
}

/// `[settings] shadow_resolution`, `ground`, `ao` and `ao_distance` as written (`None`: absent).
pub fn parse(
    resolution: Option<i64>,
    ground: Option<&str>,
    ao: AoInput,
) -> anyhow::Result<ShadowSettings> {
    let d = ShadowSettings::default();
    let resolution = match resolution {
        None => d.resolution,
        Some(r) if (MIN_RESOLUTION..=MAX_RESOLUTION).contains(&r) => r as u32,
        Some(r) => anyhow::bail!(
            "[settings] shadow_resolution = {r}: allowed {MIN_RESOLUTION} to {MAX_RESOLUTION} \
             texels a side\n  fix: use shadow_resolution = {DEFAULT_RESOLUTION} (the default; \
             4096 for sharper shadows, 16 MiB × 4 a light)"
        ),
    };
    let ground = match ground {
        None => d.ground,
        Some(g) => GroundMode::parse(g).ok_or_else(|| {
            anyhow::anyhow!(
                "[settings] ground = {g:?}: allowed \"none\", \"shadow\" or \"tile\"\n  fix: use \
                 ground = \"shadow\" (a shadow catcher over the background) or \"tile\" (a \
                 tiled floor), or leave it out"
            )
        })?,
    };
    let ao = AoSettings {
        mode: match ao.mode {
            None => AoMode::None,
            Some(m) => AoMode::parse(m).map_err(|e| anyhow::anyhow!("[settings] {e}"))?,
        },
        distance: match ao.distance {
            None => DEFAULT_AO_DISTANCE,
            Some(d) => check_ao_distance(d).map_err(|e| anyhow::anyhow!("[settings] {e}"))?,
        },
    };
    Ok(ShadowSettings {
        resolution,
        ground,
        ao,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_values_name_key_value_and_fix() {
        for r in [0, 15, 100_000, -3] {
            let e = parse(Some(r), None, AoInput::default())
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("shadow_resolution") && e.contains(&r.to_string()) && e.contains("fix:"),
                "{e}"
            );
        }
        let e = parse(None, Some("grass"), AoInput::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("ground") && e.contains("\"grass\"") && e.contains("fix:"),
            "{e}"
        );
        let ao = |mode, distance| AoInput { mode, distance };
        assert_eq!(
            parse(Some(16), Some("tile"), ao(Some("ssao"), Some(0.5)))
                .unwrap()
                .ao,
            AoSettings {
                mode: AoMode::Ssao,
                distance: 0.5
            }
        );
        assert_eq!(
            parse(None, None, AoInput::default()).unwrap(),
            ShadowSettings::default()
        );
        for (m, want) in [
            ("hbao", "allowed"),
            ("vertex", "--vertex-ao"),
            ("", "allowed"),
        ] {
            let e = parse(None, None, ao(Some(m), None))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(&format!("ao = {m:?}")) && e.contains(want) && e.contains("fix:"),
                "{e}"
            );
        }
        for d in [0.0, -1.0, 11.0, f64::NAN, f64::INFINITY] {
            let e = parse(None, None, ao(None, Some(d)))
                .unwrap_err()
                .to_string();
            assert!(e.contains("ao_distance") && e.contains("fix:"), "{e}");
        }
    }
}
