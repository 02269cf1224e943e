//! `pbrcl chart`: the speed-vs-accuracy chart (one per device) and the ladder chart from the
//! benchmark records in a results folder, as PNG + SVG.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use serde_json::Value;

#[derive(Args)]
pub struct ChartArgs {
    /// Folders (or files) with variants*.json and ladder*.json records (`pbrcl bench … --out`).
    #[arg(default_value = "results")]
    pub results: Vec<PathBuf>,
    /// Where the charts go.
    #[arg(short, long, default_value = "docs/img")]
    pub out: PathBuf,
}

fn records(paths: &[PathBuf], prefix: &str) -> anyhow::Result<Vec<Value>> {
    let mut files = Vec::new();
    for p in paths {
        if p.is_dir() {
            for e in std::fs::read_dir(p).with_context(|| format!("{}", p.display()))? {
                let f = e?.path();
                let name = f.file_name().and_then(|n| n.to_str()).unwrap_or("");
                if name.starts_with(prefix) && name.ends_with(".json") {
                    files.push(f);
                }
            }
        } else if p
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with(prefix))
        {
            files.push(p.clone());
        }
    }
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let text =
            pbrcl::input::read_text_bounded(&f, "benchmark record", pbrcl::input::RECORD_CAP)?;
        let v = serde_json::from_str::<Value>(&text).with_context(|| format!("{}", f.display()))?;
        warn_unplottable(&f, "", &v);
        match v {
            Value::Array(a) => out.extend(a),
            v => out.push(v),
        }
    }
    Ok(out)
}

/// Warns of every plotted number of a record beyond the chart's range (left off it).
fn warn_unplottable(file: &std::path::Path, at: &str, v: &Value) {
    const PLOTTED: [&str; 6] = [
        "frame_ms",
        "iteration_ms",
        "error_vs_reference",
        "normal_error_rad",
        "error_vs_sphere",
        "vertices",
    ];
    match v {
        Value::Array(a) => {
            for (k, x) in a.iter().enumerate() {
                warn_unplottable(file, &format!("{at}[{k}]"), x);
            }
        }
        Value::Object(o) => {
            for (k, x) in o {
                match x.as_f64() {
                    Some(n)
                        if PLOTTED.contains(&k.as_str())
                            && n != 0.0
                            && !pbrcl::chart::plottable(n) =>
                    {
                        eprintln!(
                            "warning: {}: {at}.{k} = {n:e} is beyond the chart's range (1e-30 … 1e30): left off the chart",
                            file.display()
                        )
                    }
                    _ => warn_unplottable(file, &format!("{at}.{k}"), x),
                }
            }
        }
        _ => {}
    }
}

pub fn run(args: ChartArgs) -> anyhow::Result<()> {
    for f in &args.results {
        if f.is_file() && (f == &args.out || pbrcl::compute::user::same_file(f, &args.out)) {
            anyhow::bail!(
                "{}: -o names the charts' folder, and this is an input record\n  fix: give a folder, e.g. -o docs/img",
                args.out.display()
            );
        }
    }
    if args.out.exists() && !args.out.is_dir() {
        anyhow::bail!(
            "{}: -o names the folder the charts go to, and this is a file\n  fix: give a folder, e.g. -o docs/img",
            args.out.display()
        );
    }
    let variants = records(&args.results, "variants")?;
    let ladder = records(&args.results, "ladder")?;
    if variants.is_empty() && ladder.is_empty() {
        anyhow::bail!(
            "no variants*.json or ladder*.json under {:?}\n  fix: run `pbrcl bench variants --out results` and `pbrcl bench ladder --out results` first",
            args.results
        );
    }
    let mut files = Vec::new();
    if !variants.is_empty() {
        files.extend(pbrcl::chart::speed_accuracy(&variants, &args.out)?);
        for (device, pts) in pbrcl::chart::points(&variants) {
            match pbrcl::chart::cheapest_invisible(&pts) {
                Some(p) => println!(
                    "{device}: cheapest invisible variant: {} ({:.3} ms a frame, error {:.1e} × diagonal, normals {:.1e} rad)",
                    p.label, p.frame_ms, p.error_vs_reference, p.normal_error_rad
                ),
                None => println!("{device}: no variant is invisible"),
            }
        }
    }
    if !ladder.is_empty() {
        files.extend(pbrcl::chart::ladder(&ladder, &args.out)?);
    }
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}
