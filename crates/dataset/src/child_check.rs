//! A file opened in a child process before this one opens it: libhdf5 1.10 segfaults or loops
//! forever on some damaged HDF5 files (docs/fuzzing.md), and neither can be caught in process.
//! The caller says how to start a child that opens the file as it would; a child killed by a
//! signal, or still at it after [`LIMIT`], means the file must not be opened here. The
//! command lines (`depthseg::cli::hdf5_probe`) and the Python package use it.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// How long a child may take to open one file (an intact file takes milliseconds).
pub const LIMIT: Duration = Duration::from_secs(10);

/// Runs `child` (its output discarded) for at most [`LIMIT`]: `Err` with the reason where it
/// died by a signal or did not finish. Any exit code is fine: a file the reader refuses with
/// an error is the caller's to report, in its own process, with its message.
pub fn survives(mut child: Command) -> Result<(), String> {
    let mut child = child
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| format!("cannot start a process to check the file with: {e}"))?;
    let start = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if start.elapsed() >= LIMIT => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!(
                    "libhdf5 did not finish opening it in {} s (a damaged file); it was not read",
                    LIMIT.as_secs()
                ));
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(2)),
            Err(e) => {
                return Err(format!(
                    "cannot wait for the process checking the file: {e}"
                ))
            }
        }
    };
    use std::os::unix::process::ExitStatusExt;
    match status.signal() {
        Some(sig) => Err(format!(
            "libhdf5 crashed opening it (signal {sig}; a damaged file); it was not read"
        )),
        None => Ok(()),
    }
}
