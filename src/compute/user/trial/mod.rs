//! The first frame of a new or reloaded user kernel on a CPU OpenCL device runs in a trial
//! process first (issue 24 item 2): CPU OpenCL has no memory protection, so a kernel that
//! writes out of bounds (`positions[i + 100000000]`), or overflows a worker's stack, takes
//! the whole program down, GL context, unsaved output and all. The trial is the program
//! itself re-executed ([`std::env::current_exe`], the hidden `__trial-frame` command: plain
//! OpenCL, no GL, no fork of a process with OpenCL threads) on a copy of the buffers, with
//! canaries around them ([`crate::compute::guard`]). Its verdict:
//!
//! * a signal (SIGSEGV, SIGABRT from a corrupted heap, …): [`UserKernelError::Trial`]
//!   naming the kernel, its file and the signal; the caller keeps the previous program;
//! * a write in a canary: the same, naming the buffer and how far past its end;
//! * still running at the watchdog's budget: killed, [`UserKernelError::Hung`];
//! * passed: the state after its frame, which the caller compares with its own first frame
//!   (a kernel whose writes stray into memory it does not own gives different results).
//!
//! Only the binary turns trials on ([`enable`]); a library user (the tests) runs without.

mod child;
pub mod wire;

use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

pub use child::{before_stage, serve};
use wire::{FrameJob, Header, Job, Setup, State};

use super::UserKernelError;

/// The hidden subcommand the trial process runs.
pub const COMMAND: &str = "__trial-frame";
/// Longest a trial process may take to start and build its kernels.
const BUILD_LIMIT: Duration = Duration::from_secs(120);

static EXE: OnceLock<PathBuf> = OnceLock::new();

/// Turns trials on for this process: `exe` is the program, run as `exe __trial-frame`.
pub fn enable(exe: PathBuf) {
    let _ = EXE.set(exe);
}

/// The program trials run, when they are on.
pub fn program() -> Option<&'static PathBuf> {
    EXE.get()
}

/// A message from the trial process (stdout lines, see [`child`]).
enum Msg {
    Built,
    Stage(usize),
    Fail(String),
    Result(State),
}

/// A trial process started on its kernels ([`Header`]: spawned as soon as the parent knows
/// its device, so the process' start-up, context and builds overlap the parent's reading
/// and set-up), then given the mesh ([`Pending::send_mesh`]), its frame not sent yet.
/// [`Pending::finish`] sends the frame and waits for the verdict; dropped unfinished, the
/// process is killed.
pub struct Pending {
    proc: std::process::Child,
    started: Instant,
    /// Messages to write on the child's stdin, in order; dropping it closes the stdin.
    to_child: Option<mpsc::Sender<Vec<u8>>>,
    writer: Option<std::thread::JoinHandle<()>>,
    reader: Option<std::thread::JoinHandle<()>>,
    errors: Option<std::thread::JoinHandle<String>>,
    rx: mpsc::Receiver<Msg>,
    header: Header,
    mesh_sent: bool,
}

impl Pending {
    /// Starts a trial process on `setup` (kernels and mesh at once).
    pub fn start_setup(setup: &Setup) -> Option<Pending> {
        let mut p = Pending::start(&setup.header)?;
        p.send_mesh(&setup.rest_positions, &setup.triangles);
        Some(p)
    }

    /// Sends the mesh: rest positions (welded, w = 1) and triangles in the parent's face
    /// order. A failure to send shows at [`Pending::finish`] (the process has ended).
    pub fn send_mesh(&mut self, rest_positions: &[[f32; 4]], triangles: &[[u32; 3]]) {
        let mut bytes = Vec::new();
        if Setup::write_mesh(&mut bytes, rest_positions, triangles).is_ok() {
            if let Some(tx) = &self.to_child {
                let _ = tx.send(bytes);
            }
        }
        self.mesh_sent = true;
    }

