//! Keys and mouse gestures to viewer actions: pure functions, so the mapping is testable
//! without a window.

use winit::event::MouseButton;
use winit::keyboard::{Key, KeyCode, NamedKey, PhysicalKey};

/// Something a key asks the viewer to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    ToggleSmoothing,
    Taubin,
    Gaussian,
    MoreIterations,
    FewerIterations,
    LambdaDown,
    LambdaUp,
    MuDown,
    MuUp,
    ResetMesh,
    Screenshot,
    SaveMesh,
    Quit,
}

impl Action {
    /// Whether holding the key down should repeat it (steps do; toggles and one-shots don't).
    pub fn repeats(self) -> bool {
        matches!(
            self,
            Action::MoreIterations
                | Action::FewerIterations
                | Action::LambdaDown
                | Action::LambdaUp
                | Action::MuDown
                | Action::MuUp
        )
    }
}

/// The help line printed on start.
pub const HELP: &str =
    "drag: orbit | right/middle drag: pan | wheel: zoom | Space: smoothing on/off | \
T/G: Taubin/Gaussian | +/-: iterations per frame | [ ]: λ | ; ': μ | R: reset mesh | \
P: screenshot | M: save the mesh (PLY with the kernels' field) | Esc/Q: quit";

/// The action for a key: the character it types first (so `+` works on any layout), the key's
/// position second (so `[` works where the layout puts another character there).
pub fn action_for_key(logical: &Key, physical: PhysicalKey) -> Option<Action> {
    let by_char = match logical {
        Key::Named(NamedKey::Space) => Some(Action::ToggleSmoothing),
        Key::Named(NamedKey::Escape) => Some(Action::Quit),
        Key::Character(s) => match s.as_str() {
            "t" | "T" => Some(Action::Taubin),
            "g" | "G" => Some(Action::Gaussian),
            "+" | "=" => Some(Action::MoreIterations),
            "-" | "_" => Some(Action::FewerIterations),
            "[" => Some(Action::LambdaDown),
            "]" => Some(Action::LambdaUp),
            ";" => Some(Action::MuDown),
            "'" => Some(Action::MuUp),
            "r" | "R" => Some(Action::ResetMesh),
            "p" | "P" => Some(Action::Screenshot),
            "m" | "M" => Some(Action::SaveMesh),
            "q" | "Q" => Some(Action::Quit),
            _ => None,
        },
        _ => None,
    };
    by_char.or(match physical {
        PhysicalKey::Code(code) => match code {
            KeyCode::NumpadAdd => Some(Action::MoreIterations),
            KeyCode::NumpadSubtract => Some(Action::FewerIterations),
            KeyCode::BracketLeft => Some(Action::LambdaDown),
            KeyCode::BracketRight => Some(Action::LambdaUp),
            KeyCode::Semicolon => Some(Action::MuDown),
            KeyCode::Quote => Some(Action::MuUp),
            _ => None,
        },
        PhysicalKey::Unidentified(_) => None,
    })
}

/// What a mouse drag does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Drag {
    Orbit,
    Pan,
}

pub fn drag_for_button(button: MouseButton) -> Option<Drag> {
    match button {
        MouseButton::Left => Some(Drag::Orbit),
        MouseButton::Right | MouseButton::Middle => Some(Drag::Pan),
        _ => None,
    }
}

/// Radians of orbit per logical pixel of drag.
pub const ORBIT_RADIANS_PER_PIXEL: f64 = 0.008;

/// The distance factor of one wheel notch (a notch up zooms in).
pub fn zoom_factor(notches: f64) -> f64 {
    0.9f64.powf(notches.clamp(-20.0, 20.0))
}

/// Mouse state between events: which drag is held and where the cursor was.
#[derive(Debug, Default)]
pub struct MouseState {
    pub drag: Option<(Drag, MouseButton)>,
    pub last: Option<(f64, f64)>,
}

impl MouseState {
    /// Records a cursor position; returns the movement since the previous one, if a drag is on.
    pub fn moved(&mut self, x: f64, y: f64) -> Option<(Drag, f64, f64)> {
        let previous = self.last.replace((x, y));
        match (self.drag, previous) {
            (Some((drag, _)), Some((px, py))) => Some((drag, x - px, y - py)),
            _ => None,
        }
    }

    pub fn pressed(&mut self, button: MouseButton) {
        if let Some(d) = drag_for_button(button) {
            self.drag = Some((d, button));
        }
    }

    pub fn released(&mut self, button: MouseButton) {
        if self.drag.is_some_and(|(_, b)| b == button) {
            self.drag = None;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ch(s: &str) -> Key {
        Key::Character(s.into())
    }

    #[test]
    fn keys_map_to_actions() {
        let none = PhysicalKey::Code(KeyCode::F24);
        assert_eq!(
            action_for_key(&Key::Named(NamedKey::Space), none),
            Some(Action::ToggleSmoothing)
        );
        assert_eq!(action_for_key(&ch("T"), none), Some(Action::Taubin));
        assert_eq!(action_for_key(&ch("+"), none), Some(Action::MoreIterations));
        assert_eq!(action_for_key(&ch("'"), none), Some(Action::MuUp));
        assert_eq!(action_for_key(&ch("m"), none), Some(Action::SaveMesh));
        assert_eq!(action_for_key(&ch("x"), none), None);
        // A layout that types something else on the bracket key still steps λ.
        assert_eq!(
            action_for_key(&ch("ü"), PhysicalKey::Code(KeyCode::BracketLeft)),
            Some(Action::LambdaDown)
        );
        assert_eq!(
            action_for_key(&Key::Named(NamedKey::Escape), none),
            Some(Action::Quit)
        );
    }

    #[test]
    fn drags_report_deltas_only_while_held() {
        let mut m = MouseState::default();
        assert_eq!(m.moved(10.0, 10.0), None);
        m.pressed(MouseButton::Right);
        assert_eq!(m.moved(13.0, 8.0), Some((Drag::Pan, 3.0, -2.0)));
        m.released(MouseButton::Left);
        assert!(m.drag.is_some());
        m.released(MouseButton::Right);
        assert_eq!(m.moved(20.0, 20.0), None);
    }

    #[test]
    fn wheel_up_zooms_in() {
        assert!(zoom_factor(1.0) < 1.0 && zoom_factor(-1.0) > 1.0);
        assert!(zoom_factor(f64::INFINITY).is_finite() && zoom_factor(1e9) > 0.0);
    }
}
