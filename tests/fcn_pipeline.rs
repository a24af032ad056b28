//! Cross-module and CLI tests of the fcn crate: it learns, it is reproducible, checkpoints
//! round-trip, predictions files follow the contract, bad input fails clearly.

use crate::common;
use crate::common::fcn_cli;
use std::path::{Path, PathBuf};

use candle_core::Device;
use dataset::{test_util, Compression, Kind, Reader, Sample, Writer};
use fcn::checkpoint::Checkpoint;
use fcn::infer::Predictor;
use fcn::optim::Optimiser;
use fcn::train::{train, TrainConfig};
use fcn::{Arch, Error};
use rand::{Rng, SeedableRng};

/// Classes of the rectangles and the depth (m) each sits at: a shape-free cue the net must learn.
const RECTS: [(u8, f32); 3] = [(1, 1.5), (5, 4.0), (9, 6.5)];

/// A samples file of `n` images with three rectangles each (classes 1, 5, 9 at 1.5, 4 and 6.5 m) (random size and place, drawn
/// far to near), every class at its own depth band, on the 10 m background.
fn write_rects(path: &Path, n: usize, w: usize, h: usize, seed: u64) -> PathBuf {
    let m = test_util::meta(n, w, h);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut wr = Writer::create(path, &m, Compression::Gzip1, true).unwrap();
    for i in 0..n {
        let mut s: Sample = test_util::sample(&m, i);
        s.depth.fill(m.max_depth);
        s.label.fill(0);
        let mut rects: Vec<(u8, f32, usize, usize, usize, usize)> = (0..3)
            .map(|_| {
                let (class, d) = RECTS[rng.random_range(0..RECTS.len())];
                let (rw, rh) = (
                    rng.random_range(w / 5..w / 2),
                    rng.random_range(h / 5..h / 2),
                );
                (
                    class,
                    d,
                    rng.random_range(0..w - rw),
                    rng.random_range(0..h - rh),
                    rw,
                    rh,
                )
            })
            .collect();
        rects.sort_by(|a, b| b.1.partial_cmp(&a.1).unwrap());
        for (class, d, x0, y0, rw, rh) in rects {
            for y in y0..y0 + rh {
                for x in x0..x0 + rw {
                    s.depth[y * w + x] = d + 0.002 * (x as f32 - x0 as f32);
                    s.label[y * w + x] = class;
                }
            }
        }
        wr.write_sample(i, &s).unwrap();
    }
    wr.finish().unwrap()
}

fn quiet(cfg: TrainConfig) -> TrainConfig {
    TrainConfig {
        progress: None,
        ..cfg
    }
}

#[test]
fn skip_net_learns_rectangles_and_beats_the_untrained_baseline() {
    let _hdf5 = common::hdf5_in_process();
    let dir = tempfile::tempdir().unwrap();
    let tr = write_rects(&dir.path().join("train.h5"), 96, 80, 60, 1);
    let te = write_rects(&dir.path().join("test.h5"), 16, 80, 60, 2);
    let cfg = quiet(TrainConfig {
        val_data: vec![te.clone()],
        epochs: 8,
        batch: 8,
        scale: 1.0,
        seed: 3,
        warmup_steps: 10,
        arch: Arch::Skip,
        // Full resolution and AdamW: at scale 0.5 with the thesis' SGD the net ends at 0.89-0.90
        // pixel accuracy, too close to the bar to survive a change of summation order.
        optimiser: Optimiser::adamw(),
        ..TrainConfig::thesis(vec![tr], dir.path().join("model"))
    });
    let r = train(&cfg, &Device::Cpu).unwrap();
    let (b, l) = (r.baseline.unwrap(), r.last.unwrap());
    eprintln!(
        "baseline {:.3}/{:.3}, trained {:.3}/{:.3}",
        b.pixel_accuracy, b.mean_class_accuracy, l.pixel_accuracy, l.mean_class_accuracy
    );
    assert!(
        l.pixel_accuracy >= 0.90,
        "pixel accuracy {}",
        l.pixel_accuracy
    );
    assert!(
        l.mean_class_accuracy > b.mean_class_accuracy + 0.3,
        "mean class accuracy {} vs untrained {}",
        l.mean_class_accuracy,
        b.mean_class_accuracy
    );

    // The saved checkpoint evaluates the same at full resolution through the public API.
    let ev = fcn::eval::evaluate(
        &fcn::eval::EvalConfig {
            model: Some(dir.path().join("model")),
            data: vec![te],
            range: None,
            batch: 4,
            confusion_out: None,
            mirror: false,
            // As training's validation counts: the network's labels as they are.
            people_only: false,
        },
        &Device::Cpu,
    )
    .unwrap();
    assert!(ev.metrics.pixel_accuracy >= 0.85, "{:?}", ev.metrics);
}

