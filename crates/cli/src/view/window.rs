//! The window: winit's event loop on the main thread, presenting the render thread's
//! frames through softbuffer (a CPU framebuffer is what mdwt makes; no GPU is
//! needed), turning input into [`controls::Input`] and the controller's actions into
//! commands, prints and quitting.
//!
//! The event loop never waits on a pass: frames arrive as user events from the
//! render thread, and input is handled as it comes. With `MDWT_VIEW_LOG=FILE` (or
//! `-` for stderr) the window logs, with wall-clock times in seconds, each input
//! event it receives, each command it sends and each frame it presents, so that the
//! time from an input to the first picture of the new view can be measured from
//! outside (scripts/test_viewer.sh does), and how late the title timer woke the
//! event loop (how promptly this thread runs while passes keep the cores busy).

use super::controls::{self, Action, Button, ChannelState, Controller, Input, Key};
use super::render_thread::{self, Command, Link, LoopOptions, Notice};
use crate::CliError;
use mdwt_integrator::Method;
use std::collections::VecDeque;
use std::io::Write;
use std::num::NonZeroU32;
use std::rc::Rc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, StartCause, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key as WinitKey, NamedKey};
use winit::window::{Window, WindowId};

/// How often the title is refreshed at most (and at least, while the window is up).
const TITLE_PERIOD: Duration = Duration::from_millis(250);
/// Pixels of scrolling that count as one wheel line (touchpads scroll in pixels).
const PIXELS_PER_LINE: f64 = 40.0;

/// Opens a window titled after `label`, `size` pixels large until the renderer says
/// otherwise, starts the render thread with `prepare` and returns when the window is
/// closed.
pub fn run(
    label: String,
    size: (u32, u32),
    method: Method,
    prepare: render_thread::Prepare,
    options: LoopOptions,
) -> Result<(), CliError> {
    let event_loop = EventLoop::<Notice>::with_user_event()
        .build()
        .map_err(|e| CliError(format!("cannot open a window: {}", os_message(&e))))?;
    let proxy = event_loop.create_proxy();
    let notify: render_thread::Notify = Box::new(move |n| {
        // A closed event loop means the window is going away: nothing to tell.
        let _ = proxy.send_event(n);
    });
    let log = Log::from_env()?;
    let (link, thread) = render_thread::spawn(prepare, options, notify)
        .map_err(|e| CliError(format!("cannot start the render thread: {e}")))?;
    let mut app = App {
        label,
        link,
        window: None,
        surface: None,
        surface_size: (0, 0),
        size,
        method,
        controller: None,
        spp: 0,
        presents: VecDeque::new(),
        last_title: None,
        log,
        error: None,
        last_seq: 0,
    };
    let result = event_loop.run_app(&mut app);
    app.link.send(Command::Quit);
    let error = app.error.take();
    let rendering = app.controller.is_some();
    // Closes the window before waiting for the render thread to notice.
    drop(app);
    // A render thread still loading or building cannot be interrupted and holds
    // nothing worth waiting for: the process ends without it. Once it renders, it
    // stops within a few rounds of samples (after finishing a screenshot it is writing).
    let joined = if rendering {
        thread.join().is_ok()
    } else {
        true
    };
    result.map_err(|e| CliError(format!("window: {e}")))?;
    if let Some(e) = error {
        return Err(CliError(e));
    }
    if joined {
        Ok(())
    } else {
        Err(CliError("the render thread failed".into()))
    }
}

struct App {
    label: String,
    link: Link,
    window: Option<Rc<Window>>,
    surface: Option<softbuffer::Surface<Rc<Window>, Rc<Window>>>,
    surface_size: (u32, u32),
    /// The size the renderer renders.
    size: (u32, u32),
    method: Method,
    /// The controls, once the renderer is ready.
    controller: Option<Controller>,
    /// Samples per pixel of the picture shown.
    spp: u32,
    /// When the frames of the last second were presented.
    presents: VecDeque<Instant>,
    last_title: Option<Instant>,
    log: Log,
    /// Why the viewer stopped, if it failed.
    error: Option<String>,
    /// The sequence number of the last frame presented.
    last_seq: u64,
}

impl App {
    fn fail(&mut self, event_loop: &ActiveEventLoop, message: String) {
        self.error.get_or_insert(message);
        event_loop.exit();
    }

