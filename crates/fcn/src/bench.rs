//! Throughput measurements on synthetic batches (no I/O): training images/s and inference ms per
//! image, each the median of several runs. Run by `fcn bench` (build with `--release`).

use std::time::Instant;

use candle_core::Device;
use dataset::NUM_CLASSES;

use crate::data::Batch;
use crate::error::Result;
use crate::model::{Arch, Model};
use crate::optim::{Optimiser, State};
use crate::train;

/// Median of `v` (mean of the middle pair for even lengths; NaN for none).
pub fn median(v: &[f64]) -> f64 {
    dataset::stats::median(&mut v.to_vec()).unwrap_or(f64::NAN)
}

/// A batch of `n` synthetic `w`×`h` images: a near box per image on background, labelled by quadrant.
pub fn synthetic_batch(n: usize, w: usize, h: usize) -> Batch {
    let mut input = vec![0f32; n * w * h];
    let mut label = vec![0u8; n * w * h];
    for b in 0..n {
        for y in h / 4..3 * h / 4 {
            for x in w / 4 + b % 3..3 * w / 4 {
                let i = b * w * h + y * w + x;
                input[i] = 1.2 + 0.001 * x as f32;
                label[i] = 1 + ((2 * y / h) * 2 + 2 * x / w) as u8 % 12;
            }
        }
    }
    Batch {
        input,
        label,
        n,
        width: w,
        height: h,
        items: (0..n).collect(),
    }
}

/// One measurement.
#[derive(Debug, Clone)]
pub struct Measurement {
    pub arch: Arch,
    pub what: &'static str,
    pub batch: usize,
    pub width: usize,
    pub height: usize,
    /// Per-run values (images/s for training, ms per image for inference).
    pub runs: Vec<f64>,
}

impl Measurement {
    pub fn median(&self) -> f64 {
        median(&self.runs)
    }
}

impl std::fmt::Display for Measurement {
    /// One row of `fcn bench`: arch, measure, batch, size, median, then every run.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let runs: Vec<String> = self.runs.iter().map(|v| format!("{v:.2}")).collect();
        write!(
            f,
            "{:<7} {:<13} {:>5} {:>9} {:>10.2}  [{}]",
            self.arch.as_str(),
            self.what,
            self.batch,
            format!("{}x{}", self.width, self.height),
            self.median(),
            runs.join(", ")
        )
    }
}

/// Training images/s: `runs` timings of `steps` SGD steps each, after one untimed warm-up step.
pub fn train_speed(
    arch: Arch,
    batch: usize,
    w: usize,
    h: usize,
    steps: usize,
    runs: usize,
    device: &Device,
) -> Result<Measurement> {
    let model = Model::new(arch, device, 0)?;
    let mut opt = State::new(Optimiser::thesis().with_lr(0.01), 0, &model.varmap);
    let b = synthetic_batch(batch, w, h);
    let weights = [1.0f32; NUM_CLASSES];
    train::step(&model, &mut opt, &b, &weights)?;
    let mut out = Vec::new();
    for _ in 0..runs {
        let t = Instant::now();
        for _ in 0..steps {
            train::step(&model, &mut opt, &b, &weights)?;
        }
        device.synchronize()?;
        out.push((steps * batch) as f64 / t.elapsed().as_secs_f64());
    }
    Ok(Measurement {
        arch,
        what: "train img/s",
        batch,
        width: w,
        height: h,
        runs: out,
    })
}

/// Inference ms per image at batch 1 (forward + argmax to host), after one untimed run.
pub fn infer_speed(
    arch: Arch,
    w: usize,
    h: usize,
    runs: usize,
    device: &Device,
) -> Result<Measurement> {
    let model = Model::new(arch, device, 0)?;
    let b = synthetic_batch(1, w, h);
    let x = b.input_tensor(device)?;
    crate::infer::argmax(&model, &x)?;
    let mut out = Vec::new();
    for _ in 0..runs {
        let t = Instant::now();
        crate::infer::argmax(&model, &x)?;
        out.push(t.elapsed().as_secs_f64() * 1e3);
    }
    Ok(Measurement {
        arch,
        what: "infer ms/img",
        batch: 1,
        width: w,
        height: h,
        runs: out,
    })
}

/// Training images/s over one epoch of `set.epoch_size` samples drawn on the fly
/// (`gen_threads` generator threads) and over the same samples read from a file written
/// first, alternating `runs` times (same network, seeds and batches: only the source differs).
/// Returns (online, file).
pub fn online_vs_file(
    arch: Arch,
    set: &crate::online::OnlineSettings,
    batch: usize,
    gen_threads: usize,
    runs: usize,
    device: &Device,
) -> Result<(Measurement, Measurement)> {
    let dir = std::env::temp_dir().join(format!("fcn-bench-online-{}", std::process::id()));
    let human = crate::online::human()?;
    let file = dir.join("samples.h5");
    crate::online::write_samples(
        set,
        human,
        set.seed,
        set.epoch_size,
        &file,
        gen_threads.max(1),
    )?;
    let (w, h) = (set.camera_size().0, set.camera_size().1);
    let cfg = |name: &str, online: bool| train::TrainConfig {
        arch,
        epochs: 1,
        batch,
        scale: 1.0,
        optimiser: Optimiser::adamw(),
        online: online.then(|| set.clone()),
        gen_threads,
        force: true,
        progress: false,
        ..train::TrainConfig::thesis(
            if online {
                Vec::new()
            } else {
                vec![file.clone()]
            },
            dir.join(name),
        )
    };
    let (mut on, mut off) = (Vec::new(), Vec::new());
    for _ in 0..runs.max(1) {
        for (online, out) in [(true, &mut on), (false, &mut off)] {
            let r = train::train(&cfg(if online { "online" } else { "file" }, online), device)?;
            out.push(r.epochs[0].images_per_s);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    let m = |what, runs| Measurement {
        arch,
        what,
        batch,
        width: w,
        height: h,
        runs,
    };
    Ok((m("train online", on), m("train file", off)))
}
