//! `fcn predict` on real depth frames: the camera a model was trained for, resampling frames of
//! other cameras to its pixel size, `--input` folders of 16-bit PNGs, and clear errors.

use crate::common;
use crate::common::{fcn_cli, s, stderr};
use std::path::{Path, PathBuf};

use candle_core::Device;
use dataset::frames::{write_pcd, write_png16, PcdData};
use dataset::{test_util, Compression, Intrinsics, Kind, Reader, Writer};
use fcn::checkpoint::Checkpoint;
use fcn::infer::Predictor;
use fcn::optim::Optimiser;
use fcn::prepare::upsample_nearest;
use fcn::train::{train, TrainConfig};
use fcn::Arch;
use rand::{Rng, SeedableRng};

/// `n` images of three rectangles (classes 1, 5, 9 at 1.5, 4 and 6.5 m) on the 10 m background.
fn write_rects(path: &Path, n: usize, w: usize, h: usize, seed: u64) -> PathBuf {
    let m = test_util::meta(n, w, h);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut wr = Writer::create(path, &m, Compression::Gzip1, true).unwrap();
    for i in 0..n {
        let mut s = test_util::sample(&m, i);
        s.depth.fill(m.max_depth);
        s.label.fill(0);
        for (class, d) in [(9u8, 6.5f32), (5, 4.0), (1, 1.5)] {
            let (rw, rh) = (
                rng.random_range(w / 5..w / 2),
                rng.random_range(h / 5..h / 2),
            );
            let (x0, y0) = (rng.random_range(0..w - rw), rng.random_range(0..h - rh));
            for y in y0..y0 + rh {
                for x in x0..x0 + rw {
                    s.depth[y * w + x] = d;
                    s.label[y * w + x] = class;
                }
            }
        }
        wr.write_sample(i, &s).unwrap();
    }
    wr.finish().unwrap()
}

fn tiny_model(dir: &Path, data: &Path, scale: f32) -> PathBuf {
    let cfg = TrainConfig {
        epochs: 1,
        batch: 4,
        scale,
        seed: 11,
        arch: Arch::Thesis,
        warmup_steps: 2,
        optimiser: Optimiser::thesis(),
        progress: None,
        ..TrainConfig::thesis(vec![data.to_path_buf()], dir.join("model"))
    };
    train(&cfg, &Device::Cpu).unwrap();
    cfg.out
}

/// Nearest 2× upsampling of one plane.
fn twice<T: Copy>(v: &[T], w: usize, h: usize) -> Vec<T> {
    upsample_nearest(v, 1, w, h, 2, 2 * w, 2 * h)
}

#[test]
fn checkpoints_record_their_camera_and_old_ones_default_to_kinect_v1() {
    let _hdf5 = common::hdf5_in_process();
    let dir = tempfile::tempdir().unwrap();
    let data = write_rects(&dir.path().join("d.h5"), 8, 40, 30, 5);
    let model = tiny_model(dir.path(), &data, 0.5);
    let ck = Checkpoint::load(&model, &Device::Cpu).unwrap();
    let m = Reader::open(&data).unwrap().meta().clone();
    assert_eq!(ck.config.camera, Some(m.camera()));
    assert_eq!(
        ck.config.net_focal(),
        (m.intrinsics.fx / 2.0, m.intrinsics.fy / 2.0)
    );
    // A checkpoint from before the camera was recorded: Kinect v1 at its width×height.
    let path = model.join("config.json");
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    json.as_object_mut().unwrap().remove("camera").unwrap();
    std::fs::write(&path, serde_json::to_string(&json).unwrap()).unwrap();
    let old = Checkpoint::load(&model, &Device::Cpu).unwrap();
    assert_eq!(old.config.camera, None);
    let c = old.config.camera();
    assert_eq!((c.width, c.height), (40, 30));
    assert_eq!(c.intrinsics(), Intrinsics::kinect(40, 30));
    assert_eq!(fcn::train::default_scale(640), 0.25);
    assert_eq!(fcn::train::default_scale(512), 1.0 / 3.0);
    assert_eq!(fcn::train::default_scale(40), 1.0);
}

