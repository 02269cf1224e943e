//! Actors (§5.1): a transform, children, components. The scene itself is the root actor.

use glam::DMat4;

use super::component::Component;
pub use super::transform::Transform;

/// A node of the scene tree.
#[derive(Default)]
pub struct Actor {
    pub name: String,
    pub transform: Transform,
    pub children: Vec<Actor>,
    pub components: Vec<Box<dyn Component>>,
}

impl Actor {
    pub fn new(name: impl Into<String>) -> Actor {
        Actor {
            name: name.into(),
            ..Default::default()
        }
    }

    pub fn with_transform(mut self, t: Transform) -> Actor {
        self.transform = t;
        self
    }

    pub fn with_component(mut self, c: impl Component) -> Actor {
        self.components.push(Box::new(c));
        self
    }

    pub fn with_child(mut self, child: Actor) -> Actor {
        self.children.push(child);
        self
    }

    /// The first component of type `T` on this actor.
    pub fn component<T: Component>(&self) -> Option<&T> {
        self.components
            .iter()
            .find_map(|c| c.as_any().downcast_ref::<T>())
    }

    pub fn component_mut<T: Component>(&mut self) -> Option<&mut T> {
        self.components
            .iter_mut()
            .find_map(|c| c.as_any_mut().downcast_mut::<T>())
    }

    /// Depth-first visit of this actor and its descendants with their world transforms.
    pub fn visit<'a>(&'a self, parent: DMat4, f: &mut impl FnMut(&'a Actor, DMat4)) {
        let world = parent * self.transform.matrix();
        f(self, world);
        for c in &self.children {
            c.visit(world, f);
        }
    }

    /// The first actor (depth first) named `name`.
    pub fn find(&self, name: &str) -> Option<&Actor> {
        if self.name == name {
            return Some(self);
        }
        self.children.iter().find_map(|c| c.find(name))
    }

    pub fn find_mut(&mut self, name: &str) -> Option<&mut Actor> {
        if self.name == name {
            return Some(self);
        }
        self.children.iter_mut().find_map(|c| c.find_mut(name))
    }
}
