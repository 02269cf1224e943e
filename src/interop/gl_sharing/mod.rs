//! The thesis' interop path (§5.6): `cl_khr_gl_sharing`. CL gets a context made with the GL
//! context's handles (`CL_GL_CONTEXT_KHR` + `CL_EGL_DISPLAY_KHR` or `CL_GLX_DISPLAY_KHR`), on
//! the device GL itself runs on (`clGetGLContextInfoKHR(CL_CURRENT_DEVICE_FOR_GL_CONTEXT_KHR)`),
//! and wraps the VBOs with `clCreateFromGLBuffer`. Each frame:
//! `glFinish` (unless `cl_khr_gl_event`) → `clEnqueueAcquireGLObjects` → chain →
//! `clEnqueueReleaseGLObjects` → wait for the release, all chained by events.
//!
//! No machine here offers the extension (PoCL 3.1 lacks it; on the H100 a C probe's
//! `clCreateContext` with EGL properties answered -59, CL_INVALID_OPERATION — pbrcl itself
//! refuses earlier, since no device lists the extension, unless `--try-unlisted` asks the
//! drivers anyway, in the order and with the answers [`find`] records), so everything that can
//! be checked without it is unit-tested (tests.rs): the property lists, device matching, the
//! platform order, the refusal, and `acquire`/`release` themselves, run against a recording
//! stub of the CL calls ([`SharingCalls`]) so that an ordering bug fails a test.
//!
//! What may import it: [`super`] (the backend choice) and `interop-probe` in the command line.

use std::ffi::c_void;

use ocl::core::{
    self, CommandQueue, ContextProperties, DeviceId, Event, Mem, MemFlags, PlatformId,
};

use super::{Backend, BackendCore, HandOver, InteropError, InteropKind};
use crate::compute::{ClContext, ComputeError, DeviceChoice, DeviceInfoSummary};
use crate::platform::{GlContext, RawGlHandles};
use crate::render::VertexBuffers;

mod find;

pub use find::{
    candidates, create_shared_context, find_device, may_wrap_unlisted, platform_order, report,
    set_try_unlisted, Answer, Found, PlatformAnswers,
};

const KIND: InteropKind = InteropKind::GlSharing;

/// Why gl-sharing cannot work with this GL context.
#[derive(Debug, thiserror::Error)]
pub enum SharingRefusal {
    #[error(
        "the GL context is OSMesa's, which CL cannot share with (no CL_*_DISPLAY_KHR \
         for it); use --gl egl on a driver with cl_khr_gl_sharing"
    )]
    OsMesa,
    #[error("the GL context does not expose its native handles")]
    NoHandles,
    #[error("clGetGLContextInfoKHR named a device that no platform lists")]
    UnknownDevice,
    /// `device`: the device's label.
    #[error("{device} lacks cl_khr_gl_sharing")]
    Lacks { device: String },
    /// `looked_at`: "NAME [PLATFORM]" of every device.
    #[error(
        "no OpenCL device lists cl_khr_gl_sharing (looked at: {})",
        if .looked_at.is_empty() { "none".to_string() } else { .looked_at.join(", ") }
    )]
    NoneListed { looked_at: Vec<String> },
    /// Without `--try-unlisted`, the refusal says the flag exists.
    #[error("{0}; --try-unlisted asks the driver anyway")]
    Unlisted(Box<SharingRefusal>),
    #[error(transparent)]
    Devices(#[from] ComputeError),
    /// `clGetGLContextInfoKHR` answered with something other than a device (its `Debug`).
    #[error("unexpected answer {0}")]
    UnexpectedAnswer(String),
    #[error("clGetGLContextInfoKHR: {0}")]
    ContextInfo(ocl::core::Error),
    /// `--device` left no OpenCL device to share with (`cpu` is the float64 reference).
    #[error("--device {choice} leaves no OpenCL device to share the GL context with")]
    NoDeviceFor { choice: DeviceChoice },
    /// `--try-unlisted`: a driver accepted the GL context on a device pbrcl does not wrap VBOs
    /// on (PoCL's clCreateFromGLBuffer exits the process), and no other platform did.
    #[error(
        "--try-unlisted: clCreateContext with the GL context's properties succeeded on {device}, \
         which does not list cl_khr_gl_sharing; pbrcl does not call clCreateFromGLBuffer on it. \
         The drivers' answers:\n  {}",
        find::report(.answers)
    )]
    AcceptedUnwrappable {
        device: String,
        answers: Vec<PlatformAnswers>,
    },
    /// No platform gave a context; every driver's answers, in the order asked.
    #[error("no platform shares the GL context. The drivers' answers:\n  {}", find::report(.answers))]
    NoPlatformAccepted { answers: Vec<PlatformAnswers> },
}