#[test]
fn a_frame_at_twice_the_resolution_gets_the_same_labels_upsampled() {
    let _hdf5 = common::hdf5_in_process();
    let dir = tempfile::tempdir().unwrap();
    let data = write_rects(&dir.path().join("d.h5"), 8, 40, 30, 5);
    // The network's labels as they are: the resampling is what is checked here.
    let predictor = Predictor::load(&tiny_model(dir.path(), &data, 0.5), &Device::Cpu)
        .unwrap()
        .with_people_only(false);
    let r = Reader::open(&data).unwrap();
    let k1 = r.meta().intrinsics;
    let k2 = k1.scaled((40, 30), (80, 60));
    for i in 0..3 {
        let clean = r.depth(i).unwrap();
        // At the model's own camera, the resampler is Prep's 2×2 blocks: the same labels.
        let r1 = predictor.resampler(40, 30, &k1).unwrap();
        assert_eq!((r1.net_width, r1.net_height), (20, 15));
        let native = predictor.predict(&clean, 1, 40, 30, true).unwrap();
        let resampled = predictor.predict_resampled(&r1, &clean, 1, true).unwrap();
        assert_eq!(native, resampled);
        // With no-reading pixels (0) scattered in, the 2× frame still labels as the 1× one.
        let mut d = clean.clone();
        for j in (0..d.len()).step_by(7) {
            d[j] = 0.0;
        }
        let one = predictor.predict_resampled(&r1, &d, 1, true).unwrap();
        let (two, note) = predictor
            .predict_camera(&twice(&d, 40, 30), 1, 80, 60, &k2, true)
            .unwrap();
        assert!(note.unwrap().contains("80×60 resampled"));
        assert_eq!(two.labels, twice(&one.labels, 40, 30), "image {i}");
        let p1 = one.prob.unwrap();
        let p2 = two.prob.unwrap();
        for c in 0..13 {
            let plane = &p1[c * 1200..(c + 1) * 1200];
            assert_eq!(&p2[c * 4800..(c + 1) * 4800], &twice(plane, 40, 30)[..]);
        }
    }
    // A camera whose field of view is too narrow for the model's pixel size is refused.
    let narrow = Intrinsics {
        fx: 2000.0,
        fy: 2000.0,
        cx: 19.5,
        cy: 14.5,
    };
    let e = predictor
        .predict_camera(&r.depth(0).unwrap(), 1, 40, 30, &narrow, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("field of view") && e.contains("at least"), "{e}");
}

