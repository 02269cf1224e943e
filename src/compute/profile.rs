//! The profile of a chain's launches: every enqueued command keeps its CL event with the
//! stage it belongs to; [`Profile::finish`] waits and turns the events into milliseconds.

use ocl::core::{self, CommandQueue, Event, ProfilingInfo};
use serde::Serialize;

use super::error::ComputeError;

/// What a profiled command was.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    Laplacian,
    /// The face-normal pass of the two-pass normals.
    FaceNormals,
    /// The vertex-normal launches of one normals recomputation (the gather, or the ring's
    /// fused pass and its irregular list).
    VertexNormals,
    /// Copying the result back into the shared buffer after an odd number of sub-steps.
    CopyBack,
    /// The UV-seam gather.
    Seams,
    /// A kernel a client of the chain enqueued ([`crate::compute::Chain::enqueue_external`]),
    /// by its name.
    External(&'static str),
}

/// Kernel durations from CL profiling events, in milliseconds.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Timings {
    /// One entry per Laplacian sub-step.
    pub laplacian_ms: Vec<f64>,
    /// One entry per normals recomputation: its face-normal pass (0 for layouts without one).
    pub face_normals_ms: Vec<f64>,
    /// One entry per normals recomputation: all its vertex-normal launches.
    pub vertex_normals_ms: Vec<f64>,
    /// Copies back into a shared positions buffer (`Chain::publish`).
    pub copy_back_ms: Vec<f64>,
    /// UV-seam gathers (`Chain::publish`).
    pub seams_ms: Vec<f64>,
    /// Clients' kernels, by name, one entry per launch.
    pub external_ms: Vec<(&'static str, f64)>,
}

impl Timings {
    pub fn clear(&mut self) {
        *self = Timings::default();
    }

    /// One entry per normals recomputation: all its launches.
    pub fn normals_ms(&self) -> Vec<f64> {
        self.face_normals_ms
            .iter()
            .zip(&self.vertex_normals_ms)
            .map(|(a, b)| a + b)
            .collect()
    }

    /// The launches of the client kernel `name`.
    pub fn external(&self, name: &str) -> Vec<f64> {
        self.external_ms
            .iter()
            .filter(|(n, _)| *n == name)
            .map(|(_, ms)| *ms)
            .collect()
    }
}

/// Pending events of one in-order queue and the durations of the finished ones.
#[derive(Default)]
pub struct Profile {
    /// (stage, normals recomputation it belongs to, event).
    pending: Vec<(Stage, u64, Event)>,
    /// The event the next command waits on.
    last: Option<Event>,
    normals_calls: u64,
    pub timings: Timings,
}

/// Events kept before `record` waits for the queue (so a long run does not hold millions).
const MAX_PENDING: usize = 1024;

impl Profile {
    /// The event the next command should wait on.
    pub fn last_event(&self) -> Option<&Event> {
        self.last.as_ref()
    }

    /// Makes the next command wait on `event` (an interop acquire).
    pub fn wait_for(&mut self, event: &Event) {
        self.last = Some(event.clone());
    }

    /// Forgets the last event (after a blocking command).
    pub fn clear_last(&mut self) {
        self.last = None;
    }

    /// Starts a normals recomputation: its launches are summed into one entry.
    pub fn begin_normals(&mut self) -> u64 {
        self.normals_calls += 1;
        self.normals_calls
    }

    /// Keeps `event` for the profile and as what the next command waits on; waits for the
    /// queue every [`MAX_PENDING`] events.
    pub fn record(
        &mut self,
        queue: &CommandQueue,
        stage: Stage,
        event: Event,
    ) -> Result<(), ComputeError> {
        self.pending
            .push((stage, self.normals_calls, event.clone()));
        self.last = Some(event);
        if self.pending.len() >= MAX_PENDING {
            self.finish(queue)?;
        }
        Ok(())
    }

    /// Waits for the queue and moves the finished commands' durations into `timings`.
    pub fn finish(&mut self, queue: &CommandQueue) -> Result<(), ComputeError> {
        core::finish(queue)?;
        // The normals recomputation being summed: (call, face ms, vertex ms).
        let mut group: Option<(u64, f64, f64)> = None;
        let t = &mut self.timings;
        let flush = |g: Option<(u64, f64, f64)>, t: &mut Timings| {
            if let Some((_, f, v)) = g {
                t.face_normals_ms.push(f);
                t.vertex_normals_ms.push(v);
            }
        };
        for (stage, call, ev) in self.pending.drain(..) {
            let t0 = core::get_event_profiling_info(&ev, ProfilingInfo::Start)?.time()?;
            let t1 = core::get_event_profiling_info(&ev, ProfilingInfo::End)?.time()?;
            let ms = t1.saturating_sub(t0) as f64 * 1e-6;
            match stage {
                Stage::Laplacian => t.laplacian_ms.push(ms),
                Stage::CopyBack => t.copy_back_ms.push(ms),
                Stage::Seams => t.seams_ms.push(ms),
                Stage::External(name) => t.external_ms.push((name, ms)),
                Stage::FaceNormals | Stage::VertexNormals => {
                    if group.is_some_and(|g| g.0 != call) {
                        flush(group.take(), t);
                    }
                    let g = group.get_or_insert((call, 0.0, 0.0));
                    if stage == Stage::FaceNormals {
                        g.1 += ms;
                    } else {
                        g.2 += ms;
                    }
                }
            }
        }
        flush(group, t);
        self.last = None;
        Ok(())
    }
}

/// Whether `event`'s command has finished (without waiting).
pub fn is_complete(event: &Event) -> Result<bool, ComputeError> {
    Ok(core::event_is_complete(event)?)
}

/// Waits for `event`'s command.
pub fn wait(event: &Event) -> Result<(), ComputeError> {
    Ok(core::wait_for_event(event)?)
}

/// Median of a sample (NaN when empty); the statistic every report uses.
pub fn median(xs: &[f64]) -> f64 {
    percentile(xs, 0.5)
}

/// Nearest-rank percentile `q` in [0, 1] (NaN when empty).
pub fn percentile(xs: &[f64], q: f64) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let rank = (q * v.len() as f64).ceil() as usize;
    v[rank.clamp(1, v.len()) - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_with_known_inputs() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.0);
        let xs: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&xs, 0.95), 95.0);
        assert_eq!(percentile(&xs, 1.0), 100.0);
        assert!(median(&[]).is_nan());
    }
}
