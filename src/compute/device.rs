//! OpenCL platforms and devices: listing them with the extensions that matter to pbrcl, and
//! choosing one by platform and device type — never "the first platform" (the GPU machine
//! lists NVIDIA and PoCL side by side).

use ocl::core::{self, DeviceId, DeviceInfo, DeviceInfoResult, PlatformId, PlatformInfo};
use serde::Serialize;

use super::error::ComputeError;

/// What `--device` asks for.
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DeviceChoice {
    /// The best device: a GPU if any platform has one, else a CPU OpenCL device (PoCL).
    #[default]
    Auto,
    /// An OpenCL GPU device; an error if there is none.
    Gpu,
    /// PoCL, the portable CPU implementation (what CI runs).
    Pocl,
    /// No OpenCL: the float64 CPU reference.
    Cpu,
}

impl std::fmt::Display for DeviceChoice {
    /// The `--device` name (the serde name).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            DeviceChoice::Auto => "auto",
            DeviceChoice::Gpu => "gpu",
            DeviceChoice::Pocl => "pocl",
            DeviceChoice::Cpu => "cpu",
        })
    }
}

/// One OpenCL device with what pbrcl cares about.
#[derive(Clone, Debug, Serialize)]
pub struct DeviceInfoSummary {
    pub platform: String,
    pub platform_version: String,
    pub name: String,
    pub vendor: String,
    pub driver: String,
    pub version: String,
    pub kind: String,
    pub compute_units: u32,
    pub global_mem_bytes: u64,
    pub max_alloc_bytes: u64,
    pub fp64: bool,
    pub gl_sharing: bool,
    pub gl_event: bool,
    pub external_memory_opaque_fd: bool,
    pub external_semaphore_opaque_fd: bool,
    pub device_uuid: bool,
    pub extensions: Vec<String>,
    #[serde(skip)]
    pub platform_id: PlatformId,
    #[serde(skip)]
    pub device_id: DeviceId,
}

impl DeviceInfoSummary {
    pub fn is_gpu(&self) -> bool {
        self.kind.contains("GPU")
    }
    pub fn is_pocl(&self) -> bool {
        self.platform.contains("Portable Computing Language") || self.platform.contains("PoCL")
    }
    /// One line for summaries: "NVIDIA H100 (NVIDIA CUDA, OpenCL 3.0 …)".
    pub fn label(&self) -> String {
        format!(
            "{} ({}, driver {})",
            self.name.trim(),
            self.platform.trim(),
            self.driver.trim()
        )
    }
    pub fn has_extension(&self, ext: &str) -> bool {
        self.extensions.iter().any(|e| e == ext)
    }
}

fn platform_string(p: PlatformId, what: PlatformInfo) -> String {
    core::get_platform_info(p, what)
        .map(|r| r.to_string())
        .unwrap_or_default()
}

fn device_string(d: DeviceId, what: DeviceInfo) -> String {
    core::get_device_info(d, what)
        .map(|r| r.to_string())
        .unwrap_or_default()
}

/// All devices on all platforms, enumerated once per process (concurrent first calls into
/// some ICD loaders race). No platform at all is an error that names the package.
pub fn list() -> Result<Vec<DeviceInfoSummary>, ComputeError> {
    static DEVICES: std::sync::OnceLock<Result<Vec<DeviceInfoSummary>, NoPlatformReason>> =
        std::sync::OnceLock::new();
    DEVICES
        .get_or_init(enumerate)
        .clone()
        .map_err(|e| ComputeError::NoPlatform(e.to_string()))
}

/// Why the platform walk found no platform (kept once per process, hence `Clone`).
#[derive(Clone, Debug, thiserror::Error)]
pub enum NoPlatformReason {
    /// `clGetPlatformIDs` failed; ocl's message (its error is not `Clone`).
    #[error("{0}")]
    Query(String),
    #[error("the ICD loader found no platform")]
    Empty,
}

