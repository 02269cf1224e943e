//! The thesis' interop path (§5.6): `cl_khr_gl_sharing`. CL gets a context made with the GL
//! context's handles (`CL_GL_CONTEXT_KHR` + `CL_EGL_DISPLAY_KHR` or `CL_GLX_DISPLAY_KHR`), on
//! the device GL itself runs on (`clGetGLContextInfoKHR(CL_CURRENT_DEVICE_FOR_GL_CONTEXT_KHR)`),
//! and wraps the VBOs with `clCreateFromGLBuffer`. Each frame:
//! `glFinish` (unless `cl_khr_gl_event`) → `clEnqueueAcquireGLObjects` → chain →
//! `clEnqueueReleaseGLObjects` → wait for the release, all chained by events.
//!
//! No machine here offers the extension (PoCL 3.1 lacks it; the H100's CL refuses the
//! properties with -59), so everything that can be checked without it is unit-tested: the
//! property lists, device matching, the sync steps, the refusal.

use std::ffi::c_void;

use ocl::core::{
    self, ContextProperties, DeviceId, Event, GlContextInfo, GlContextInfoResult, Mem, MemFlags,
    PlatformId,
};

use super::{Interop, InteropError, InteropKind};
use crate::compute::{device, smoother::ClContext, DeviceInfoSummary};
use crate::platform::{GlContext, RawGlHandles};
use crate::render::VertexBuffers;

const KIND: InteropKind = InteropKind::GlSharing;

/// The CL context properties that tie a CL context to `handles`' GL context on `platform`.
/// OSMesa and unknown contexts have no display kind CL accepts: an error saying so.
pub fn context_properties(
    platform: PlatformId,
    handles: RawGlHandles,
) -> Result<ContextProperties, String> {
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
        RawGlHandles::OsMesa { .. } => {
            return Err(
                "the GL context is OSMesa's, which CL cannot share with (no CL_*_DISPLAY_KHR \
                 for it); use --gl egl on a driver with cl_khr_gl_sharing"
                    .into(),
            )
        }
        RawGlHandles::Unknown => {
            return Err("the GL context does not expose its native handles".into())
        }
    }
    Ok(props)
}

/// The listed device GL reported, which must also list `cl_khr_gl_sharing`.
pub fn match_device(
    gl_device: DeviceId,
    devices: &[DeviceInfoSummary],
) -> Result<&DeviceInfoSummary, String> {
    let d = devices
        .iter()
        .find(|d| d.device_id == gl_device)
        .ok_or_else(|| "clGetGLContextInfoKHR named a device that no platform lists".to_string())?;
    if !d.gl_sharing {
        return Err(format!("{} lacks cl_khr_gl_sharing", d.label()));
    }
    Ok(d)
}

