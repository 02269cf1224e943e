//! What every benchmark record carries (device, driver, mesh, backend, commit), the
//! median/p95 statistic, and writing records as JSON + CSV into a results folder.

use std::path::Path;

use anyhow::Context;
use serde::Serialize;

use crate::compute::{median, percentile};

/// Median and 95th percentile (nearest rank) of a sample, in its unit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Stat {
    pub median: f64,
    pub p95: f64,
    pub samples: usize,
}

impl Stat {
    pub fn of(xs: &[f64]) -> Stat {
        Stat {
            median: median(xs),
            p95: percentile(xs, 0.95),
            samples: xs.len(),
        }
    }
}

/// Where a number came from.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Provenance {
    /// CL device name and platform.
    pub device: String,
    /// CL driver version.
    pub driver: String,
    /// GL renderer (empty when nothing was rendered).
    pub gl_renderer: String,
    /// Interop backend (gl-sharing, external-memory, host-copy) or "kernels".
    pub backend: String,
    /// `git describe --always --dirty` at run time, or `$PBRCL_COMMIT`, or "unknown".
    pub commit: String,
    /// The host CPU (`/proc/cpuinfo` model name) and its online cores.
    pub host_cpu: String,
}

impl Provenance {
    pub fn new(device: &crate::compute::DeviceInfoSummary, backend: &str) -> Provenance {
        Provenance {
            device: format!("{} ({})", device.name.trim(), device.platform.trim()),
            driver: device.driver.trim().to_string(),
            gl_renderer: String::new(),
            backend: backend.to_string(),
            commit: commit(),
            host_cpu: host_cpu(),
        }
    }
}

/// The commit the binary runs from: `$PBRCL_COMMIT` if set, else `git describe --always
/// --dirty` in the current directory, else "unknown".
pub fn commit() -> String {
    if let Ok(c) = std::env::var("PBRCL_COMMIT") {
        if !c.trim().is_empty() {
            return c.trim().to_string();
        }
    }
    std::process::Command::new("git")
        .args(["describe", "--always", "--dirty", "--abbrev=12"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into())
}

/// "Intel(R) Xeon(R) Processor, 2 cores".
pub fn host_cpu() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    format!("{model}, {cores} cores")
}

/// Peak resident set size of this process (VmHWM) and the current one (VmRSS), bytes.
pub fn rss() -> (u64, u64) {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        s.lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<u64>().ok())
            .map(|kb| kb * 1024)
            .unwrap_or(0)
    };
    (field("VmHWM:"), field("VmRSS:"))
}

/// Resets VmHWM to the current RSS (Linux: `5` into /proc/self/clear_refs); false if refused.
pub fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// Writes `records` as `<dir>/<name>.json` (pretty) and `<dir>/<name>.csv` (one row per
/// record, nested fields flattened with dots). Returns the two paths.
/// Checks `--out DIR` before any work (made only when the records are written): a file
/// there, or under a file, is refused with the path and the fix, not after the benchmark.
pub fn claim_results_dir(dir: Option<&Path>) -> anyhow::Result<()> {
    let Some(dir) = dir else {
        return Ok(());
    };
    let mut p = Some(dir);
    while let Some(d) = p.filter(|d| !d.as_os_str().is_empty()) {
        if d.exists() {
            if !d.is_dir() {
                anyhow::bail!(
                    "{}: --out names the results folder, and {} is a file\n  fix: give a folder (made if missing), e.g. --out results",
                    dir.display(),
                    d.display()
                );
            }
            break;
        }
        p = d.parent();
    }
    Ok(())
}

/// [`write_records`] into `out` when there is one, saying on stderr what it wrote.
pub fn publish<T: Serialize>(out: Option<&Path>, name: &str, records: &[T]) -> anyhow::Result<()> {
    if let Some(dir) = out {
        let (j, c) = write_records(dir, name, records)?;
        eprintln!("wrote {} and {}", j.display(), c.display());
    }
    Ok(())
}

/// Prints `value` as pretty JSON on stdout (a bench's `--json`).
pub fn print_json<T: Serialize + ?Sized>(value: &T) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}

pub fn write_records<T: Serialize>(
    dir: &Path,
    name: &str,
    records: &[T],
) -> anyhow::Result<(std::path::PathBuf, std::path::PathBuf)> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{}: cannot create the results folder", dir.display()))?;
    let json = dir.join(format!("{name}.json"));
    let csv = dir.join(format!("{name}.csv"));
    std::fs::write(&json, serde_json::to_string_pretty(records)? + "\n")
        .with_context(|| format!("{}: cannot write", json.display()))?;
    std::fs::write(&csv, to_csv(records)?)
        .with_context(|| format!("{}: cannot write", csv.display()))?;
    Ok((json, csv))
}

/// Records as CSV: the header is the union of flattened keys in first-seen order.
pub fn to_csv<T: Serialize>(records: &[T]) -> anyhow::Result<String> {
    let rows: Vec<Vec<(String, String)>> = records
        .iter()
        .map(|r| {
            let mut row = Vec::new();
            flatten("", &serde_json::to_value(r)?, &mut row);
            Ok(row)
        })
        .collect::<anyhow::Result<_>>()?;
    let mut header: Vec<String> = Vec::new();
    for row in &rows {
        for (k, _) in row {
            if !header.contains(k) {
                header.push(k.clone());
            }
        }
    }
    let mut out = header
        .iter()
        .map(|h| quote(h))
        .collect::<Vec<_>>()
        .join(",")
        + "\n";
    for row in &rows {
        let cells: Vec<String> = header
            .iter()
            .map(|h| {
                row.iter()
                    .find(|(k, _)| k == h)
                    .map(|(_, v)| quote(v))
                    .unwrap_or_default()
            })
            .collect();
        out += &(cells.join(",") + "\n");
    }
    Ok(out)
}

fn flatten(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, String)>) {
    let key = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                flatten(&key(k), x, out);
            }
        }
        serde_json::Value::Array(a) => out.push((
            prefix.to_string(),
            serde_json::to_string(a).unwrap_or_default(),
        )),
        serde_json::Value::String(s) => out.push((prefix.to_string(), s.clone())),
        serde_json::Value::Null => out.push((prefix.to_string(), String::new())),
        other => out.push((prefix.to_string(), other.to_string())),
    }
}

fn quote(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_and_p95_of_known_samples() {
        let xs: Vec<f64> = (1..=300).rev().map(f64::from).collect();
        let s = Stat::of(&xs);
        assert_eq!(s.median, 150.0);
        assert_eq!(s.p95, 285.0);
        assert_eq!(s.samples, 300);
        let s = Stat::of(&[5.0, 1.0, 3.0]);
        assert_eq!((s.median, s.p95), (3.0, 5.0));
        // One outlier moves p95 but not the median.
        let mut ys = vec![1.0; 99];
        ys.push(1000.0);
        let s = Stat::of(&ys);
        assert_eq!((s.median, s.p95), (1.0, 1.0));
        ys.extend([1000.0; 5]);
        assert_eq!(Stat::of(&ys).p95, 1000.0);
        assert!(Stat::of(&[]).median.is_nan());
    }

    #[test]
    fn csv_flattens_nested_fields_and_quotes() {
        #[derive(Serialize)]
        struct R {
            name: String,
            t: Stat,
        }
        let csv = to_csv(&[R {
            name: "a,b".into(),
            t: Stat::of(&[2.0]),
        }])
        .unwrap();
        assert_eq!(csv, "name,t.median,t.p95,t.samples\n\"a,b\",2.0,2.0,1\n");
    }
}