#[test]
fn cli_predicts_a_folder_of_png16_frames_and_refuses_bad_input_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let data = write_rects(&d.join("d.h5"), 6, 40, 30, 8);
    let model = s(&d.join("model"));
    // --scale left out: it follows the files (40 px wide -> 1).
    let o = fcn_cli(&[
        "train",
        "--data",
        &s(&data),
        "--out",
        &model,
        "--epochs",
        "1",
        "--batch",
        "3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--scale 1.0000 (1/1: 40×30 files -> 40×30 network input)"),
        "{}",
        stderr(&o)
    );

    let r = Reader::open(&data).unwrap();
    let frames = d.join("frames");
    std::fs::create_dir(&frames).unwrap();
    for (i, name) in ["b", "a"].iter().enumerate() {
        let mut depth = r.depth(i).unwrap();
        depth[0] = 0.0; // a no-reading pixel
        write_png16(&frames.join(format!("{name}.png")), &depth, 40, 30).unwrap();
    }
    let out = d.join("out");
    let o = fcn_cli(&predict_args(
        &model,
        &s(&frames),
        &s(&out),
        &["--camera", "kinect-v1"],
    ));
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("2 frames") && stdout.contains("ms/frame"),
        "{stdout}"
    );
    // kinect-v1 scaled to 40×30 is the training camera: no resampling, and it says the scaling.
    assert!(!stderr(&o).contains("resampled"), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("camera preset kinect-v1 (640×480) scaled"),
        "{}",
        stderr(&o)
    );
    let p = Reader::open(out.join("predictions.h5")).unwrap();
    assert_eq!(p.meta().kind, Kind::Predictions);
    assert_eq!((p.len(), p.meta().width, p.meta().height), (2, 40, 30));
    assert_eq!(p.meta().source, s(&frames));
    // Sorted: a.png is frame 0. Its PNGs agree with the predictions file.
    for (slot, name) in ["a", "b"].iter().enumerate() {
        let labels = p.label(slot).unwrap();
        let rgb = image::open(out.join(format!("{name}.labels.png")))
            .unwrap()
            .to_rgb8();
        assert_eq!(rgb.dimensions(), (40, 30));
        assert_eq!(
            rgb.into_raw(),
            dataset::label_image(&labels, 40, 30).into_raw()
        );
        match image::open(out.join(format!("{name}.classes.png"))).unwrap() {
            image::DynamicImage::ImageLuma16(g) => {
                let ids: Vec<u8> = g.into_raw().into_iter().map(|v| v as u8).collect();
                assert_eq!(ids, labels);
            }
            other => panic!("classes PNG is {:?}", other.color()),
        }
    }
    // Frames of another camera (2× the resolution, given by --intrinsics): resampled, said so.
    let big = d.join("big");
    std::fs::create_dir(&big).unwrap();
    let depth = r.depth(0).unwrap();
    write_png16(&big.join("x.png"), &twice(&depth, 40, 30), 80, 60).unwrap();
    let k = Intrinsics::kinect(40, 30).scaled((40, 30), (80, 60));
    let ks = format!("{},{},{},{}", k.fx, k.fy, k.cx, k.cy);
    let o = fcn_cli(&predict_args(
        &model,
        &s(&big.join("*.png")),
        &s(&d.join("out-big")),
        &["--intrinsics", &ks],
    ));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("80×60 resampled to the model's pixel size: 40×30 network input"),
        "{}",
        stderr(&o)
    );
    let pb = Reader::open(d.join("out-big/predictions.h5")).unwrap();
    let native = Predictor::load(Path::new(&model), &Device::Cpu)
        .unwrap()
        .predict(&depth, 1, 40, 30, false)
        .unwrap();
    assert_eq!(pb.label(0).unwrap(), twice(&native.labels, 40, 30));

    // Bad input: clear messages naming the file, exit code 2.
    let bad = |args: &[&str], want: &[&str]| {
        let o = fcn_cli(args);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        for w in want {
            assert!(e.contains(w), "{args:?}: wanted '{w}' in: {e}");
        }
    };
    let o2 = s(&d.join("o2"));
    bad(
        &predict_args(&model, &s(&frames), &o2, &[]),
        &[
            "a.png",
            "holds no camera intrinsics",
            "--camera",
            "--intrinsics",
        ],
    );
    bad(
        &predict_args(&model, &s(&frames), &o2, &["--camera", "kinect-v9"]),
        &[
            "unknown camera preset 'kinect-v9'",
            "kinect-v1, kinect-v2, azure-kinect, realsense-d435",
        ],
    );
    bad(
        &predict_args(&model, &s(&frames), &o2, &["--camera", "kinect-v2"]),
        &["a.png", "preset kinect-v2 is 512×424"],
    );
    bad(
        &predict_args(&model, &s(&frames), &s(&out), &["--camera", "kinect-v1"]),
        &["predictions.h5", "already exists", "--force"],
    );
    bad(
        &predict_args(
            &model,
            &s(&frames),
            &o2,
            &["--intrinsics", "2000,2000,19.5,14.5"],
        ),
        &[
            "a.png",
            "cannot be brought to the model's pixel size",
            "field of view",
        ],
    );
    bad(
        &predict_args(&model, &s(&frames), &o2, &["--intrinsics", "525,525"]),
        &["--intrinsics '525,525'", "fx,fy,cx,cy"],
    );
    // An 8-bit PNG among the frames, or one of another size: that file is named and the run
    // says some failed (3); the others are predicted (tests/some_inputs_fail.rs).
    let frames_dir = s(&frames);
    let some_failed = |want: &[&str]| {
        let args = predict_args(
            &model,
            &frames_dir,
            &o2,
            &["--camera", "kinect-v1", "--force"],
        );
        let o = fcn_cli(&args);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(3), "{e}");
        for w in want {
            assert!(e.contains(w), "wanted '{w}' in: {e}");
        }
        assert!(e.contains("1 of 3 input frames failed"), "{e}");
    };
    image::GrayImage::new(40, 30)
        .save(frames.join("c8.png"))
        .unwrap();
    some_failed(&["c8.png", "16-bit single-channel millimetres", "8-bit grey"]);
    std::fs::remove_file(frames.join("c8.png")).unwrap();
    write_png16(&frames.join("c.png"), &vec![2.0; 48 * 30], 48, 30).unwrap();
    some_failed(&["c.png", "48×30", "share a size"]);
    // An unorganised PCD; a missing input.
    let flat = d.join("flat.pcd");
    write_pcd(&flat, &[[0.0, 0.0, 2.0]; 12], 12, 1, PcdData::Binary).unwrap();
    bad(
        &predict_args(&model, &s(&flat), &o2, &[]),
        &["flat.pcd", "not an organised point cloud"],
    );
    bad(
        &predict_args(&model, &s(&d.join("nope.pcd")), &o2, &[]),
        &["nope.pcd", "no such file"],
    );
}