    fn open(&mut self, event_loop: &ActiveEventLoop) -> Result<(), String> {
        let attributes = Window::default_attributes()
            .with_title(self.title())
            .with_inner_size(PhysicalSize::new(self.size.0, self.size.1));
        let window = Rc::new(
            event_loop
                .create_window(attributes)
                .map_err(|e| format!("cannot open a window: {}", os_message(&e)))?,
        );
        let context = softbuffer::Context::new(window.clone())
            .map_err(|e| format!("cannot draw in the window: {e}"))?;
        let surface = softbuffer::Surface::new(&context, window.clone())
            .map_err(|e| format!("cannot draw in the window: {e}"))?;
        self.log.line("window");
        self.window = Some(window.clone());
        self.surface = Some(surface);
        window.request_redraw();
        Ok(())
    }

    fn title(&self) -> String {
        format!(
            "mdwt — {} — {} spp — {:.1} fps",
            self.label,
            self.spp,
            self.fps()
        )
    }

    /// Frames presented in the last second (as of the last title refresh).
    fn fps(&self) -> f64 {
        self.presents.len() as f64
    }

    fn refresh_title(&mut self, force: bool) {
        let now = Instant::now();
        if !force && self.last_title.is_some_and(|t| now - t < TITLE_PERIOD) {
            return;
        }
        while self
            .presents
            .front()
            .is_some_and(|&t| now - t > Duration::from_secs(1))
        {
            self.presents.pop_front();
        }
        self.last_title = Some(now);
        if let Some(w) = &self.window {
            w.set_title(&self.title());
        }
    }

    /// Copies the latest frame into the window and shows it.
    fn present(&mut self) -> Result<(), String> {
        let (Some(window), Some(surface)) = (&self.window, &mut self.surface) else {
            return Ok(());
        };
        let size = window.inner_size();
        let (Some(w), Some(h)) = (NonZeroU32::new(size.width), NonZeroU32::new(size.height)) else {
            return Ok(());
        };
        if self.surface_size != (size.width, size.height) {
            surface.resize(w, h).map_err(|e| e.to_string())?;
            self.surface_size = (size.width, size.height);
        }
        let mut buffer = surface.buffer_mut().map_err(|e| e.to_string())?;
        let shown = {
            let frame = self
                .link
                .shared()
                .frame
                .lock()
                .unwrap_or_else(|p| p.into_inner());
            blit(
                &frame.pixels,
                (frame.width, frame.height),
                &mut buffer,
                (size.width, size.height),
            );
            (
                frame.seq,
                frame.generation,
                frame.input_seq,
                frame.spp,
                frame.pass_spp,
                frame.preview_block,
                frame.pass_seconds,
            )
        };
        buffer.present().map_err(|e| e.to_string())?;
        let (seq, generation, input_seq, spp, pass_spp, preview_block, pass_seconds) = shown;
        if seq != self.last_seq {
            self.last_seq = seq;
            self.spp = spp;
            self.presents.push_back(Instant::now());
            self.log.line(&format!(
                "present frame={seq} gen={generation} input={input_seq} spp={spp} pass_spp={pass_spp} preview_block={preview_block} pass_ms={:.1}",
                pass_seconds * 1e3
            ));
        }
        self.refresh_title(false);
        Ok(())
    }

    fn act(&mut self, event_loop: &ActiveEventLoop, actions: Vec<Action>) {
        for a in actions {
            match a {
                Action::Render(c) => {
                    let what = command_name(&c);
                    let seq = self.link.send(c);
                    self.log.line(&format!("input seq={seq} {what}"));
                }
                Action::Print(text) => crate::print_stdout(&format!("{text}\n")),
                Action::Note(text) => eprintln!("{text}"),
                Action::Quit => event_loop.exit(),
            }
        }
    }

    fn input(&mut self, event_loop: &ActiveEventLoop, input: Input) {
        let actions = match &mut self.controller {
            Some(c) => c.handle(input),
            // Before the renderer is ready: quitting and the help only.
            None => match input {
                Input::Key {
                    key: Key::Escape, ..
                } => vec![Action::Quit],
                Input::Key {
                    key: Key::Char('h' | '?'),
                    repeat: false,
                } => vec![Action::Print(controls::HELP.into())],
                _ => vec![],
            },
        };
        self.act(event_loop, actions);
    }

