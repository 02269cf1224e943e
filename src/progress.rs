//! Progress on the terminal for anything that takes over a second: a bar for counted work
//! (iterations, frames, runs), a spinner for a stage that cannot count (reading a file).
//!
//! Silent unless stderr is a terminal, and silent after [`set_quiet`] (`--json`): output
//! that scripts read never carries escape codes. Nothing is drawn in the first second, so
//! quick commands print exactly what they printed before.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// How long work runs before its progress appears.
pub const DELAY: Duration = Duration::from_secs(1);

static QUIET: AtomicBool = AtomicBool::new(false);

/// Turns all progress off for this process (`--json`, or a caller that prints its own).
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, Ordering::Relaxed);
}

/// Whether progress would be drawn: stderr is a terminal and nobody asked for quiet.
pub fn enabled() -> bool {
    !QUIET.load(Ordering::Relaxed) && std::io::stderr().is_terminal()
}

/// A bar over `len` units of counted work; hidden until [`DELAY`] has passed.
pub struct Bar {
    bar: Option<ProgressBar>,
    start: Instant,
    shown: bool,
}

impl Bar {
    /// A bar for `len` units of `what` (e.g. "iterations").
    pub fn new(len: u64, what: &str) -> Bar {
        let bar = enabled().then(|| {
            let b = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::hidden());
            b.set_style(
                ProgressStyle::with_template(
                    "{msg} [{bar:30}] {pos}/{len} ({elapsed}, ~{eta} left)",
                )
                .expect("static template")
                .progress_chars("=> "),
            );
            b.set_message(what.to_string());
            b
        });
        Bar {
            bar,
            start: Instant::now(),
            shown: false,
        }
    }

    /// Whether anything can be drawn (callers that must sync to report skip it otherwise).
    pub fn is_live(&self) -> bool {
        self.bar.is_some()
    }

    /// `done` units are finished.
    pub fn set(&mut self, done: u64) {
        if let Some(b) = &self.bar {
            if !self.shown && self.start.elapsed() >= DELAY {
                b.set_draw_target(ProgressDrawTarget::stderr());
                self.shown = true;
            }
            b.set_position(done);
        }
    }

    /// Clears the bar (the command's own output follows).
    pub fn finish(self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// A spinner naming a stage, drawn from a helper thread once the stage has run [`DELAY`];
/// cleared when dropped.
pub struct Spinner {
    stop: Option<mpsc::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl Spinner {
    pub fn new(what: &str) -> Spinner {
        if !enabled() {
            return Spinner {
                stop: None,
                thread: None,
            };
        }
        let (tx, rx) = mpsc::channel::<()>();
        // A path in the label (`reading NAME`) may hold terminal escapes: shown escaped.
        let what = crate::params::printable(what);
        let thread = std::thread::spawn(move || {
            if rx.recv_timeout(DELAY).is_ok() {
                return;
            }
            let s = ProgressBar::new_spinner();
            s.set_style(
                ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
                    .expect("static template"),
            );
            s.set_message(what);
            s.enable_steady_tick(Duration::from_millis(120));
            // Until the stage ends (a message, or the sender dropped).
            let _ = rx.recv();
            s.finish_and_clear();
        });
        Spinner {
            stop: Some(tx),
            thread: Some(thread),
        }
    }
}

impl Drop for Spinner {
    fn drop(&mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Runs `f` under a [`Spinner`] naming it.
pub fn stage<T>(what: &str, f: impl FnOnce() -> T) -> T {
    let _s = Spinner::new(what);
    f()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quiet_turns_progress_off_and_an_off_bar_counts_silently() {
        set_quiet(true);
        assert!(!enabled());
        let mut b = Bar::new(10, "iterations");
        assert!(!b.is_live(), "a quiet process draws no bar");
        b.set(5);
        b.finish();
        // A quiet spinner starts no thread and hands the stage's value through.
        assert!(Spinner::new("nothing").thread.is_none());
        assert_eq!(stage("nothing", || 7), 7);
        set_quiet(false);
    }
}