fn tiny_run(dir: &Path, name: &str, data: &Path, arch: Arch) -> TrainConfig {
    quiet(TrainConfig {
        epochs: 1,
        batch: 4,
        scale: 1.0,
        seed: 11,
        arch,
        warmup_steps: 2,
        optimiser: Optimiser::thesis(),
        ..TrainConfig::thesis(vec![data.to_path_buf()], dir.join(name))
    })
}

#[test]
fn training_is_reproducible_and_checkpoints_round_trip() {
    let _hdf5 = common::hdf5_in_process();
    let dir = tempfile::tempdir().unwrap();
    let data = write_rects(&dir.path().join("d.h5"), 8, 40, 30, 5);
    let (a, b) = (
        tiny_run(dir.path(), "a", &data, Arch::Thesis),
        tiny_run(dir.path(), "b", &data, Arch::Thesis),
    );
    train(&a, &Device::Cpu).unwrap();
    train(&b, &Device::Cpu).unwrap();
    let wa = std::fs::read(a.out.join("model.safetensors")).unwrap();
    let wb = std::fs::read(b.out.join("model.safetensors")).unwrap();
    assert!(wa == wb, "same seed, different weights");

    // Load -> predict twice (fresh loads) -> identical masks and probabilities.
    let r = Reader::open_samples(&data).unwrap();
    let depth = r.depth_range(0..3).unwrap();
    let p1 = Predictor::load(&a.out, &Device::Cpu)
        .unwrap()
        .predict(&depth, 3, 40, 30, true)
        .unwrap();
    let p2 = Predictor::load(&b.out, &Device::Cpu)
        .unwrap()
        .predict(&depth, 3, 40, 30, true)
        .unwrap();
    assert_eq!(p1, p2);
    // Against the in-memory model the checkpoint was saved from: resume for one more epoch
    // continues from the saved state (steps carry on).
    let c = TrainConfig {
        epochs: 2,
        resume: true,
        ..a.clone()
    };
    let rep = train(&c, &Device::Cpu).unwrap();
    assert_eq!(rep.epochs.len(), 1);
    assert_eq!(rep.epochs[0].steps, 4);
    let ck = Checkpoint::load(&a.out, &Device::Cpu).unwrap();
    assert_eq!(
        (
            ck.config.epochs_done,
            ck.config.steps_done,
            ck.config.history.len()
        ),
        (2, 4, 2)
    );
    // Fine-tuning at a coarser (or finer) input scale from now on: recorded in the checkpoint
    // and the epoch's history entry, and predictions still come back at the files' size.
    let c = TrainConfig {
        epochs: 3,
        resume: true,
        resume_scale: Some(0.5),
        ..a.clone()
    };
    train(&c, &Device::Cpu).unwrap();
    let ck = Checkpoint::load(&a.out, &Device::Cpu).unwrap();
    assert_eq!((ck.config.scale, ck.config.factor), (0.5, 2));
    let scales: Vec<_> = ck.config.history.iter().map(|e| e.scale).collect();
    assert_eq!(scales, [None, None, Some(0.5)]);
    let p = Predictor::load(&a.out, &Device::Cpu)
        .unwrap()
        .predict(&depth, 3, 40, 30, false)
        .unwrap();
    assert_eq!(p.labels.len(), 3 * 40 * 30);
}