    fn ready(&mut self, ready: render_thread::Ready) {
        let channels = ready
            .transfer_functions
            .iter()
            .enumerate()
            .flat_map(|(i, tfs)| {
                let names = ready.channel_names.get(i);
                tfs.iter().enumerate().map(move |(c, tf)| ChannelState {
                    instance: i,
                    channel: c,
                    name: names
                        .and_then(|n| n.get(c))
                        .cloned()
                        .unwrap_or_else(|| format!("{}", c + 1)),
                    original: tf.clone(),
                    factor: 1.0,
                    visible: true,
                })
            })
            .collect();
        // The scene's camera may have sized the image: the window follows (and if
        // the window system says otherwise, the renderer follows the window).
        if ready.size != self.size {
            self.size = ready.size;
            if let Some(w) = &self.window {
                let _ = w.request_inner_size(PhysicalSize::new(ready.size.0, ready.size.1));
            }
        }
        self.controller = Some(Controller::new(
            ready.camera,
            &ready.bounds,
            ready.lights,
            channels,
            self.method,
            self.size.1,
        ));
        self.log
            .line(&format!("ready build_seconds={:.3}", ready.build_seconds));
    }
}

/// A winit error without the source location it starts with (`os error at
/// src/….rs:788: Failed to open connection to X server`): the user wants the reason.
fn os_message(e: &dyn std::fmt::Display) -> String {
    let text = e.to_string();
    match text.find(".rs:") {
        Some(i) => match text[i..].find(": ") {
            Some(j) => text[i + j + 2..].to_string(),
            None => text,
        },
        None => text,
    }
}

/// Copies a `fw × fh` frame to the top left of a `w × h` buffer, black elsewhere.
fn blit(frame: &[u32], (fw, fh): (u32, u32), buffer: &mut [u32], (w, h): (u32, u32)) {
    let (fw, fh, w, h) = (fw as usize, fh as usize, w as usize, h as usize);
    let frame_ok = frame.len() == fw * fh;
    for (y, row) in buffer.chunks_exact_mut(w).take(h).enumerate() {
        if frame_ok && y < fh {
            let n = fw.min(w);
            row[..n].copy_from_slice(&frame[y * fw..y * fw + n]);
            row[n..].fill(0);
        } else {
            row.fill(0);
        }
    }
}

fn command_name(c: &Command) -> &'static str {
    match c {
        Command::Camera(_) => "camera",
        Command::Lights(_) => "lights",
        Command::TransferFunction { .. } => "tf",
        Command::Method(_) => "method",
        Command::Resize(..) => "resize",
        Command::Screenshot(_) => "screenshot",
        Command::Quit => "quit",
    }
}

