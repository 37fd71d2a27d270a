//! The render thread: it owns the [`Renderer`], applies the commands the window
//! sends, renders passes sized by the [`Pacer`], and after each pass writes the
//! picture's display words into a [`Frame`] shared with the window.
//!
//! The window never waits for a pass. It sends a command on a channel and, through
//! [`Link::send`], aborts the pass in flight if a picture of that pass's view has
//! already been shown: the pass stops within a few rounds of samples and the render
//! thread takes the command at once. Otherwise (the first pass of a view) input does not
//! abort it (only quitting does), so that a continuous drag still shows a new picture
//! after every pass; and a frame is published only once every pixel has a sample.
//!
//! When one sample per pixel takes longer than the first pass of a view aims at (a
//! quarter of the pass target: a big image, a big volume, a busy machine), a new view
//! is first shown as a coarse preview ([`Renderer::preview_into`]: one sample per
//! block of pixels, sized to take about half the target), and the full pass that
//! follows may then be aborted by the next input: a drag shows previews at a steady
//! rate, and refines once it stops.
//!
//! Commands that arrive together are coalesced: of several cameras (lights, methods,
//! sizes, or TFs of one channel) only the last is applied.

use super::pacing::{FIRST_PASS_SHARE, Pacer};
use mdwt_core::{Aabb, Camera, Light, TransferFunction};
use mdwt_integrator::{AbortHandle, Method, PassOutcome, Renderer};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, Sender, TryRecvError};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// The coarsest preview: one sample per 16 × 16 pixels.
const MAX_PREVIEW_BLOCK: u32 = 16;

/// A screenshot's format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShotKind {
    /// 8-bit PNG with straight alpha, as `mdwt render` writes it.
    Png,
    /// 32-bit float EXR.
    Exr,
}

impl ShotKind {
    fn extension(self) -> &'static str {
        match self {
            ShotKind::Png => "png",
            ShotKind::Exr => "exr",
        }
    }
}

/// What the window asks of the render thread.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Look through this camera (restarts the accumulation; rebuilds nothing).
    Camera(Camera),
    /// Light the scene with these lights (restarts).
    Lights(Vec<Light>),
    /// Replace one channel's transfer function (recomputes that instance's
    /// majorants; restarts).
    TransferFunction {
        /// The instance.
        instance: usize,
        /// The channel of its volume.
        channel: usize,
        /// The new transfer function.
        tf: TransferFunction,
    },
    /// Render with this method (restarts).
    Method(Method),
    /// Render this many pixels (restarts).
    Resize(u32, u32),
    /// Write the current picture to the next free `mdwt-view-NNNN` file.
    Screenshot(ShotKind),
    /// Stop.
    Quit,
}

impl Command {
    /// Whether a later command `other` makes this one pointless.
    fn superseded_by(&self, other: &Command) -> bool {
        use Command as C;
        match (self, other) {
            (C::Camera(_), C::Camera(_))
            | (C::Lights(_), C::Lights(_))
            | (C::Method(_), C::Method(_))
            | (C::Resize(..), C::Resize(..)) => true,
            (
                C::TransferFunction {
                    instance: i,
                    channel: c,
                    ..
                },
                C::TransferFunction {
                    instance: j,
                    channel: d,
                    ..
                },
            ) => (i, c) == (j, d),
            _ => false,
        }
    }
}

/// The picture the window presents: written by the render thread after each pass.
#[derive(Clone, Debug, Default)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `0x00RRGGBB` words, row 0 at the top.
    pub pixels: Vec<u32>,
    /// Samples per pixel in the picture.
    pub spp: u32,
    /// Restarts of the accumulation so far: a new value is a new view.
    pub generation: u64,
    /// The sequence number of the last command applied before this picture.
    pub input_seq: u64,
    /// Pictures published so far.
    pub seq: u64,
    /// Samples per pixel the last pass asked for.
    pub pass_spp: u32,
    /// Seconds the last pass took.
    pub pass_seconds: f64,
    /// The block size of a coarse preview (`spp` 0), or 0 for an accumulated picture.
    pub preview_block: u32,
}

