//! `pbrcl info`: OpenCL platforms and devices with the extensions that matter here.

use clap::Args;

use pbrcl::compute::device;

#[derive(Args)]
pub struct InfoArgs {
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: InfoArgs) -> anyhow::Result<()> {
    let devices = device::list()?;
    let best = device::select(device::DeviceChoice::Auto, &devices)?;
    if args.json {
        let v = serde_json::json!({
            "devices": devices,
            "auto": best.as_ref().map(|d| d.label()),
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
    Ok(())
}
