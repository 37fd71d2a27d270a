//! `mdwt.Renderer`: a live renderer over one scene, rendering with the GIL released
//! and stopping at Ctrl-C.

use crate::arrays;
use crate::errors;
use crate::options::{self, Parsed};
use mdwt_core::{Camera, Projection};
use mdwt_integrator::{AbortHandle, PassOutcome, Renderer};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::sync::MutexExt;
use pyo3::types::{PyDict, PyList};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard, mpsc};
use std::time::{Duration, Instant};

/// How often a waiting render looks for Ctrl-C (and lets other Python threads run).
const SIGNAL_POLL: Duration = Duration::from_millis(20);

/// A point or vector as Python receives it.
type Triple = (f32, f32, f32);

/// What one channel of the scene holds, for `Renderer.channels`.
struct ChannelInfo {
    instance: usize,
    name: String,
    dtype: &'static str,
    shape: (u32, u32, u32),
    borrowed: bool,
    address: usize,
}

/// A renderer that lives as long as its scene.
///
/// `Renderer(source, **settings)` loads `source` exactly as `mdwt render` does and
/// prepares it; `render()` accumulates the samples asked for and returns the picture;
/// the `set_…` methods change the view in place, rebuilding only what depends on them.
/// Arrays given as the source are borrowed, not copied: do not write into them while
/// the renderer exists.
#[pyclass(module = "mdwt", name = "Renderer", frozen)]
pub struct PyRenderer {
    inner: Mutex<Renderer>,
    abort: AbortHandle,
    /// Samples per pixel that `render()` takes.
    spp: u32,
    time_limit: Option<Duration>,
    label: String,
    warnings: Vec<String>,
    channels: Vec<ChannelInfo>,
    /// Threads waiting in [`PyRenderer::lock`].
    waiting: AtomicUsize,
}

/// The longest a `render()` between two passes waits for the threads that asked for
/// the renderer to get it.
const HANDOFF_WAIT: Duration = Duration::from_millis(50);

