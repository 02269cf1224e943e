//! What a GL context allows a frame (its size and sample limits), and why a frame size or a
//! framebuffer cannot be had: queried here, beside the context, so that the window and the
//! renderer both read them without the context importing the renderer.

use glow::HasContext;

/// Why a frame size or a framebuffer cannot be had on this GL. The CLI adds the fix in
/// terms of its flags where the size came from one (`--width`, `--samples`).
#[derive(Debug, thiserror::Error)]
pub enum TargetError {
    #[error(
        "{width}×{height} px: this GL allows 1 to {} px wide and 1 to {} px high \
         (GL_MAX_RENDERBUFFER_SIZE {}, GL_MAX_TEXTURE_SIZE {}, GL_MAX_VIEWPORT_DIMS {}×{})",
        limits.max_size().0,
        limits.max_size().1,
        limits.max_renderbuffer_size,
        limits.max_texture_size,
        limits.max_viewport_dims.0,
        limits.max_viewport_dims.1
    )]
    Size {
        width: u32,
        height: u32,
        limits: SizeLimits,
    },
    #[error("{samples} MSAA samples: this GL allows 1 (off) to {max} (GL_MAX_SAMPLES)")]
    Samples { samples: u32, max: u32 },
    #[error("framebuffer size {width}×{height}: both must be at least 1")]
    Empty { width: u32, height: u32 },
    /// The driver refused the storage: `bytes` in all (see `render::core::target::incomplete`). The CLI adds the
    /// fix (a smaller size or fewer samples, in its flags).
    #[error(
        "{what} of {width}×{height} px with {samples} sample(s) is incomplete (status \
         0x{status:x}{}): it needs about {:.1} GiB, more than the driver gives one buffer \
         or has free",
        if *out_of_memory { ", GL_OUT_OF_MEMORY" } else { "" },
        *bytes as f64 / (1u64 << 30) as f64
    )]
    Incomplete {
        what: String,
        width: u32,
        height: u32,
        samples: u32,
        status: u32,
        out_of_memory: bool,
        bytes: u64,
    },
    /// A GL object the driver would not create (glow's message).
    #[error("{0}")]
    Gl(String),
    #[error("no depth buffer")]
    NoDepth,
}

impl From<String> for TargetError {
    /// glow's `create_*` calls fail with a `String`.
    fn from(message: String) -> Self {
        TargetError::Gl(message)
    }
}

/// What this GL context allows a frame: the renderer draws into renderbuffers and the
/// post pass's HDR texture through a viewport, so all four limits apply.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SizeLimits {
    pub max_renderbuffer_size: u32,
    pub max_texture_size: u32,
    pub max_viewport_dims: (u32, u32),
    pub max_samples: u32,
}

impl SizeLimits {
    pub fn query(gl: &glow::Context) -> SizeLimits {
        let mut vp = [0i32; 2];
        // SAFETY: plain queries on the current context; MAX_VIEWPORT_DIMS writes two ints.
        unsafe {
            gl.get_parameter_i32_slice(glow::MAX_VIEWPORT_DIMS, &mut vp);
            SizeLimits {
                max_renderbuffer_size: gl.get_parameter_i32(glow::MAX_RENDERBUFFER_SIZE).max(0)
                    as u32,
                max_texture_size: gl.get_parameter_i32(glow::MAX_TEXTURE_SIZE).max(0) as u32,
                max_viewport_dims: (vp[0].max(0) as u32, vp[1].max(0) as u32),
                max_samples: gl.get_parameter_i32(glow::MAX_SAMPLES).max(1) as u32,
            }
        }
    }

    /// The largest width and height a frame may have here.
    pub fn max_size(&self) -> (u32, u32) {
        let side = self.max_renderbuffer_size.min(self.max_texture_size);
        (
            side.min(self.max_viewport_dims.0),
            side.min(self.max_viewport_dims.1),
        )
    }

    /// `width`×`height` against [`SizeLimits::max_size`]; the message names the limits.
    pub fn check_size(&self, width: u32, height: u32) -> Result<(), TargetError> {
        let (mw, mh) = self.max_size();
        if (1..=mw).contains(&width) && (1..=mh).contains(&height) {
            return Ok(());
        }
        Err(TargetError::Size {
            width,
            height,
            limits: *self,
        })
    }

    /// `samples` (1 = no MSAA) against GL_MAX_SAMPLES.
    pub fn check_samples(&self, samples: u32) -> Result<(), TargetError> {
        if (1..=self.max_samples).contains(&samples) {
            return Ok(());
        }
        Err(TargetError::Samples {
            samples,
            max: self.max_samples,
        })
    }
}
