//! Components (§5.1): behaviour attached to an actor, with `start` once and `update` per frame.

use std::any::Any;

use super::transform::Transform;

/// What a component may touch while it runs: its actor's transform, the GL context (to write
/// buffers), and the clock.
pub struct UpdateContext<'a> {
    pub gl: &'a glow::Context,
    /// The transform of the actor the component sits on.
    pub transform: &'a mut Transform,
    /// Seconds since the previous frame.
    pub dt: f64,
    /// Seconds since the scene started.
    pub time: f64,
}

/// Downcasting support, implemented for every `'static` type.
pub trait AsAny: Any {
    fn as_any(&self) -> &dyn Any;
    fn as_any_mut(&mut self) -> &mut dyn Any;
}

impl<T: Any> AsAny for T {
    fn as_any(&self) -> &dyn Any {
        self
    }
    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }
}

/// A component. Both hooks default to doing nothing: a MeshRenderer only holds data.
pub trait Component: AsAny {
    /// Runs once, before the first update.
    fn start(&mut self, _ctx: &mut UpdateContext) -> anyhow::Result<()> {
        Ok(())
    }
    /// Runs every frame before rendering.
    fn update(&mut self, _ctx: &mut UpdateContext) -> anyhow::Result<()> {
        Ok(())
    }
    /// Frees GL objects it owns.
    fn destroy(&mut self, _gl: &glow::Context) {}
}
