use super::{FrameInfo, FrameLoop, FrameStages, HEADLESS_DT};

/// Records which phase ran in which frame, and fails `compute` at frame `fail_at`.
#[derive(Default)]
struct Log {
    calls: Vec<(&'static str, u32)>,
    dts: Vec<f64>,
    fail_at: Option<u32>,
}

impl FrameStages for Log {
    fn update(&mut self, f: &FrameInfo) -> anyhow::Result<()> {
        self.calls.push(("update", f.index));
        self.dts.push(f.dt);
        Ok(())
    }
    fn compute(&mut self, f: &FrameInfo) -> anyhow::Result<()> {
        if self.fail_at == Some(f.index) {
            anyhow::bail!("compute failed at frame {}", f.index);
        }
        self.calls.push(("compute", f.index));
        Ok(())
    }
    fn render(&mut self, f: &FrameInfo) -> anyhow::Result<()> {
        self.calls.push(("render", f.index));
        Ok(())
    }
    fn present(&mut self, f: &FrameInfo) -> anyhow::Result<()> {
        self.calls.push(("present", f.index));
        Ok(())
    }
}

#[test]
fn headless_frames_run_every_phase_in_order_at_the_fixed_step() {
    let mut log = Log::default();
    let mut lp = FrameLoop::headless();
    let mut seen = Vec::new();
    lp.run(&mut log, 2, |_, i, t| {
        assert!(t.wall_ms >= t.update_ms + t.compute_ms + t.render_ms);
        seen.push(i);
        Ok(())
    })
    .unwrap();
    let phases = ["update", "compute", "render", "present"];
    let want: Vec<_> = (0..2)
        .flat_map(|f| phases.iter().map(move |p| (*p, f)))
        .collect();
    assert_eq!(log.calls, want);
    assert_eq!(seen, [0, 1]);
    assert_eq!(log.dts, [HEADLESS_DT, HEADLESS_DT]);
    assert_eq!(lp.frames(), 2);
}

#[test]
fn compute_only_frames_never_render_or_present() {
    let mut log = Log::default();
    let mut lp = FrameLoop::compute_only();
    lp.run(&mut log, 3, |_, _, t| {
        assert_eq!((t.render_ms, t.present_ms), (0.0, 0.0));
        Ok(())
    })
    .unwrap();
    assert!(log
        .calls
        .iter()
        .all(|(p, _)| *p == "update" || *p == "compute"));
    assert_eq!(log.calls.len(), 6);
}

#[test]
fn a_failed_phase_stops_the_run_and_is_not_counted() {
    let mut log = Log {
        fail_at: Some(1),
        ..Log::default()
    };
    let mut lp = FrameLoop::headless();
    let e = lp.run(&mut log, 5, |_, _, _| Ok(())).unwrap_err();
    assert_eq!(e.to_string(), "compute failed at frame 1");
    assert_eq!(lp.frames(), 1);
    // Frame 1 updated, then stopped: no render of it.
    assert_eq!(log.calls.last(), Some(&("update", 1)));
}

#[test]
fn a_window_frame_s_dt_is_the_time_since_the_last_start() {
    let mut log = Log::default();
    let mut lp = FrameLoop::windowed();
    lp.frame(&mut log).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(20));
    lp.frame(&mut log).unwrap();
    assert_eq!(log.dts[0], 0.0);
    assert!(log.dts[1] >= 0.02, "{:?}", log.dts);
    // A skipped frame restarts the interval.
    std::thread::sleep(std::time::Duration::from_millis(20));
    lp.skip();
    lp.frame(&mut log).unwrap();
    assert!(log.dts[2] < 0.02, "{:?}", log.dts);
}
