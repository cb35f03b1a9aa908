//! Stopping a run from outside: SIGINT and SIGTERM, or a request from the calling code.
use signal_hook::consts::{SIGINT, SIGTERM};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Duration;

/// The request installed for the process ([`Stop::install`]), if any.
static INSTALLED: OnceLock<Stop> = OnceLock::new();

/// How often a stage that cannot stop half-way looks for a signal.
const WATCH_INTERVAL: Duration = Duration::from_millis(20);

/// A request to stop a run after its current iteration, with the number of the signal that
/// asked. Installed for the process, the first SIGINT or SIGTERM asks to stop; a second one ends
/// the process at once (exit status 128 + the signal; the recording is then readable up to its
/// last complete chunk).
#[derive(Clone, Debug, Default)]
pub struct Stop {
    signal: Arc<AtomicUsize>,
}

impl Stop {
    /// A request that only [`Stop::request`] sets (no signal handlers).
    pub fn new() -> Stop {
        Stop::default()
    }

    /// Install the handlers of SIGINT and SIGTERM.
    pub fn install() -> Result<Stop, std::io::Error> {
        let asked = Arc::new(AtomicBool::new(false));
        let signal = Arc::new(AtomicUsize::new(0));
        for sig in [SIGINT, SIGTERM] {
            // Registered first, so it sees the flag as the previous signal left it.
            signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&asked))?;
            signal_hook::flag::register(sig, Arc::clone(&asked))?;
            signal_hook::flag::register_usize(sig, Arc::clone(&signal), sig as usize)?;
        }
        let stop = Stop { signal };
        let _ = INSTALLED.set(stop.clone());
        Ok(stop)
    }

    /// Ask to stop, as the signal `sig` would.
    pub fn request(&self, sig: i32) {
        self.signal.store(sig as usize, Ordering::SeqCst);
    }

    /// The signal asking to stop, if one came.
    pub fn requested(&self) -> Option<i32> {
        match self.signal.load(Ordering::SeqCst) {
            0 => None,
            s => Some(s as i32),
        }
    }
}

/// Run `f`, a stage before anything is written (the preparation of a flow) that has no point to
/// stop at: a signal while it runs ends the process within [`WATCH_INTERVAL`], saying so on
/// stderr (exit status 128 + the signal). Without installed handlers, just `f`.
pub fn exit_on_signal_during<T>(what: &str, f: impl FnOnce() -> T) -> T {
    let Some(stop) = INSTALLED.get() else { return f() };
    let done = AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| {
            while !done.load(Ordering::SeqCst) {
                if let Some(sig) = stop.requested() {
                    eprintln!("error: stopped by {} while {what}: nothing was written", signal_name(sig));
                    std::process::exit(128 + sig);
                }
                std::thread::sleep(WATCH_INTERVAL);
            }
        });
        let out = f();
        done.store(true, Ordering::SeqCst);
        out
    })
}

/// The name of a stopping signal, for messages.
pub fn signal_name(sig: i32) -> &'static str {
    match sig {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}
