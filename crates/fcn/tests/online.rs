//! `fcn train --online`: batches drawn by the generator on the fly, at a small size.

use std::path::Path;

use candle_core::Device;
use fcn::checkpoint::Checkpoint;
use fcn::online::{OnlineSettings, VALIDATION_FILE};
use fcn::optim::Optimiser;
use fcn::train::{train, TrainConfig};
use fcn::Arch;
use raycast_gen::scene::sets::SetDef;

fn settings(seed: u64) -> OnlineSettings {
    let mut set = SetDef::preset_named("1").unwrap();
    set.camera = set.camera.resized(40, 30);
    OnlineSettings {
        set_name: "1".into(),
        set,
        seed,
        epoch_size: 64,
        validation_size: 32,
    }
}

fn run(out: &Path, seed: u64, epochs: usize, gen_threads: usize) -> TrainConfig {
    TrainConfig {
        online: Some(settings(seed)),
        gen_threads,
        arch: Arch::Skip,
        epochs,
        batch: 8,
        seed: 3,
        optimiser: Optimiser::adamw(),
        warmup_steps: 4,
        progress: None,
        ..TrainConfig::thesis(Vec::new(), out.to_path_buf())
    }
}

#[test]
fn online_training_is_reproducible_and_learns() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    // Same seeds, other generator thread counts: the same samples in the same order.
    let ra = train(&run(&a, 5, 4, 1), &Device::Cpu).unwrap();
    train(&run(&b, 5, 4, 2), &Device::Cpu).unwrap();
    let w = |d: &Path| std::fs::read(d.join("model.safetensors")).unwrap();
    assert!(w(&a) == w(&b), "same seeds, different weights");
    assert!(a.join(VALIDATION_FILE).exists());

    // Learning: held-out person IoU and mean class accuracy rise well above the untrained net.
    let (base, last) = (ra.baseline.unwrap(), ra.last.unwrap());
    eprintln!("untrained {base:?}\nafter 4 epochs {last:?}");
    // (Measured here: person IoU 0.05 -> 0.31, mean class accuracy 7.2 % -> 18.1 %.)
    assert!(last.person_iou > base.person_iou + 0.15, "{last:?}");
    assert!(
        last.mean_class_accuracy > base.mean_class_accuracy + 0.05,
        "{last:?}"
    );

    // Every epoch draws new samples: the history records the drawing, the checkpoint the set.
    let ck = Checkpoint::load(&a, &Device::Cpu).unwrap();
    let o = ck.config.training.online.as_ref().unwrap();
    assert_eq!(
        (o.seed, o.epoch_size, ck.config.width, ck.config.height),
        (5, 64, 40, 30)
    );
    assert!(ck.config.history.iter().all(|e| e.generation_s.is_some()));

    // A resume draws on from where it stopped: 4 + 1 epochs equal 5 in one go.
    let resumed = TrainConfig {
        resume: true,
        ..run(&a, 5, 5, 1)
    };
    train(&resumed, &Device::Cpu).unwrap();
    let d = dir.path().join("d");
    train(&run(&d, 5, 5, 1), &Device::Cpu).unwrap();
    assert!(
        w(&a) == w(&d),
        "resumed online run differs from an uninterrupted one"
    );
}
