//! Stopping long work cleanly on SIGTERM and SIGINT: the signal only sets a flag, and the work
//! asks [`StopOnSignal::check`] between iterations, so finished results are written before the
//! process exits. This is what a Slurm requeue or preemption (SIGTERM, then SIGKILL after
//! `KillWait`) and Ctrl-C need. A second signal ends the process at once.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

use signal_hook::consts::{SIGINT, SIGTERM};

use crate::error::{Error, Result};

/// The signal flags of this process, installed once per command that can be stopped.
pub struct StopOnSignal {
    got: Arc<AtomicUsize>,
}

impl StopOnSignal {
    /// Installs the handlers for SIGTERM and SIGINT.
    pub fn install() -> Result<StopOnSignal> {
        let got = Arc::new(AtomicUsize::new(0));
        let armed = Arc::new(AtomicBool::new(false));
        for sig in [SIGTERM, SIGINT] {
            let fail =
                |e: std::io::Error| Error::System(format!("cannot handle signal {sig}: {e}"));
            // Registered first, so it sees the flag as the previous signal left it.
            signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, armed.clone())
                .map_err(fail)?;
            signal_hook::flag::register_usize(sig, got.clone(), sig as usize).map_err(fail)?;
            signal_hook::flag::register(sig, armed.clone()).map_err(fail)?;
        }
        Ok(StopOnSignal { got })
    }

    /// The signal received so far, if any.
    pub fn received(&self) -> Option<i32> {
        match self.got.load(Ordering::SeqCst) {
            0 => None,
            s => Some(s as i32),
        }
    }

    /// `Err(Interrupted)` once a signal has arrived; `what` says what was kept.
    pub fn check(&self, what: &str) -> Result<()> {
        match self.received() {
            None => Ok(()),
            Some(sig) => Err(Error::Interrupted {
                message: format!(
                    "stopped by {}: {what}",
                    if sig == SIGTERM { "SIGTERM" } else { "SIGINT" }
                ),
                exit_code: 128 + sig,
            }),
        }
    }
}