    /// Starts a trial process on the kernels of `header`; [`Pending::send_mesh`] follows.
    /// `None`: trials are off, or the process could not start (said in the log; the frame
    /// then runs unchecked).
    pub fn start(header: &Header) -> Option<Pending> {
        let exe = program()?;
        let started = Instant::now();
        let spawned = Command::new(exe)
            .arg(COMMAND)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn();
        let mut proc = match spawned {
            Ok(p) => p,
            Err(e) => {
                log::warn!(
                    "{}: cannot start a trial process ({e}); the kernels' first frame runs unchecked",
                    exe.display()
                );
                return None;
            }
        };
        let (Some(mut stdin), Some(stdout), Some(mut stderr)) =
            (proc.stdin.take(), proc.stdout.take(), proc.stderr.take())
        else {
            let _ = proc.kill();
            let _ = proc.wait();
            return None;
        };
        let mut bytes = Vec::new();
        if let Err(e) = header.write(&mut bytes) {
            log::warn!("a trial's set-up: {e}; the kernels' first frame runs unchecked");
            let _ = proc.kill();
            let _ = proc.wait();
            return None;
        }
        // Writes and reads on threads: a message can exceed a pipe's buffer while the
        // child talks.
        let (tx, messages) = mpsc::channel::<Vec<u8>>();
        let _ = tx.send(bytes);
        let writer = std::thread::spawn(move || {
            for m in messages {
                if std::io::Write::write_all(&mut stdin, &m).is_err() {
                    return;
                }
            }
        });
        let errors = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = stderr.read_to_string(&mut s);
            s
        });
        let (mtx, rx) = mpsc::channel();
        let reader = std::thread::spawn(move || read_messages(stdout, mtx));
        Some(Pending {
            proc,
            started,
            to_child: Some(tx),
            writer: Some(writer),
            reader: Some(reader),
            errors: Some(errors),
            rx,
            header: header.clone(),
            mesh_sent: false,
        })
    }

    /// Whether this trial was set up for kernels `specs` with texts `texts`.
    pub fn is_for(&self, specs: &[super::UserKernelSpec], texts: &[String]) -> bool {
        self.mesh_sent && self.header.specs == specs && self.header.texts == texts
    }

    /// Sends `frame` and waits for the verdict. `Ok(None)`: no verdict (the process ended
    /// without one: said in the log); `Ok(Some(state))`: it passed, with the state after
    /// it; `Err`: the kernel is refused, the message names it. `budget_ms`: the frame's
    /// watchdog; `rest_positions`: the mesh's, as sent ([`Pending::send_mesh`]).
    pub fn finish(
        mut self,
        frame: &FrameJob,
        rest_positions: &[[f32; 4]],
        budget_ms: f64,
    ) -> Result<Option<State>, UserKernelError> {
        let sent = Instant::now();
        let mut bytes = Vec::new();
        frame.write(&mut bytes, rest_positions).map_err(trial_io)?;
        if let Some(tx) = self.to_child.take() {
            // A child that already ended (a failed build) has closed its stdin: its
            // message says why, below.
            let _ = tx.send(bytes);
        }
        let t = self.started;
        let (mut frame_start, mut stage, mut fail, mut result) = (None, 0, None, None);
        let timed_out = loop {
            match self.rx.recv_timeout(Duration::from_millis(5)) {
                Ok(Msg::Built) => frame_start = Some(Instant::now()),
                Ok(Msg::Stage(k)) => stage = k,
                Ok(Msg::Fail(m)) => fail = Some(m),
                Ok(Msg::Result(s)) => result = Some(s),
                Err(mpsc::RecvTimeoutError::Disconnected) => break None,
                Err(mpsc::RecvTimeoutError::Timeout) => {}
            }
            let over = match frame_start {
                Some(f) => f.elapsed().as_secs_f64() * 1e3 > budget_ms,
                None => t.elapsed() > BUILD_LIMIT,
            };
            if over {
                break Some(frame_start.map(|f| f.elapsed().as_secs_f64()));
            }
        };
        if timed_out.is_some() {
            // This process's own child, by its handle.
            let _ = self.proc.kill();
        }
        let status = self.proc.wait().map_err(trial_io)?;
        let stderr = self.join_threads();
        // The wait is what the user sees: the rest overlapped the parent's set-up.
        log::info!(
            "trial of the first frame: {:.0} ms waited for, {:.0} ms since the process started",
            sent.elapsed().as_secs_f64() * 1e3,
            t.elapsed().as_secs_f64() * 1e3
        );
        let specs = &self.header.specs;
        let spec = |k: usize| &specs[k.min(specs.len() - 1)];
        let named = |k: usize| {
            let s = spec(k);
            (
                crate::params::printable(&s.path.display().to_string()),
                frame
                    .header
                    .entries
                    .get(k)
                    .cloned()
                    .or_else(|| s.entry.clone())
                    .unwrap_or_else(|| "(its kernel)".into()),
            )
        };
        match timed_out {
            Some(Some(seconds)) => {
                let (path, entry) = named(stage);
                return Err(UserKernelError::Hung {
                    path,
                    entry,
                    seconds,
                    frame: frame.header.clock.frame,
                });
            }
            Some(None) => {
                return Err(UserKernelError::Trial(format!(
                    "the trial process of the kernels' first frame did not start in {} s\n  fix: check the machine's load, or report this",
                    BUILD_LIMIT.as_secs()
                )))
            }
            None => {}
        }
        if let Some(m) = fail {
            return Err(UserKernelError::Trial(m));
        }
        use std::os::unix::process::ExitStatusExt as _;
        if let Some(sig) = status.signal() {
            let (path, entry) = named(stage);
            let when = if frame_start.is_some() {
                "on its first frame"
            } else {
                "while it was being built"
            };
            let detail = last_line(&stderr);
            return Err(UserKernelError::Trial(format!(
                "{path}: kernel {entry} crashed {when} with {}{} in a trial process (CPU OpenCL has no memory protection, so it is not run here)\n  fix: keep every index below vertex_count (face_count for faces): a write like positions[i + 100000000] or a large private array (a CPU worker's stack is a few MB) crashes",
                signal_name(sig),
                if detail.is_empty() { String::new() } else { format!(" (\"{detail}\")") }
            )));
        }
        match result {
            Some(mut s) if status.success() => {
                s.fill(frame.base());
                Ok(Some(s))
            }
            _ => {
                log::warn!(
                    "the trial process ended with {status} and no result: {}; the kernels' first frame runs unchecked",
                    last_line(&stderr)
                );
                Ok(None)
            }
        }
    }

    /// Closes the child's stdin and joins the pipe threads; the child's stderr.
    fn join_threads(&mut self) -> String {
        self.to_child = None;
        for h in [self.writer.take(), self.reader.take()]
            .into_iter()
            .flatten()
        {
            let _ = h.join();
        }
        self.errors
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default()
    }
}