/// State shared by the window and the render thread.
#[derive(Debug, Default)]
pub struct Shared {
    /// The latest picture.
    pub frame: Mutex<Frame>,
    /// Set while a pass that refines an already published picture runs.
    abortable: AtomicBool,
    /// The renderer's abort handle, once the renderer exists.
    abort: OnceLock<AbortHandle>,
    /// The sequence number of the last command sent.
    sent: AtomicU64,
    /// A [`Notice::Frame`] is on its way and not yet taken
    /// ([`Shared::take_frame_notice`]).
    frame_pending: AtomicBool,
}

impl Shared {
    /// Clears the flag that keeps the render thread from flooding the window with
    /// frame notices; the window calls it when it takes one.
    pub fn take_frame_notice(&self) {
        self.frame_pending.store(false, Ordering::SeqCst);
    }

    fn interrupt(&self, force: bool) {
        if force || self.abortable.load(Ordering::SeqCst) {
            if let Some(h) = self.abort.get() {
                h.abort();
            }
        }
    }
}

/// What the render thread tells the window.
#[derive(Debug)]
pub enum Notice {
    /// The renderer is built: the view it starts from.
    Ready(Box<Ready>),
    /// A new [`Frame`] is in [`Shared::frame`].
    Frame,
    /// The renderer could not be built (the message names what is wrong).
    Failed(String),
}

/// The starting view, once the renderer is built.
#[derive(Clone, Debug)]
pub struct Ready {
    /// The camera in use.
    pub camera: Camera,
    /// World bounds of the scene.
    pub bounds: Aabb,
    /// The lights as given.
    pub lights: Vec<Light>,
    /// Per instance, its channels' transfer functions.
    pub transfer_functions: Vec<Vec<TransferFunction>>,
    /// Per instance, its channels' names.
    pub channel_names: Vec<Vec<String>>,
    /// The image size rendered (the scene's camera may have chosen it).
    pub size: (u32, u32),
    /// Seconds spent building acceleration structures.
    pub build_seconds: f64,
}

/// The window's end of the link to the render thread.
#[derive(Debug)]
pub struct Link {
    tx: Sender<(u64, Command)>,
    shared: Arc<Shared>,
    seq: u64,
}

impl Link {
    /// Sends `command` and stops the pass in flight if it only refines the picture
    /// (any pass, to quit). Returns the command's sequence number. A render thread
    /// that has ended ignores it.
    pub fn send(&mut self, command: Command) -> u64 {
        self.seq += 1;
        let force = command == Command::Quit;
        let _ = self.tx.send((self.seq, command));
        // Published after the send and before reading `abortable`; the render thread
        // sets `abortable` before reading `sent`: one of the two sees the other.
        self.shared.sent.store(self.seq, Ordering::SeqCst);
        self.shared.interrupt(force);
        self.seq
    }

    /// The state shared with the render thread.
    pub fn shared(&self) -> &Arc<Shared> {
        &self.shared
    }
}

/// How the render thread paces and stores its work.
#[derive(Clone, Debug)]
pub struct LoopOptions {
    /// Samples per pixel at which refinement pauses until the next command.
    pub max_spp: u32,
    /// The time each pass aims at.
    pub pass_target: Duration,
    /// Where screenshots go.
    pub shot_dir: PathBuf,
}

/// A sink for [`Notice`]s (the window's event-loop proxy, or a test's channel).
pub type Notify = Box<dyn Fn(Notice) + Send>;

/// What the render thread does before it renders: load the input and build the
/// renderer (returning it with each instance's channel names), or say why not.
pub type Prepare = Box<dyn FnOnce() -> Result<(Renderer, Vec<Vec<String>>), String> + Send>;

/// Starts the render thread: it runs `prepare` (reporting [`Notice::Ready`] or
/// [`Notice::Failed`]) and then renders until [`Command::Quit`] or until the link is
/// dropped. Loading and building happen there so that the window is up meanwhile.
pub fn spawn(
    prepare: Prepare,
    options: LoopOptions,
    notify: Notify,
) -> std::io::Result<(Link, std::thread::JoinHandle<()>)> {
    let (tx, rx) = mpsc::channel();
    let shared = Arc::new(Shared::default());
    let link = Link {
        tx,
        shared: shared.clone(),
        seq: 0,
    };
    let handle = std::thread::Builder::new()
        .name("mdwt-render".into())
        .spawn(move || {
            let (renderer, names) = match prepare() {
                Ok(r) => r,
                Err(e) => return notify(Notice::Failed(e)),
            };
            let mut looper = RenderLoop::new(renderer, rx, shared, options, notify);
            looper.announce(names);
            while looper.step() {}
        })?;
    Ok((link, handle))
}

