//! How a command ends for the person who ran it: one line on stderr and an exit
//! status of 0, 1, 2, or 128 + a signal; never a backtrace.

use std::error::Error;

/// Prints a report on stdout: JSON (`--json`) or its text for people. A reader that
/// stopped reading comes back as a broken pipe (exit 0); a full or closed stdout is
/// named.
pub fn show<T: serde::Serialize + std::fmt::Display>(
    report: &T,
    as_json: bool,
) -> Result<(), crate::SessionError> {
    use std::io::Write;
    // JSON is written as it is made: per-scenario fields stream out.
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let written = match as_json {
        true => serde_json::to_writer(&mut out, report).map_err(std::io::Error::from),
        false => write!(out, "{report}"),
    };
    written
        .and_then(|()| writeln!(out))
        .and_then(|()| out.flush())
        .map_err(crate::SessionError::io(
            "write",
            std::path::Path::new("standard output"),
        ))
}

/// Makes a panic (a defect, never the answer to an input) print one line; the caller
/// catches the unwind and exits 1 instead of 101.
pub fn report_panics_in_one_line() {
    std::panic::set_hook(Box::new(|info| {
        let message = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_default();
        let place = info
            .location()
            .map_or(String::new(), |l| format!(" at {l}"));
        crate::process::human::tell_user(format_args!(
            "error: internal error{place}: {message} (a bug: please report it)"
        ));
    }));
}

/// The error and its causes on one line, leaving out a cause whose text the line
/// already holds (library errors often carry their source's text).
pub fn one_line(err: &(dyn Error + 'static)) -> String {
    let mut line = String::new();
    let mut cause = Some(err);
    while let Some(e) = cause {
        let text = e.to_string();
        if !line.contains(&text) {
            if !line.is_empty() {
                line.push_str(": ");
            }
            line.push_str(&text);
        }
        cause = e.source();
    }
    line
}

/// The exit of a command that failed with `err`: 0 for a reader that stopped reading
/// (`pegasus … | head`), 128 + the signal for a requested stop, 1 otherwise, each
/// with its one line.
pub fn exit_for(err: &(dyn Error + 'static)) -> u8 {
    let mut cause = Some(err);
    while let Some(e) = cause {
        if e.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
        {
            return 0;
        }
        cause = e.source();
    }
    if let Some(signal) = pegasus_core::stop_requested() {
        // The run loop says what it kept; anything else just stopped.
        let mut cause = Some(err);
        let mut line = format!("stopped by {}", crate::process::error::signal_name(signal));
        while let Some(e) = cause {
            if let Some(
                stopped @ (crate::SessionError::Interrupted(_)
                | crate::SessionError::InterruptedWaiting { .. }),
            ) = e.downcast_ref()
            {
                line = stopped.to_string();
            }
            #[cfg(feature = "mpi")]
            if let Some(lost) = lost_ranks(e) {
                line = format!("{line} {lost}");
            }
            cause = e.source();
        }
        crate::process::human::tell_user(format_args!("error: {line}"));
        return (128 + signal).clamp(0, 255) as u8;
    }
    crate::process::human::tell_user(format_args!("error: {}", one_line(err)));
    1
}

/// The ranks an MPI batch was waiting for when a signal stopped it.
#[cfg(feature = "mpi")]
pub(crate) fn lost_ranks<'a>(
    e: &'a (dyn Error + 'static),
) -> Option<&'a pegasus_farm::mpi::MpiError> {
    use pegasus_core::EvalError;
    let eval = match e.downcast_ref::<crate::SessionError>() {
        Some(crate::SessionError::Eval(eval)) => eval,
        _ => e.downcast_ref::<EvalError>()?,
    };
    let EvalError::Backend(inner) = eval else {
        return None;
    };
    match inner.downcast_ref()? {
        lost @ pegasus_farm::mpi::MpiError::Interrupted { .. } => Some(lost),
        _ => None,
    }
}

#[cfg(not(feature = "mpi"))]
pub(crate) fn lost_ranks(_: &(dyn Error + 'static)) -> Option<String> {
    None
}
