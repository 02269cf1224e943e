//! Running the `pbrcl` binary as a user does, and what a clean failure must look like.

use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The built binary with `args`, to add environment or run it.
pub fn command(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_pbrcl"));
    c.args(args);
    c
}

/// Runs the binary with `args` to its end.
pub fn pbrcl(args: &[&str]) -> Output {
    command(args).output().expect("run pbrcl")
}

/// Runs the binary with `args` and `env` set.
pub fn pbrcl_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = command(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run pbrcl")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Non-zero exit, the message names every one of `what`, says `fix:`, no panic, no clap tip.
pub fn assert_clean_failure(o: &Output, what: &[&str]) {
    let err = stderr(o);
    println!("--- {what:?}\n{}", err.trim());
    assert!(!o.status.success(), "should fail: {err}");
    for w in what {
        assert!(err.contains(w), "message should name {w:?}: {err}");
    }
    assert!(
        err.contains("fix:"),
        "message should say how to fix it: {err}"
    );
    assert!(!err.contains("panicked"), "must not panic: {err}");
    assert!(!err.contains("tip: to pass"), "clap's '-- -1' tip: {err}");
}

/// The stdout of a run that must have succeeded; a failure shows `what`, stdout and stderr.
pub fn success_stdout(o: &Output, what: &str) -> String {
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{what}: {stdout}\n{}", stderr(o));
    stdout
}

/// A successful run's stdout as one JSON object (`interop-probe`, `smooth --json`).
pub fn json_of(o: &Output, what: &str) -> serde_json::Value {
    let stdout = success_stdout(o, what);
    serde_json::from_str(stdout.trim()).expect("one JSON object")
}

/// Runs `c` to its end, killing it (this child only) and failing the test past `limit`
/// (a hang, or a second open of a one-shot FIFO, shows up here); with the time it took.
pub fn bounded(mut c: Command, limit: Duration) -> (Output, Duration) {
    let start = Instant::now();
    let mut child = c
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run pbrcl");
    loop {
        if child.try_wait().expect("wait").is_some() {
            break;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            panic!(
                "still running after {limit:?} (killed): {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let elapsed = start.elapsed();
    (child.wait_with_output().unwrap(), elapsed)
}

/// Exit code 1 (a clean failure), not a signal; no panic or failed allocation; each of
/// `what` in stderr, which is returned.
pub fn assert_failed_cleanly(o: &Output, what: &[&str]) -> String {
    let err = stderr(o);
    println!("--- {what:?}\n{}", err.trim());
    assert_eq!(o.status.signal(), None, "killed by a signal: {err}");
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(!err.contains("memory allocation"), "{err}");
    for w in what {
        assert!(err.contains(w), "message should name {w:?}: {err}");
    }
    err
}

/// Whether process `pid` holds an unnamed (`O_TMPFILE`) file in `dir` open: its claim of
/// the output, which has no name (`/proc/PID/fd` shows `DIR/#INODE (deleted)`).
pub fn claims_unnamed(pid: u32, dir: &Path) -> bool {
    let Ok(fds) = std::fs::read_dir(format!("/proc/{pid}/fd")) else {
        return false;
    };
    let dir = std::fs::canonicalize(dir).unwrap();
    fds.filter_map(|e| e.ok())
        .filter_map(|e| std::fs::read_link(e.path()).ok())
        .any(|l| l.starts_with(&dir) && l.to_string_lossy().ends_with("(deleted)"))
}
