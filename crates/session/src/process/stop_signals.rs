//! SIGINT and SIGTERM as requests to stop cleanly: the run loop stops after the next
//! checkpoint, a farm stops its workers and removes its shared memory, and the command
//! exits with 128 + the signal. A second signal exits at once, unless a cleanup is
//! under way (a farm stopping its workers, which takes milliseconds).

/// Installs the handlers; call once, early, in the command-line process (not in
/// workers, which leave the decision to their coordinator).
pub fn stop_on_signals() {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only does an atomic swap and, the second time, `_exit`;
        // both are async-signal-safe.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as *const () as libc::sighandler_t;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(signal, &action, std::ptr::null_mut());
        }
    }
}

extern "C" fn on_signal(signal: libc::c_int) {
    if pegasus_core::request_stop(signal).is_some() && !pegasus_core::cleanup_pending() {
        // SAFETY: `_exit` is async-signal-safe; a second Ctrl-C means now.
        unsafe { libc::_exit(128 + signal) };
    }
}

/// The signal a stop was requested for, as an error once the loop has stopped.
pub(crate) fn check() -> Result<(), crate::SessionError> {
    match pegasus_core::stop_requested() {
        Some(signal) => Err(crate::SessionError::Interrupted(signal)),
        None => Ok(()),
    }
}

/// A batch that failed because a stop was requested, as the stop it was: the run
/// keeps its last checkpoint either way. An MPI batch says which ranks it waited for.
pub(crate) fn stopped_in_batch(error: crate::SessionError) -> crate::SessionError {
    let Some(signal) = pegasus_core::stop_requested() else {
        return error;
    };
    match crate::process::exit::lost_ranks(&error) {
        Some(waiting) => crate::SessionError::InterruptedWaiting {
            signal,
            waiting: waiting.to_string(),
        },
        None => crate::SessionError::Interrupted(signal),
    }
}