#[test]
fn a_pcd_gives_its_own_intrinsics_and_one_that_fits_no_pinhole_needs_them_given() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let data = write_rects(&d.join("d.h5"), 8, 40, 30, 5);
    let model = tiny_model(d, &data, 1.0);
    let r = Reader::open(&data).unwrap();
    let k = r.meta().intrinsics;
    let depth = r.depth(0).unwrap();
    let pts: Vec<[f32; 3]> = (0..40 * 30)
        .map(|i| {
            let p = k.back_project((i % 40) as f64, (i / 40) as f64, depth[i] as f64);
            [p[0] as f32, p[1] as f32, p[2] as f32]
        })
        .collect();
    let pcd = d.join("cloud.pcd");
    write_pcd(&pcd, &pts, 40, 30, PcdData::BinaryCompressed).unwrap();
    let o = fcn_cli(&predict_args(&s(&model), &s(&pcd), &s(&d.join("o")), &[]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("resampled"), "{}", stderr(&o));
    let native = Predictor::load(&model, &Device::Cpu)
        .unwrap()
        .predict(&depth, 1, 40, 30, false)
        .unwrap();
    let p = Reader::open(d.join("o/predictions.h5")).unwrap();
    assert_eq!(p.label(0).unwrap(), native.labels);
    // Points that are no pinhole projection (x scrambled): no intrinsics, a clear error.
    let odd: Vec<[f32; 3]> = pts
        .iter()
        .enumerate()
        .map(|(i, p)| [((i * 7919) % 97) as f32 * 0.01, p[1], p[2]])
        .collect();
    write_pcd(&pcd, &odd, 40, 30, PcdData::Binary).unwrap();
    let o = fcn_cli(&predict_args(&s(&model), &s(&pcd), &s(&d.join("o2")), &[]));
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("cloud.pcd") && stderr(&o).contains("imply no pinhole intrinsics"),
        "{}",
        stderr(&o)
    );
}

/// `fcn predict --model MODEL --input INPUT --out OUT` and `extra`.
fn predict_args<'a>(
    model: &'a str,
    input: &'a str,
    out: &'a str,
    extra: &[&'a str],
) -> Vec<&'a str> {
    let mut v = vec!["predict", "--model", model, "--input", input, "--out", out];
    v.extend_from_slice(extra);
    v
}
