//! SIGINT, SIGTERM and SIGHUP: each asks a run to stop at the next step and
//! write its report, as Ctrl-C always did; the signal is remembered so that
//! the exit code says which one it was (128 + its number: 130, 143, 129).
//!
//! `signal-hook` rather than `ctrlc`: ctrlc's "termination" feature catches
//! SIGTERM and SIGHUP too but calls one handler for all three without saying
//! which arrived, and the exit code must.

use std::sync::atomic::{AtomicUsize, Ordering};

/// The number of the first stop signal received; 0 while none has.
static SIGNAL: AtomicUsize = AtomicUsize::new(0);

#[cfg(unix)]
const STOP: [(i32, &str); 3] = [
    (signal_hook::consts::SIGINT, "SIGINT"),
    (signal_hook::consts::SIGTERM, "SIGTERM"),
    (signal_hook::consts::SIGHUP, "SIGHUP"),
];
#[cfg(not(unix))]
const STOP: [(i32, &str); 2] = [
    (signal_hook::consts::SIGINT, "SIGINT"),
    (signal_hook::consts::SIGTERM, "SIGTERM"),
];

/// Install the handlers (once per process; later calls do nothing more).
pub fn install() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        for (sig, name) in STOP {
            // Only the first signal is kept: a SIGTERM after a Ctrl-C still
            // exits as interrupted by Ctrl-C.
            let r = unsafe {
                signal_hook::low_level::register(sig, move || {
                    let _ = SIGNAL.compare_exchange(
                        0,
                        sig as usize,
                        Ordering::SeqCst,
                        Ordering::SeqCst,
                    );
                })
            };
            if let Err(e) = r {
                eprintln!("warning: cannot handle {name}: {e}");
            }
        }
    });
}

/// Whether a stop signal has arrived.
pub fn stop_requested() -> bool {
    SIGNAL.load(Ordering::Relaxed) != 0
}

/// The stop signal received, if any: (number, name).
pub fn received() -> Option<(i32, &'static str)> {
    let s = SIGNAL.load(Ordering::Relaxed) as i32;
    STOP.iter().copied().find(|(n, _)| *n == s)
}

/// The exit code of a run stopped by a signal: 128 + its number, as a
/// shell reports a process killed by it.
pub fn exit_code() -> u8 {
    received().map_or(130, |(n, _)| (128 + n) as u8)
}
