//! Running the `pbrcl` binary as a user does, and what a clean failure must look like.

use std::process::{Command, Output};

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
