//! `[settings] shadow_resolution` and `ground`, checked before anything is loaded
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
}

impl Default for ShadowSettings {
    fn default() -> Self {
        ShadowSettings {
            resolution: DEFAULT_RESOLUTION,
            ground: GroundMode::None,
        }
    }
}

/// `[settings] shadow_resolution` and `ground` as written (`None`: absent).
pub fn parse(resolution: Option<i64>, ground: Option<&str>) -> anyhow::Result<ShadowSettings> {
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
    Ok(ShadowSettings { resolution, ground })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_values_name_key_value_and_fix() {
        for r in [0, 15, 100_000, -3] {
            let e = parse(Some(r), None).unwrap_err().to_string();
            assert!(
                e.contains("shadow_resolution") && e.contains(&r.to_string()) && e.contains("fix:"),
                "{e}"
            );
        }
        let e = parse(None, Some("grass")).unwrap_err().to_string();
        assert!(
            e.contains("ground") && e.contains("\"grass\"") && e.contains("fix:"),
            "{e}"
        );
        assert_eq!(parse(Some(16), Some("tile")).unwrap().resolution, 16);
        assert_eq!(parse(None, None).unwrap(), ShadowSettings::default());
    }
}