/// The render thread's loop, one [`step`](Self::step) at a time.
pub struct RenderLoop {
    renderer: Renderer,
    rx: Receiver<(u64, Command)>,
    shared: Arc<Shared>,
    notify: Notify,
    pacer: Pacer,
    options: LoopOptions,
    /// The display words of the next frame (swapped with the shared frame's).
    display: Vec<u32>,
    scratch: Vec<f32>,
    generation: u64,
    /// Sequence number of the last command taken.
    applied: u64,
    /// Screenshots asked for and not yet written.
    shots: Vec<ShotKind>,
    /// Whether a picture of the current view has been published.
    shown: bool,
}

impl RenderLoop {
    /// A loop over `renderer`, taking commands from `rx`.
    pub fn new(
        renderer: Renderer,
        rx: Receiver<(u64, Command)>,
        shared: Arc<Shared>,
        options: LoopOptions,
        notify: Notify,
    ) -> Self {
        let _ = shared.abort.set(renderer.abort_handle());
        Self {
            renderer,
            rx,
            shared,
            notify,
            pacer: Pacer::new(options.pass_target),
            options,
            display: Vec::new(),
            scratch: Vec::new(),
            generation: 0,
            applied: 0,
            shots: Vec::new(),
            shown: false,
        }
    }

    /// The renderer.
    #[cfg(test)]
    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    /// Sends [`Notice::Ready`] with the renderer's starting view and the channels'
    /// `names`.
    pub fn announce(&self, names: Vec<Vec<String>>) {
        let r = &self.renderer;
        let tfs = (0..r.media().len())
            .map(|i| r.transfer_functions(i).unwrap_or_default().to_vec())
            .collect();
        (self.notify)(Notice::Ready(Box::new(Ready {
            camera: *r.camera(),
            bounds: r.bounds(),
            lights: r.lights().to_vec(),
            transfer_functions: tfs,
            channel_names: names,
            size: (r.settings().width, r.settings().height),
            build_seconds: r.stats().build_seconds,
        })));
    }

    /// Takes the commands waiting (waiting for one if there is nothing to render),
    /// applies them, renders one pass if refinement is not done, publishes the
    /// picture and writes the screenshots asked for. Returns `false` once told to
    /// quit or once the window's end of the link is gone.
    pub fn step(&mut self) -> bool {
        let mut batch = Vec::new();
        if self.idle() {
            match self.rx.recv() {
                Ok(c) => batch.push(c),
                Err(_) => return false,
            }
        }
        loop {
            match self.rx.try_recv() {
                Ok(c) => batch.push(c),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => return false,
            }
        }
        if !self.apply(batch) {
            return false;
        }
        if self.renderer.samples_done() < self.options.max_spp {
            self.pass();
        }
        self.write_shots();
        true
    }

    fn idle(&self) -> bool {
        self.renderer.samples_done() >= self.options.max_spp && self.shots.is_empty()
    }

    /// Applies a batch of commands in order, skipping those a later one supersedes.
    /// Returns `false` on [`Command::Quit`].
    fn apply(&mut self, batch: Vec<(u64, Command)>) -> bool {
        for (i, (seq, command)) in batch.iter().enumerate() {
            self.applied = *seq;
            if batch[i + 1..].iter().any(|(_, c)| command.superseded_by(c)) {
                continue;
            }
            let r = &mut self.renderer;
            let result = match command {
                Command::Quit => return false,
                Command::Screenshot(kind) => {
                    self.shots.push(*kind);
                    continue;
                }
                Command::Camera(c) => r.set_camera(*c),
                Command::Lights(l) => r.set_lights(l.clone()),
                Command::TransferFunction {
                    instance,
                    channel,
                    tf,
                } => r.set_transfer_function(*instance, *channel, tf.clone()),
                Command::Method(m) => r.set_method(*m),
                Command::Resize(w, h) => r.resize(*w, *h),
            };
            match result {
                Ok(()) => {
                    self.generation += 1;
                    self.shown = false;
                }
                Err(e) => eprintln!("warning: {e}"),
            }
        }
        true
    }

