//! Cross-module and CLI tests of the fcn crate: it learns, it is reproducible, checkpoints
//! round-trip, predictions files follow the contract, bad input fails clearly.

use std::path::{Path, PathBuf};
use std::process::Command;

use candle_core::Device;
use dataset::{test_util, Compression, Kind, Reader, Sample, Writer};
use fcn::checkpoint::Checkpoint;
use fcn::infer::Predictor;
use fcn::optim::Optimiser;
use fcn::train::{train, TrainConfig};
use fcn::{Arch, Error};
use rand::{Rng, SeedableRng};

/// Classes of the rectangles and the depth (m) each sits at: a shape-free cue the net must learn.
const RECTS: [(u8, f32); 4] = [(1, 1.5), (3, 2.5), (5, 3.5), (9, 4.5)];

/// A samples file of `n` images with three rectangles each (random size and place, drawn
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
        progress: false,
        ..cfg
    }
}

#[test]
fn thesis_net_learns_rectangles_and_beats_the_untrained_baseline() {
    let dir = tempfile::tempdir().unwrap();
    let tr = write_rects(&dir.path().join("train.h5"), 64, 80, 60, 1);
    let te = write_rects(&dir.path().join("test.h5"), 16, 80, 60, 2);
    let cfg = quiet(TrainConfig {
        val_data: vec![te.clone()],
        epochs: 8,
        batch: 8,
        scale: 0.5,
        seed: 3,
        warmup_steps: 10,
        ..TrainConfig::thesis(vec![tr], dir.path().join("model"))
    });
    let r = train(&cfg, &Device::Cpu).unwrap();
    let (b, l) = (r.baseline.unwrap(), r.last.unwrap());
    for e in &r.epochs {
        eprintln!("{e:?}");
    }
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
            model: dir.path().join("model"),
            data: vec![te],
            range: None,
            batch: 4,
            confusion_out: None,
        },
        &Device::Cpu,
    )
    .unwrap();
    assert!(ev.metrics.pixel_accuracy >= 0.85, "{:?}", ev.metrics);
}
