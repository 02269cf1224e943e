//! The thesis' interop path (§5.6): `cl_khr_gl_sharing`. CL gets a context made with the GL
//! context's handles (`CL_GL_CONTEXT_KHR` + `CL_EGL_DISPLAY_KHR` or `CL_GLX_DISPLAY_KHR`), on
//! the device GL itself runs on (`clGetGLContextInfoKHR(CL_CURRENT_DEVICE_FOR_GL_CONTEXT_KHR)`),
//! and wraps the VBOs with `clCreateFromGLBuffer`. Each frame:
//! `glFinish` (unless `cl_khr_gl_event`) → `clEnqueueAcquireGLObjects` → chain →
//! `clEnqueueReleaseGLObjects` → wait for the release, all chained by events.
//!
//! No machine here offers the extension (PoCL 3.1 lacks it; on the H100 a C probe's
//! `clCreateContext` with these properties answered -59, CL_INVALID_OPERATION — pbrcl itself
//! refuses earlier, since no device lists the extension, unless `--try-unlisted` asks the
//! driver anyway), so everything that can be checked without it is unit-tested: the property
//! lists, device matching, the refusal, and `acquire`/`release` themselves, run against a
//! recording stub of the CL calls ([`SharingCalls`]) so that an ordering bug fails a test.

use std::ffi::c_void;
use std::sync::atomic::{AtomicBool, Ordering};

use ocl::core::{
    self, CommandQueue, ContextProperties, DeviceId, Event, GlContextInfo, GlContextInfoResult,
    Mem, MemFlags, PlatformId,
};

use super::{Backend, BackendCore, InteropError, InteropKind};
use crate::compute::{device, ClContext, ComputeError, DeviceInfoSummary};
use crate::platform::{GlContext, RawGlHandles};
use crate::render::VertexBuffers;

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
    /// One reason per platform asked.
    #[error("{}", .0.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "))]
    Platforms(Vec<SharingRefusal>),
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

/// `--try-unlisted`: ask every platform for a GL-shared context even where no device lists
/// `cl_khr_gl_sharing`, so the refusal is the driver's own answer (set once by the CLI).
static TRY_UNLISTED: AtomicBool = AtomicBool::new(false);

/// Sets `--try-unlisted` for the gl-sharing backends made after this.
pub fn set_try_unlisted(on: bool) {
    TRY_UNLISTED.store(on, Ordering::Relaxed);
}

/// The GL context's CL device, or why there is none. With `--try-unlisted`
/// ([`set_try_unlisted`]) every platform is asked, and where `clGetGLContextInfoKHR` does not
/// name a device, the platform's GPUs (else its first device) are candidates, so that
/// `clCreateContext` gives the driver's answer.
pub fn find_device(
    gl_ctx: &dyn GlContext,
) -> Result<(DeviceInfoSummary, ContextProperties), SharingRefusal> {
    let devices = device::list()?;
    let unlisted = TRY_UNLISTED.load(Ordering::Relaxed);
    let platforms = match sharing_platforms(&devices) {
        Ok(p) => p,
        Err(e) if !unlisted => return Err(SharingRefusal::Unlisted(Box::new(e))),
        Err(_) => {
            let mut all: Vec<PlatformId> = Vec::new();
            for d in &devices {
                if !all.contains(&d.platform_id) {
                    all.push(d.platform_id);
                }
            }
            all
        }
    };
    let mut reasons = Vec::new();
    for p in platforms {
        let props = context_properties(p, gl_ctx.raw_handles())?;
        match core::get_gl_context_info_khr(&props, GlContextInfo::CurrentDevice) {
            Ok(GlContextInfoResult::CurrentDevice(id)) => match match_device(id, &devices) {
                Ok(d) => return Ok((d.clone(), props)),
                Err(e) if unlisted => {
                    if let Some(d) = devices.iter().find(|d| d.device_id == id) {
                        log::warn!("gl-sharing --try-unlisted: {e}; trying it anyway");
                        return Ok((d.clone(), props));
                    }
                    reasons.push(e)
                }
                Err(e) => reasons.push(e),
            },
            Ok(other) => reasons.push(SharingRefusal::UnexpectedAnswer(format!("{other:?}"))),
            Err(e) => {
                let why = e.to_string();
                reasons.push(SharingRefusal::ContextInfo(e));
                if unlisted {
                    let on: Vec<&DeviceInfoSummary> =
                        devices.iter().filter(|d| d.platform_id == p).collect();
                    if let Some(d) = on.iter().find(|d| d.is_gpu()).or(on.first()) {
                        log::warn!(
                            "gl-sharing --try-unlisted: clGetGLContextInfoKHR: {why}; trying \
                             clCreateContext on {} anyway",
                            d.label()
                        );
                        return Ok(((*d).clone(), props));
                    }
                }
            }
        }
    }
    Err(SharingRefusal::Platforms(reasons))
}

