//! The frame loop every front end drives: a frame is **update → compute → render → present**,
//! in that order, always.
//!
//! A front end says what each phase does ([`FrameStages`]); the loop owns their order, the
//! clock and the timing of each phase ([`PhaseTimes`]). The viewer presents by swapping the
//! window's buffers, `bench frame` and its user-kernel phase "present" by finishing GL (the
//! read-back point of a headless frame); `render` and `compute` run compute-only frames
//! ([`FrameLoop::compute_only`]: no render, no present), `compute` with no GL context at all,
//! `render` before its one picture. The benchmarks read their phases' times from here instead
//! of wrapping their own clocks around a copy of the loop.
//!
//! The shape is the wgpu examples' (a trait with the per-frame hooks, a framework that calls
//! them), without the event loop in it: the viewer calls [`FrameLoop::frame`] from its
//! `RedrawRequested`, the headless callers [`FrameLoop::run`].

use std::time::Instant;

/// The fixed step of a headless frame (s): 60 Hz, what `render --frames` and the benchmarks
/// advance the scene by.
pub const HEADLESS_DT: f64 = 1.0 / 60.0;

/// What a front end does in each phase of a frame. Only `compute` is required.
pub trait FrameStages {
    /// Input and scene time: controls applied, the scene's components updated.
    fn update(&mut self, _frame: &FrameInfo) -> anyhow::Result<()> {
        Ok(())
    }
    /// The frame's OpenCL work: smoothing, user kernels.
    fn compute(&mut self, frame: &FrameInfo) -> anyhow::Result<()>;
    /// Drawing into the target; not called in compute-only mode.
    fn render(&mut self, _frame: &FrameInfo) -> anyhow::Result<()> {
        Ok(())
    }
    /// Swapping the window's buffers, or finishing GL and reading back headless; not called
    /// in compute-only mode.
    fn present(&mut self, _frame: &FrameInfo) -> anyhow::Result<()> {
        Ok(())
    }
}

/// Stages that only compute, from a closure: the frames of `compute` and those `render` runs
/// before its picture.
pub struct ComputeOnly<F>(pub F);

impl<F: FnMut(&FrameInfo) -> anyhow::Result<()>> FrameStages for ComputeOnly<F> {
    fn compute(&mut self, frame: &FrameInfo) -> anyhow::Result<()> {
        (self.0)(frame)
    }
}

/// The frame being run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameInfo {
    /// 0 for the first frame this loop runs.
    pub index: u32,
    /// Seconds since the previous frame: the fixed step headless, the wall time between
    /// frame starts in a window (0 for the first).
    pub dt: f64,
}

/// Host wall ms of each phase of one frame, and of the whole frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhaseTimes {
    pub update_ms: f64,
    pub compute_ms: f64,
    pub render_ms: f64,
    pub present_ms: f64,
    /// Start of `update` to the end of the last phase run.
    pub wall_ms: f64,
}

/// How the loop advances time.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Clock {
    /// The same step (s) every frame: reproducible headless runs.
    Fixed(f64),
    /// The time between frame starts: a window.
    Wall,
}

/// The loop's state: its clock, which phases run, how many frames have run. `Copy`, so a
/// caller can hold it next to the state its stages borrow.
#[derive(Clone, Copy, Debug)]
pub struct FrameLoop {
    clock: Clock,
    /// Whether render and present run.
    draws: bool,
    frames: u32,
    last_start: Option<Instant>,
}

impl FrameLoop {
    /// A window's loop: wall-clock time, every phase.
    pub fn windowed() -> FrameLoop {
        FrameLoop::new(Clock::Wall, true)
    }

    /// A headless loop that draws every frame at the fixed 60 Hz step (the benchmarks).
    pub fn headless() -> FrameLoop {
        FrameLoop::new(Clock::Fixed(HEADLESS_DT), true)
    }

    /// Update and compute only, at the fixed step: `compute` (no GL) and `render`'s frames
    /// before its picture.
    pub fn compute_only() -> FrameLoop {
        FrameLoop::new(Clock::Fixed(HEADLESS_DT), false)
    }

    fn new(clock: Clock, draws: bool) -> FrameLoop {
        FrameLoop {
            clock,
            draws,
            frames: 0,
            last_start: None,
        }
    }

    /// Frames run so far.
    pub fn frames(&self) -> u32 {
        self.frames
    }

    /// A frame not run (a minimised window): its time passes, so the next frame's `dt` does
    /// not span the pause.
    pub fn skip(&mut self) {
        self.last_start = Some(Instant::now());
    }

    /// Runs one frame's phases in order; the first error stops the frame (and is not counted
    /// as one).
    pub fn frame<S: FrameStages + ?Sized>(&mut self, stages: &mut S) -> anyhow::Result<PhaseTimes> {
        let start = Instant::now();
        let dt = match self.clock {
            Clock::Fixed(dt) => dt,
            Clock::Wall => self
                .last_start
                .map_or(0.0, |t| start.duration_since(t).as_secs_f64()),
        };
        self.last_start = Some(start);
        let info = FrameInfo {
            index: self.frames,
            dt,
        };
        let mut mark = start;
        let mut lap = || {
            let now = Instant::now();
            let ms = now.duration_since(mark).as_secs_f64() * 1e3;
            mark = now;
            ms
        };
        let mut times = PhaseTimes::default();
        stages.update(&info)?;
        times.update_ms = lap();
        stages.compute(&info)?;
        times.compute_ms = lap();
        if self.draws {
            stages.render(&info)?;
            times.render_ms = lap();
            stages.present(&info)?;
            times.present_ms = lap();
        }
        times.wall_ms = start.elapsed().as_secs_f64() * 1e3;
        self.frames += 1;
        Ok(times)
    }

    /// `n` frames; `each` runs after every one with its index and times (samples, a progress
    /// bar). The first error stops the run.
    pub fn run<S: FrameStages + ?Sized>(
        &mut self,
        stages: &mut S,
        n: usize,
        mut each: impl FnMut(&mut S, u32, &PhaseTimes) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        for _ in 0..n {
            let index = self.frames;
            let times = self.frame(stages)?;
            each(stages, index, &times)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