/// The platform walk behind `list`; the error is the reason there is no platform.
fn enumerate() -> Result<Vec<DeviceInfoSummary>, NoPlatformReason> {
    let platforms = core::get_platform_ids().map_err(|e| NoPlatformReason::Query(e.to_string()))?;
    if platforms.is_empty() {
        return Err(NoPlatformReason::Empty);
    }
    let mut out = Vec::new();
    for p in platforms {
        let platform = platform_string(p, PlatformInfo::Name);
        let platform_version = platform_string(p, PlatformInfo::Version);
        let devices = match core::get_device_ids(p, Some(core::DEVICE_TYPE_ALL), None) {
            Ok(d) => d,
            Err(e) => {
                log::warn!("platform {platform}: no devices ({e})");
                continue;
            }
        };
        for d in devices {
            let extensions: Vec<String> = device_string(d, DeviceInfo::Extensions)
                .split_whitespace()
                .map(str::to_owned)
                .collect();
            let has = |e: &str| extensions.iter().any(|x| x == e);
            let kind = match core::get_device_info(d, DeviceInfo::Type) {
                Ok(DeviceInfoResult::Type(t)) => format!("{t:?}"),
                _ => String::new(),
            };
            let compute_units = match core::get_device_info(d, DeviceInfo::MaxComputeUnits) {
                Ok(DeviceInfoResult::MaxComputeUnits(n)) => n,
                _ => 0,
            };
            let global_mem_bytes = match core::get_device_info(d, DeviceInfo::GlobalMemSize) {
                Ok(DeviceInfoResult::GlobalMemSize(n)) => n,
                _ => 0,
            };
            let max_alloc_bytes = match core::get_device_info(d, DeviceInfo::MaxMemAllocSize) {
                Ok(DeviceInfoResult::MaxMemAllocSize(n)) => n,
                _ => 0,
            };
            out.push(DeviceInfoSummary {
                platform: platform.clone(),
                platform_version: platform_version.clone(),
                name: device_string(d, DeviceInfo::Name),
                vendor: device_string(d, DeviceInfo::Vendor),
                driver: device_string(d, DeviceInfo::DriverVersion),
                version: device_string(d, DeviceInfo::Version),
                kind,
                compute_units,
                global_mem_bytes,
                max_alloc_bytes,
                fp64: has("cl_khr_fp64"),
                gl_sharing: has("cl_khr_gl_sharing"),
                gl_event: has("cl_khr_gl_event"),
                external_memory_opaque_fd: has("cl_khr_external_memory_opaque_fd"),
                external_semaphore_opaque_fd: has("cl_khr_external_semaphore_opaque_fd"),
                device_uuid: has("cl_khr_device_uuid"),
                extensions,
                platform_id: p,
                device_id: d,
            });
        }
    }
    Ok(out)
}

/// Picks a device for `choice` from `devices`. `Ok(None)` means the float64 CPU reference.
pub fn select(
    choice: DeviceChoice,
    devices: &[DeviceInfoSummary],
) -> Result<Option<DeviceInfoSummary>, ComputeError> {
    let gpu = || devices.iter().find(|d| d.is_gpu() && !d.is_pocl());
    let pocl = || devices.iter().find(|d| d.is_pocl());
    let names = || {
        devices
            .iter()
            .map(|d| format!("{} [{}]", d.name.trim(), d.platform.trim()))
            .collect::<Vec<_>>()
            .join(", ")
    };
    match choice {
        DeviceChoice::Cpu => Ok(None),
        DeviceChoice::Gpu => gpu().cloned().map(Some).ok_or_else(|| {
            ComputeError::NoDevice(format!(
                "no OpenCL GPU device (found: {}); install the GPU vendor's OpenCL ICD, or use PoCL",
                names()
            ))
        }),
        DeviceChoice::Pocl => pocl().cloned().map(Some).ok_or_else(|| {
            ComputeError::NoDevice(format!(
                "no PoCL platform (found: {}); install Debian's `pocl-opencl-icd`",
                names()
            ))
        }),
        DeviceChoice::Auto => Ok(gpu()
            .or_else(pocl)
            .or_else(|| devices.first())
            .cloned()),
    }
}

/// `list` then `select`; with `Auto`, a machine without any OpenCL falls back to the
/// reference with a warning instead of failing.
pub fn choose(choice: DeviceChoice) -> Result<Option<DeviceInfoSummary>, ComputeError> {
    match (choice, list()) {
        (DeviceChoice::Cpu, _) => Ok(None),
        (DeviceChoice::Auto, Err(e)) => {
            log::warn!("{e}; using the float64 CPU reference");
            Ok(None)
        }
        (_, Err(e)) => Err(e),
        (c, Ok(devices)) => select(c, &devices),
    }
}

impl DeviceInfoSummary {
    /// Refuses a state whose `largest` buffer exceeds `CL_DEVICE_MAX_MEM_ALLOC_SIZE` or whose
    /// `total` (when known) exceeds `CL_DEVICE_GLOBAL_MEM_SIZE`, before anything is allocated
    /// (0 from the device: no limit known).
    pub(crate) fn check_fits(&self, largest: u64, total: Option<u64>) -> Result<(), ComputeError> {
        let dev = self;
        let too_large = |what: &str, needed: u64, available: u64| ComputeError::TooLarge {
            device: dev.label(),
            what: what.into(),
            needed,
            available,
        };
        if dev.max_alloc_bytes > 0 && largest > dev.max_alloc_bytes {
            return Err(too_large(
                "largest single buffer vs CL_DEVICE_MAX_MEM_ALLOC_SIZE",
                largest,
                dev.max_alloc_bytes,
            ));
        }
        match total {
            Some(total) if dev.global_mem_bytes > 0 && total > dev.global_mem_bytes => {
                Err(too_large(
                    "all buffers vs CL_DEVICE_GLOBAL_MEM_SIZE",
                    total,
                    dev.global_mem_bytes,
                ))
            }
            _ => Ok(()),
        }
    }
}
