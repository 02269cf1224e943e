//! Which OpenCL device shares the GL context: the platforms asked in order — the one whose
//! device has the GL device's UUID first, then platforms with a GPU, then the rest, as
//! `--device` allows — and every driver's exact answer to each call of the thesis' path
//! (`clGetExtensionFunctionAddressForPlatform`, `clGetGLContextInfoKHR`, `clCreateContext`),
//! so that a refusal says which driver said what.
//!
//! Without `--try-unlisted` only platforms whose devices list `cl_khr_gl_sharing` are asked.
//! With it every platform is, since a driver may accept GL properties it does not advertise
//! (NVIDIA offers the extension only with GLX); a platform that accepts the context on a device
//! pbrcl must not wrap VBOs on (PoCL: its `clCreateFromGLBuffer` exits the process) is recorded
//! and the next platform asked.

use std::ffi::c_void;
use std::sync::atomic::{AtomicBool, Ordering};

use ocl::core::{self, ContextProperties, GlContextInfo, GlContextInfoResult, PlatformId};

use super::{context_properties, sharing_platforms, SharingRefusal};
use crate::compute::{device, DeviceChoice, DeviceInfoSummary};
use crate::interop::external_memory::{cl_device_uuid, cl_status_name, gl_loader_for, GlMemoryFns};
use crate::interop::vulkan::Uuid;
use crate::platform::GlContext;

/// `--try-unlisted`: ask every platform for a GL-shared context even where no device lists
/// `cl_khr_gl_sharing`, so the refusal is the driver's own answer (set once by the CLI).
static TRY_UNLISTED: AtomicBool = AtomicBool::new(false);

/// Sets `--try-unlisted` for the gl-sharing backends made after this.
pub fn set_try_unlisted(on: bool) {
    TRY_UNLISTED.store(on, Ordering::Relaxed);
}

/// One call of the path and what the driver answered, word for word where it gave words.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Answer {
    pub call: &'static str,
    pub answer: String,
}

/// One platform's answers, in the order the calls were made.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PlatformAnswers {
    pub platform: String,
    pub answers: Vec<Answer>,
}

impl PlatformAnswers {
    pub fn push(&mut self, call: &'static str, answer: impl Into<String>) {
        self.answers.push(Answer {
            call,
            answer: answer.into(),
        });
    }
}

impl std::fmt::Display for PlatformAnswers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "[{}]", self.platform.trim())?;
        for (i, a) in self.answers.iter().enumerate() {
            let sep = if i == 0 { " " } else { "; " };
            write!(f, "{sep}{} → {}", a.call, a.answer)?;
        }
        Ok(())
    }
}

/// Every platform's answers, one per line after the first.
pub fn report(answers: &[PlatformAnswers]) -> String {
    answers
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("\n  ")
}

/// The devices `--device` lets gl-sharing use. `cpu` is the float64 reference, which has no
/// OpenCL context to share; `gpu` leaves out CPU devices such as PoCL's.
pub fn candidates(
    devices: &[DeviceInfoSummary],
    choice: DeviceChoice,
) -> Result<Vec<DeviceInfoSummary>, SharingRefusal> {
    let keep = |d: &&DeviceInfoSummary| match choice {
        DeviceChoice::Auto => true,
        DeviceChoice::Gpu => d.is_gpu(),
        DeviceChoice::Pocl => d.is_pocl(),
        DeviceChoice::Cpu => false,
    };
    if choice == DeviceChoice::Cpu {
        return Err(SharingRefusal::NoDeviceFor { choice });
    }
    let out: Vec<DeviceInfoSummary> = devices.iter().filter(keep).cloned().collect();
    if out.is_empty() {
        return Err(SharingRefusal::NoDeviceFor { choice });
    }
    Ok(out)
}

/// How early a device's platform is asked: 0 its CL UUID is the GL device's, 1 a GPU, 2 other.
fn rank(
    d: &DeviceInfoSummary,
    gl_uuids: &[Uuid],
    uuid_of: &dyn Fn(&DeviceInfoSummary) -> Option<Uuid>,
) -> u8 {
    if uuid_of(d).is_some_and(|u| gl_uuids.contains(&u)) {
        0
    } else if d.is_gpu() {
        1
    } else {
        2
    }
}

