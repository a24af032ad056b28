//! HDF5 frame files opened in a child process first, so that no damaged file brings the run
//! down: libhdf5 1.10 segfaults or loops forever on some (docs/fuzzing.md), and neither can be
//! caught in process. The child is this same binary, started with [`PROBE_ENV`] naming the
//! file: it opens the file as a run would (all its attributes and datasets' shapes, and its
//! first frame) and exits. A child killed by a signal, or still at it after [`LIMIT`], is a
//! refused file with that reason; the run goes on with the others. About 20 ms a file.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Names the file a probing child opens.
pub const PROBE_ENV: &str = "DEPTHSEG_PROBE_HDF5_FRAMES";
/// How long a child may take to open one file (an intact file takes milliseconds).
pub const LIMIT: Duration = Duration::from_secs(10);

/// Call first in `main`: in a probing child, opens the file and exits; otherwise makes every
/// HDF5 frame file of this process go through [`probe`] first.
pub fn install() {
    if let Some(path) = std::env::var_os(PROBE_ENV) {
        // The reader's own errors are the parent's to report, with its message: only a crash
        // or a hang is the child's news.
        if let Ok(f) = dataset::frames::FrameFile::open(Path::new(&path)) {
            if !f.is_empty() {
                let _ = f.read(0);
            }
        }
        std::process::exit(0);
    }
    dataset::frames::set_hdf5_probe(probe);
}

/// Opens `path` in a child process: `Err` where libhdf5 crashed or hung on it.
pub fn probe(path: &Path) -> Result<(), String> {
    let exe = std::env::current_exe()
        .map_err(|e| format!("cannot find this program to check the file with: {e}"))?;
    let mut child = Command::new(exe)
        .env(PROBE_ENV, path)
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
    match (status.code(), status.signal()) {
        (Some(0), _) => Ok(()),
        (_, Some(sig)) => Err(format!(
            "libhdf5 crashed opening it (signal {sig}; a damaged file); it was not read"
        )),
        (code, _) => Err(format!(
            "the process checking it failed (exit code {code:?}); it was not read"
        )),
    }
}
