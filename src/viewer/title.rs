//! The title bar: frame time, the kernels' time and the interop backend, averaged over a
//! short window so the numbers are readable (and `set_title` isn't called every frame).

use std::time::{Duration, Instant};

/// How often the title is refreshed.
pub const REFRESH: Duration = Duration::from_millis(250);
/// How long a note (a refused key, a saved screenshot) stays in the title.
pub const NOTE_DURATION: Duration = Duration::from_secs(3);

/// Frame and kernel times since the last refresh.
#[derive(Debug)]
pub struct FrameStats {
    since: Instant,
    frames: u32,
    frame_ms: f64,
    kernel_ms: f64,
    kernel_frames: u32,
}

/// Averages over one refresh window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Averages {
    pub frame_ms: f64,
    /// `None` when no frame in the window ran the kernels.
    pub kernel_ms: Option<f64>,
}

impl FrameStats {
    pub fn new(now: Instant) -> FrameStats {
        FrameStats {
            since: now,
            frames: 0,
            frame_ms: 0.0,
            kernel_ms: 0.0,
            kernel_frames: 0,
        }
    }

    /// Adds one frame: its wall time and, if smoothing ran, the kernels' time.
    pub fn add(&mut self, frame_ms: f64, kernel_ms: Option<f64>) {
        self.frames += 1;
        self.frame_ms += frame_ms;
        if let Some(k) = kernel_ms {
            self.kernel_ms += k;
            self.kernel_frames += 1;
        }
    }

    /// The averages once [`REFRESH`] has passed (and restarts the window), else `None`.
    pub fn take_if_due(&mut self, now: Instant) -> Option<Averages> {
        if now.duration_since(self.since) < REFRESH || self.frames == 0 {
            return None;
        }
        let a = Averages {
            frame_ms: self.frame_ms / self.frames as f64,
            kernel_ms: (self.kernel_frames > 0).then(|| self.kernel_ms / self.kernel_frames as f64),
        };
        *self = FrameStats::new(now);
        Some(a)
    }
}

/// `pbrcl — bunny | 16.7 ms (60 fps) | kernels 0.42 ms | host-copy | Taubin λ=0.50 …`.
pub fn format_title(scene: &str, a: &Averages, backend: &str, smoothing: &str) -> String {
    let fps = if a.frame_ms > 0.0 {
        1e3 / a.frame_ms
    } else {
        0.0
    };
    let kernels = match a.kernel_ms {
        Some(k) => format!("kernels {k:.2} ms"),
        None => "kernels –".to_string(),
    };
    format!(
        "pbrcl — {scene} | {:.1} ms ({fps:.0} fps) | {kernels} | {backend} | {smoothing} | M: save mesh",
        a.frame_ms
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn averages_over_the_window() {
        let t0 = Instant::now();
        let mut s = FrameStats::new(t0);
        s.add(10.0, None);
        s.add(20.0, Some(1.0));
        assert_eq!(s.take_if_due(t0), None);
        let a = s.take_if_due(t0 + REFRESH).unwrap();
        assert_eq!(a.frame_ms, 15.0);
        assert_eq!(a.kernel_ms, Some(1.0));
        let title = format_title("bunny", &a, "host-copy", "Taubin");
        assert!(title.contains("15.0 ms") && title.contains("kernels 1.00 ms"));
        assert!(title.contains("host-copy"), "{title}");
        assert!(title.contains("M: save mesh"), "{title}");
    }
}
