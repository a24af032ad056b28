//! The whole pipeline at a small size: generate -> train briefly -> predict -> estimate -> score,
//! with real bounds at each step. Everything is seeded and runs on the CPU.

use crate::common;
use std::path::Path;

use dataset::{Compression, Reader};
use fcn::train::{train, TrainConfig};
use raycast_gen::generate::{run, Generator, RunConfig, Shard};
use raycast_gen::human::HumanModel;
use raycast_gen::scene::sets::SetDef;

fn generate(model: &HumanModel, out: &Path, n: usize, seed: u64) {
    let mut set = SetDef::preset(1).unwrap();
    set.camera = set.camera.resized(80, 60);
    // Closer bodies: more pixels per part at this small size.
    set.distance_m = (1.8, 2.6);
    let g = Generator::new(model, set, seed).unwrap();
    let cfg = RunConfig {
        out: out.into(),
        n,
        shard: Shard::WHOLE,
        threads: 2,
        force: true,
        resume: false,
        compression: Compression::Gzip1,
        durability: Default::default(),
        stop: None,
    };
    let s = run(&g, &cfg, |_| {}, None).unwrap();
    assert_eq!(s.written, n);
}

#[test]
fn generate_train_predict_estimate_score() {
    let _hdf5 = common::hdf5_in_process();
    let dir = tempfile::tempdir().unwrap();
    let (train_h5, test_h5) = (dir.path().join("train.h5"), dir.path().join("test.h5"));
    let model = HumanModel::default_human().unwrap();
    generate(&model, &train_h5, 96, 1);
    generate(&model, &test_h5, 12, 2);

    // Step 1: the generated data hold people: every part appears, about 8-25 % of pixels.
    let r = Reader::open_samples(&test_h5).unwrap();
    let labels = r.label_range(0..r.len()).unwrap();
    let person = labels.iter().filter(|&&l| l > 0).count() as f64 / labels.len() as f64;
    assert!((0.05..0.3).contains(&person), "person share {person}");
    for k in 1..=12u8 {
        assert!(labels.contains(&k), "part {k} missing from the test set");
    }

    // Step 2: the stage's own error, on ground-truth masks: median centre error within the
    // visible-surface bias (about 0.8 × part radius, see the pose README section).
    let gt = pose::score_file(&test_h5, None, &pose::Options::default()).unwrap();
    let o = gt.overall;
    assert!(
        o.centre_median_mm.unwrap() < 90.0,
        "ground-truth masks: {o:?}"
    );
    assert!(o.within_10cm.unwrap() > 0.75, "ground-truth masks: {o:?}");
    assert!(
        o.axis_median_deg.unwrap() < 15.0,
        "ground-truth masks: {o:?}"
    );

    // Step 3: a short training run of the skip network learns to segment.
    let model_dir = dir.path().join("model");
    let mut cfg = TrainConfig::thesis(vec![train_h5.clone()], model_dir.clone());
    cfg.arch = fcn::Arch::Skip;
    cfg.scale = 1.0;
    cfg.epochs = 8;
    cfg.batch = 8;
    cfg.seed = 3;
    cfg.val_data = vec![test_h5.clone()];
    cfg.progress = None;
    let dev = fcn::device(fcn::DeviceKind::Cpu).unwrap();
    let report = train(&cfg, &dev).unwrap();
    let (before, after) = (report.baseline.unwrap(), report.last.unwrap());
    assert!(
        after.pixel_accuracy > 0.9,
        "pixel accuracy {:.3}",
        after.pixel_accuracy
    );
    assert!(
        after.mean_class_accuracy > before.mean_class_accuracy + 0.15
            && after.mean_class_accuracy > 0.3,
        "mean class accuracy {:.3} -> {:.3}",
        before.mean_class_accuracy,
        after.mean_class_accuracy
    );

    // Step 4: predict masks into the contract, and score the whole system on them.
    let pred_h5 = dir.path().join("pred.h5");
    let pcfg = fcn::infer::PredictConfig {
        model: Some(model_dir),
        data: test_h5.clone(),
        out: pred_h5.clone(),
        prob: false,
        preview: None,
        preview_count: 0,
        batch: 4,
        force: true,
        mirror: true,
        people_only: true,
    };
    fcn::infer::predict(&pcfg, &dev).unwrap();
    let pr = Reader::open(&pred_h5).unwrap();
    assert_eq!(pr.len(), r.len());
    let pred = pose::score_file(&test_h5, Some(&pred_h5), &pose::Options::default()).unwrap();
    let p = pred.overall;
    // A briefly trained net at 80×60 finds the larger parts; small ones fall under min_points.
    assert!(
        p.scored >= 12 * 12 / 3,
        "predicted masks yield a third of the parts or more: {p:?}"
    );
    assert!(
        p.centre_median_mm.unwrap() < 250.0,
        "predicted masks: {p:?}"
    );
    assert!(
        p.centre_median_mm.unwrap() >= o.centre_median_mm.unwrap() * 0.8,
        "predictions should not beat ground truth by much: {p:?} vs {o:?}"
    );

    // Step 5: the estimate file holds a skeleton per sample.
    let poses = pose::estimate_file(&test_h5, Some(&pred_h5), &pose::Options::default()).unwrap();
    let json = serde_json::to_string(&poses).unwrap();
    assert!(json.contains("centre") && !json.contains("NaN"));
}