#[test]
fn bad_input_gets_clear_errors() {
    let _hdf5 = common::hdf5_in_process();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let data = write_rects(&d.join("d.h5"), 4, 40, 30, 5);
    let other = write_rects(&d.join("other.h5"), 4, 48, 32, 5);
    // Missing file.
    let e = train(
        &tiny_run(d, "m", &d.join("nope.h5"), Arch::Thesis),
        &Device::Cpu,
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("nope.h5") && e.to_string().contains("no such file"),
        "{e}"
    );
    // Incomplete file.
    let inc = d.join("incomplete.h5");
    {
        let m = test_util::meta(2, 40, 30);
        let mut w = Writer::create(&inc, &m, Compression::Gzip1, false).unwrap();
        w.write_sample(0, &test_util::sample(&m, 0)).unwrap();
    }
    let e = train(&tiny_run(d, "m", &inc, Arch::Thesis), &Device::Cpu).unwrap_err();
    assert!(
        e.to_string().contains("incomplete.h5") && e.to_string().contains("incomplete"),
        "{e}"
    );
    // Mismatched sizes across files.
    let cfg = TrainConfig {
        data: vec![data.clone(), other.clone()],
        ..tiny_run(d, "m", &data, Arch::Thesis)
    };
    let e = train(&cfg, &Device::Cpu).unwrap_err();
    assert!(
        matches!(e, Error::SizeMismatch { .. }) && e.to_string().contains("other.h5"),
        "{e}"
    );
    // A checkpoint of another architecture.
    let t = tiny_run(d, "t", &data, Arch::Thesis);
    train(&t, &Device::Cpu).unwrap();
    let e = train(
        &TrainConfig {
            arch: Arch::Skip,
            resume: true,
            epochs: 2,
            ..t.clone()
        },
        &Device::Cpu,
    )
    .unwrap_err();
    assert!(
        matches!(e, Error::ArchMismatch { .. }) && e.to_string().contains("'thesis'"),
        "{e}"
    );
    let cfg_path = t.out.join("config.json");
    let text = std::fs::read_to_string(&cfg_path)
        .unwrap()
        .replace("\"arch\": \"thesis\"", "\"arch\": \"skip\"");
    std::fs::write(&cfg_path, text).unwrap();
    let e = Checkpoint::load(&t.out, &Device::Cpu).err().unwrap();
    assert!(
        e.to_string().contains("model.safetensors") && e.to_string().contains("'skip'"),
        "{e}"
    );
    // Retraining into an existing checkpoint without --resume/--force.
    let e = train(&tiny_run(d, "t", &data, Arch::Thesis), &Device::Cpu).unwrap_err();
    assert!(matches!(e, fcn::Error::CheckpointExists { .. }), "{e}");
}

#[test]
fn cli_trains_evaluates_and_predicts_into_a_contract_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let data = write_rects(&d.join("d.h5"), 6, 40, 30, 8);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (model, pred, prev) = (
        s(&d.join("model")),
        s(&d.join("pred.h5")),
        s(&d.join("prev")),
    );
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
        "--scale",
        "0.5",
        "--val-range",
        "4..6",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = fcn_cli(&["eval", "--model", &model, "--data", &s(&data)]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && out.contains("Non Person") && out.contains("mean IoU"),
        "{out}"
    );
    assert!(d.join("model/confusion.csv").exists() && d.join("model/confusion.json").exists());
    // The shipped model (no --model) has no folder of its own: no confusion matrix, no panic.
    let o = fcn_cli(&["eval", "--data", &s(&data)]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && out.contains("mean IoU"),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!out.contains("confusion matrix"), "{out}");
    let o = fcn_cli(&[
        "predict",
        "--model",
        &model,
        "--data",
        &s(&data),
        "--out",
        &pred,
        "--prob",
        "--preview",
        &prev,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = Reader::open(&pred).unwrap();
    assert_eq!(r.meta().kind, Kind::Predictions);
    assert_eq!((r.meta().width, r.meta().height, r.len()), (40, 30, 6));
    assert_eq!(r.meta().source, s(&data));
    assert!(r.has_prob() && r.prob(0).unwrap().len() == 13 * 40 * 30);
    assert_eq!(r.label(0).unwrap().len(), 40 * 30);
    assert_eq!(std::fs::read_dir(d.join("prev")).unwrap().count(), 6);

    // Bad input: clear message, non-zero exit.
    let o = fcn_cli(&[
        "eval",
        "--model",
        &model,
        "--data",
        &s(&d.join("missing.h5")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.h5"));
    let o = fcn_cli(&[
        "predict",
        "--model",
        &s(&d.join("nomodel")),
        "--data",
        &s(&data),
        "--out",
        &s(&d.join("p2.h5")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("config.json"));
    if !cfg!(feature = "cuda") {
        let o = fcn_cli(&[
            "eval",
            "--model",
            &model,
            "--data",
            &s(&data),
            "--device",
            "cuda",
        ]);
        assert_eq!(o.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&o.stderr).contains("no CUDA support"));
    }
}
