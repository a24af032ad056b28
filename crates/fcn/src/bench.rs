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
    /// The process's peak resident memory during the case (MB), where Linux tells it.
    pub peak_rss_mb: Option<f64>,
}

impl Measurement {
    pub fn median(&self) -> f64 {
        median(&self.runs)
    }

    /// How many times better than `base` (same case): images/s over images/s for training,
    /// ms over ms for inference, so that above 1 is always fcn ahead.
    pub fn ratio_to(&self, base: &BaselineCase) -> f64 {
        if self.what.starts_with("infer") {
            base.median / self.median()
        } else {
            self.median() / base.median
        }
    }
}

/// Peak RSS from here on: Linux resets the high-water mark when "5" is written to
/// /proc/self/clear_refs, so each case reports its own peak, not the largest so far.
pub fn reset_peak_rss() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// The process's peak resident memory since [`reset_peak_rss`], MB (`VmHWM`).
pub fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// PyTorch's figures for the cases of `fcn bench`, measured by `tools/pytorch-bench.py` and
/// kept, dated, in `crates/fcn/baselines/pytorch-cpu.toml` (the bench cannot call PyTorch).
#[derive(Debug, Clone, serde::Deserialize)]
pub struct Baseline {
    pub measured: String,
    pub torch: String,
    pub threads: usize,
    /// Where and how it was measured.
    pub machine: String,
    #[serde(rename = "case")]
    pub cases: Vec<BaselineCase>,
}

/// One case of [`Baseline`].
#[derive(Debug, Clone, serde::Deserialize)]
pub struct BaselineCase {
    pub arch: String,
    /// "train" or "infer".
    pub what: String,
    pub batch: usize,
    pub width: usize,
    pub height: usize,
    /// images/s for training, ms per image for inference.
    pub median: f64,
    pub runs: Vec<f64>,
    pub peak_rss_mb: f64,
}

impl Baseline {
    /// The stored PyTorch CPU figures.
    pub fn pytorch_cpu() -> Self {
        toml::from_str(include_str!("../baselines/pytorch-cpu.toml"))
            .expect("crates/fcn/baselines/pytorch-cpu.toml parses (a unit test checks it)")
    }

    /// The stored figure for `m`'s case, if any.
    pub fn case_of(&self, m: &Measurement) -> Option<&BaselineCase> {
        let what = if m.what.starts_with("infer") {
            "infer"
        } else {
            "train"
        };
        self.cases.iter().find(|c| {
            c.arch == m.arch.as_str()
                && c.what == what
                && (c.batch, c.width, c.height) == (m.batch, m.width, m.height)
        })
    }
}

impl Measurement {
    /// arch, measure, batch, size and median, in `fcn bench`'s columns.
    fn head(&self) -> String {
        format!(
            "{:<7} {:<13} {:>5} {:>9} {:>10.2}",
            self.arch.as_str(),
            self.what,
            self.batch,
            format!("{}x{}", self.width, self.height),
            self.median()
        )
    }

    fn runs_list(&self) -> String {
        let runs: Vec<String> = self.runs.iter().map(|v| format!("{v:.2}")).collect();
        runs.join(", ")
    }

    /// One row of `fcn bench` with the stored figure of the same case (if any), the ratio and
    /// both peak RSS, then every run.
    pub fn compared(&self, base: Option<&BaselineCase>) -> String {
        let cell = |v: Option<f64>, digits: usize| {
            v.map_or("–".to_string(), |v| format!("{v:.digits$}"))
        };
        format!(
            "{} {:>9} {:>8} {:>9} {:>9}  [{}]",
            self.head(),
            cell(base.map(|b| b.median), 2),
            cell(base.map(|b| self.ratio_to(b)), 2) + "×",
            cell(self.peak_rss_mb, 0),
            cell(base.map(|b| b.peak_rss_mb), 0),
            self.runs_list()
        )
    }
}

impl std::fmt::Display for Measurement {
    /// One row of `fcn bench --online`: arch, measure, batch, size, median, then every run.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}  [{}]", self.head(), self.runs_list())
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
    reset_peak_rss();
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
        peak_rss_mb: peak_rss_mb(),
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
    reset_peak_rss();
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
        peak_rss_mb: peak_rss_mb(),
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
        progress: None,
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
        peak_rss_mb: None,
    };
    Ok((m("train online", on), m("train file", off)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stored table parses and covers every case `fcn bench` runs.
    #[test]
    fn the_pytorch_table_covers_every_case() {
        let b = Baseline::pytorch_cpu();
        for arch in [Arch::Thesis, Arch::Skip] {
            for (what, batch, w, h) in [
                ("train img/s", 8, 160, 120),
                ("train img/s", 2, 640, 480),
                ("infer ms/img", 1, 160, 120),
                ("infer ms/img", 1, 640, 480),
            ] {
                let m = Measurement {
                    arch,
                    what,
                    batch,
                    width: w,
                    height: h,
                    runs: vec![1.0],
                    peak_rss_mb: None,
                };
                let c = b
                    .case_of(&m)
                    .unwrap_or_else(|| panic!("no {arch:?} {what} {w}x{h}"));
                assert!(c.median > 0.0 && c.peak_rss_mb > 0.0);
            }
        }
    }
}