/// Whether gl-sharing would work with this context: the device label, or why not.
pub fn probe(gl_ctx: &dyn GlContext) -> Result<String, SharingRefusal> {
    find_device(gl_ctx).map(|(d, _)| d.label())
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

/// `clCreateContext` called directly: ocl's wrapper refuses GL properties by itself when the
/// device does not list `cl_khr_gl_sharing`, and `--try-unlisted` wants the driver's answer.
/// The error is the CL status.
fn create_shared_context(
    props: &ContextProperties,
    device: DeviceId,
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
            std::ptr::null_mut(),
            &mut status,
        )
    };
    if status != 0 || ctx.is_null() {
        return Err(status);
    }
    // SAFETY: a context clCreateContext just returned, owned by the wrapper from here on.
    Ok(unsafe { core::Context::from_raw_create_ptr(ctx) })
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
    pub fn new(gl_ctx: &dyn GlContext, buffers: VertexBuffers) -> Result<GlSharing, InteropError> {
        let (dev, props) = find_device(gl_ctx).map_err(|r| InteropError::unavailable(KIND, r))?;
        let unlisted = if dev.gl_sharing {
            ""
        } else {
            " (--try-unlisted: the device does not list cl_khr_gl_sharing; this is the driver's answer)"
        };
        let context = create_shared_context(&props, dev.device_id).map_err(|status| {
            InteropError::unavailable(
                KIND,
                format!(
                    "clCreateContext on {}: {}{unlisted}",
                    dev.label(),
                    super::external_memory::cl_status_name(status)
                ),
            )
        })?;
        if !dev.gl_sharing {
            // --try-unlisted got this far: the driver accepted the GL properties. Wrapping VBOs
            // needs the extension the device does not offer (PoCL's clCreateFromGLBuffer exits
            // the process), so the answer is recorded and the backend refused here.
            drop(context);
            return Err(InteropError::unavailable(
                KIND,
                format!(
                    "--try-unlisted: clCreateContext with the GL context's properties succeeded \
                     on {}, which does not list cl_khr_gl_sharing; pbrcl does not call \
                     clCreateFromGLBuffer on it",
                    dev.label()
                ),
            ));
        }
        let cl = ClContext::with_context(&dev, context)?;
        let wrap = |vbo: glow::Buffer| -> Result<Mem, InteropError> {
            // SAFETY: `vbo` is a live buffer of the GL context this CL context shares.
            unsafe {
                core::create_from_gl_buffer(&cl.context, vbo.0.get(), MemFlags::new().read_write())
            }
            .map_err(|e| {
                InteropError::unavailable(KIND, format!("clCreateFromGLBuffer: {e}{unlisted}"))
            })
        };
        let mems = [wrap(buffers.position)?, wrap(buffers.normal)?];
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

    fn hand_to_cl(&mut self, gl: &glow::Context) -> Result<Option<Event>, InteropError> {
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

    fn hand_to_gl(
        &mut self,
        _gl: &glow::Context,
        after: Option<&Event>,
    ) -> Result<Option<Event>, InteropError> {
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
mod tests {
    use super::*;
    use crate::interop::Interop;

    const CL_CONTEXT_PLATFORM: isize = 0x1084;
    const CL_GL_CONTEXT_KHR: isize = 0x2008;
    const CL_EGL_DISPLAY_KHR: isize = 0x2009;
    const CL_GLX_DISPLAY_KHR: isize = 0x200A;

    /// The (key, value) pairs of a zero-terminated property list.
    fn pairs(raw: &[isize]) -> Vec<(isize, isize)> {
        assert_eq!(raw.last(), Some(&0), "property list must end with 0");
        raw[..raw.len() - 1]
            .chunks_exact(2)
            .map(|c| (c[0], c[1]))
            .collect()
    }

    fn fake_platform() -> PlatformId {
        // SAFETY: never passed to OpenCL; only serialised into a property list.
        unsafe { PlatformId::from_raw(std::ptr::without_provenance_mut(0x1000)) }
    }

    #[test]
    fn egl_properties_name_context_display_and_platform() {
        let h = RawGlHandles::Egl {
            display: std::ptr::without_provenance(0xd15),
            context: std::ptr::without_provenance(0xc7c),
        };
        let mut p = pairs(&context_properties(fake_platform(), h).unwrap().to_raw());
        p.sort();
        assert_eq!(
            p,
            vec![
                (CL_CONTEXT_PLATFORM, 0x1000),
                (CL_GL_CONTEXT_KHR, 0xc7c),
                (CL_EGL_DISPLAY_KHR, 0xd15)
            ]
        );
    }

    #[test]
    fn glx_properties_use_the_glx_display() {
        let h = RawGlHandles::Glx {
            display: std::ptr::without_provenance(0xd15),
            context: std::ptr::without_provenance(0xc7c),
        };
        let p = pairs(&context_properties(fake_platform(), h).unwrap().to_raw());
        assert!(p.contains(&(CL_GLX_DISPLAY_KHR, 0xd15)));
        assert!(p.contains(&(CL_GL_CONTEXT_KHR, 0xc7c)));
        assert!(!p.iter().any(|&(k, _)| k == CL_EGL_DISPLAY_KHR));
    }

    #[test]
    fn osmesa_and_unknown_contexts_are_refused() {
        let e = context_properties(
            fake_platform(),
            RawGlHandles::OsMesa {
                context: std::ptr::without_provenance(1),
            },
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("OSMesa"), "{e}");
        assert!(context_properties(fake_platform(), RawGlHandles::Unknown).is_err());
    }

    /// What the stub saw, with events by handle.
    #[derive(Clone, Debug, PartialEq, Eq)]
    enum Call {
        GlFinish,
        Acquire { mems: [usize; 2], event: usize },
        Release { after: Option<usize>, event: usize },
        Wait(usize),
    }

    /// Records every call; hands out completed user events; fails `acquire` when told to.
    struct Stub {
        log: std::rc::Rc<std::cell::RefCell<Vec<Call>>>,
        context: ocl::core::Context,
        fail_acquire: bool,
    }

    fn handle(e: &Event) -> usize {
        // SAFETY: reads the handle's value only; the event outlives the call.
        unsafe { *ocl::core::ClEventPtrRef::as_ptr_ref(e) as usize }
    }

    impl Stub {
        fn event(&self) -> ocl::core::Result<Event> {
            let e = core::create_user_event(&self.context)?;
            core::set_user_event_status(&e, ocl::core::CommandExecutionStatus::Complete)?;
            Ok(e)
        }
    }

    impl SharingCalls for Stub {
        fn gl_finish(&mut self, _gl: &glow::Context) {
            self.log.borrow_mut().push(Call::GlFinish);
        }
        fn acquire(&mut self, _q: &CommandQueue, mems: &[Mem; 2]) -> ocl::core::Result<Event> {
            if self.fail_acquire {
                return Err("stub: CL_INVALID_GL_OBJECT".into());
            }
            let e = self.event()?;
            self.log.borrow_mut().push(Call::Acquire {
                mems: [mems[0].as_ptr() as usize, mems[1].as_ptr() as usize],
                event: handle(&e),
            });
            Ok(e)
        }
        fn release(
            &mut self,
            _q: &CommandQueue,
            _mems: &[Mem; 2],
            after: Option<&Event>,
        ) -> ocl::core::Result<Event> {
            let e = self.event()?;
            self.log.borrow_mut().push(Call::Release {
                after: after.map(handle),
                event: handle(&e),
            });
            Ok(e)
        }
        fn wait(&mut self, event: &Event) -> ocl::core::Result<()> {
            self.log.borrow_mut().push(Call::Wait(handle(event)));
            Ok(())
        }
    }

    /// A GlSharing over PoCL with plain CL buffers as its "GL objects" and the stub doing the
    /// calls, on a real EGL context (llvmpipe in CI) for the `gl` argument.
    struct Rig {
        ctx: crate::platform::HeadlessContext,
        gpu: crate::render::GpuMesh,
        backend: GlSharing,
        log: std::rc::Rc<std::cell::RefCell<Vec<Call>>>,
        mems: [usize; 2],
    }

    fn rig(gl_event: bool, fail_acquire: bool) -> Rig {
        let pocl = device::choose(crate::compute::DeviceChoice::Pocl)
            .expect("OpenCL")
            .expect("PoCL (CI installs pocl-opencl-icd)");
        let cl = ClContext::new(&pocl).expect("PoCL context");
        let ctx = crate::platform::HeadlessContext::new(crate::platform::GlBackend::Egl)
            .expect("an EGL context (CI: Mesa llvmpipe)");
        let gpu =
            crate::render::GpuMesh::upload(ctx.gl(), &crate::mesh::generate::icosphere(1, 1.0))
                .expect("upload");
        let buffer = || {
            // SAFETY: a plain read-write allocation, no host pointer.
            unsafe {
                core::create_buffer::<_, f32>(&cl.context, MemFlags::new().read_write(), 64, None)
            }
            .expect("CL buffer")
        };
        let mems = [buffer(), buffer()];
        let ids = [mems[0].as_ptr() as usize, mems[1].as_ptr() as usize];
        let log = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
        let stub = Stub {
            log: log.clone(),
            context: cl.context.clone(),
            fail_acquire,
        };
        let backend =
            GlSharing::with_calls(cl, gpu.vertex_buffers(), mems, gl_event, Box::new(stub));
        Rig {
            ctx,
            gpu,
            backend,
            log,
            mems: ids,
        }
    }

    impl Drop for Rig {
        fn drop(&mut self) {
            self.gpu.destroy(self.ctx.gl());
        }
    }

    #[test]
    fn acquire_finishes_gl_then_acquires_and_release_waits_on_the_chain() {
        let mut r = rig(false, false);
        let gl = r.ctx.gl();
        let acquired = r.backend.acquire(gl).unwrap().expect("acquire's event");
        // The chain: an event the caller's kernels would end with.
        let chain = core::create_user_event(&r.backend.cl().context).unwrap();
        core::set_user_event_status(&chain, ocl::core::CommandExecutionStatus::Complete).unwrap();
        let released = r
            .backend
            .release(gl, Some(&chain))
            .unwrap()
            .expect("release's event");
        assert_eq!(
            *r.log.borrow(),
            vec![
                Call::GlFinish,
                Call::Acquire {
                    mems: r.mems,
                    event: handle(&acquired)
                },
                Call::Release {
                    after: Some(handle(&chain)),
                    event: handle(&released)
                },
                Call::Wait(handle(&released)),
            ],
            "glFinish → acquire (both VBOs, its event returned) → release after the chain → wait"
        );
        // A second frame repeats the same sequence.
        r.backend.acquire(gl).unwrap();
        r.backend.release(gl, None).unwrap();
        let log = r.log.borrow();
        assert_eq!(log.len(), 8);
        assert_eq!(log[4], Call::GlFinish);
        assert!(matches!(log[6], Call::Release { after: None, .. }));
    }

    #[test]
    fn with_gl_event_acquire_does_not_finish_gl() {
        let mut r = rig(true, false);
        let gl = r.ctx.gl();
        r.backend.acquire(gl).unwrap();
        r.backend.release(gl, None).unwrap();
        let log = r.log.borrow();
        assert!(!log.contains(&Call::GlFinish), "{log:?}");
        assert!(matches!(log[0], Call::Acquire { .. }), "{log:?}");
        assert!(matches!(log[1], Call::Release { .. }), "{log:?}");
        assert!(matches!(log[2], Call::Wait(_)), "{log:?}");
    }

    #[test]
    fn misuse_is_refused_before_any_cl_call() {
        let mut r = rig(false, false);
        let gl = r.ctx.gl();
        let e = r
            .backend
            .release(gl, None)
            .expect_err("release without acquire");
        assert!(matches!(e, InteropError::Misuse(_)), "{e}");
        assert!(r.log.borrow().is_empty(), "{:?}", r.log.borrow());
        r.backend.acquire(gl).unwrap();
        let n = r.log.borrow().len();
        let e = r.backend.acquire(gl).expect_err("acquire twice");
        assert!(matches!(e, InteropError::Misuse(_)), "{e}");
        assert_eq!(r.log.borrow().len(), n, "a refused acquire made CL calls");
        r.backend.release(gl, None).unwrap();
    }

    #[test]
    fn a_failed_acquire_is_an_error_and_leaves_nothing_acquired() {
        let mut r = rig(false, true);
        let gl = r.ctx.gl();
        let e = r.backend.acquire(gl).expect_err("the stub refuses");
        assert!(e.to_string().contains("CL_INVALID_GL_OBJECT"), "{e}");
        // Not acquired: release is misuse, not a CL call on objects CL does not hold.
        let e = r.backend.release(gl, None).expect_err("nothing to release");
        assert!(matches!(e, InteropError::Misuse(_)), "{e}");
        assert_eq!(*r.log.borrow(), vec![Call::GlFinish]);
    }

    #[test]
    fn glfinish_only_without_gl_event_and_release_after_chain() {
        use SyncStep::*;
        assert_eq!(
            frame_steps(false),
            vec![GlFinish, Acquire, Chain, Release, WaitRelease]
        );
        assert_eq!(
            frame_steps(true),
            vec![Acquire, Chain, Release, WaitRelease]
        );
    }

    #[test]
    fn pocl_is_refused_with_the_missing_extension_named() {
        let devices = device::list().expect("PoCL is installed in CI");
        let pocl: Vec<DeviceInfoSummary> =
            devices.iter().filter(|d| d.is_pocl()).cloned().collect();
        assert!(!pocl.is_empty(), "no PoCL device to test the refusal on");
        assert!(pocl.iter().all(|d| !d.gl_sharing), "PoCL grew gl_sharing?");
        let e = sharing_platforms(&pocl).unwrap_err().to_string();
        assert!(e.contains("cl_khr_gl_sharing"), "{e}");
        assert!(e.contains(pocl[0].name.trim()), "{e}");
        // The device matcher finds the device but still refuses it for the extension.
        let e = match_device(pocl[0].device_id, &pocl)
            .unwrap_err()
            .to_string();
        assert!(e.contains("lacks cl_khr_gl_sharing"), "{e}");
        // With the flag set (as on a sharing-capable driver) the same device matches.
        let mut capable = pocl.clone();
        capable[0].gl_sharing = true;
        assert_eq!(
            match_device(pocl[0].device_id, &capable).unwrap().device_id,
            pocl[0].device_id
        );
        assert_eq!(
            sharing_platforms(&capable).unwrap(),
            vec![pocl[0].platform_id]
        );
        // A device id no platform lists is not matched.
        // SAFETY: never passed to OpenCL; only compared with the listed ids.
        let stranger = unsafe { DeviceId::from_raw(std::ptr::without_provenance_mut(0x5)) };
        assert!(match_device(stranger, &capable).is_err());
    }
}
