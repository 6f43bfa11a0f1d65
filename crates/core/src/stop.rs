//! A process-wide request to stop, set from a signal handler (SIGINT, SIGTERM) and
//! read by every loop that can stop cleanly: the run loop after a checkpoint, the farm
//! between waits. An atomic store is all a signal handler may safely do.

use std::sync::atomic::{AtomicI32, Ordering};

static SIGNAL: AtomicI32 = AtomicI32::new(0);

/// Asks every loop to stop, for `signal`; returns the signal asked for before, if any.
/// Async-signal-safe.
pub fn request_stop(signal: i32) -> Option<i32> {
    match SIGNAL.swap(signal, Ordering::SeqCst) {
        0 => None,
        earlier => Some(earlier),
    }
}

/// The signal a stop was requested for, if one was.
pub fn stop_requested() -> Option<i32> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        signal => Some(signal),
    }
}
