//! What a frame of user kernels runs at ([`Clock`]) and reports ([`FrameReport`]: the
//! kernels' times and the ones stopped, with why).

use serde::{Deserialize, Serialize};

/// The clock a frame runs at.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    pub frame: u32,
    pub time: f32,
    pub dt: f32,
}

impl Clock {
    /// Frame `frame` at a fixed 60 Hz (headless runs: reproducible).
    pub fn fixed(frame: u32) -> Clock {
        Clock {
            frame,
            time: frame as f32 / 60.0,
            dt: 1.0 / 60.0,
        }
    }
}

/// Why a kernel was stopped.
#[derive(Clone, Debug, PartialEq)]
pub enum Stopped {
    /// It wrote NaN/Inf at `vertex` (the frame was rolled back).
    NonFinite { vertex: u32 },
    /// One launch took `ms` > `max_ms`.
    TooSlow { ms: f64, max_ms: f64 },
    /// A rebuild failed; the previous program keeps running (not stopped).
    Launch(String),
    /// Its first frame differed from the trial process' (stopped), or a reload failed its
    /// trial (the previous program keeps running, not stopped).
    Trial(String),
}

/// A stopped kernel: which, why, as the message the user sees.
#[derive(Clone, Debug, PartialEq)]
pub struct StageFailure {
    pub stage: usize,
    pub why: Stopped,
    pub message: String,
}

/// What one frame did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameReport {
    /// CL-event ms of each running kernel (entry name, ms), in order.
    pub kernel_ms: Vec<(String, f64)>,
    /// CL-event ms of the host's own work: snapshots, normals, scans, pack, seams.
    pub support_ms: f64,
    /// CL-event ms of the Laplacian sub-steps the chain ran before the kernels this frame
    /// (a smoothing client's, [`crate::engine::components::UserCompute::with_smoothing`]);
    /// not in `support_ms`.
    pub laplacian_ms: f64,
    /// How many sub-steps that was.
    pub sub_steps: usize,
    /// CL-event ms of the chain's normals passes this frame (the smoothing's and the
    /// kernels' `normals = true`); part of `support_ms`.
    pub normals_ms: f64,
    /// Kernels stopped this frame.
    pub failures: Vec<StageFailure>,
    /// The field's range this frame (finite min, max), when a kernel has a field.
    pub field_range: Option<[f32; 2]>,
}

impl FrameReport {
    pub fn kernels_total_ms(&self) -> f64 {
        self.kernel_ms.iter().map(|(_, m)| m).sum()
    }
}