/// The CL context properties that tie a CL context to `handles`' GL context on `platform`.
/// OSMesa and unknown contexts have no display kind CL accepts: an error saying so.
pub fn context_properties(
    platform: PlatformId,
    handles: RawGlHandles,
) -> Result<ContextProperties, SharingRefusal> {
    let mut props = ContextProperties::new().platform(platform);
    match handles {
        RawGlHandles::Egl { display, context } => {
            props.set_gl_context(context as *mut c_void);
            props.set_egl_display(display as *mut c_void);
        }
        RawGlHandles::Glx { display, context } => {
            props.set_gl_context(context as *mut c_void);
            props.set_glx_display(display as *mut c_void);
        }
        RawGlHandles::OsMesa { .. } => return Err(SharingRefusal::OsMesa),
        RawGlHandles::Unknown => return Err(SharingRefusal::NoHandles),
    }
    Ok(props)
}

/// The listed device GL reported, which must also list `cl_khr_gl_sharing`.
pub fn match_device(
    gl_device: DeviceId,
    devices: &[DeviceInfoSummary],
) -> Result<&DeviceInfoSummary, SharingRefusal> {
    let d = devices
        .iter()
        .find(|d| d.device_id == gl_device)
        .ok_or(SharingRefusal::UnknownDevice)?;
    if !d.gl_sharing {
        return Err(SharingRefusal::Lacks { device: d.label() });
    }
    Ok(d)
}

/// Platforms worth asking: those with a device that lists `cl_khr_gl_sharing`. Empty is the
/// refusal, naming every device that was looked at.
pub fn sharing_platforms(devices: &[DeviceInfoSummary]) -> Result<Vec<PlatformId>, SharingRefusal> {
    let mut out: Vec<PlatformId> = Vec::new();
    for d in devices.iter().filter(|d| d.gl_sharing) {
        if !out.contains(&d.platform_id) {
            out.push(d.platform_id);
        }
    }
    if out.is_empty() {
        let looked_at: Vec<String> = devices
            .iter()
            .map(|d| format!("{} [{}]", d.name.trim(), d.platform.trim()))
            .collect();
        return Err(SharingRefusal::NoneListed { looked_at });
    }
    Ok(out)
}

/// One step of the per-frame synchronisation, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SyncStep {
    /// `glFinish`: GL's pending writes land before CL reads (no `cl_khr_gl_event`).
    GlFinish,
    /// `clEnqueueAcquireGLObjects`; the chain waits on its event.
    Acquire,
    /// The smoothing chain (run by the caller between `acquire` and `release`).
    Chain,
    /// `clEnqueueReleaseGLObjects`, waiting on the chain's last event.
    Release,
    /// Wait for the release event, so GL commands issued next see the writes.
    WaitRelease,
}

/// The frame's steps: with `cl_khr_gl_event` the acquire itself orders CL after GL's
/// commands (the extension makes acquire an implicit GL sync), so `glFinish` is dropped.
pub fn frame_steps(gl_event: bool) -> Vec<SyncStep> {
    let mut v = Vec::with_capacity(5);
    if !gl_event {
        v.push(SyncStep::GlFinish);
    }
    v.extend([
        SyncStep::Acquire,
        SyncStep::Chain,
        SyncStep::Release,
        SyncStep::WaitRelease,
    ]);
    v
}

/// Whether gl-sharing would work with this context: the device label, or why not.
pub fn probe(gl_ctx: &dyn GlContext, choice: DeviceChoice) -> Result<String, SharingRefusal> {
    find_device(gl_ctx, choice).map(|f| f.device.label())
}

/// The calls `acquire` and `release` make, in the order they make them. [`ClCalls`] is the
/// real one; tests put a recording stub in ([`GlSharing::with_calls`]), so the real
/// acquire/release code runs where no driver has `cl_khr_gl_sharing`.
pub trait SharingCalls {
    /// `glFinish` (only without `cl_khr_gl_event`).
    fn gl_finish(&mut self, gl: &glow::Context);
    /// `clEnqueueAcquireGLObjects` on `mems`; its event.
    fn acquire(&mut self, queue: &CommandQueue, mems: &[Mem; 2]) -> ocl::core::Result<Event>;
    /// `clEnqueueReleaseGLObjects` on `mems`, waiting on `after`; its event.
    fn release(
        &mut self,
        queue: &CommandQueue,
        mems: &[Mem; 2],
        after: Option<&Event>,
    ) -> ocl::core::Result<Event>;
    /// `clWaitForEvents` on one event.
    fn wait(&mut self, event: &Event) -> ocl::core::Result<()>;
}

/// The real OpenCL (and GL) calls.
pub struct ClCalls;