impl PyRenderer {
    /// Loads `source` and prepares it, with the GIL released.
    pub fn create(
        py: Python<'_>,
        source: &Bound<'_, PyAny>,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let Parsed {
            options,
            copy,
            time_limit,
        } = options::parse(py, kwargs)?;
        let (source, copied) = options::source(py, source, copy)?;
        let loaded = py.detach(|| {
            let input = mdwt_setup::load(&source, &options)?;
            let settings = mdwt_setup::settings_for(&options, &input.scene);
            let renderer = Renderer::new(&input.scene, settings);
            Ok::<_, mdwt_setup::SetupError>((input, renderer))
        });
        let (input, renderer) = loaded.map_err(|e| errors::setup(py, &e))?;
        let renderer = renderer.map_err(|e| errors::render(py, &e, Some(&input.label)))?;
        let mut channels = Vec::new();
        for (i, inst) in input.scene.instances.iter().enumerate() {
            for (c, ch) in inst.volume.channels().iter().enumerate() {
                let d = ch.dims();
                let shared = arrays::data_is_shared(ch.data());
                channels.push(ChannelInfo {
                    instance: i,
                    name: ch.name().to_string(),
                    dtype: ch.data().scalar_type().name(),
                    shape: (d.z, d.y, d.x),
                    // Borrowed from the caller's array (not from a mapped file).
                    borrowed: shared && copied.get(c).is_some_and(|copied| !copied),
                    address: arrays::data_address(ch.data()),
                });
            }
        }
        Ok(Self {
            abort: renderer.abort_handle(),
            inner: Mutex::new(renderer),
            spp: options.spp,
            time_limit,
            label: input.label,
            warnings: input.warnings,
            channels,
            waiting: AtomicUsize::new(0),
        })
    }

    /// The renderer, locked without holding the GIL while waiting (another thread may
    /// be rendering).
    fn lock(&self, py: Python<'_>) -> PyResult<MutexGuard<'_, Renderer>> {
        // Counted while waiting, so that a `render()` between passes lets this
        // thread in (see `work`).
        self.waiting.fetch_add(1, Ordering::SeqCst);
        let guard = self.inner.lock_py_attached(py);
        self.waiting.fetch_sub(1, Ordering::SeqCst);
        guard.map_err(|_| errors::internal(py, POISONED))
    }

    /// Runs passes until `target` samples per pixel (or `deadline`), on a worker thread,
    /// while this thread waits without the GIL and checks for signals: Ctrl-C aborts the
    /// pass in flight and raises `KeyboardInterrupt` here. `Samples::Pass` runs the
    /// samples as one pass (`render_pass`), `Samples::UpTo` as passes of about
    /// [`PASS_SECONDS`].
    fn run(
        &self,
        py: Python<'_>,
        samples: Samples,
        deadline: Option<Instant>,
    ) -> PyResult<PassOutcome> {
        let stop = AtomicBool::new(false);
        let (done_tx, done_rx) = mpsc::channel::<()>();
        // Waited on with the GIL released, which needs `Sync`.
        let done_rx = Mutex::new(done_rx);
        let wait = |timeout: Option<Duration>| {
            let rx = done_rx.lock().unwrap_or_else(|p| p.into_inner());
            match timeout {
                Some(t) => rx.recv_timeout(t),
                None => rx.recv().map_err(|_| mpsc::RecvTimeoutError::Disconnected),
            }
        };
        let inner = &self.inner;
        let result = std::thread::scope(|s| {
            let worker = s.spawn(|| {
                let _done = DoneOnDrop(done_tx);
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    work(inner, &self.waiting, samples, deadline, &stop)
                }))
            });
            let mut interrupted = None;
            loop {
                let waited = py.detach(|| wait(Some(SIGNAL_POLL)));
                if !matches!(waited, Err(mpsc::RecvTimeoutError::Timeout)) {
                    break;
                }
                if let Err(e) = py.check_signals() {
                    stop.store(true, Ordering::Relaxed);
                    self.abort.abort();
                    interrupted = Some(e);
                    // Wait for the pass to stop (it does within a sample round).
                    let _ = py.detach(|| wait(None));
                    break;
                }
            }
            let joined = py.detach(|| worker.join());
            (joined, interrupted)
        });
        let (joined, interrupted) = result;
        let outcome = match joined {
            Ok(Ok(r)) => r,
            Ok(Err(payload)) | Err(payload) => {
                return Err(errors::internal(
                    py,
                    errors::panic_message(payload.as_ref()),
                ));
            }
        };
        if let Some(e) = interrupted {
            // Clear an abort the pass may not have seen, so the next pass runs.
            if let Ok(mut r) = self.inner.lock_py_attached(py) {
                r.render_pass(0);
            }
            return Err(e);
        }
        outcome.map_err(|()| errors::internal(py, POISONED))
    }

    fn image_array<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let r = self.lock(py)?;
        let (w, h) = (r.settings().width as usize, r.settings().height as usize);
        let mut pixels = vec![0f32; w * h * 4];
        r.image_into(&mut pixels)
            .map_err(|e| errors::render(py, &e, None))?;
        drop(r);
        let array = Array3::from_shape_vec((h, w, 4), pixels)
            .map_err(|e| errors::internal(py, e.to_string()))?;
        Ok(array.into_pyarray(py))
    }

    /// Runs `f` on the locked renderer, its error raised as `mdwt.RenderError`.
    fn change(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut Renderer) -> Result<(), mdwt_integrator::RenderError>,
    ) -> PyResult<()> {
        errors::guard(py, || {
            let mut r = self.lock(py)?;
            f(&mut r).map_err(|e| errors::render(py, &e, None))
        })
    }
}

const POISONED: &str =
    "an earlier internal error left this Renderer unusable (a bug in mdwt, please report it)";

