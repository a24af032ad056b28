//! The `raycast-gen` binary: a small run, previews, merge, and clear errors for bad input.

use crate::common::{stderr, Alone};
use std::path::Path;
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_raycast-gen"))
}

fn run(args: &[&str], dir: &Path) -> Output {
    bin()
        .args(args)
        .current_dir(dir)
        .output_alone()
        .expect("binary runs")
}

#[test]
fn generates_previews_and_merges_from_any_folder() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let small = ["--width", "80", "--height", "60", "--threads", "2"];
    let o = run(
        &[&["--set", "2", "--n", "4", "--out", "a.h5"][..], &small].concat(),
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("wrote 4 samples"), "{}", stderr(&o));
    let r = dataset::Reader::open_samples(d.join("a.h5")).unwrap();
    assert_eq!((r.len(), r.meta().width, r.meta().height), (4, 80, 60));
    assert!(r.meta().set_json.contains("\"set2\""));

    let o = run(&["preview", "a.h5", "--index", "0..2", "--out", "prev"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let png = image::open(d.join("prev/sample_000001.png")).unwrap();
    assert_eq!(
        (png.width(), png.height()),
        (80 * 3 + 2 * 4, 60),
        "labels | depth | instances"
    );

    for (i, name) in ["s0.h5", "s1.h5"].iter().enumerate() {
        let shard = format!("{i}/2");
        let o = run(
            &[
                &["--set", "2", "--n", "4", "--shard", &shard, "--out", name][..],
                &small,
            ]
            .concat(),
            d,
        );
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let o = run(&["merge", "s1.h5", "s0.h5", "--out", "m.h5"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = dataset::Reader::open_samples(d.join("m.h5")).unwrap();
    assert_eq!(m.label_range(0..4).unwrap(), r.label_range(0..4).unwrap());

    // Slurm job arrays: the shard comes from the environment.
    let o = bin()
        .args([&["--set", "2", "--n", "4", "--out", "slurm.h5"][..], &small].concat())
        .env("SLURM_ARRAY_TASK_ID", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "2")
        .current_dir(d)
        .output_alone()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        dataset::Reader::open(d.join("slurm.h5"))
            .unwrap()
            .indices()
            .unwrap(),
        vec![2, 3]
    );
}

#[test]
fn bad_input_fails_clearly_and_leaves_no_finished_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let expect_fail = |args: &[&str], needle: &str| {
        let o = run(args, d);
        assert!(!o.status.success(), "{args:?} should fail");
        let e = stderr(&o);
        assert!(e.contains(needle), "{args:?}: expected '{needle}' in: {e}");
        assert!(!e.contains("panicked"), "{e}");
    };
    expect_fail(
        &["--set", "7", "--n", "2", "--out", "x.h5"],
        "unknown set 7",
    );
    expect_fail(
        &["--set", "1", "--n", "0", "--out", "x.h5"],
        "at least one sample",
    );
    std::fs::write(
        d.join("bad.toml"),
        "name = \"mine\"\ndistance_m = [3.0, 1.0]\n",
    )
    .unwrap();
    expect_fail(
        &["--config", "bad.toml", "--n", "2", "--out", "x.h5"],
        "bad.toml",
    );
    std::fs::write(
        d.join("typo.toml"),
        "name = \"mine\"\ndistance = [1.0, 3.0]\n",
    )
    .unwrap();
    expect_fail(
        &["--config", "typo.toml", "--n", "2", "--out", "x.h5"],
        "unknown field",
    );
    expect_fail(
        &["--human", "nope.glb", "--n", "2", "--out", "x.h5"],
        "nope.glb: no such file",
    );
    expect_fail(&["--n", "2", "--out", "no/such/dir/x.h5"], "does not exist");
    expect_fail(
        &["--n", "2", "--shard", "2/2", "--out", "x.h5"],
        "shard 2/2 does not exist",
    );
    assert!(!d.join("x.h5").exists(), "a failed run left x.h5 behind");
    std::fs::write(d.join("taken.h5"), b"precious").unwrap();
    expect_fail(&["--n", "2", "--out", "taken.h5"], "already exists");
    // The library says what is wrong; the binary adds the flags that help.
    expect_fail(&["--n", "2", "--out", "taken.h5"], "help: pass --force");
    assert_eq!(std::fs::read(d.join("taken.h5")).unwrap(), b"precious");
    expect_fail(&["preview", "taken.h5"], "taken.h5");

    // A custom set from TOML works end to end.
    std::fs::write(
        d.join("mine.toml"),
        "name = \"mine\"\nyaw_deg = [-90.0, 90.0]\ndistance_m = [2.0, 3.0]\nclutter_count = [1, 2]\n[camera]\nwidth = 64\nheight = 48\nfx = 52.5\nfy = 52.5\ncx = 31.5\ncy = 23.5\nmax_depth = 8.0\n",
    )
    .unwrap();
    let o = run(
        &["--config", "mine.toml", "--n", "2", "--out", "mine.h5"],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let r = dataset::Reader::open_samples(d.join("mine.h5")).unwrap();
    assert_eq!((r.meta().width, r.meta().max_depth), (64, 8.0));
}

#[test]
fn help_explains_the_tool() {
    let o = bin().arg("--help").output_alone().unwrap();
    let h = String::from_utf8_lossy(&o.stdout);
    for needle in [
        "--set",
        "--shard",
        "--resume",
        "preview",
        "merge",
        "SLURM_ARRAY_TASK_ID",
    ] {
        assert!(h.contains(needle), "--help lacks {needle}");
    }
}
