//! gl-sharing without a driver that offers it: property lists, device matching, platform order,
//! refusals, and acquire/release against a recording stub of the CL calls.

use super::*;
use crate::compute::device;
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
    let gpu = crate::render::GpuMesh::upload(ctx.gl(), &crate::mesh::generate::icosphere(1, 1.0))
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
    let backend = GlSharing::with_calls(cl, gpu.vertex_buffers(), mems, gl_event, Box::new(stub));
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
    let pocl: Vec<DeviceInfoSummary> = devices.iter().filter(|d| d.is_pocl()).cloned().collect();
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

/// A listed device that is never passed to OpenCL: only its ids, kind and names are read.
fn fake_device(
    platform: usize,
    device: usize,
    name: &str,
    kind: &str,
    on: &str,
) -> DeviceInfoSummary {
    DeviceInfoSummary {
        platform: on.into(),
        platform_version: String::new(),
        name: name.into(),
        vendor: String::new(),
        driver: String::new(),
        version: String::new(),
        kind: kind.into(),
        compute_units: 1,
        global_mem_bytes: 0,
        max_alloc_bytes: 0,
        fp64: false,
        gl_sharing: false,
        gl_event: false,
        external_memory_opaque_fd: false,
        external_semaphore_opaque_fd: false,
        device_uuid: false,
        extensions: Vec::new(),
        // SAFETY: never passed to OpenCL; only compared with the other fake ids.
        platform_id: unsafe { PlatformId::from_raw(std::ptr::without_provenance_mut(platform)) },
        // SAFETY: as above.
        device_id: unsafe { DeviceId::from_raw(std::ptr::without_provenance_mut(device)) },
    }
}

/// The GPU machine's listing: PoCL first (as its ICD order has it), NVIDIA second.
fn pocl_then_nvidia() -> Vec<DeviceInfoSummary> {
    vec![
        fake_device(
            0x10,
            0x11,
            "cpu-sapphirerapids",
            "CPU",
            "Portable Computing Language",
        ),
        fake_device(0x20, 0x21, "NVIDIA H200", "GPU", "NVIDIA CUDA"),
        fake_device(0x20, 0x22, "NVIDIA H200 #2", "GPU", "NVIDIA CUDA"),
    ]
}

#[test]
fn the_gl_devices_platform_is_asked_first_then_gpus_then_the_rest() {
    let devices = pocl_then_nvidia();
    let (pocl, nvidia) = (devices[0].platform_id, devices[1].platform_id);
    let no_uuid = |_: &DeviceInfoSummary| None;
    // No UUIDs known (GL without GL_EXT_memory_object): the GPU platform first anyway.
    assert_eq!(platform_order(&devices, &[], &no_uuid), vec![nvidia, pocl]);
    // The UUID decides over the kind: a CPU device whose UUID is the GL device's comes first.
    let uuid_of = |d: &DeviceInfoSummary| (d.kind == "CPU").then_some([7u8; 16]);
    assert_eq!(
        platform_order(&devices, &[[7u8; 16]], &uuid_of),
        vec![pocl, nvidia]
    );
    // Among equals, the listing order.
    let two_cpus = vec![
        fake_device(0x30, 0x31, "a", "CPU", "A"),
        fake_device(0x40, 0x41, "b", "CPU", "B"),
    ];
    assert_eq!(
        platform_order(&two_cpus, &[], &no_uuid),
        vec![two_cpus[0].platform_id, two_cpus[1].platform_id]
    );
}

#[test]
fn device_choice_decides_which_platforms_are_asked() {
    let devices = pocl_then_nvidia();
    let gpu = candidates(&devices, DeviceChoice::Gpu).unwrap();
    assert!(gpu.iter().all(|d| d.kind == "GPU"), "{gpu:?}");
    assert_eq!(gpu.len(), 2);
    let pocl = candidates(&devices, DeviceChoice::Pocl).unwrap();
    assert_eq!(pocl.len(), 1);
    assert!(pocl[0].is_pocl());
    assert_eq!(candidates(&devices, DeviceChoice::Auto).unwrap().len(), 3);
    let e = candidates(&devices, DeviceChoice::Cpu)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--device cpu"), "{e}");
    let e = candidates(&devices[..1], DeviceChoice::Gpu)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--device gpu"), "{e}");
    // PoCL's clCreateFromGLBuffer exits the process: never called unlisted; others may be.
    assert!(!may_wrap_unlisted(&devices[0]));
    assert!(may_wrap_unlisted(&devices[1]));
}

#[test]
fn the_report_gives_each_platforms_answers_in_order() {
    let mut a = PlatformAnswers {
        platform: "NVIDIA CUDA".into(),
        answers: Vec::new(),
    };
    a.push("clGetGLContextInfoKHR", "CL_INVALID_OPERATION");
    a.push("clCreateContext", "CL_SUCCESS on NVIDIA H200");
    let b = PlatformAnswers {
        platform: "Portable Computing Language".into(),
        answers: vec![Answer {
            call: "clCreateContext",
            answer: "CL_SUCCESS".into(),
        }],
    };
    let r = report(&[a, b]);
    assert_eq!(
        r,
        "[NVIDIA CUDA] clGetGLContextInfoKHR → CL_INVALID_OPERATION; clCreateContext → \
         CL_SUCCESS on NVIDIA H200\n  [Portable Computing Language] clCreateContext → CL_SUCCESS"
    );
}
