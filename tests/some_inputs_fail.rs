//! A folder of frames with bad files among good ones: `fcn predict --input` and `pose estimate
//! --input` predict and write every good frame, name each bad file with its reason (on stderr,
//! and in poses.json's `failed`), and exit 3. When no frame can be predicted: exit 2, nothing
//! written.

use crate::common::{self, fcn_cli, s, stderr, Alone};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use dataset::frames::write_png16;
use dataset::Reader;

const W: usize = 40;
const H: usize = 30;

/// The folder's files in name order, and whether each is good.
const FILES: [(&str, bool); 7] = [
    ("a.png", true),
    ("b.png", false), // not a PNG at all
    ("c.png", true),
    ("d.png", false), // a PNG cut short: its header reads, its pixels do not
    ("e.png", true),
    ("f.pcd", false), // not a PCD
    ("g.png", false), // a good PNG of another size than the others
];

/// Writes the folder `mixed/` (FILES) and `good/` (the good ones alone) from the depth of
/// `data`'s first samples; a tiny model trained on `data` goes to `model/`.
fn setup(d: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let data = d.join("d.h5");
    let depths: Vec<Vec<f32>> = {
        let _hdf5 = common::hdf5_in_process();
        dataset::test_util::write_file(&data, 6, W, H).unwrap();
        let r = Reader::open(&data).unwrap();
        (0..3).map(|i| r.depth(i).unwrap()).collect()
    };
    let model = d.join("model");
    let o = fcn_cli(&[
        "train",
        "--data",
        &s(&data),
        "--out",
        &s(&model),
        "--epochs",
        "1",
        "--batch",
        "3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (mixed, good) = (d.join("mixed"), d.join("good"));
    std::fs::create_dir_all(&mixed).unwrap();
    std::fs::create_dir_all(&good).unwrap();
    let mut next = depths.iter();
    for (name, ok) in FILES {
        let p = mixed.join(name);
        match name {
            "b.png" => std::fs::write(&p, b"not a png").unwrap(),
            "d.png" => {
                write_png16(&p, &depths[0], W, H).unwrap();
                let bytes = std::fs::read(&p).unwrap();
                std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
            }
            "f.pcd" => std::fs::write(&p, "VERSION 0.7\nFIELDS x y z\nnonsense\n").unwrap(),
            "g.png" => write_png16(&p, &vec![2.0; 48 * H], 48, H).unwrap(),
            _ => {
                let depth = next.next().unwrap();
                write_png16(&p, depth, W, H).unwrap();
                write_png16(&good.join(name), depth, W, H).unwrap();
            }
        }
        assert_eq!(ok, good.join(name).exists());
    }
    // d.png fails only once its pixels are read, after the run has sized its predictions file.
    let cut = dataset::frames::FrameFile::open(&mixed.join("d.png")).unwrap();
    assert!(cut.read(0).is_err());
    (model, mixed, good)
}

fn predict(model: &Path, input: &Path, out: &Path) -> Output {
    fcn_cli(&[
        "predict",
        "--model",
        &s(model),
        "--input",
        &s(input),
        "--out",
        &s(out),
        "--camera",
        "kinect-v1",
    ])
}

fn pose(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pose"))
        .args(args)
        .output_alone()
        .unwrap()
}

/// The `error: PATH: REASON` line of each bad file, its reason.
fn reasons(err: &str, dir: &Path) -> Vec<(String, String)> {
    FILES
        .iter()
        .filter(|(_, ok)| !ok)
        .map(|(name, _)| {
            let head = format!("error: {}: ", dir.join(name).display());
            let line = err
                .lines()
                .find(|l| l.starts_with(&head))
                .unwrap_or_else(|| panic!("no line for {name} in:\n{err}"));
            (name.to_string(), line[head.len()..].to_string())
        })
        .collect()
}

/// Labels and index of every slot of a predictions file.
fn slots(path: &Path) -> Vec<(u64, Vec<u8>)> {
    let _hdf5 = common::hdf5_in_process();
    let r = Reader::open(path).unwrap();
    let idx = r.indices().unwrap();
    (0..r.len())
        .map(|i| (idx[i], r.label(i).unwrap()))
        .collect()
}

/// Only finished files: no temporary (`.NAME.tmp-…`) left behind.
fn no_temporaries(dir: &Path) {
    for e in std::fs::read_dir(dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.starts_with('.'), "{name} left in {}", dir.display());
    }
}

#[test]
fn a_folder_with_bad_files_gets_its_good_frames_predicted_and_the_bad_ones_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (model, mixed, good) = setup(d);

    let out = d.join("out");
    let o = predict(&model, &mixed, &out);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    let why = reasons(&err, &mixed);
    assert!(why[0].1.starts_with("not a readable PNG"), "{why:?}");
    assert!(!why[1].1.is_empty(), "{why:?}");
    assert!(!why[2].1.is_empty(), "{why:?}");
    assert!(
        why[3].1.contains("48×30") && why[3].1.contains("share a size"),
        "{why:?}"
    );
    assert!(
        err.contains(&format!(
            "error: 4 of 7 input frames failed (each named above); the other 3 are done, in {}",
            out.display()
        )),
        "{err}"
    );
    assert!(
        String::from_utf8_lossy(&o.stdout).starts_with("3 frames"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    // The good frames, as a run on them alone predicts them; each keeps its position among
    // the inputs (a, c, e: 0, 2, 4) as its index.
    let alone = d.join("out-good");
    let o = predict(&model, &good, &alone);
    assert!(o.status.success(), "{}", stderr(&o));
    let (mixed_slots, good_slots) = (
        slots(&out.join("predictions.h5")),
        slots(&alone.join("predictions.h5")),
    );
    let idx: Vec<u64> = mixed_slots.iter().map(|(i, _)| *i).collect();
    assert_eq!(idx, [0, 2, 4]);
    for (a, b) in mixed_slots.iter().zip(&good_slots) {
        assert_eq!(a.1, b.1);
    }
    for (name, ok) in FILES {
        let stem = name.split('.').next().unwrap();
        for ext in ["labels.png", "classes.png", "overlay.png", "cloud.ply"] {
            assert_eq!(
                out.join(format!("{stem}.{ext}")).exists(),
                ok,
                "{stem}.{ext}"
            );
        }
    }
    no_temporaries(&out);

    // pose estimate on the folder: the same frames estimated, the same ones failed, with the
    // segmentation's reasons, on stderr and in the JSON.
    let poses = d.join("poses.json");
    let o = pose(&[
        "estimate",
        "--input",
        &s(&mixed),
        "--model",
        &s(&model),
        "--camera",
        "kinect-v1",
        "--out",
        &s(&poses),
    ]);
    let perr = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{perr}");
    assert_eq!(reasons(&perr, &mixed), why);
    assert!(
        perr.contains("error: 4 of 7 input frames failed (each named above); the other 3 are done"),
        "{perr}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&poses).unwrap()).unwrap();
    let indices: Vec<u64> = json["samples"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["index"].as_u64().unwrap())
        .collect();
    assert_eq!(indices, [0, 2, 4]);
    let failed: Vec<(String, u64, String)> = json["failed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            (
                f["path"].as_str().unwrap().to_string(),
                f["index"].as_u64().unwrap(),
                f["why"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let want: Vec<(String, u64, String)> = [1, 3, 5, 6]
        .iter()
        .zip(&why)
        .map(|(&i, (name, w))| (s(&mixed.join(name)), i, w.clone()))
        .collect();
    assert_eq!(failed, want);
    no_temporaries(d);

    // With fcn's predictions given (--pred): the same pairing, each frame by its index; the
    // unreadable files say why, the one fcn refused has no prediction.
    let o = pose(&[
        "estimate",
        "--input",
        &s(&mixed),
        "--pred",
        &s(&out.join("predictions.h5")),
        "--out",
        &s(&d.join("poses2.json")),
    ]);
    let perr = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{perr}");
    let why2 = reasons(&perr, &mixed);
    assert_eq!(why2[..3], why[..3]);
    assert!(why2[3].1.starts_with("has no prediction in"), "{why2:?}");
    let again: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("poses2.json")).unwrap()).unwrap();
    assert_eq!(again["samples"], json["samples"]);
}

#[test]
fn a_folder_of_bad_files_alone_is_refused_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let frames = d.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    std::fs::write(frames.join("b.png"), b"not a png").unwrap();
    std::fs::write(frames.join("f.pcd"), "VERSION 0.7\nnonsense\n").unwrap();
    let out = d.join("out");
    // The shipped model: nothing gets as far as the network.
    let o = fcn_cli(&[
        "predict",
        "--input",
        &s(&frames),
        "--out",
        &s(&out),
        "--camera",
        "kinect-v1",
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("none of the 2 input frames could be predicted")
            && err.contains(&format!(
                "{}: not a readable PNG",
                frames.join("b.png").display()
            ))
            && err.contains(&s(&frames.join("f.pcd"))),
        "{err}"
    );
    assert!(!out.join("predictions.h5").exists());
    // pose estimate segments them through fcn: refused alike, with fcn's code.
    let poses = d.join("poses.json");
    let o = pose(&[
        "estimate",
        "--input",
        &s(&frames),
        "--camera",
        "kinect-v1",
        "--out",
        &s(&poses),
    ]);
    let perr = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{perr}");
    assert!(
        perr.contains("none of the 2 input frames could be predicted"),
        "{perr}"
    );
    assert!(!poses.exists());
}