impl SharingCalls for ClCalls {
    fn gl_finish(&mut self, gl: &glow::Context) {
        // SAFETY: a plain GL call on the current context.
        unsafe { glow::HasContext::finish(gl) }
    }
    fn acquire(&mut self, queue: &CommandQueue, mems: &[Mem; 2]) -> ocl::core::Result<Event> {
        let mut event = Event::null();
        core::enqueue_acquire_gl_objects(queue, mems, None::<Event>, Some(&mut event))?;
        Ok(event)
    }
    fn release(
        &mut self,
        queue: &CommandQueue,
        mems: &[Mem; 2],
        after: Option<&Event>,
    ) -> ocl::core::Result<Event> {
        let mut event = Event::null();
        core::enqueue_release_gl_objects(queue, mems, after, Some(&mut event))?;
        Ok(event)
    }
    fn wait(&mut self, event: &Event) -> ocl::core::Result<()> {
        core::wait_for_event(event)
    }
}

/// CL views of the GL position and normal VBOs in a GL-shared context.
pub struct GlSharing {
    /// Its `[positions, normals]` are as `clEnqueue*GLObjects` takes them.
    core: BackendCore,
    gl_event: bool,
    calls: Box<dyn SharingCalls>,
}

impl GlSharing {
    /// Ties CL to `gl_ctx` and wraps `buffers`' VBOs (read-write).
    pub fn new(
        gl_ctx: &dyn GlContext,
        choice: DeviceChoice,
        buffers: VertexBuffers,
    ) -> Result<GlSharing, InteropError> {
        let Found {
            device: dev,
            context,
            answers,
        } = find_device(gl_ctx, choice).map_err(|r| InteropError::unavailable(KIND, r))?;
        log::info!(
            "gl-sharing: the drivers' answers:\n  {}",
            find::report(&answers)
        );
        let unlisted = if dev.gl_sharing {
            String::new()
        } else {
            format!(
                " (--try-unlisted: {} does not list cl_khr_gl_sharing; this is the driver's \
                 answer). The drivers' answers:\n  {}",
                dev.label(),
                find::report(&answers)
            )
        };
        let cl = ClContext::with_context(&dev, context)?;
        let wrap = |vbo: glow::Buffer| -> Result<Mem, InteropError> {
            // SAFETY: `vbo` is a live buffer of the GL context this CL context shares.
            unsafe {
                core::create_from_gl_buffer(&cl.context, vbo.0.get(), MemFlags::new().read_write())
            }
            .map_err(|e| {
                let e = e.to_string();
                let first = e.lines().next().unwrap_or_default().trim();
                InteropError::unavailable(KIND, format!("clCreateFromGLBuffer: {first}{unlisted}"))
            })
        };
        let mems = [wrap(buffers.position)?, wrap(buffers.normal)?];
        if !dev.gl_sharing {
            log::warn!(
                "gl-sharing --try-unlisted: {} accepted clCreateFromGLBuffer on both VBOs \
                 although it does not list cl_khr_gl_sharing",
                dev.label()
            );
        }
        Ok(GlSharing::with_calls(
            cl,
            buffers,
            mems,
            dev.gl_event,
            Box::new(ClCalls),
        ))
    }

    /// The backend over already-made CL objects with `calls` doing the per-frame work: the
    /// seam through which tests run the real `acquire`/`release` against a stub.
    pub fn with_calls(
        cl: ClContext,
        buffers: VertexBuffers,
        mems: [Mem; 2],
        gl_event: bool,
        calls: Box<dyn SharingCalls>,
    ) -> GlSharing {
        GlSharing {
            core: BackendCore::new(KIND, cl, buffers, mems),
            gl_event,
            calls,
        }
    }
}

impl Backend for GlSharing {
    type Mems = [Mem; 2];
    fn core(&self) -> &BackendCore {
        &self.core
    }

    fn hand_to_cl(&mut self, gl: &glow::Context) -> HandOver {
        let mut event = None;
        for step in frame_steps(self.gl_event) {
            match step {
                SyncStep::GlFinish => self.calls.gl_finish(gl),
                SyncStep::Acquire => {
                    event = Some(self.calls.acquire(&self.core.cl.queue, &self.core.mems)?)
                }
                _ => break,
            }
        }
        Ok(event)
    }

    fn hand_to_gl(&mut self, _gl: &glow::Context, after: Option<&Event>) -> HandOver {
        let event = match self
            .calls
            .release(&self.core.cl.queue, &self.core.mems, after)
        {
            Ok(event) => event,
            Err(e) => {
                // Not released: the objects are still CL's, so a later release may retry.
                self.core.acquired.set(true);
                return Err(e.into());
            }
        };
        // Released even if the wait fails: the objects are back with GL either way.
        self.calls.wait(&event)?;
        Ok(Some(event))
    }
}

#[cfg(test)]
mod tests;