impl ApplicationHandler<Notice> for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.window.is_none() {
            if let Err(e) = self.open(event_loop) {
                self.fail(event_loop, e);
            }
        }
    }

    fn user_event(&mut self, event_loop: &ActiveEventLoop, notice: Notice) {
        match notice {
            Notice::Frame => {
                self.link.shared().take_frame_notice();
                if let Some(w) = &self.window {
                    w.request_redraw();
                }
            }
            Notice::Ready(r) => self.ready(*r),
            Notice::Failed(e) => self.fail(event_loop, e),
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _: WindowId, event: WindowEvent) {
        let input = match event {
            WindowEvent::CloseRequested => {
                self.log.line("event close");
                event_loop.exit();
                return;
            }
            WindowEvent::RedrawRequested => {
                if let Err(e) = self.present() {
                    self.fail(event_loop, format!("cannot draw in the window: {e}"));
                }
                return;
            }
            WindowEvent::Resized(size) => {
                let size = (size.width, size.height);
                if size.0 > 0 && size.1 > 0 && size != self.size {
                    self.size = size;
                    if let Some(c) = &mut self.controller {
                        c.set_height(size.1);
                    }
                    self.act(
                        event_loop,
                        vec![Action::Render(Command::Resize(size.0, size.1))],
                    );
                }
                return;
            }
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed => {
                let key = match &event.logical_key {
                    WinitKey::Named(NamedKey::Escape) => Key::Escape,
                    WinitKey::Character(s) => match s.chars().next() {
                        Some(c) => Key::Char(c),
                        None => return,
                    },
                    _ => return,
                };
                self.log.line(&format!("event key {key:?}"));
                Input::Key {
                    key,
                    repeat: event.repeat,
                }
            }
            WindowEvent::ModifiersChanged(m) => Input::Shift(m.state().shift_key()),
            WindowEvent::MouseInput { state, button, .. } => {
                let button = match button {
                    MouseButton::Left => Button::Left,
                    MouseButton::Middle => Button::Middle,
                    MouseButton::Right => Button::Right,
                    _ => return,
                };
                self.log.line(&format!("event button {button:?} {state:?}"));
                match state {
                    ElementState::Pressed => Input::Press(button),
                    ElementState::Released => Input::Release(button),
                }
            }
            WindowEvent::CursorMoved { position, .. } => {
                self.log
                    .line(&format!("event motion {} {}", position.x, position.y));
                Input::Cursor(position.x, position.y)
            }
            WindowEvent::MouseWheel { delta, .. } => Input::Wheel(match delta {
                MouseScrollDelta::LineDelta(_, y) => y,
                MouseScrollDelta::PixelDelta(p) => (p.y / PIXELS_PER_LINE) as f32,
            }),
            WindowEvent::Focused(false) => Input::FocusLost,
            _ => return,
        };
        self.input(event_loop, input);
    }

    fn new_events(&mut self, _: &ActiveEventLoop, cause: StartCause) {
        // How late the title timer woke the event loop: a measure of how promptly
        // the window thread runs while passes keep the cores busy.
        if let StartCause::ResumeTimeReached {
            requested_resume, ..
        } = cause
        {
            let late = Instant::now().saturating_duration_since(requested_resume);
            self.log
                .line(&format!("tick late_ms={:.1}", late.as_secs_f64() * 1e3));
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        self.refresh_title(false);
        let next = self.last_title.unwrap_or_else(Instant::now) + TITLE_PERIOD;
        event_loop.set_control_flow(ControlFlow::WaitUntil(next));
    }
}

/// The optional event log of `MDWT_VIEW_LOG`.
struct Log(Option<Box<dyn Write>>);

impl Log {
    fn from_env() -> Result<Self, CliError> {
        let Some(path) = std::env::var_os("MDWT_VIEW_LOG") else {
            return Ok(Self(None));
        };
        if path == "-" {
            return Ok(Self(Some(Box::new(std::io::stderr()))));
        }
        let file = std::fs::File::create(&path).map_err(|e| {
            CliError(format!(
                "MDWT_VIEW_LOG: {}: {e}",
                std::path::Path::new(&path).display()
            ))
        })?;
        Ok(Self(Some(Box::new(file))))
    }

    /// Writes `text` after the wall-clock time in seconds (unbuffered, so that a
    /// reader sees each line as it happens).
    fn line(&mut self, text: &str) {
        if let Some(w) = &mut self.0 {
            let t = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .unwrap_or_default()
                .as_secs_f64();
            // One write per line, so that lines never interleave.
            let _ = w.write_all(format!("{t:.6} {text}\n").as_bytes());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn winit_errors_lose_their_source_location() {
        let e = "os error at /home/u/.cargo/winit-0.30/src/linux/mod.rs:788: Failed to open connection to X server";
        assert_eq!(os_message(&e), "Failed to open connection to X server");
        assert_eq!(os_message(&"no display"), "no display");
    }

    #[test]
    fn blit_copies_the_overlap_and_blacks_out_the_rest() {
        let frame: Vec<u32> = (1..=6).collect(); // 3 × 2
        let mut buf = vec![7u32; 4 * 3];
        blit(&frame, (3, 2), &mut buf, (4, 3));
        assert_eq!(buf, [1, 2, 3, 0, 4, 5, 6, 0, 0, 0, 0, 0]);
        let mut small = vec![7u32; 2];
        blit(&frame, (3, 2), &mut small, (2, 1));
        assert_eq!(small, [1, 2]);
        // No frame yet: black.
        let mut buf = vec![7u32; 4];
        blit(&[], (0, 0), &mut buf, (2, 2));
        assert_eq!(buf, [0; 4]);
    }
}
