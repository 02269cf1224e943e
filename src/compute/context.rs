//! A context and an in-order, profiling command queue on one device.

use ocl::core::{self, CommandQueue, Context, ContextProperties};

use super::device::DeviceInfoSummary;
use super::error::ComputeError;

/// A context and an in-order, profiling command queue on one device (cheap to clone: the
/// handles are reference counted).
#[derive(Clone)]
pub struct ClContext {
    pub device: DeviceInfoSummary,
    pub context: Context,
    pub queue: CommandQueue,
}

impl ClContext {
    /// Waits until every command on the queue is done.
    pub fn finish(&self) -> Result<(), ComputeError> {
        Ok(core::finish(&self.queue)?)
    }

    /// Submits the queue's commands to the device without waiting.
    pub fn flush(&self) -> Result<(), ComputeError> {
        Ok(core::flush(&self.queue)?)
    }

    /// A plain context on `device` (the interop layer makes its own with GL properties).
    pub fn new(device: &DeviceInfoSummary) -> Result<ClContext, ComputeError> {
        let props = ContextProperties::new().platform(device.platform_id);
        let context = core::create_context(Some(&props), &[device.device_id], None, None)?;
        Self::with_context(device, context)
    }

    /// Wraps an existing context (e.g. one created with `CL_GL_CONTEXT_KHR`).
    pub fn with_context(
        device: &DeviceInfoSummary,
        context: Context,
    ) -> Result<ClContext, ComputeError> {
        let queue = core::create_command_queue(
            &context,
            device.device_id,
            Some(core::QUEUE_PROFILING_ENABLE),
        )?;
        Ok(ClContext {
            device: device.clone(),
            context,
            queue,
        })
    }
}

/// Milliseconds since `t`.
pub fn ms_since(t: std::time::Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
