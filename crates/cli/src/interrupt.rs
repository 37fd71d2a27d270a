//! SIGINT and SIGTERM during a render: the first stops the pass in flight, so the work
//! done is written out with its real sample count; a second ends the process at once.
//!
//! The signal handlers only set atomics (all a handler may safely do, through
//! `signal-hook`); a small watcher thread turns the first signal into
//! [`AbortHandle::abort`], which stops the renderer's pass within a few rounds of samples.

use mdwt_integrator::AbortHandle;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// How often the watcher looks for a signal: well below what a user notices.
const POLL: Duration = Duration::from_millis(20);

/// The interrupt signals this process handles, once installed.
pub struct Interrupts {
    /// The last signal received (0: none).
    signal: Arc<AtomicUsize>,
}

impl Interrupts {
    /// Installs the handlers for SIGINT and SIGTERM.
    pub fn install() -> std::io::Result<Self> {
        use signal_hook::consts::{SIGINT, SIGTERM};
        let signal = Arc::new(AtomicUsize::new(0));
        let armed = Arc::new(AtomicBool::new(false));
        for sig in [SIGINT, SIGTERM] {
            // The shutdown must be registered first: it runs before the flag that arms
            // it is set, so only a second signal ends the process.
            #[cfg(unix)]
            signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, armed.clone())?;
            signal_hook::flag::register_usize(sig, signal.clone(), sig as usize)?;
            signal_hook::flag::register(sig, armed.clone())?;
        }
        Ok(Self { signal })
    }

    /// The signal received so far, if any.
    pub fn received(&self) -> Option<i32> {
        match self.signal.load(Ordering::Relaxed) {
            0 => None,
            s => Some(s as i32),
        }
    }

    /// Aborts the renderer's passes through `abort` as soon as a signal arrives, until
    /// the returned watcher is dropped.
    pub fn watch(&self, abort: AbortHandle) -> Watcher {
        let signal = self.signal.clone();
        let stop = Arc::new(AtomicBool::new(false));
        let done = stop.clone();
        let thread = std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                if signal.load(Ordering::Relaxed) != 0 {
                    abort.abort();
                    return;
                }
                // Parked rather than asleep: dropping the watcher unparks it, so the
                // join does not wait out the poll (up to 20 ms after every render).
                std::thread::park_timeout(POLL);
            }
        });
        Watcher {
            stop,
            thread: Some(thread),
        }
    }
}

/// The thread of [`Interrupts::watch`]; dropping it stops the thread.
pub struct Watcher {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Drop for Watcher {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}

/// The conventional name of a signal number, for messages.
pub fn name(signal: i32) -> &'static str {
    match signal {
        signal_hook::consts::SIGINT => "SIGINT",
        signal_hook::consts::SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}