    /// Renders one pass (after a preview, for a new view whose samples are slow) and
    /// publishes its picture.
    fn pass(&mut self) {
        if !self.shown {
            if let Some(block) = self.preview_block() {
                self.publish_preview(block);
            }
        }
        // The first pass of a view is abortable by input only once something of the
        // view is shown: see the module docs.
        self.shared.abortable.store(self.shown, Ordering::SeqCst);
        if self.shared.sent.load(Ordering::SeqCst) > self.applied {
            // A command came in since the batch was taken: take it first.
            self.shared.abortable.store(false, Ordering::SeqCst);
            return;
        }
        let before = self.renderer.samples_done();
        let remaining = self.options.max_spp - before;
        let n = if self.shown {
            self.pacer.next(remaining)
        } else {
            self.pacer.next_first(remaining)
        };
        let start = Instant::now();
        let outcome = self.renderer.render_pass(n);
        let elapsed = start.elapsed();
        self.shared.abortable.store(false, Ordering::SeqCst);
        if outcome == PassOutcome::Complete {
            self.pacer.record(n, elapsed);
        }
        if self.renderer.samples_done() > 0 {
            let s = self.renderer.settings();
            let pixels = s.width as usize * s.height as usize;
            self.display.resize(pixels, 0);
            self.scratch.resize(pixels * 4, 0.0);
            match self
                .renderer
                .display_into(&mut self.display, &mut self.scratch)
            {
                Ok(()) => self.publish(n, elapsed, 0),
                Err(e) => eprintln!("warning: {e}"),
            }
        }
    }

    /// The preview block size for a new view, if one sample per pixel takes longer
    /// than the first pass of a view aims at ([`FIRST_PASS_SHARE`] of the target): a
    /// first pass that cannot be aborted would then keep the next input waiting. The
    /// preview takes about half the target, and at most a quarter of a sample per
    /// pixel.
    fn preview_block(&self) -> Option<u32> {
        let per_spp = self.pacer.seconds_per_spp()?;
        let target = self.options.pass_target.as_secs_f64();
        if per_spp <= target * FIRST_PASS_SHARE {
            return None;
        }
        let block = (per_spp / (0.5 * target)).sqrt().ceil();
        Some(block.clamp(2.0, MAX_PREVIEW_BLOCK as f64) as u32)
    }

    fn publish_preview(&mut self, block: u32) {
        let s = self.renderer.settings();
        let pixels = s.width as usize * s.height as usize;
        self.display.resize(pixels, 0);
        let start = Instant::now();
        match self.renderer.preview_into(block, &mut self.display) {
            Ok(()) => self.publish(0, start.elapsed(), block),
            Err(e) => eprintln!("warning: {e}"),
        }
    }

    /// Publishes the words in `self.display` as the new frame.
    fn publish(&mut self, pass_spp: u32, elapsed: Duration, preview_block: u32) {
        let s = self.renderer.settings();
        let (width, height) = (s.width, s.height);
        {
            let mut f = self.shared.frame.lock().unwrap_or_else(|p| p.into_inner());
            std::mem::swap(&mut f.pixels, &mut self.display);
            f.width = width;
            f.height = height;
            f.spp = self.renderer.samples_done();
            f.generation = self.generation;
            f.input_seq = self.applied;
            f.seq += 1;
            f.pass_spp = pass_spp;
            f.pass_seconds = elapsed.as_secs_f64();
            f.preview_block = preview_block;
        }
        self.shown = true;
        if !self.shared.frame_pending.swap(true, Ordering::SeqCst) {
            (self.notify)(Notice::Frame);
        }
    }

    /// Writes the screenshots asked for, once the picture has a sample everywhere.
    fn write_shots(&mut self) {
        if self.shots.is_empty() || self.renderer.samples_done() == 0 {
            return;
        }
        let image = self.renderer.image();
        for kind in std::mem::take(&mut self.shots) {
            let written = next_free_path(&self.options.shot_dir, kind).and_then(|path| {
                mdwt_io::write_image(&path, &image, true)
                    .map(|()| path)
                    .map_err(|e| e.to_string())
            });
            match written {
                Ok(path) => crate::print_stdout(&format!(
                    "wrote {} ({} spp)\n",
                    path.display(),
                    self.renderer.samples_done()
                )),
                Err(e) => eprintln!("warning: screenshot not written: {e}"),
            }
        }
    }
}

