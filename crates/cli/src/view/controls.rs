//! From input to actions: the viewer's bindings (SPEC section 8) as a state machine
//! over window-independent input events. The window translates its events into
//! [`Input`]; the [`Controller`] keeps the view state (camera, lights, channel
//! visibility and opacity, method) and answers with [`Action`]s: commands for the
//! render thread, lines to print, or quitting.

use super::camera_control::{self as cc, Limits};
use super::render_thread::{Command, ShotKind};
use glam::Vec3;
use mdwt_core::{Aabb, Camera, Light, TransferFunction};
use mdwt_integrator::Method;

/// A mouse button.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Button {
    /// Orbits (pans with shift; moves the light in light mode).
    Left,
    /// Pans.
    Middle,
    /// Dollies.
    Right,
}

/// A key, as the text it types (so `S` is shift-s on any layout).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Key {
    /// A key that types this character.
    Char(char),
    /// Escape.
    Escape,
}

/// One input event, in window pixels (`y` down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Input {
    /// A button went down.
    Press(Button),
    /// A button came up.
    Release(Button),
    /// The cursor is at `(x, y)`.
    Cursor(f64, f64),
    /// The wheel turned by this many lines (positive: away from the user).
    Wheel(f32),
    /// Shift went down (`true`) or up.
    Shift(bool),
    /// A key was pressed (`repeat`: by the keyboard's auto-repeat).
    Key {
        /// The key.
        key: Key,
        /// Whether auto-repeat sent it.
        repeat: bool,
    },
    /// The window lost the focus: any drag ends (its release may never come).
    FocusLost,
}

/// What the controller asks for.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// A command for the render thread.
    Render(Command),
    /// A line for stdout (asked for: the camera line, the help).
    Print(String),
    /// A status line for stderr.
    Note(String),
    /// Close the viewer (exit status 0).
    Quit,
}

/// Opacity scale factor per `[` or `]` press.
pub const OPACITY_STEP: f32 = 1.25;
/// The opacity factor stays within `[1/MAX_OPACITY_FACTOR, MAX_OPACITY_FACTOR]` of
/// the channel's original `opacity_scale`.
pub const MAX_OPACITY_FACTOR: f32 = 1024.0;

/// One channel as the controls see it.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelState {
    /// Its instance.
    pub instance: usize,
    /// Its index in the instance's volume.
    pub channel: usize,
    /// Its name, for messages.
    pub name: String,
    /// The transfer function as loaded: toggling and scaling start from it.
    pub original: TransferFunction,
    /// The factor `[`/`]` applied to the original opacity scale.
    pub factor: f32,
    /// Whether it is shown (hidden: opacity scale 0).
    pub visible: bool,
}

impl ChannelState {
    /// The transfer function the renderer should have for this state.
    pub fn tf(&self) -> TransferFunction {
        let scale = if self.visible {
            self.original.opacity_scale * self.factor
        } else {
            0.0
        };
        self.original.clone().with_opacity_scale(scale)
    }
}

/// What a drag does, fixed when its button goes down.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum DragKind {
    Orbit,
    Dolly,
    Pan,
    Light,
}

/// The view state and the bindings.
#[derive(Clone, Debug)]
pub struct Controller {
    camera: Camera,
    home: Camera,
    limits: Limits,
    /// Image height in pixels, for pans.
    height: u32,
    cursor: Option<(f64, f64)>,
    drag: Option<(Button, DragKind)>,
    shift: bool,
    light_mode: bool,
    lights: Vec<Light>,
    channels: Vec<ChannelState>,
    selected: usize,
    method: Method,
}

/// The help `h` prints.
pub const HELP: &str = "\
mdwt view controls:
  left drag            orbit around the target
  right drag, wheel    dolly (move towards or away from the target)
  middle drag,
  shift + left drag    pan
  1-9                  show or hide channel 1-9 (and select it)
  [ ]                  lower or raise the selected channel's opacity (x0.8, x1.25);
                       the selected channel is the last one toggled (channel 1 at start)
  m  M                 next, previous method
  l                    light mode on or off: left drag moves the first directional
                       light (one is added, along the view, if the scene has none)
  r                    back to the starting view
  s  S                 write the picture: PNG, EXR (mdwt-view-NNNN.png/.exr)
  c                    print the --camera flag of this view
  h                    this help
  Esc                  quit";

