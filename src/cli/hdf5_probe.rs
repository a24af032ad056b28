//! HDF5 frame files opened in a child process first, so that no damaged file brings the run
//! down: libhdf5 1.10 segfaults or loops forever on some (docs/fuzzing.md), and neither can be
//! caught in process. The child is this same binary, started with [`PROBE_ENV`] naming the
//! file: it opens the file as a run would (all its attributes and datasets' shapes, and its
//! first frame) and exits. A child killed by a signal, or still at it after
//! [`dataset::child_check::LIMIT`], is a refused file with that reason; the run goes on with
//! the others. About 20 ms a file.

use std::path::Path;
use std::process::Command;

/// Names the file a probing child opens.
pub const PROBE_ENV: &str = "DEPTHSEG_PROBE_HDF5_FRAMES";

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
    let mut child = Command::new(exe);
    child.env(PROBE_ENV, path);
    dataset::child_check::survives(child)
}