/// The platforms of `devices` in the order they are asked: by their best device's rank
/// (UUID match, GPU, other), ties in listing order.
pub fn platform_order(
    devices: &[DeviceInfoSummary],
    gl_uuids: &[Uuid],
    uuid_of: &dyn Fn(&DeviceInfoSummary) -> Option<Uuid>,
) -> Vec<PlatformId> {
    let mut best: Vec<(PlatformId, u8)> = Vec::new();
    for d in devices {
        let r = rank(d, gl_uuids, uuid_of);
        match best.iter_mut().find(|(p, _)| *p == d.platform_id) {
            Some((_, b)) => *b = (*b).min(r),
            None => best.push((d.platform_id, r)),
        }
    }
    best.sort_by_key(|&(_, r)| r);
    best.into_iter().map(|(p, _)| p).collect()
}

/// The device of `platform` to try when its driver names none: the best-ranked one.
fn fallback<'a>(
    platform: PlatformId,
    devices: &'a [DeviceInfoSummary],
    gl_uuids: &[Uuid],
    uuid_of: &dyn Fn(&DeviceInfoSummary) -> Option<Uuid>,
) -> Option<&'a DeviceInfoSummary> {
    devices
        .iter()
        .filter(|d| d.platform_id == platform)
        .min_by_key(|d| rank(d, gl_uuids, uuid_of))
}

/// A CL context tied to the GL context, on `device`, with every platform's answers so far.
pub struct Found {
    pub device: DeviceInfoSummary,
    pub context: core::Context,
    pub answers: Vec<PlatformAnswers>,
}

/// Whether pbrcl may call `clCreateFromGLBuffer` on a device that does not list the extension:
/// not on PoCL, whose stub exits the process.
pub fn may_wrap_unlisted(d: &DeviceInfoSummary) -> bool {
    !d.is_pocl()
}

/// The GL device's UUIDs where the context has `GL_EXT_memory_object` (NVIDIA's GLX and EGL
/// do), else none: platform order then falls back to GPUs first.
fn gl_device_uuids(gl_ctx: &dyn GlContext) -> Vec<Uuid> {
    let Ok(loader) = gl_loader_for(gl_ctx) else {
        return Vec::new();
    };
    match GlMemoryFns::load(gl_ctx.gl(), &loader) {
        Ok(fns) => fns.device_uuids(gl_ctx.gl()),
        Err(_) => Vec::new(),
    }
}

/// `clGetExtensionFunctionAddressForPlatform(platform, "clGetGLContextInfoKHR")`: whether the
/// platform's driver exports the query at all.
fn extension_function_answer(platform: PlatformId) -> String {
    // SAFETY: a platform id the ICD loader listed and a NUL-terminated name; the call only
    // looks the name up.
    let f = unsafe {
        cl_sys::clGetExtensionFunctionAddressForPlatform(
            platform.as_ptr(),
            c"clGetGLContextInfoKHR".as_ptr(),
        )
    };
    if f.is_null() {
        "NULL".into()
    } else {
        "an address".into()
    }
}

/// `clCreateContext` called directly: ocl's wrapper refuses GL properties by itself when the
/// device does not list `cl_khr_gl_sharing`, and `--try-unlisted` wants the driver's answer.
/// The error is the CL status.
pub fn create_shared_context(
    props: &ContextProperties,
    device: core::DeviceId,
) -> Result<core::Context, cl_sys::cl_int> {
    let raw = props.to_raw();
    let dev = device.as_raw();
    let mut status = 0;
    // SAFETY: a zero-terminated property list and one device id, both alive for the call; no
    // callback, so no user data.
    let ctx = unsafe {
        cl_sys::clCreateContext(
            raw.as_ptr(),
            1,
            &dev,
            None,
            std::ptr::null_mut::<c_void>(),
            &mut status,
        )
    };
    if status != 0 || ctx.is_null() {
        return Err(status);
    }
    // SAFETY: a context clCreateContext just returned, owned by the wrapper from here on.
    Ok(unsafe { core::Context::from_raw_create_ptr(ctx) })
}

