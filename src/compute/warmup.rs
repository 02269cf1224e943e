//! Start-up that waits for nothing: finding the device, creating its CL context and building
//! the chain's program depend only on the command line, so they run on a thread while the
//! main thread reads the file and builds the topology and the layout. The main thread waits
//! only for what was not hidden (the `context` stage then names that wait).

use std::thread::JoinHandle;
use std::time::Instant;

use super::chain::{ChainConfig, ChainProgram};
use super::context::{ms_since, ClContext};
use super::device::DeviceInfoSummary;
use super::error::ComputeError;

/// A device made ready: its context and queue, and the chain's program built on it.
pub struct Prepared {
    pub device: DeviceInfoSummary,
    pub ctx: ClContext,
    pub program: ChainProgram,
    /// The thread's own wall time: choosing the device, the context, the program (ms).
    pub choose_ms: f64,
    pub context_ms: f64,
    pub program_build_ms: f64,
    /// What the caller's own step on the thread took ([`Warmup::start_then`]; ms).
    pub then_ms: f64,
    /// Made on the start-up thread (its times overlapped the main thread's work).
    pub on_thread: bool,
}

impl Prepared {
    /// On this thread: the context on `device` and the program of `config`.
    pub fn now(device: &DeviceInfoSummary, config: &ChainConfig) -> Result<Prepared, ComputeError> {
        let t = Instant::now();
        let ctx = ClContext::new(device)?;
        let context_ms = ms_since(t);
        let t = Instant::now();
        let program = ChainProgram::build(&ctx, config)?;
        Ok(Prepared {
            device: device.clone(),
            ctx,
            program,
            choose_ms: 0.0,
            context_ms,
            program_build_ms: ms_since(t),
            then_ms: 0.0,
            on_thread: false,
        })
    }

    /// The thread's whole wall time.
    pub fn thread_ms(&self) -> f64 {
        self.choose_ms + self.context_ms + self.program_build_ms + self.then_ms
    }
}

/// The device being made ready on a thread; `None` from the chooser means the float64 CPU
/// reference (no device). Dropped unjoined (an error on the main thread), it still waits for
/// the thread: a process that exits while the thread is inside the OpenCL driver's start-up
/// runs the driver's static destructors under it (PoCL's LLVM aborted with "inconsistency in
/// registered CommandLine options" or a SIGSEGV on the error exits of `smooth`).
pub struct Warmup<E, X = ()> {
    handle: Option<JoinHandle<Ready<E, X>>>,
}

/// What the start-up thread ends with: the device made ready and the caller's extra, or none.
type Ready<E, X> = Result<Option<(Prepared, X)>, E>;

impl<E: From<ComputeError> + Send + 'static> Warmup<E> {
    /// Starts `choose` (which device, if any), then the context and `config`'s program, on
    /// a thread of its own.
    pub fn start(
        choose: impl FnOnce() -> Result<Option<DeviceInfoSummary>, E> + Send + 'static,
        config: ChainConfig,
    ) -> Warmup<E> {
        Warmup::start_then(choose, config, |_| ())
    }

    /// Waits for the thread; a panic there is carried on here.
    pub fn join(self) -> Result<Option<Prepared>, E> {
        Ok(self.join_then()?.map(|(p, ())| p))
    }
}

impl<E: From<ComputeError> + Send + 'static, X: Send + 'static> Warmup<E, X> {
    /// As [`Warmup::start`], then `then` on the new context, on the same thread: what else
    /// depends only on the command line (`compute` builds the user kernels there).
    pub fn start_then(
        choose: impl FnOnce() -> Result<Option<DeviceInfoSummary>, E> + Send + 'static,
        config: ChainConfig,
        then: impl FnOnce(&ClContext) -> X + Send + 'static,
    ) -> Warmup<E, X> {
        let handle = std::thread::Builder::new()
            .name("pbrcl-device-warmup".into())
            .spawn(move || {
                let t = Instant::now();
                let Some(device) = choose()? else {
                    return Ok(None);
                };
                let choose_ms = ms_since(t);
                let mut p = Prepared::now(&device, &config)?;
                p.choose_ms = choose_ms;
                p.on_thread = true;
                let t = Instant::now();
                let x = then(&p.ctx);
                p.then_ms = ms_since(t);
                Ok(Some((p, x)))
            })
            .expect("spawning the device start-up thread");
        Warmup {
            handle: Some(handle),
        }
    }

    /// Waits for the thread: the device made ready and what `then` gave; a panic there is
    /// carried on here.
    pub fn join_then(mut self) -> Result<Option<(Prepared, X)>, E> {
        let handle = self.handle.take().expect("joined once: join takes self");
        match handle.join() {
            Ok(r) => r,
            Err(panic) => std::panic::resume_unwind(panic),
        }
    }
}

impl<E, X> Drop for Warmup<E, X> {
    fn drop(&mut self) {
        if let Some(handle) = self.handle.take() {
            // What it made (or its error) is not wanted: only its end.
            let _ = handle.join();
        }
    }
}
