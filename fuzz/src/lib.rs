//! What the fuzz targets share: a per-process scratch file for readers that take a path.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A folder of this process's own (in /dev/shm where there is one: no disk writes per case).
pub fn scratch_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let base = if Path::new("/dev/shm").is_dir() {
            PathBuf::from("/dev/shm")
        } else {
            std::env::temp_dir()
        };
        let d = base.join(format!("depthseg-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("scratch folder");
        d
    })
}

/// Writes `bytes` to the scratch file `name` and returns its path.
pub fn scratch(name: &str, bytes: &[u8]) -> PathBuf {
    let p = scratch_dir().join(name);
    std::fs::write(&p, bytes).expect("scratch file");
    p
}

/// Opens `bytes` as a frame file named `name` (its extension picks the reader) and reads every
/// frame it claims (at most 4): any `Ok` or `Err` is fine, a panic is a finding.
pub fn frames(name: &str, bytes: &[u8]) {
    let p = scratch(name, bytes);
    if let Ok(f) = dataset::frames::FrameFile::open(&p) {
        for i in 0..f.len().min(4) {
            if let Ok(fr) = f.read(i) {
                assert_eq!(fr.depth.len(), f.width() * f.height(), "a frame of its claimed size");
            }
        }
    }
}
