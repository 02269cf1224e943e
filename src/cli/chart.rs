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
        let text = std::fs::read_to_string(&f).with_context(|| format!("{}", f.display()))?;
        match serde_json::from_str::<Value>(&text).with_context(|| format!("{}", f.display()))? {
            Value::Array(a) => out.extend(a),
            v => out.push(v),
        }
    }
    Ok(out)
}

pub fn run(args: ChartArgs) -> anyhow::Result<()> {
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