impl Drop for Pending {
    fn drop(&mut self) {
        if self.errors.is_some() {
            // Never finished (its kernels changed, or the run stopped first): not wanted.
            let _ = self.proc.kill();
            let _ = self.proc.wait();
            let _ = self.join_threads();
        }
    }
}

/// Runs `job`'s frame in a trial process started now. `Ok(None)`: no trial (off, or the
/// process could not start: said in the log); `Ok(Some(state))`: it passed, with the state
/// after it; `Err`: the kernel is refused, the message names it. `budget_ms`: the frame's
/// watchdog.
pub fn run(job: &Job, budget_ms: f64) -> Result<Option<State>, UserKernelError> {
    match Pending::start_setup(&job.setup) {
        None => Ok(None),
        Some(p) => p.finish(&job.frame, &job.setup.rest_positions, budget_ms),
    }
}

fn trial_io(e: std::io::Error) -> UserKernelError {
    UserKernelError::Trial(format!(
        "the trial process of the kernels' first frame: {e}\n  fix: report this"
    ))
}

/// Parses the trial process' stdout into `tx` until it closes.
fn read_messages(stdout: std::process::ChildStdout, tx: mpsc::Sender<Msg>) {
    let mut r = BufReader::new(stdout);
    let mut line = String::new();
    loop {
        line.clear();
        match r.read_line(&mut line) {
            Ok(0) | Err(_) => return,
            Ok(_) => {}
        }
        let l = line.trim_end();
        let msg = if l == "built" {
            Msg::Built
        } else if let Some(k) = l.strip_prefix("stage ") {
            Msg::Stage(k.parse().unwrap_or(0))
        } else if let Some(m) = l.strip_prefix("fail ") {
            Msg::Fail(serde_json::from_str(m).unwrap_or_else(|_| m.to_string()))
        } else if l == "result" {
            match State::read(&mut r) {
                Ok(s) => Msg::Result(s),
                Err(_) => return,
            }
        } else {
            continue;
        };
        if tx.send(msg).is_err() {
            return;
        }
    }
}

/// The last non-empty line of `s`, cut and printable (a crash's stderr: malloc's complaint).
fn last_line(s: &str) -> String {
    let l = s.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("");
    crate::params::printable(&l.chars().take(200).collect::<String>())
}

/// SIGSEGV and friends by name, with what they mean here.
pub fn signal_name(sig: i32) -> String {
    match sig {
        libc::SIGSEGV => "SIGSEGV (a read or write outside its memory)".into(),
        libc::SIGBUS => "SIGBUS (a bad memory access)".into(),
        libc::SIGABRT => "SIGABRT (an abort, e.g. a corrupted heap)".into(),
        libc::SIGILL => "SIGILL (an illegal instruction)".into(),
        libc::SIGFPE => "SIGFPE (an arithmetic fault)".into(),
        libc::SIGKILL => "SIGKILL (killed, e.g. out of memory)".into(),
        s => format!("signal {s}"),
    }
}
