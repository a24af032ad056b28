//! The `pose` binary end to end on tiny contract files.
//!
//! Kept apart from tests/pose.rs on purpose: libhdf5 opens files without close-on-exec, so a
//! child spawned while another test thread holds an HDF5 file open for writing inherits its
//! lock, and that thread's next open fails with "unable to lock file" (seen here). Test binaries
//! run one at a time, so spawning only from this one avoids the race.

use std::path::{Path, PathBuf};
use std::process::Command;

use dataset::test_util;

fn fixture(dir: &Path) -> PathBuf {
    let p = dir.join("set.h5");
    test_util::write_file(&p, 3, 32, 24).unwrap();
    p
}

fn cli(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_pose"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn cli_estimate_score_export() {
    let dir = tempfile::tempdir().unwrap();
    let data = fixture(dir.path());
    let d = data.to_str().unwrap();
    let poses = dir.path().join("poses.json");
    let o = cli(&["estimate", "--data", d, "--out", poses.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(pose::PoseFile::read(&poses).unwrap().samples.len(), 3);

    let o = cli(&["score", "--data", d, "--method", "plain"]);
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && table.contains("method plain") && table.contains("lower_leg_right"),
        "{table}"
    );
    let o = cli(&["score", "--data", d, "--json"]);
    let r: pose::ScoreReport = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r.overall.missing, 33);

    let out = dir.path().join("x");
    let o = cli(&[
        "export",
        "--data",
        d,
        "--index",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("skeleton.png").exists());

    let o = cli(&["score", "--data", d, "--method", "median"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("robust, plain"));
    let o = cli(&[
        "score",
        "--data",
        dir.path().join("absent.h5").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("absent.h5: no such file"),
        "{err}"
    );
}
