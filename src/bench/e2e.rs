//! `pbrcl bench e2e`: whole commands as a user times them — each run a child process, from
//! spawn to exit — with the median over several runs, and each `smooth --json` run's own
//! stage table (read … write) so the wall time is explained where it goes.
//!
//! Commands are given as shell-free strings split on whitespace (`--cmd 'smooth a.obj -n
//! 100 -o /tmp/o.obj'`); the first word is a pbrcl subcommand run with this binary, unless it
//! is a path to another program. Runs alternate between the commands (A B A B …), so a
//! machine's drift hits all of them alike.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{bail, Context};
use serde::Serialize;

use super::record::{self, Stat};
use crate::progress;
use crate::smoothing::StageTimes;

#[derive(Clone, Debug)]
pub struct E2eOptions {
    /// A command to time (repeatable): pbrcl's own arguments (`smooth IN -n 100 -o OUT`), or
    /// a program path and its arguments. Split on whitespace; no shell.
    pub commands: Vec<String>,
    /// Timed runs of each command (after one untimed warm-up run each).
    pub runs: usize,
    /// Untimed runs first (file cache, PoCL's kernel cache).
    pub warmup: usize,
    /// Write the records (e2e.json / e2e.csv) into this folder.
    pub out: Option<PathBuf>,
    /// Print the records as JSON.
    pub json: bool,
}

/// One command's result.
#[derive(Clone, Debug, Serialize)]
pub struct E2eRecord {
    pub command: String,
    /// Wall ms, spawn to exit.
    pub wall_ms: Stat,
    pub min_ms: f64,
    pub max_ms: f64,
    /// Median of each stage over the runs, when the command is `smooth … --json`.
    pub stages: Option<crate::smoothing::StageTimes>,
    pub host_cpu: String,
    pub commit: String,
}

fn argv(cmd: &str) -> anyhow::Result<(PathBuf, Vec<String>)> {
    let words: Vec<String> = cmd.split_whitespace().map(str::to_string).collect();
    let Some(first) = words.first() else {
        bail!("--cmd '': an empty command\n  fix: give pbrcl's arguments, e.g. --cmd 'smooth in.obj -n 100'");
    };
    if first.contains('/') {
        return Ok((PathBuf::from(first), words[1..].to_vec()));
    }
    let me = std::env::current_exe().context("finding this pbrcl binary")?;
    Ok((me, words))
}

/// Runs `cmd` once; returns its wall ms and stdout.
fn run_once(cmd: &str) -> anyhow::Result<(f64, String)> {
    let (program, args) = argv(cmd)?;
    let t = Instant::now();
    let out = Command::new(&program)
        .args(&args)
        .stdin(Stdio::null())
        .output()
        .with_context(|| format!("{}: cannot start", program.display()))?;
    let ms = t.elapsed().as_secs_f64() * 1e3;
    if !out.status.success() {
        bail!(
            "`{cmd}` failed ({}):\n{}\n  fix: run it alone to see why",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok((ms, String::from_utf8_lossy(&out.stdout).into_owned()))
}

/// The stage table of a `smooth --json` run's output, if it has one.
fn stages_of(stdout: &str) -> Option<crate::smoothing::StageTimes> {
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).ok()?;
    let s = v.get("stages")?;
    // Keys a record lacks (older records) read as 0, as a stage that did not run.
    serde_json::from_value(s.clone()).ok()
}

/// Per-field median of stage tables.
fn median_stages(all: &[StageTimes]) -> StageTimes {
    let mut columns: Vec<Vec<f64>> = (0..12).map(|_| Vec::with_capacity(all.len())).collect();
    for s in all {
        let mut s = *s;
        for (column, x) in columns.iter_mut().zip(s.fields_mut()) {
            column.push(*x);
        }
    }
    let mut out = StageTimes::default();
    for (x, column) in out.fields_mut().into_iter().zip(&columns) {
        *x = crate::compute::median(column);
    }
    out
}

pub fn run(a: &E2eOptions) -> anyhow::Result<()> {
    record::claim_results_dir(a.out.as_deref())?;
    if a.runs == 0 {
        bail!("--runs 0: nothing to time\n  fix: give --runs 1 or more (5 is the default)");
    }
    for _ in 0..a.warmup {
        for c in &a.commands {
            run_once(c)?;
        }
    }
    let mut walls: Vec<Vec<f64>> = vec![Vec::new(); a.commands.len()];
    let mut stages: Vec<Vec<crate::smoothing::StageTimes>> = vec![Vec::new(); a.commands.len()];
    let mut bar = progress::Bar::new((a.runs * a.commands.len()) as u64, "e2e runs");
    let mut done = 0u64;
    for _ in 0..a.runs {
        for (k, c) in a.commands.iter().enumerate() {
            let (ms, out) = run_once(c)?;
            walls[k].push(ms);
            stages[k].extend(stages_of(&out));
            done += 1;
            bar.set(done);
        }
    }
    bar.finish();
    let (commit, host_cpu) = (record::commit(), record::host_cpu());
    let records: Vec<E2eRecord> = a
        .commands
        .iter()
        .enumerate()
        .map(|(k, c)| E2eRecord {
            command: c.clone(),
            wall_ms: Stat::of(&walls[k]),
            min_ms: walls[k].iter().copied().fold(f64::INFINITY, f64::min),
            max_ms: walls[k].iter().copied().fold(0.0, f64::max),
            stages: (!stages[k].is_empty()).then(|| median_stages(&stages[k])),
            host_cpu: host_cpu.clone(),
            commit: commit.clone(),
        })
        .collect();
    record::publish(a.out.as_deref(), "e2e", &records)?;
    if a.json {
        return record::print_json(&records);
    }
    println!(
        "whole process, median of {} runs (min – max), {host_cpu}:",
        a.runs
    );
    let base = records[0].wall_ms.median;
    for r in &records {
        println!(
            "{:>10.1} ms ({:.1} – {:.1})  {:>6.2}× the first  {}",
            r.wall_ms.median,
            r.min_ms,
            r.max_ms,
            r.wall_ms.median / base,
            r.command
        );
        if let Some(s) = &r.stages {
            println!("            stages: {}", s.line());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_are_read_from_smooth_json_and_medians_are_per_field() {
        let out =
            r#"{"input": "x", "stages": {"read_ms": 2.0, "kernels_ms": 5.0, "total_ms": 9.0}}"#;
        let s = stages_of(out).expect("stages");
        assert_eq!((s.read_ms, s.kernels_ms, s.total_ms), (2.0, 5.0, 9.0));
        assert!(stages_of("not json").is_none());
        let m = median_stages(&[
            s,
            crate::smoothing::StageTimes { read_ms: 4.0, ..s },
            crate::smoothing::StageTimes {
                read_ms: 100.0,
                ..s
            },
        ]);
        assert_eq!(m.read_ms, 4.0);
    }

    #[test]
    fn a_bare_word_is_a_pbrcl_subcommand_and_a_path_is_a_program() {
        let (p, a) = argv("/bin/true x y").unwrap();
        assert_eq!(p, PathBuf::from("/bin/true"));
        assert_eq!(a, ["x", "y"]);
        let (_, a) = argv("smooth in.obj -n 3").unwrap();
        assert_eq!(a, ["smooth", "in.obj", "-n", "3"]);
        assert!(argv("   ").is_err());
    }
}