/// The GL context's CL device and a context on it, asking the platforms in [`platform_order`]
/// and recording each answer; or why there is none, with every answer.
pub fn find_device(gl_ctx: &dyn GlContext, choice: DeviceChoice) -> Result<Found, SharingRefusal> {
    let unlisted = TRY_UNLISTED.load(Ordering::Relaxed);
    let devices = candidates(&device::list()?, choice)?;
    let listed = match sharing_platforms(&devices) {
        Ok(p) => p,
        Err(e) if !unlisted => return Err(SharingRefusal::Unlisted(Box::new(e))),
        Err(_) => Vec::new(),
    };
    let gl_uuids = gl_device_uuids(gl_ctx);
    let uuid_of = |d: &DeviceInfoSummary| cl_device_uuid(d);
    let order: Vec<PlatformId> = platform_order(&devices, &gl_uuids, &uuid_of)
        .into_iter()
        .filter(|p| unlisted || listed.contains(p))
        .collect();
    let mut answers = Vec::new();
    // A context accepted on a device pbrcl may not wrap (PoCL), kept for the refusal.
    let mut accepted_unusable: Option<String> = None;
    for p in order {
        let props = context_properties(p, gl_ctx.raw_handles())?;
        let mut pa = PlatformAnswers {
            platform: devices
                .iter()
                .find(|d| d.platform_id == p)
                .map(|d| d.platform.clone())
                .unwrap_or_default(),
            answers: Vec::new(),
        };
        pa.push(
            "clGetExtensionFunctionAddressForPlatform(clGetGLContextInfoKHR)",
            extension_function_answer(p),
        );
        let named = match core::get_gl_context_info_khr(&props, GlContextInfo::CurrentDevice) {
            Ok(GlContextInfoResult::CurrentDevice(id)) => {
                let d = devices.iter().find(|d| d.device_id == id);
                pa.push(
                    "clGetGLContextInfoKHR(CL_CURRENT_DEVICE_FOR_GL_CONTEXT_KHR)",
                    d.map(|d| d.label())
                        .unwrap_or_else(|| "a device no platform lists for --device".into()),
                );
                d
            }
            Ok(other) => {
                pa.push(
                    "clGetGLContextInfoKHR(CL_CURRENT_DEVICE_FOR_GL_CONTEXT_KHR)",
                    format!("unexpected answer {other:?}"),
                );
                None
            }
            Err(e) => {
                pa.push(
                    "clGetGLContextInfoKHR(CL_CURRENT_DEVICE_FOR_GL_CONTEXT_KHR)",
                    e.to_string()
                        .lines()
                        .next()
                        .unwrap_or_default()
                        .trim()
                        .to_string(),
                );
                None
            }
        };
        let device = match named {
            Some(d) if d.gl_sharing || unlisted => Some(d),
            Some(d) => {
                pa.push(
                    "clCreateContext",
                    format!(
                        "not called: {}",
                        SharingRefusal::Lacks { device: d.label() }
                    ),
                );
                None
            }
            None if unlisted => fallback(p, &devices, &gl_uuids, &uuid_of),
            None => None,
        };
        if let Some(d) = device {
            match create_shared_context(&props, d.device_id) {
                Ok(context) if d.gl_sharing || may_wrap_unlisted(d) => {
                    pa.push("clCreateContext", format!("CL_SUCCESS on {}", d.label()));
                    answers.push(pa);
                    return Ok(Found {
                        device: d.clone(),
                        context,
                        answers,
                    });
                }
                Ok(context) => {
                    drop(context);
                    pa.push("clCreateContext", format!("CL_SUCCESS on {}", d.label()));
                    accepted_unusable.get_or_insert_with(|| d.label());
                }
                Err(status) => {
                    pa.push(
                        "clCreateContext",
                        format!("{} on {}", cl_status_name(status), d.label()),
                    );
                }
            }
        }
        answers.push(pa);
    }
    Err(match accepted_unusable {
        Some(device) => SharingRefusal::AcceptedUnwrappable { device, answers },
        None => SharingRefusal::NoPlatformAccepted { answers },
    })
}
