//! `pbrcl info`: OpenCL platforms and devices with the extensions that matter here, and for
//! a headless GL context which interop backends would work (and why the others would not).

use clap::Args;

use pbrcl::compute::{device, DeviceChoice};
use pbrcl::interop::{self, InteropKind};
use pbrcl::platform::{GlBackend, GlContext, HeadlessContext};

#[derive(Args)]
pub struct InfoArgs {
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Headless GL context to test the interop backends with.
    #[arg(long, value_enum, default_value_t = GlBackend::Auto)]
    pub gl: GlBackend,
    /// CL device the host-copy, mapped and external-memory backends would use.
    #[arg(long, value_enum, default_value_t = DeviceChoice::Auto)]
    pub device: DeviceChoice,
}

/// Per backend: the device it would use, or why it cannot work; `Err` when there is no GL.
type InteropReport = Result<(String, Vec<(InteropKind, Result<String, interop::Refusal>)>), String>;

fn interop_report(gl: GlBackend, device: DeviceChoice) -> InteropReport {
    let ctx = HeadlessContext::new(gl).map_err(|e| {
        let e = anyhow::Error::from(e);
        format!("{e}{}", super::smooth::fix_lines(&e))
    })?;
    let label = format!("{} ({})", ctx.info().renderer, ctx.backend());
    Ok((label, interop::probe(&ctx, device)))
}

pub fn run(args: InfoArgs) -> anyhow::Result<()> {
    let devices = device::list()?;
    let best = device::select(device::DeviceChoice::Auto, &devices)?;
    let report = interop_report(args.gl, args.device);
    let auto_interop = report.as_ref().ok().and_then(|(_, r)| {
        r.iter()
            .find(|(_, ok)| ok.is_ok())
            .map(|(k, _)| k.to_string())
    });
    if args.json {
        let interop = match &report {
            Ok((gl, r)) => serde_json::json!({
                "gl": gl,
                "auto": auto_interop,
                "backends": r.iter().map(|(k, res)| match res {
                    Ok(dev) => serde_json::json!({"backend": k, "available": true, "device": dev}),
                    Err(why) => serde_json::json!({"backend": k, "available": false, "reason": why.to_string()}),
                }).collect::<Vec<_>>(),
            }),
            Err(e) => serde_json::json!({"gl": null, "error": e}),
        };
        let v = serde_json::json!({
            "devices": devices,
            "auto": best.as_ref().map(|d| d.label()),
            "interop": interop,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    let yes = |b: bool| if b { "yes" } else { "no" };
    for (i, d) in devices.iter().enumerate() {
        println!("[{i}] {}", d.name.trim());
        println!(
            "    platform   {} ({})",
            d.platform.trim(),
            d.platform_version.trim()
        );
        println!(
            "    type       {}   compute units {}   driver {}",
            d.kind,
            d.compute_units,
            d.driver.trim()
        );
        println!(
            "    memory     {:.1} GiB global, {:.1} GiB max allocation",
            d.global_mem_bytes as f64 / (1u64 << 30) as f64,
            d.max_alloc_bytes as f64 / (1u64 << 30) as f64
        );
        println!(
            "    fp64 {}   gl_sharing {}   gl_event {}   external_memory_opaque_fd {}   external_semaphore_opaque_fd {}   device_uuid {}",
            yes(d.fp64),
            yes(d.gl_sharing),
            yes(d.gl_event),
            yes(d.external_memory_opaque_fd),
            yes(d.external_semaphore_opaque_fd),
            yes(d.device_uuid)
        );
    }
    match best {
        Some(d) => println!("--device auto picks: {}", d.label()),
        None => println!("--device auto picks: the float64 CPU reference"),
    }
    match &report {
        Ok((gl, r)) => {
            println!("interop with {gl}:");
            for (k, res) in r {
                match res {
                    Ok(dev) => println!("    {k:<16} yes ({dev})"),
                    Err(why) => println!("    {k:<16} no: {why}"),
                }
            }
            match &auto_interop {
                Some(k) => println!("--interop auto picks: {k}"),
                None => println!("--interop auto picks: none works"),
            }
        }
        Err(e) => println!("interop: no headless GL context ({e})"),
    }
    Ok(())
}
