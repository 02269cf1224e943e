//! Where `pbrcl render`'s wall time goes, start to file: contiguous stages (each closes where
//! the next begins), so what the line names adds up to the command's time and a slow step
//! has a name (issue 26 item 3; the smoothing set-up has its own table a mesh).

use std::time::Instant;

use pbrcl::smoothing::fmt_ms;

/// Stages closed by [`RenderStages::mark`], in order.
pub struct RenderStages {
    start: Instant,
    last: Instant,
    stages: Vec<(&'static str, f64)>,
}

impl RenderStages {
    /// Starts the clock (the first stage runs from here).
    pub fn start() -> RenderStages {
        let now = Instant::now();
        RenderStages {
            start: now,
            last: now,
            stages: Vec::new(),
        }
    }

    /// Closes the stage that ran since the previous mark as `name`.
    pub fn mark(&mut self, name: &'static str) {
        let now = Instant::now();
        self.stages
            .push((name, now.duration_since(self.last).as_secs_f64() * 1e3));
        self.last = now;
    }

    /// `stages: GL context 120 ms, …, total 1.52 s` (stages under 0.5 ms are left out of the
    /// line, not of the total).
    pub fn line(&self) -> String {
        let total = self.start.elapsed().as_secs_f64() * 1e3;
        let mut parts: Vec<String> = self
            .stages
            .iter()
            .filter(|(_, ms)| *ms >= 0.5)
            .map(|(name, ms)| format!("{name} {}", fmt_ms(*ms)))
            .collect();
        parts.push(format!("total {}", fmt_ms(total)));
        format!("stages: {}", parts.join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_are_contiguous_and_named_in_order() {
        let mut s = RenderStages::start();
        std::thread::sleep(std::time::Duration::from_millis(3));
        s.mark("first");
        s.mark("empty");
        std::thread::sleep(std::time::Duration::from_millis(2));
        s.mark("second");
        let line = s.line();
        assert!(line.starts_with("stages: first "), "{line}");
        assert!(!line.contains("empty"), "a 0 ms stage is left out: {line}");
        let named: f64 = s.stages.iter().map(|(_, ms)| ms).sum();
        assert!(named >= 5.0, "{named}");
        assert!(s
            .stages
            .iter()
            .map(|(n, _)| *n)
            .eq(["first", "empty", "second"]));
    }
}