/// Platforms worth asking: those with a device that lists `cl_khr_gl_sharing`. Empty is the
/// refusal, naming every device that was looked at.
pub fn sharing_platforms(devices: &[DeviceInfoSummary]) -> Result<Vec<PlatformId>, String> {
    let mut out: Vec<PlatformId> = Vec::new();
    for d in devices.iter().filter(|d| d.gl_sharing) {
        if !out.contains(&d.platform_id) {
            out.push(d.platform_id);
        }
    }
    if out.is_empty() {
        let names: Vec<String> = devices
            .iter()
            .map(|d| format!("{} [{}]", d.name.trim(), d.platform.trim()))
            .collect();
        return Err(format!(
            "no OpenCL device lists cl_khr_gl_sharing (looked at: {})",
            if names.is_empty() {
                "none".to_string()
            } else {
                names.join(", ")
            }
        ));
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

/// The GL context's CL device, or why there is none.
pub fn find_device(
    gl_ctx: &dyn GlContext,
) -> Result<(DeviceInfoSummary, ContextProperties), String> {
    let devices = device::list().map_err(|e| e.to_string())?;
    let platforms = sharing_platforms(&devices)?;
    let mut reasons = Vec::new();
    for p in platforms {
        let props = context_properties(p, gl_ctx.raw_handles())?;
        match core::get_gl_context_info_khr(&props, GlContextInfo::CurrentDevice) {
            Ok(GlContextInfoResult::CurrentDevice(id)) => match match_device(id, &devices) {
                Ok(d) => return Ok((d.clone(), props)),
                Err(e) => reasons.push(e),
            },
            Ok(other) => reasons.push(format!("unexpected answer {other:?}")),
            Err(e) => reasons.push(format!("clGetGLContextInfoKHR: {e}")),
        }
    }
    Err(reasons.join("; "))
}

/// Whether gl-sharing would work with this context: the device label, or why not.
pub fn probe(gl_ctx: &dyn GlContext) -> Result<String, String> {
    find_device(gl_ctx).map(|(d, _)| d.label())
}

/// CL views of the GL position and normal VBOs in a GL-shared context.
pub struct GlSharing {
    cl: ClContext,
    buffers: VertexBuffers,
    /// `[positions, normals]`, as `clEnqueue*GLObjects` takes them.
    mems: [Mem; 2],
    gl_event: bool,
    acquired: bool,
}

impl GlSharing {
    /// Ties CL to `gl_ctx` and wraps `buffers`' VBOs (read-write).
    pub fn new(gl_ctx: &dyn GlContext, buffers: VertexBuffers) -> Result<GlSharing, InteropError> {
        let (dev, props) = find_device(gl_ctx).map_err(|r| InteropError::unavailable(KIND, r))?;
        let context = core::create_context(Some(&props), &[dev.device_id], None, None)
            .map_err(|e| InteropError::unavailable(KIND, format!("clCreateContext: {e}")))?;
        let cl = ClContext::with_context(&dev, context)?;
        let wrap = |vbo: glow::Buffer| -> Result<Mem, InteropError> {
            // SAFETY: `vbo` is a live buffer of the GL context this CL context shares.
            unsafe {
                core::create_from_gl_buffer(&cl.context, vbo.0.get(), MemFlags::new().read_write())
            }
            .map_err(|e| InteropError::unavailable(KIND, format!("clCreateFromGLBuffer: {e}")))
        };
        let mems = [wrap(buffers.position)?, wrap(buffers.normal)?];
        Ok(GlSharing {
            gl_event: dev.gl_event,
            cl,
            buffers,
            mems,
            acquired: false,
        })
    }
}

impl Interop for GlSharing {
    fn kind(&self) -> InteropKind {
        KIND
    }
    fn cl(&self) -> &ClContext {
        &self.cl
    }
    fn buffers(&self) -> VertexBuffers {
        self.buffers
    }
    fn cl_positions(&self) -> &Mem {
        &self.mems[0]
    }
    fn cl_normals(&self) -> &Mem {
        &self.mems[1]
    }

    fn acquire(&mut self, gl: &glow::Context) -> Result<Option<Event>, InteropError> {
        if self.acquired {
            return Err(InteropError::Misuse("acquire twice without release".into()));
        }
        let mut event = Event::null();
        for step in frame_steps(self.gl_event) {
            match step {
                // SAFETY: a plain GL call on the current context.
                SyncStep::GlFinish => unsafe { glow::HasContext::finish(gl) },
                SyncStep::Acquire => core::enqueue_acquire_gl_objects(
                    &self.cl.queue,
                    &self.mems,
                    None::<Event>,
                    Some(&mut event),
                )?,
                _ => break,
            }
        }
        self.acquired = true;
        Ok(Some(event))
    }

    fn release(
        &mut self,
        _gl: &glow::Context,
        after: Option<&Event>,
    ) -> Result<Option<Event>, InteropError> {
        if !self.acquired {
            return Err(InteropError::Misuse("release without acquire".into()));
        }
        let mut event = Event::null();
        core::enqueue_release_gl_objects(&self.cl.queue, &self.mems, after, Some(&mut event))?;
        core::wait_for_event(&event)?;
        self.acquired = false;
        Ok(Some(event))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        .unwrap_err();
        assert!(e.contains("OSMesa"), "{e}");
        assert!(context_properties(fake_platform(), RawGlHandles::Unknown).is_err());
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
        let e = sharing_platforms(&pocl).unwrap_err();
        assert!(e.contains("cl_khr_gl_sharing"), "{e}");
        assert!(e.contains(pocl[0].name.trim()), "{e}");
        // The device matcher finds the device but still refuses it for the extension.
        let e = match_device(pocl[0].device_id, &pocl).unwrap_err();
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
        let stranger = unsafe { DeviceId::from_raw(std::ptr::without_provenance_mut(0x5)) };
        assert!(match_device(stranger, &capable).is_err());
    }
}
