//! The `pose` binary end to end on tiny contract files.
//! (Children are forked only while no other test holds an HDF5 file open: crate::common.)

use crate::common::Alone;
use std::path::{Path, PathBuf};
use std::process::Command;

use dataset::test_util;

/// The tests here write HDF5 files and spawn children: a child forked between libhdf5's open
/// and our close-on-exec mark inherits the lock of a file another test is writing, whose next
/// open then fails ("unable to lock file"). So they take turns.
static TURNS: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn fixture(dir: &Path) -> PathBuf {
    let p = dir.join("set.h5");
    test_util::write_file(&p, 3, 32, 24).unwrap();
    p
}

fn cli(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_pose"))
        .args(args)
        .output_alone()
        .unwrap()
}

/// Runs the binary and requires success.
fn cli_ok(args: &[&str]) -> std::process::Output {
    let o = cli(args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

#[test]
fn cli_estimate_score_export() {
    let _turn = TURNS.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let data = fixture(dir.path());
    let d = data.to_str().unwrap();
    let poses = dir.path().join("poses.json");
    cli_ok(&["estimate", "--data", d, "--out", poses.to_str().unwrap()]);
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
    cli_ok(&[
        "export",
        "--data",
        d,
        "--index",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(out.join("skeleton.png").exists());

    let o = cli(&["score", "--data", d, "--method", "median"]);
    assert!(
        !o.status.success()
            && String::from_utf8_lossy(&o.stderr).contains("robust, plain, surface")
    );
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

/// A real-frame input: a 16-bit PNG and the predictions file `fcn predict --input` would write
/// for it. The skeleton matches the one fitted on the samples file the frame came from (to the
/// PNG's millimetre steps), and `score` refuses frames, which have no ground truth.
#[test]
fn cli_estimate_on_a_real_frame_with_its_predictions() {
    let _turn = TURNS.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let data = fixture(dir.path());
    let r = dataset::Reader::open_samples(&data).unwrap();
    let (depth, label) = (r.depth(0).unwrap(), r.label(0).unwrap());
    let png = dir.path().join("frame.png");
    // The fixture's background is max_depth; a camera reads no return there.
    let raw: Vec<f32> = depth
        .iter()
        .map(|&z| if z >= r.meta().max_depth { 0.0 } else { z })
        .collect();
    dataset::frames::write_png16(&png, &raw, 32, 24).unwrap();
    let pred = dir.path().join("pred.h5");
    let meta = dataset::Meta {
        kind: dataset::Kind::Predictions,
        len: 1,
        ..r.meta().clone()
    };
    let mut w = dataset::Writer::create(&pred, &meta, dataset::Compression::Gzip1, false).unwrap();
    w.write_prediction(0, 0, &label, None).unwrap();
    w.finish().unwrap();
    drop(r);

    let (p, f) = (pred.to_str().unwrap(), png.to_str().unwrap());
    let from_frame = dir.path().join("frame.json");
    cli_ok(&[
        "estimate",
        "--input",
        f,
        "--pred",
        p,
        "--out",
        from_frame.to_str().unwrap(),
    ]);
    let from_data = dir.path().join("data.json");
    cli_ok(&[
        "estimate",
        "--data",
        data.to_str().unwrap(),
        "--limit",
        "1",
        "--out",
        from_data.to_str().unwrap(),
    ]);
    let (a, b) = (
        pose::PoseFile::read(&from_frame).unwrap(),
        pose::PoseFile::read(&from_data).unwrap(),
    );
    assert_eq!(a.masks, "predicted");
    // The fixture shows one part.
    let found = a.samples[0].people[0]
        .parts
        .iter()
        .filter(|p| !p.missing)
        .count();
    assert_eq!(found, 1, "{found} parts found");
    for (pa, pb) in a.samples[0].people[0]
        .parts
        .iter()
        .zip(&b.samples[0].people[0].parts)
    {
        assert_eq!(pa.missing, pb.missing);
        if let (Some(ca), Some(cb)) = (pa.centre, pb.centre) {
            let d = (0..3).map(|k| (ca[k] - cb[k]).powi(2)).sum::<f64>().sqrt();
            assert!(d < 0.005, "part centres {d} m apart");
        }
    }

    let o = cli(&["score", "--input", f, "--pred", p]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no ground truth"));
    // A frame without a prediction (the second input): named, the other estimated, exit 3.
    let o = cli(&[
        "estimate",
        "--input",
        f,
        f,
        "--pred",
        p,
        "--out",
        from_frame.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains(&format!("error: {f}: has no prediction in {p}")),
        "{err}"
    );
    assert_eq!(pose::PoseFile::read(&from_frame).unwrap().samples.len(), 1);
    // Predictions of frames the inputs do not hold: refused with both counts named.
    let two = dir.path().join("two.h5");
    let meta = dataset::Meta { len: 2, ..meta };
    let mut w = dataset::Writer::create(&two, &meta, dataset::Compression::Gzip1, false).unwrap();
    for slot in 0..2 {
        w.write_prediction(slot, slot as u64, &label, None).unwrap();
    }
    w.finish().unwrap();
    let o = cli(&[
        "estimate",
        "--input",
        f,
        "--pred",
        two.to_str().unwrap(),
        "--out",
        from_frame.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(
            "holds 2 predictions, one for frame 1 of its inputs, but these inputs hold 1 frames"
        ),
        "{err}"
    );
}

/// A real person cut by the image's top edge (a UTD frame's lower half, the intrinsics' centre
/// moved with the crop) keeps the joints the camera saw, and none guessed beyond the edge; a
/// frame with no reading gives no person. Both exit 0.
#[test]
fn cli_estimate_on_a_cut_person_makes_up_nothing_beyond_the_edge() {
    let _t = TURNS.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let frame = dataset::frames::FrameFile::open_with(
        &test_util::shared_real("utd-dev/png16/0000.png"),
        1000.0,
    )
    .unwrap()
    .read(0)
    .unwrap();
    let (w, top) = (frame.width, 130);
    let h = frame.height - top;
    let cut = dir.path().join("cut.png");
    dataset::frames::write_png16(&cut, &frame.depth[top * w..], w, h).unwrap();
    let empty = dir.path().join("empty.png");
    dataset::frames::write_png16(&empty, &vec![0.0; w * h], w, h).unwrap();
    let (fy, cy) = (285.63, 120.0 - top as f64);
    let k = format!("285.63,{fy},159,{cy}");
    for (input, people) in [(&cut, 1), (&empty, 0)] {
        let out = dir.path().join("poses.json");
        cli_ok(&[
            "estimate",
            "--input",
            input.to_str().unwrap(),
            "--intrinsics",
            &k,
            "--out",
            out.to_str().unwrap(),
        ]);
        let poses: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        let found = poses["samples"][0]["people"].as_array().unwrap();
        assert_eq!(found.len(), people, "{}", input.display());
        for j in found.iter().flat_map(|p| p["joints"].as_array().unwrap()) {
            let Some(p) = j["position"].as_array() else {
                continue;
            };
            let (y, z) = (p[1].as_f64().unwrap(), p[2].as_f64().unwrap());
            let v = fy * y / z + cy;
            let guessed = j["support"].as_u64() == Some(0);
            assert!(
                !guessed || (0.0..h as f64).contains(&v),
                "{}: a guessed joint at row {v:.0} of {h}",
                j["name"]
            );
        }
    }
}