impl Controller {
    /// Controls for a view starting at `camera`, of a scene with `bounds`, lit by
    /// `lights`, with `channels`, rendered by `method` at an image `height` pixels
    /// high.
    pub fn new(
        camera: Camera,
        bounds: &Aabb,
        lights: Vec<Light>,
        channels: Vec<ChannelState>,
        method: Method,
        height: u32,
    ) -> Self {
        Self {
            camera,
            home: camera,
            limits: Limits::new(bounds, &camera),
            height,
            cursor: None,
            drag: None,
            shift: false,
            light_mode: false,
            lights,
            channels,
            selected: 0,
            method,
        }
    }

    #[cfg(test)]
    /// The camera of the current view.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    #[cfg(test)]
    /// The channels' states.
    pub fn channels(&self) -> &[ChannelState] {
        &self.channels
    }

    #[cfg(test)]
    /// The method in use.
    pub fn method(&self) -> Method {
        self.method
    }

    #[cfg(test)]
    /// Whether left drags move the light.
    pub fn light_mode(&self) -> bool {
        self.light_mode
    }

    /// The image is now `height` pixels high (pans follow the cursor at this size).
    pub fn set_height(&mut self, height: u32) {
        self.height = height.max(1);
    }

    /// Handles one input event.
    pub fn handle(&mut self, input: Input) -> Vec<Action> {
        match input {
            Input::Press(button) => {
                if self.drag.is_none() {
                    let kind = match button {
                        Button::Left if self.light_mode => DragKind::Light,
                        Button::Left if self.shift => DragKind::Pan,
                        Button::Left => DragKind::Orbit,
                        Button::Middle => DragKind::Pan,
                        Button::Right => DragKind::Dolly,
                    };
                    self.drag = Some((button, kind));
                }
                vec![]
            }
            Input::Release(button) => {
                if self.drag.is_some_and(|(b, _)| b == button) {
                    self.drag = None;
                }
                vec![]
            }
            Input::Cursor(x, y) => {
                let last = self.cursor.replace((x, y));
                match (self.drag, last) {
                    (Some((_, kind)), Some((x0, y0))) => {
                        self.dragged(kind, (x - x0) as f32, (y - y0) as f32)
                    }
                    _ => vec![],
                }
            }
            Input::Wheel(lines) => self.move_camera(cc::dolly(
                &self.camera,
                cc::wheel_dolly_factor(lines),
                &self.limits,
            )),
            Input::Shift(down) => {
                self.shift = down;
                vec![]
            }
            Input::FocusLost => {
                self.drag = None;
                self.shift = false;
                vec![]
            }
            Input::Key { key, repeat } => self.key(key, repeat),
        }
    }

    fn dragged(&mut self, kind: DragKind, dx: f32, dy: f32) -> Vec<Action> {
        if dx == 0.0 && dy == 0.0 {
            return vec![];
        }
        match kind {
            DragKind::Orbit => self.move_camera(cc::orbit(&self.camera, dx, dy)),
            DragKind::Dolly => {
                let factor = cc::drag_dolly_factor(dy);
                self.move_camera(cc::dolly(&self.camera, factor, &self.limits))
            }
            DragKind::Pan => {
                self.move_camera(cc::pan(&self.camera, dx, dy, self.height, &self.limits))
            }
            DragKind::Light => {
                let Some(i) = self.directional_light() else {
                    return vec![];
                };
                if let Light::Directional { direction, .. } = &mut self.lights[i] {
                    *direction = cc::drag_direction(*direction, &self.camera, dx, dy);
                }
                vec![Action::Render(Command::Lights(self.lights.clone()))]
            }
        }
    }

    fn move_camera(&mut self, camera: Camera) -> Vec<Action> {
        if camera == self.camera || camera.validate().is_err() {
            return vec![];
        }
        self.camera = camera;
        vec![Action::Render(Command::Camera(camera))]
    }

    fn directional_light(&self) -> Option<usize> {
        self.lights
            .iter()
            .position(|l| matches!(l, Light::Directional { .. }))
    }