/// How many samples a run adds.
#[derive(Clone, Copy)]
enum Samples {
    /// Up to this many per pixel in all, in passes of about [`PASS_SECONDS`].
    UpTo(u32),
    /// This many more, as one pass.
    Pass(u32),
}

/// About how long each pass of `render()` lasts (the first takes one sample per pixel):
/// other threads reading the picture or changing the view between passes wait at most
/// this; longer passes spend less on the pool's sleep and wake-up between them.
const PASS_SECONDS: f64 = 0.1;

/// Sends on drop, so the waiting thread wakes however the worker ends.
struct DoneOnDrop(mpsc::Sender<()>);

impl Drop for DoneOnDrop {
    fn drop(&mut self) {
        let _ = self.0.send(());
    }
}

/// The worker's loop: passes, locking the renderer for each so that other threads can
/// read the picture (or change the view) between them. `Err` when the lock is poisoned.
fn work(
    inner: &Mutex<Renderer>,
    waiting: &AtomicUsize,
    samples: Samples,
    deadline: Option<Instant>,
    stop: &AtomicBool,
) -> Result<PassOutcome, ()> {
    match samples {
        Samples::Pass(n) => Ok(inner.lock().map_err(|_| ())?.render_pass(n)),
        Samples::UpTo(target) => {
            let mut per_sample = None;
            loop {
                let mut r = inner.lock().map_err(|_| ())?;
                let done = r.samples_done();
                if done >= target {
                    return Ok(PassOutcome::Complete);
                }
                if stop.load(Ordering::Relaxed) {
                    return Ok(PassOutcome::Aborted);
                }
                let budget = deadline.map_or(PASS_SECONDS, |d| {
                    PASS_SECONDS.min(d.saturating_duration_since(Instant::now()).as_secs_f64())
                });
                let n = mdwt_integrator::pass_samples(target - done, per_sample, budget);
                let start = Instant::now();
                if r.render_pass(n) == PassOutcome::Aborted {
                    return Ok(PassOutcome::Aborted);
                }
                let added = r.samples_done().saturating_sub(done);
                if added > 0 {
                    per_sample = Some(start.elapsed().as_secs_f64() / added as f64);
                }
                drop(r);
                // A thread waiting for the renderer (`image()`, `samples_done`) gets it
                // now: std's mutex is not fair, and relocking at once would keep it
                // out until the last pass. It takes the lock within microseconds of
                // its wake-up; the bound only keeps a lost wake-up from stalling us.
                let handoff = Instant::now();
                while waiting.load(Ordering::SeqCst) > 0 && handoff.elapsed() < HANDOFF_WAIT {
                    std::thread::yield_now();
                }
                // As `--time-limit`: at least one sample per pixel is taken.
                if deadline.is_some_and(|d| Instant::now() >= d) {
                    return Ok(PassOutcome::Aborted);
                }
            }
        }
    }
}

#[pymethods]
impl PyRenderer {
    #[new]
    #[pyo3(signature = (source, **settings))]
    fn new(
        py: Python<'_>,
        source: &Bound<'_, PyAny>,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        errors::guard(py, || Self::create(py, source, settings))
    }