/// The first `mdwt-view-NNNN` name in `dir` with neither a PNG nor an EXR file, so
/// that a PNG and an EXR of one view can share a number only if asked in a row.
pub fn next_free_path(dir: &Path, kind: ShotKind) -> Result<PathBuf, String> {
    const LIMIT: u32 = 1_000_000;
    for i in 1..LIMIT {
        let stem = format!("mdwt-view-{i:04}");
        let taken = |ext: &str| dir.join(format!("{stem}.{ext}")).exists();
        if !taken("png") && !taken("exr") {
            return Ok(dir.join(format!("{stem}.{}", kind.extension())));
        }
    }
    Err(format!(
        "{}: every name up to mdwt-view-{LIMIT} is taken",
        dir.display()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{UVec3, Vec3};
    use mdwt_core::{Channel, Scene, Volume, VoxelData};
    use mdwt_integrator::RenderSettings;

    fn scene() -> Scene {
        let n = 8u32;
        let dims = UVec3::splat(n);
        let mut v = Vec::new();
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let p = (UVec3::new(i, j, k).as_vec3() + 0.5) / n as f32 - 0.5;
                    v.push((1.0 - p.length() / 0.45).max(0.0));
                }
            }
        }
        let ch = Arc::new(Channel::new("ball", dims, VoxelData::F32(v.into())).unwrap());
        let vol = Arc::new(Volume::new(dims, Vec3::ONE, vec![ch]).unwrap());
        let tf = TransferFunction::new(vec![[0.0, 0.9, 0.5, 0.2]], vec![[0.0, 0.0], [1.0, 0.7]]);
        Scene::from_volume(vol, vec![tf])
    }

    fn settings() -> RenderSettings {
        RenderSettings {
            width: 12,
            height: 10,
            seed: 3,
            threads: Some(2),
            ..RenderSettings::default()
        }
    }

    fn harness_with_target(max_spp: u32, target: Duration) -> Harness {
        let mut h = harness(max_spp);
        h.looper.options.pass_target = target;
        h.looper.pacer = Pacer::new(target);
        h
    }

    struct Harness {
        looper: RenderLoop,
        link: Link,
        notices: Receiver<Notice>,
        dir: tempfile::TempDir,
    }

    fn harness(max_spp: u32) -> Harness {
        let (tx, rx) = mpsc::channel();
        let shared = Arc::new(Shared::default());
        let link = Link {
            tx,
            shared: shared.clone(),
            seq: 0,
        };
        let dir = tempfile::tempdir().unwrap();
        let options = LoopOptions {
            max_spp,
            pass_target: Duration::from_millis(30),
            shot_dir: dir.path().to_path_buf(),
        };
        let (ntx, notices) = mpsc::channel();
        let notify: Notify = Box::new(move |n| {
            let _ = ntx.send(n);
        });
        let renderer = Renderer::new(&scene(), settings()).unwrap();
        let looper = RenderLoop::new(renderer, rx, shared, options, notify);
        Harness {
            looper,
            link,
            notices,
            dir,
        }
    }

    fn frame(h: &Harness) -> Frame {
        h.link.shared().frame.lock().unwrap().clone()
    }

    /// The display words a fresh renderer gives for `scene` after `spp` samples.
    fn fresh_display(scene: &Scene, settings: RenderSettings, spp: u32) -> Vec<u32> {
        let mut r = Renderer::new(scene, settings).unwrap();
        r.render_pass(spp);
        let n = (r.settings().width * r.settings().height) as usize;
        let (mut out, mut scratch) = (vec![0; n], vec![0.0; 4 * n]);
        r.display_into(&mut out, &mut scratch).unwrap();
        out
    }

    fn camera() -> Camera {
        Camera::look_at(Vec3::new(9.0, 6.0, 14.0), Vec3::splat(4.0), Vec3::Y, 40.0)
    }

    #[test]
    fn ready_describes_the_starting_view() {
        let h = harness(8);
        h.looper.announce(vec![vec!["ball".into()]]);
        let Notice::Ready(r) = h.notices.try_recv().unwrap() else {
            panic!()
        };
        assert_eq!(r.camera, *h.looper.renderer().camera());
        assert_eq!(r.size, (12, 10));
        assert_eq!(r.channel_names, [["ball"]]);
        assert_eq!(
            r.transfer_functions,
            vec![scene().instances[0].transfer_functions.clone()]
        );
    }

    #[test]
    fn passes_accumulate_and_publish_what_a_fresh_render_shows() {
        let mut h = harness(1000);
        for _ in 0..3 {
            assert!(h.looper.step());
        }
        let f = frame(&h);
        assert!(f.spp >= 3, "at least a sample per pass: {}", f.spp);
        assert_eq!(f.seq, 3);
        assert_eq!((f.width, f.height), (12, 10));
        assert_eq!(f.pixels, fresh_display(&scene(), settings(), f.spp));
        // One frame notice until the window takes it.
        assert!(matches!(h.notices.try_recv(), Ok(Notice::Frame)));
        assert!(h.notices.try_recv().is_err());
        h.link.shared().take_frame_notice();
        h.looper.step();
        assert!(matches!(h.notices.try_recv(), Ok(Notice::Frame)));
    }

    #[test]
    fn a_camera_restarts_the_accumulation_and_shows_the_new_view() {
        let mut h = harness(1000);
        for _ in 0..4 {
            h.looper.step();
        }
        let seq = h.link.send(Command::Camera(camera()));
        h.looper.step();
        let f = frame(&h);
        assert_eq!(f.generation, 1);
        assert_eq!(f.input_seq, seq);
        assert_eq!(f.spp, f.pass_spp, "only the new pass's samples");
        let mut moved = scene();
        moved.camera = Some(camera());
        assert_eq!(f.pixels, fresh_display(&moved, settings(), f.spp));
    }

    #[test]
    fn commands_that_arrive_together_are_coalesced() {
        let mut h = harness(1000);
        h.looper.step();
        let g = frame(&h).generation;
        let far = Camera::look_at(Vec3::new(-30.0, 2.0, 5.0), Vec3::splat(4.0), Vec3::Y, 40.0);
        h.link.send(Command::Camera(far));
        h.link.send(Command::Method(Method::Cumulative));
        h.link.send(Command::Camera(camera()));
        let last = h.link.send(Command::Method(Method::Ndda));
        h.looper.step();
        let f = frame(&h);
        assert_eq!(f.generation, g + 2, "one camera, one method");
        assert_eq!(f.input_seq, last);
        assert_eq!(*h.looper.renderer().camera(), camera());
        assert_eq!(h.looper.renderer().settings().method, Method::Ndda);
    }

    #[test]
    fn tf_method_lights_and_size_restart_screenshots_do_not() {
        let mut h = harness(1000);
        h.looper.step();
        h.looper.step();
        let spp = frame(&h).spp;
        h.link.send(Command::Screenshot(ShotKind::Png));
        h.link.send(Command::Screenshot(ShotKind::Exr));
        h.link.send(Command::Screenshot(ShotKind::Png));
        h.looper.step();
        let f = frame(&h);
        assert!(f.spp > spp, "no restart");
        assert_eq!(f.generation, 0);
        for name in [
            "mdwt-view-0001.png",
            "mdwt-view-0002.exr",
            "mdwt-view-0003.png",
        ] {
            assert!(h.dir.path().join(name).is_file(), "{name}");
        }
        let hidden = scene().instances[0].transfer_functions[0]
            .clone()
            .with_opacity_scale(0.0);
        let commands = [
            Command::TransferFunction {
                instance: 0,
                channel: 0,
                tf: hidden,
            },
            Command::Method(Method::RmDensity),
            Command::Lights(vec![Light::directional(Vec3::NEG_Y, Vec3::ONE)]),
            Command::Resize(7, 5),
        ];
        for c in commands {
            h.looper.step();
            let before = frame(&h);
            h.link.send(c.clone());
            h.looper.step();
            let f = frame(&h);
            assert_eq!(f.generation, before.generation + 1, "{c:?}");
            assert_eq!(f.spp, f.pass_spp, "only the new pass's samples: {c:?}");
        }
        let f = frame(&h);
        assert_eq!((f.width, f.height, f.pixels.len()), (7, 5, 35));
        // An empty channel: the picture is the background.
        assert!(f.pixels.iter().all(|&p| p == 0));
    }

    #[test]
    fn refinement_stops_at_the_cap_and_quit_ends_the_loop() {
        let mut h = harness(5);
        for _ in 0..20 {
            if h.looper.renderer().samples_done() >= 5 {
                break;
            }
            h.looper.step();
        }
        assert_eq!(h.looper.renderer().samples_done(), 5, "exactly the cap");
        // Idle now: a step waits for a command; quit ends it.
        h.link.send(Command::Quit);
        assert!(!h.looper.step());
        // A dropped link ends it too.
        let mut h = harness(5);
        drop(h.link);
        assert!(!h.looper.step());
    }

    #[test]
    fn an_aborted_first_pass_publishes_nothing_and_the_next_completes_it() {
        let mut h = harness(1000);
        h.looper.renderer.abort_handle().abort();
        h.looper.step();
        assert_eq!(frame(&h).seq, 0, "no picture with unsampled bands");
        h.looper.step();
        let f = frame(&h);
        assert_eq!(f.seq, 1);
        assert!(f.spp >= 1);
        assert_eq!(f.pixels, fresh_display(&scene(), settings(), f.spp));
    }

    #[test]
    fn input_between_passes_does_not_abort_the_next_first_pass() {
        let mut h = harness(1000);
        h.looper.step();
        h.looper.step();
        // Sent while no pass runs: nothing is aborted, the command is applied and
        // the first pass of the new view completes.
        h.link.send(Command::Camera(camera()));
        h.looper.step();
        let f = frame(&h);
        assert_eq!(f.generation, 1);
        assert!(f.spp >= 1);
        // Quit aborts whatever runs.
        h.link.send(Command::Quit);
        assert!(!h.looper.step());
    }

    #[test]
    fn a_slow_view_is_previewed_before_its_first_pass() {
        // Every pass is slower than a 1 ns target: a new view gets a preview first.
        let mut h = harness_with_target(1000, Duration::from_nanos(1));
        h.looper.step();
        assert_eq!(frame(&h).preview_block, 0, "no estimate yet: no preview");
        h.link.send(Command::Camera(camera()));
        // The full pass after the preview is aborted (as input would abort it): the
        // preview stays on show, and is what `preview_into` gives.
        h.looper.renderer.abort_handle().abort();
        h.looper.step();
        let f = frame(&h);
        assert_eq!(
            (f.spp, f.preview_block, f.generation),
            (0, MAX_PREVIEW_BLOCK, 1)
        );
        let mut want = vec![0; 120];
        h.looper
            .renderer()
            .preview_into(MAX_PREVIEW_BLOCK, &mut want)
            .unwrap();
        assert_eq!(f.pixels, want);
        // The next step completes the first pass and shows it.
        h.looper.step();
        let f = frame(&h);
        assert_eq!(f.preview_block, 0);
        assert!(f.spp >= 1);
        // A fast view is not previewed.
        let mut h = harness_with_target(1000, Duration::from_secs(10));
        h.looper.step();
        h.link.send(Command::Camera(camera()));
        let seq = frame(&h).seq;
        h.looper.step();
        assert_eq!(frame(&h).seq, seq + 1, "only the pass was published");
    }

    #[test]
    fn previews_start_where_a_sample_outlasts_the_first_pass_budget() {
        let mut h = harness(1000);
        let block_after = |h: &mut Harness, ms: u64| {
            h.looper.pacer = Pacer::new(Duration::from_millis(30));
            h.looper.pacer.record(1, Duration::from_millis(ms));
            h.looper.preview_block()
        };
        // The first pass of a view aims at 7.5 ms of the 30 ms target.
        assert_eq!(block_after(&mut h, 5), None);
        assert_eq!(block_after(&mut h, 20), Some(2));
        // One sample per 9 × 9 pixels of a 1 s sample: 12 ms.
        assert_eq!(block_after(&mut h, 1000), Some(9));
        assert_eq!(block_after(&mut h, 100_000), Some(MAX_PREVIEW_BLOCK));
    }

    #[test]
    fn screenshot_names_skip_taken_numbers() {
        let dir = tempfile::tempdir().unwrap();
        let p = |k| next_free_path(dir.path(), k).unwrap();
        assert_eq!(p(ShotKind::Png), dir.path().join("mdwt-view-0001.png"));
        std::fs::write(dir.path().join("mdwt-view-0001.exr"), b"").unwrap();
        std::fs::write(dir.path().join("mdwt-view-0002.png"), b"").unwrap();
        assert_eq!(p(ShotKind::Exr), dir.path().join("mdwt-view-0003.exr"));
    }
}