    fn key(&mut self, key: Key, repeat: bool) -> Vec<Action> {
        let c = match key {
            Key::Escape => return vec![Action::Quit],
            Key::Char(c) => c,
        };
        // Only the opacity keys act on auto-repeat: a held `s` should not write a
        // screenshot per repeat.
        if repeat && !matches!(c, '[' | ']') {
            return vec![];
        }
        match c {
            '1'..='9' => self.toggle(c as usize - '1' as usize),
            '[' => self.scale_opacity(1.0 / OPACITY_STEP),
            ']' => self.scale_opacity(OPACITY_STEP),
            'm' => self.step_method(1),
            'M' => self.step_method(Method::ALL.len() - 1),
            'l' | 'L' => self.toggle_light_mode(),
            'r' | 'R' => {
                let mut a = self.move_camera(self.home);
                a.push(Action::Note("view: back to the start".into()));
                a
            }
            's' => vec![Action::Render(Command::Screenshot(ShotKind::Png))],
            'S' => vec![Action::Render(Command::Screenshot(ShotKind::Exr))],
            'c' | 'C' => vec![match cc::camera_value(&self.camera) {
                Some(v) => Action::Print(format!("--camera {v}")),
                None => Action::Note(
                    "the view is orthographic: --camera gives perspective cameras only".into(),
                ),
            }],
            'h' | 'H' | '?' => vec![Action::Print(HELP.into())],
            _ => vec![],
        }
    }

    fn toggle(&mut self, k: usize) -> Vec<Action> {
        let count = self.channels.len();
        let Some(ch) = self.channels.get_mut(k) else {
            return vec![Action::Note(format!(
                "no channel {}: the scene has {count}",
                k + 1
            ))];
        };
        ch.visible = !ch.visible;
        self.selected = k;
        let note = format!(
            "channel {} ({}): {}",
            k + 1,
            ch.name,
            if ch.visible { "shown" } else { "hidden" }
        );
        vec![
            Action::Render(Command::TransferFunction {
                instance: ch.instance,
                channel: ch.channel,
                tf: ch.tf(),
            }),
            Action::Note(note),
        ]
    }

    fn scale_opacity(&mut self, step: f32) -> Vec<Action> {
        let k = self.selected;
        let Some(ch) = self.channels.get_mut(k) else {
            return vec![Action::Note("no channel to scale".into())];
        };
        let factor = (ch.factor * step).clamp(1.0 / MAX_OPACITY_FACTOR, MAX_OPACITY_FACTOR);
        // Scaling a hidden channel shows it: the user wants to see the change.
        if factor == ch.factor && ch.visible {
            return vec![Action::Note(format!(
                "channel {} ({}): opacity factor is at its limit {factor}",
                k + 1,
                ch.name
            ))];
        }
        ch.factor = factor;
        ch.visible = true;
        let note = format!(
            "channel {} ({}): opacity scale {} (x{:.3} of the original)",
            k + 1,
            ch.name,
            ch.original.opacity_scale * factor,
            factor
        );
        vec![
            Action::Render(Command::TransferFunction {
                instance: ch.instance,
                channel: ch.channel,
                tf: ch.tf(),
            }),
            Action::Note(note),
        ]
    }

    fn step_method(&mut self, by: usize) -> Vec<Action> {
        let all = Method::ALL;
        let i = all.iter().position(|&m| m == self.method).unwrap_or(0);
        self.method = all[(i + by) % all.len()];
        vec![
            Action::Render(Command::Method(self.method)),
            Action::Note(format!("method: {}", self.method)),
        ]
    }

