//! A pseudo-terminal for a child process, shared by the tests and the progress bench
//! (`#[path]`-included by both).

use std::os::fd::{FromRawFd, OwnedFd};

/// A pseudo-terminal of 160 columns: (the side read here, the side a child writes to).
pub fn pseudo_terminal() -> (std::fs::File, OwnedFd) {
    let (mut reader, mut writer) = (-1, -1);
    // A terminal of 160 columns, as a person's would be.
    let size = libc::winsize {
        ws_row: 40,
        ws_col: 160,
        ws_xpixel: 0,
        ws_ypixel: 0,
    };
    // SAFETY: openpty writes two new descriptors into the pointers given and reads
    // the window size; no name or termios is passed.
    let opened = unsafe {
        libc::openpty(
            &mut reader,
            &mut writer,
            std::ptr::null_mut(),
            std::ptr::null(),
            &size,
        )
    };
    assert_eq!(opened, 0, "openpty: {}", std::io::Error::last_os_error());
    // SAFETY: both descriptors were just opened and are owned by nothing else.
    unsafe {
        (
            std::fs::File::from_raw_fd(reader),
            OwnedFd::from_raw_fd(writer),
        )
    }
}