    /// Accumulates samples until `spp` per pixel are done (default: the `spp` the
    /// renderer was made with), or `time_limit` seconds have passed, and returns the
    /// picture. Releases the GIL; Ctrl-C stops it within a few rounds of samples and
    /// raises `KeyboardInterrupt` (the samples done so far are kept).
    #[pyo3(signature = (spp = None, time_limit = None))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        spp: Option<u32>,
        time_limit: Option<f64>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        errors::guard(py, || {
            let limit = match time_limit {
                Some(t) if !(t.is_finite() && t > 0.0) => {
                    return Err(errors::input(
                        py,
                        format!("time_limit: {t} must be a positive number of seconds"),
                    ));
                }
                Some(t) => Duration::try_from_secs_f64(t).ok(),
                None => self.time_limit,
            };
            let deadline = limit.and_then(|l| Instant::now().checked_add(l));
            self.run(py, Samples::UpTo(spp.unwrap_or(self.spp)), deadline)?;
            self.image_array(py)
        })
    }

    /// Adds `samples` samples to every pixel in one pass; `True` when the pass
    /// completed, `False` when `abort()` stopped it. Releases the GIL; Ctrl-C raises
    /// `KeyboardInterrupt`.
    #[pyo3(signature = (samples = 1))]
    fn render_pass(&self, py: Python<'_>, samples: u32) -> PyResult<bool> {
        errors::guard(py, || {
            Ok(self.run(py, Samples::Pass(samples), None)? == PassOutcome::Complete)
        })
    }

    /// Stops the pass in flight (from any thread) after the rounds of samples it is on.
    fn abort(&self) {
        self.abort.abort();
    }

    /// The picture so far: a new `(height, width, 4)` float32 array of RGBA, row 0 at
    /// the top, premultiplied (the estimate over black, and alpha), as the EXR files of
    /// `mdwt render` hold it.
    fn image<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        errors::guard(py, || self.image_array(py))
    }

    /// The extra layers asked for with `aovs=`: name → `(height, width)` float32.
    fn layers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        errors::guard(py, || {
            let image = self.lock(py)?.image();
            let (w, h) = (image.width as usize, image.height as usize);
            let out = PyDict::new(py);
            for layer in image.layers {
                let a: Bound<'py, PyArray2<f32>> = Array2::from_shape_vec((h, w), layer.values)
                    .map_err(|e| errors::internal(py, e.to_string()))?
                    .into_pyarray(py);
                out.set_item(layer.name, a)?;
            }
            Ok(out)
        })
    }

    /// Samples per pixel accumulated so far.
    #[getter]
    fn samples_done(&self, py: Python<'_>) -> PyResult<u32> {
        Ok(self.lock(py)?.samples_done())
    }

    /// Samples per pixel that `render()` takes.
    #[getter]
    fn spp(&self) -> u32 {
        self.spp
    }

    /// Image width in pixels.
    #[getter]
    fn width(&self, py: Python<'_>) -> PyResult<u32> {
        Ok(self.lock(py)?.settings().width)
    }

    /// Image height in pixels.
    #[getter]
    fn height(&self, py: Python<'_>) -> PyResult<u32> {
        Ok(self.lock(py)?.settings().height)
    }

    /// The method in use.
    #[getter]
    fn method(&self, py: Python<'_>) -> PyResult<String> {
        Ok(self.lock(py)?.settings().method.name().to_string())
    }

    /// What the scene was loaded from.
    #[getter]
    fn source(&self) -> String {
        self.label.clone()
    }

    /// Warnings from loading (approximated TFs, non-finite voxels, …).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.warnings.clone()
    }

    /// One dict per channel of every volume instance: `instance`, `name`, `dtype`,
    /// `shape` (z, y, x), `borrowed` (the voxels are the caller's array, not a copy) and
    /// `address` (of the first voxel, as `array.ctypes.data` gives it).
    #[getter]
    fn channels<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for c in &self.channels {
            let d = PyDict::new(py);
            d.set_item("instance", c.instance)?;
            d.set_item("name", &c.name)?;
            d.set_item("dtype", c.dtype)?;
            d.set_item("shape", c.shape)?;
            d.set_item("borrowed", c.borrowed)?;
            d.set_item("address", c.address)?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// Render statistics, as `mdwt render --stats` writes them.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = self.lock(py)?;
        let s = r.stats().clone();
        let (w, h) = (r.settings().width, r.settings().height);
        drop(r);
        let d = PyDict::new(py);
        d.set_item("spp", s.spp)?;
        d.set_item("width", w)?;
        d.set_item("height", h)?;
        d.set_item("threads", s.threads)?;
        d.set_item("build_seconds", s.build_seconds)?;
        d.set_item("bvh_seconds", s.bvh_seconds)?;
        d.set_item("render_seconds", s.render_seconds)?;
        d.set_item("density_samples", s.density_samples)?;
        d.set_item("null_collisions", s.null_collisions)?;
        d.set_item("accel_bytes", s.accel_bytes)?;
        d.set_item("macrocell_sizes", s.macrocell_sizes)?;
        Ok(d)
    }

    /// World bounds of the scene: `((x0, y0, z0), (x1, y1, z1))`.
    #[getter]
    fn bounds(&self, py: Python<'_>) -> PyResult<(Triple, Triple)> {
        let b = self.lock(py)?.bounds();
        Ok((b.min.into(), b.max.into()))
    }

    /// The camera in use as `(eye, target, up, fovy_degrees)` (`None` for the fovy of
    /// an orthographic camera).
    #[getter]
    #[allow(clippy::type_complexity)]
    fn camera(
        &self,
        py: Python<'_>,
    ) -> PyResult<(
        (f32, f32, f32),
        (f32, f32, f32),
        (f32, f32, f32),
        Option<f32>,
    )> {
        let c: Camera = *self.lock(py)?.camera();
        let fovy = match c.projection {
            Projection::Perspective { fovy_degrees } => Some(fovy_degrees),
            Projection::Orthographic { .. } => None,
        };
        Ok((c.eye.into(), c.target.into(), c.up.into(), fovy))
    }

    /// Looks from `eye` at `target` with `up` and a vertical field of view of `fovy`
    /// degrees (as `camera=`). Restarts accumulation.
    fn set_camera(
        &self,
        py: Python<'_>,
        eye: &Bound<'_, PyAny>,
        target: &Bound<'_, PyAny>,
        up: &Bound<'_, PyAny>,
        fovy: f32,
    ) -> PyResult<()> {
        let camera = Camera::look_at(
            options::vec3(py, eye, "eye")?,
            options::vec3(py, target, "target")?,
            options::vec3(py, up, "up")?,
            fovy,
        );
        self.change(py, |r| r.set_camera(camera))
    }

    /// Replaces the lights: `[(direction, intensity), …]` as `lights=`; `[]` for none
    /// (unshaded emission). Restarts accumulation.
    fn set_lights(&self, py: Python<'_>, lights: &Bound<'_, PyAny>) -> PyResult<()> {
        let lights = options::lights(py, lights)?;
        self.change(py, |r| r.set_lights(lights))
    }

    /// Sets the exposure of the lights: stops, `"auto"`, or `None` (0 EV).
    #[pyo3(signature = (exposure))]
    fn set_exposure(&self, py: Python<'_>, exposure: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let e = exposure.map(|e| options::exposure(py, e)).transpose()?;
        self.change(py, |r| r.set_exposure(e))
    }

    /// Sets the ambient term of the shading with lights.
    fn set_ambient(&self, py: Python<'_>, ambient: f32) -> PyResult<()> {
        self.change(py, |r| r.set_ambient(ambient))
    }

    /// Sets the background colour `(r, g, b)`.
    fn set_background(&self, py: Python<'_>, background: &Bound<'_, PyAny>) -> PyResult<()> {
        let b = options::vec3(py, background, "background")?;
        self.change(py, |r| r.set_background(b))
    }

    /// Switches the method (`"1dda"`, `"ndda"`, …, as `method=`).
    fn set_method(&self, py: Python<'_>, method: &str) -> PyResult<()> {
        let m = mdwt_setup::parse_method(method, mdwt_setup::Naming::Keywords)
            .map_err(|e| errors::setup(py, &e))?;
        self.change(py, |r| r.set_method(m))
    }

    /// Turns shadow rays on or off.
    fn set_shadows(&self, py: Python<'_>, shadows: bool) -> PyResult<()> {
        self.change(py, |r| {
            r.set_shadows(shadows);
            Ok(())
        })
    }

    /// Chooses the shadow-ray estimator: `"delta"` or `"ratio"`.
    fn set_shadow_estimator(&self, py: Python<'_>, estimator: &str) -> PyResult<()> {
        let e = mdwt_setup::parse_shadow_estimator(estimator, mdwt_setup::Naming::Keywords)
            .map_err(|e| errors::setup(py, &e))?;
        self.change(py, |r| {
            r.set_shadow_estimator(e);
            Ok(())
        })
    }

    /// Turns gradient (Blinn–Phong) shading on or off.
    fn set_gradient_shading(&self, py: Python<'_>, on: bool) -> PyResult<()> {
        self.change(py, |r| {
            r.set_gradient_shading(on);
            Ok(())
        })
    }

    /// Renders `width × height` pixels from now on.
    fn resize(&self, py: Python<'_>, width: u32, height: u32) -> PyResult<()> {
        self.change(py, |r| r.resize(width, height))
    }

    /// Discards the samples accumulated so far.
    fn reset(&self, py: Python<'_>) -> PyResult<()> {
        self.change(py, |r| {
            r.reset();
            Ok(())
        })
    }

    /// Replaces the transfer function of `channel` of volume instance `instance`: a
    /// path, a colour-map name or a dict in the native JSON form. Recomputes only that
    /// instance's majorants; restarts accumulation.
    #[pyo3(signature = (channel, tf, *, instance = 0))]
    fn set_transfer_function(
        &self,
        py: Python<'_>,
        channel: usize,
        tf: &Bound<'_, PyAny>,
        instance: usize,
    ) -> PyResult<()> {
        let tf = options::tf_now(py, tf, channel)?;
        self.change(py, |r| r.set_transfer_function(instance, channel, tf))
    }

    /// Replaces the transfer functions of instance `instance`, one per channel in
    /// order (channels past the end get the built-in map of their index).
    #[pyo3(signature = (tfs, *, instance = 0))]
    fn set_transfer_functions(
        &self,
        py: Python<'_>,
        tfs: &Bound<'_, PyAny>,
        instance: usize,
    ) -> PyResult<()> {
        let specs = options::tf_list(py, tfs)?;
        let mut list = Vec::with_capacity(specs.len());
        for (i, s) in specs.iter().enumerate() {
            let t = mdwt_setup::resolve_tf(s, i, mdwt_setup::Naming::Keywords)
                .map_err(|e| errors::setup(py, &e))?;
            list.push(t.tf);
        }
        self.change(py, |r| r.set_transfer_functions(instance, &list))
    }

    /// The transfer functions of instance `instance`, one dict per channel in the
    /// native JSON form (what `set_transfer_function` and `tfs=` take).
    #[pyo3(signature = (instance = 0))]
    fn transfer_functions<'py>(
        &self,
        py: Python<'py>,
        instance: usize,
    ) -> PyResult<Bound<'py, PyList>> {
        let texts: Vec<String> = {
            let r = self.lock(py)?;
            let count = r.media().len();
            let tfs = r.transfer_functions(instance).ok_or_else(|| {
                errors::input(
                    py,
                    format!("instance: no instance {instance} (the scene has {count})"),
                )
            })?;
            tfs.iter().map(mdwt_io::tf_to_json).collect()
        };
        let json = py.import("json")?;
        let out = PyList::empty(py);
        for t in texts {
            out.append(json.call_method1("loads", (t,))?)?;
        }
        Ok(out)
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let r = self.lock(py)?;
        let s = r.settings();
        Ok(format!(
            "mdwt.Renderer({}, {}x{}, method {}, {} of {} spp)",
            self.label,
            s.width,
            s.height,
            s.method,
            r.samples_done(),
            self.spp
        ))
    }
}
