//! Stopping a run from outside: SIGINT and SIGTERM, or a request from the calling code.
use signal_hook::consts::{SIGINT, SIGTERM};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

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
        Ok(Stop { signal })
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

/// The name of a stopping signal, for messages.
pub fn signal_name(sig: i32) -> &'static str {
    match sig {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}
