//! HDF5 files that crash or hang libhdf5 itself (two of the CI mutation test's mutants of a
//! frames file, tests/fixtures/libhdf5-*.h5: a SIGSEGV and an endless loop in H5HG_read while
//! reading a string attribute) are refused with a reason, and the run goes on with the good
//! frames beside them: the binaries open every HDF5 frame file in a child process first
//! (`depthseg::cli::hdf5_probe`).

use std::path::Path;
use std::process::Command;

use crate::common::{fcn_cli, s, stderr, Alone};

fn fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// A 640×480 frame of a flat wall at 2 m.
fn good_png(p: &Path) {
    dataset::frames::write_png16(p, &vec![2.0f32; 640 * 480], 640, 480).unwrap();
}

#[test]
fn a_file_that_crashes_libhdf5_is_refused_and_the_good_frames_are_predicted() {
    let d = tempfile::tempdir().unwrap();
    let input = d.path().join("in");
    std::fs::create_dir_all(&input).unwrap();
    std::fs::copy(fixture("libhdf5-segfault.h5"), input.join("a.h5")).unwrap();
    std::fs::copy(fixture("libhdf5-hang.h5"), input.join("b.h5")).unwrap();
    good_png(&input.join("c.png"));
    let out = d.path().join("out");
    let o = fcn_cli(&[
        "predict",
        "--input",
        &s(&input),
        "--intrinsics",
        "525,525,319.5,239.5",
        "--out",
        &s(&out),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("a.h5: libhdf5 crashed opening it (signal 11"),
        "{err}"
    );
    assert!(
        err.contains("b.h5: libhdf5 did not finish opening it in 10 s"),
        "{err}"
    );
    assert!(
        out.join("c.labels.png").exists(),
        "the good frame is predicted"
    );
    // The pose stage reads the same inputs again, through the same check.
    let poses = d.path().join("poses.json");
    let input_crash = d.path().join("crash");
    std::fs::create_dir_all(&input_crash).unwrap();
    std::fs::copy(fixture("libhdf5-segfault.h5"), input_crash.join("a.h5")).unwrap();
    good_png(&input_crash.join("c.png"));
    let o = Command::new(env!("CARGO_BIN_EXE_pose"))
        .args([
            "estimate",
            "--input",
            &s(&input_crash),
            "--intrinsics",
            "525,525,319.5,239.5",
            "--out",
            &s(&poses),
        ])
        .output_alone()
        .unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&poses).unwrap()).unwrap();
    let failed = json["failed"].as_array().unwrap();
    assert_eq!(failed.len(), 1, "{json}");
    assert!(
        failed[0]["why"]
            .as_str()
            .unwrap()
            .contains("libhdf5 crashed"),
        "{json}"
    );
    assert_eq!(json["samples"].as_array().unwrap().len(), 1);
}
