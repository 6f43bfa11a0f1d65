//! A process-wide request to stop, set from a signal handler (SIGINT, SIGTERM) and
//! read by every loop that can stop cleanly: the run loop after a checkpoint, the farm
//! between waits. An atomic store is all a signal handler may safely do.

use std::sync::atomic::{AtomicI32, AtomicUsize, Ordering};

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

/// Takes back a stop request, returning its signal: for a host that turns a stop into
/// an exception of its own and goes on (the Python module's `KeyboardInterrupt`).
pub fn take_stop() -> Option<i32> {
    match SIGNAL.swap(0, Ordering::SeqCst) {
        0 => None,
        signal => Some(signal),
    }
}

static CLEANUPS: AtomicUsize = AtomicUsize::new(0);

/// Held while something must be cleaned up before the process may exit (a farm's
/// workers and shared memory): a second signal then waits for the clean stop the
/// first one asked for, instead of exiting at once.
#[derive(Debug)]
pub struct CleanupGuard(());

impl CleanupGuard {
    /// Marks a cleanup as pending until the guard is dropped.
    pub fn new() -> CleanupGuard {
        CLEANUPS.fetch_add(1, Ordering::SeqCst);
        CleanupGuard(())
    }
}

impl Default for CleanupGuard {
    fn default() -> CleanupGuard {
        CleanupGuard::new()
    }
}

impl Drop for CleanupGuard {
    fn drop(&mut self) {
        CLEANUPS.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Whether some [`CleanupGuard`] is alive. Async-signal-safe.
pub fn cleanup_pending() -> bool {
    CLEANUPS.load(Ordering::SeqCst) > 0
}