    fn toggle_light_mode(&mut self) -> Vec<Action> {
        self.light_mode = !self.light_mode;
        self.drag = None;
        if !self.light_mode {
            return vec![Action::Note("light mode off: left drag orbits".into())];
        }
        let mut actions = Vec::new();
        if self.directional_light().is_none() {
            let (forward, _, _) = cc::frame(&self.camera);
            self.lights.push(Light::directional(forward, Vec3::ONE));
            actions.push(Action::Render(Command::Lights(self.lights.clone())));
            actions.push(Action::Note(
                "no directional light: added one travelling along the view (irradiance 1)".into(),
            ));
        }
        actions.push(Action::Note(
            "light mode on: left drag moves the light, l again to orbit".into(),
        ));
        actions
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tf(scale: f32) -> TransferFunction {
        TransferFunction::new(vec![[0.0, 1.0, 1.0, 1.0]], vec![[0.0, 0.0], [1.0, 1.0]])
            .with_opacity_scale(scale)
    }

    fn controller(lights: Vec<Light>) -> Controller {
        let channels = (0..3)
            .map(|c| ChannelState {
                instance: 0,
                channel: c,
                name: format!("c{c}"),
                original: tf(0.5 + c as f32),
                factor: 1.0,
                visible: true,
            })
            .collect();
        let camera = Camera::look_at(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y, 30.0);
        let bounds = Aabb::new(Vec3::splat(-1.0), Vec3::ONE);
        Controller::new(camera, &bounds, lights, channels, Method::OneDda, 512)
    }

    fn key(c: char) -> Input {
        Input::Key {
            key: Key::Char(c),
            repeat: false,
        }
    }

    fn commands(actions: &[Action]) -> Vec<&Command> {
        actions
            .iter()
            .filter_map(|a| match a {
                Action::Render(c) => Some(c),
                _ => None,
            })
            .collect()
    }

    fn drag(c: &mut Controller, button: Button, to: &[(f64, f64)]) -> Vec<Action> {
        let mut all = c.handle(Input::Cursor(100.0, 100.0));
        all.extend(c.handle(Input::Press(button)));
        for &(x, y) in to {
            all.extend(c.handle(Input::Cursor(x, y)));
        }
        all.extend(c.handle(Input::Release(button)));
        all
    }

    #[test]
    fn each_drag_kind_sends_the_camera_it_made() {
        let mut c = controller(vec![]);
        let start = *c.camera();
        let a = drag(&mut c, Button::Left, &[(110.0, 100.0), (120.0, 95.0)]);
        let cmds = commands(&a);
        assert_eq!(cmds.len(), 2, "one camera per motion");
        assert_eq!(*cmds[1], Command::Camera(*c.camera()));
        assert_eq!(
            *c.camera(),
            cc::orbit(&cc::orbit(&start, 10.0, 0.0), 10.0, -5.0)
        );

        // Right drag dollies, middle and shift-left pan.
        let mut c = controller(vec![]);
        drag(&mut c, Button::Right, &[(100.0, 80.0)]);
        let d = (c.camera().eye - c.camera().target).length();
        assert!(d < 5.0, "drag up moves in: {d}");
        for (button, shift) in [(Button::Middle, false), (Button::Left, true)] {
            let mut c = controller(vec![]);
            c.handle(Input::Shift(shift));
            drag(&mut c, button, &[(90.0, 100.0)]);
            assert_eq!(c.camera().target.y, 0.0);
            assert!(c.camera().target.x > 0.0, "drag left: the view moves right");
            assert_eq!(c.camera().eye - c.camera().target, start.eye - start.target);
        }
    }

    #[test]
    fn no_motion_without_a_button_and_no_command_without_a_change() {
        let mut c = controller(vec![]);
        assert!(c.handle(Input::Cursor(10.0, 10.0)).is_empty());
        assert!(c.handle(Input::Cursor(30.0, 50.0)).is_empty());
        c.handle(Input::Press(Button::Left));
        assert!(c.handle(Input::Cursor(30.0, 50.0)).is_empty(), "same place");
        c.handle(Input::FocusLost);
        assert!(c.handle(Input::Cursor(60.0, 50.0)).is_empty(), "drag ended");
    }

    #[test]
    fn the_wheel_dollies() {
        let mut c = controller(vec![]);
        let a = c.handle(Input::Wheel(2.0));
        assert_eq!(commands(&a).len(), 1);
        let d = (c.camera().eye - c.camera().target).length();
        assert!((d - 5.0 * 0.81).abs() < 1e-4, "{d}");
    }

    #[test]
    fn digits_toggle_channels_back_to_their_original_transfer_function() {
        let mut c = controller(vec![]);
        let a = c.handle(key('2'));
        let Command::TransferFunction {
            instance,
            channel,
            tf: hidden,
        } = commands(&a)[0].clone()
        else {
            panic!("{a:?}")
        };
        assert_eq!((instance, channel), (0, 1));
        assert_eq!(hidden.opacity_scale, 0.0);
        assert_eq!(hidden.opacity, tf(1.5).opacity);
        let a = c.handle(key('2'));
        let Command::TransferFunction { tf: shown, .. } = commands(&a)[0].clone() else {
            panic!("{a:?}")
        };
        assert_eq!(shown, tf(1.5), "exactly the original");
        // No such channel: a note, no command.
        let a = c.handle(key('7'));
        assert!(commands(&a).is_empty());
        assert!(matches!(&a[0], Action::Note(n) if n.contains("3")));
    }

    #[test]
    fn brackets_scale_the_last_toggled_channel() {
        let mut c = controller(vec![]);
        // At start channel 1 is selected.
        let a = c.handle(key(']'));
        let Command::TransferFunction { channel, tf, .. } = commands(&a)[0].clone() else {
            panic!()
        };
        assert_eq!(channel, 0);
        assert_eq!(tf.opacity_scale, 0.5 * OPACITY_STEP);
        // Toggle 3 off: it becomes the selected one; scaling shows it again.
        c.handle(key('3'));
        let a = c.handle(Input::Key {
            key: Key::Char('['),
            repeat: true,
        });
        let Command::TransferFunction { channel, tf, .. } = commands(&a)[0].clone() else {
            panic!()
        };
        assert_eq!(channel, 2);
        assert!((tf.opacity_scale - 2.5 / OPACITY_STEP).abs() < 1e-6);
        assert!(c.channels()[2].visible);
        // The factor stops at its limit.
        for _ in 0..100 {
            c.handle(key(']'));
        }
        assert_eq!(c.channels()[2].factor, MAX_OPACITY_FACTOR);
        let a = c.handle(key(']'));
        assert!(commands(&a).is_empty());
    }

    #[test]
    fn m_cycles_every_method_and_back() {
        let mut c = controller(vec![]);
        let mut seen = vec![c.method()];
        for _ in 0..Method::ALL.len() {
            let a = c.handle(key('m'));
            assert_eq!(commands(&a), [&Command::Method(c.method())]);
            seen.push(c.method());
        }
        assert_eq!(seen.first(), seen.last());
        let mut distinct = seen.clone();
        distinct.sort_by_key(|m| m.name());
        distinct.dedup();
        assert_eq!(distinct.len(), Method::ALL.len());
        c.handle(key('M'));
        assert_eq!(c.method(), Method::ALL[0], "M goes back");
    }

    #[test]
    fn light_mode_drags_the_first_directional_light_only() {
        let point = Light::point(Vec3::new(3.0, 3.0, 3.0), Vec3::ONE);
        let sun = Light::directional(Vec3::new(0.0, -1.0, 0.0), Vec3::splat(2.0));
        let mut c = controller(vec![point, sun]);
        let cam = *c.camera();
        c.handle(key('l'));
        assert!(c.light_mode());
        let a = drag(&mut c, Button::Left, &[(120.0, 100.0)]);
        assert_eq!(*c.camera(), cam, "the camera stays");
        let Command::Lights(lights) = commands(&a)[0] else {
            panic!("{a:?}")
        };
        assert_eq!(lights[0], point);
        let Light::Directional {
            direction,
            irradiance,
        } = lights[1]
        else {
            panic!()
        };
        assert_eq!(irradiance, Vec3::splat(2.0));
        assert!((direction.length() - 1.0).abs() < 1e-5 && direction != Vec3::NEG_Y);
        c.handle(key('l'));
        drag(&mut c, Button::Left, &[(130.0, 100.0)]);
        assert_ne!(*c.camera(), cam, "orbits again");
    }

    #[test]
    fn light_mode_adds_a_light_to_an_unlit_scene() {
        let mut c = controller(vec![]);
        let a = c.handle(key('l'));
        assert_eq!(
            commands(&a),
            [&Command::Lights(vec![Light::directional(
                Vec3::NEG_Z,
                Vec3::ONE
            )])]
        );
        // Toggling again adds nothing more.
        c.handle(key('l'));
        assert!(commands(&c.handle(key('l'))).is_empty());
    }

    #[test]
    fn keys_for_screenshots_camera_help_and_quit() {
        let mut c = controller(vec![]);
        assert_eq!(
            c.handle(key('s')),
            [Action::Render(Command::Screenshot(ShotKind::Png))]
        );
        assert_eq!(
            c.handle(key('S')),
            [Action::Render(Command::Screenshot(ShotKind::Exr))]
        );
        let held = Input::Key {
            key: Key::Char('s'),
            repeat: true,
        };
        assert!(
            c.handle(held).is_empty(),
            "auto-repeat writes no screenshot"
        );
        let [Action::Print(line)] = &c.handle(key('c'))[..] else {
            panic!()
        };
        assert_eq!(line, "--camera 0,0,5,0,0,0,0,1,0,30");
        assert!(matches!(&c.handle(key('h'))[..], [Action::Print(h)] if h.contains("orbit")));
        assert_eq!(
            c.handle(Input::Key {
                key: Key::Escape,
                repeat: false
            }),
            [Action::Quit]
        );
        // `r` returns to the start.
        drag(&mut c, Button::Left, &[(150.0, 120.0)]);
        let a = c.handle(key('r'));
        assert_eq!(commands(&a), [&Command::Camera(c.home)]);
    }
}
