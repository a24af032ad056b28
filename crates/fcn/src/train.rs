//! Training loop: shuffled prefetched mini-batches, weighted NLL on log-softmax, validation and a
//! checkpoint after every epoch, `--resume` from the last one.

use std::ops::Range;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use candle_core::Device;
use dataset::NUM_CLASSES;

use crate::checkpoint::{self, Checkpoint};
use crate::config::{EpochReport, ModelConfig, Settings};
use crate::data::{self, DataSet, Loader};
use crate::error::{Error, Result};
use crate::infer::argmax;
use crate::metrics::{ConfusionMatrix, Metrics};
use crate::model::{Arch, Model};
use crate::optim::{Optimiser, State};
use crate::prepare::{self, Normalisation, Prep};

/// A training run, as resolved from the CLI (or built by a test).
#[derive(Debug, Clone)]
pub struct TrainConfig {
    pub data: Vec<PathBuf>,
    /// Samples of `data` to train on (all when `None`).
    pub train_range: Option<Range<usize>>,
    /// Validation files; when empty, `val_range` of `data` (excluded from training) if given.
    pub val_data: Vec<PathBuf>,
    pub val_range: Option<Range<usize>>,
    pub out: PathBuf,
    pub arch: Arch,
    pub epochs: usize,
    pub batch: usize,
    pub scale: f32,
    pub seed: u64,
    pub optimiser: Optimiser,
    pub warmup_steps: u64,
    pub class_weights: data::ClassWeighting,
    pub resume: bool,
    /// A learning rate for a resumed run (fine-tuning on new data, lower rate); a fresh run
    /// takes its rate from `optimiser`.
    pub resume_lr: Option<f64>,
    /// A new input scale for a resumed run (fine-tuning a model at a finer resolution: the net is
    /// fully convolutional, so the same weights run at any scale); a fresh run uses `scale`.
    pub resume_scale: Option<f32>,
    /// Mirror half the training samples each epoch (see [`Settings::mirror`]); on a resumed run,
    /// `true` turns it on from now.
    pub mirror: bool,
    /// Also keep each epoch's weights in `out/epoch-N/` (a later epoch is not always better).
    pub keep_epochs: bool,
    /// Train on samples the generator draws on the fly instead of `data` (which stays empty).
    pub online: Option<crate::online::OnlineSettings>,
    /// Generator threads of an online run (they share the cores with the optimiser).
    pub gen_threads: usize,
    /// Overwrite an existing checkpoint in `out`.
    pub force: bool,
    /// Told of every step and epoch as the run goes (the `fcn` binary draws a progress bar);
    /// `None`: a quiet run.
    pub progress: Option<Arc<dyn Progress>>,
}

/// What a training run reports while it works. The library says where it stands; how that is
/// shown (a progress bar, a log line) is the caller's choice.
pub trait Progress: Send + Sync + std::fmt::Debug {
    /// Epoch `epoch` (from 0) of `epochs` begins, `steps` batches long.
    fn epoch_started(&self, epoch: usize, epochs: usize, steps: usize);
    /// One more batch is done; `status` gives the running loss, images/s and learning rate.
    fn stepped(&self, status: &str);
    /// The epoch's batches are done (its validation follows).
    fn steps_done(&self);
    /// The epoch is validated; `summary` is one line on how it went.
    fn epoch_ended(&self, summary: &str);
}

impl TrainConfig {
    /// The thesis' settings (§4.1) for `data` -> `out`: SGD 0.1, 3 epochs, batch 8, scale 0.25.
    pub fn thesis(data: Vec<PathBuf>, out: PathBuf) -> Self {
        Self {
            data,
            train_range: None,
            val_data: Vec::new(),
            val_range: None,
            out,
            arch: Arch::Thesis,
            epochs: 3,
            batch: 8,
            scale: 0.25,
            seed: 0,
            optimiser: Optimiser::thesis(),
            warmup_steps: 100,
            class_weights: data::ClassWeighting::None,
            resume: false,
            resume_lr: None,
            resume_scale: None,
            mirror: false,
            keep_epochs: false,
            online: None,
            gen_threads: 1,
            force: false,
            progress: None,
        }
    }
}

/// The `--scale` that follows the files: 1/k with k the integer that brings `width` nearest
/// to 160 network pixels (640×480 -> 0.25, i.e. 160×120, the thesis' input; 40 -> 1).
pub fn default_scale(width: usize) -> f32 {
    let k = ((width as f64 / 160.0).round() as usize).max(1);
    1.0 / k as f32
}

/// What [`train`] did.
#[derive(Debug, Clone)]
pub struct TrainReport {
    pub out: PathBuf,
    pub parameters: usize,
    /// This run's epochs (after a resume, only the new ones).
    pub epochs: Vec<EpochReport>,
    /// Validation metrics of the initial (untrained, or resumed) network, when validating.
    pub baseline: Option<Metrics>,
    pub last: Option<Metrics>,
}

/// One optimisation step on a batch; returns the loss.
pub fn step(
    model: &Model,
    opt: &mut State,
    batch: &data::Batch,
    weights: &[f32; NUM_CLASSES],
) -> Result<f32> {
    let dev = model.device();
    let x = batch.input_tensor(dev)?;
    let (t, norm) = batch.target_tensor(weights, dev)?;
    let loss = crate::ops::softmax_nll(&model.forward(&x)?, &t, norm)?;
    let grads = loss.backward()?;
    opt.step(&grads)?;
    Ok(loss.to_scalar::<f32>()?)
}

/// Confusion matrix of `model` on `items` at the prepared (training) size.
pub fn validate(
    model: &Model,
    set: &DataSet,
    items: &[usize],
    prep: Prep,
    batch: usize,
) -> Result<ConfusionMatrix> {
    let mut cm = ConfusionMatrix::default();
    for b in Loader::spawn(set, items.to_vec(), batch, prep, 2) {
        let b = b?;
        let pred = argmax(model, &b.input_tensor(model.device())?)?;
        let reading = b.input.iter().map(|&x| x != Normalisation::NO_READING);
        cm.add_readings(&b.label, &pred, reading);
    }
    Ok(cm)
}

fn range_items(r: &Option<Range<usize>>, len: usize, what: &str) -> Result<Vec<usize>> {
    match r {
        Some(r) if r.end > len => Err(Error::Invalid(format!(
            "{what} {}..{} beyond the {len} samples of the data",
            r.start, r.end
        ))),
        Some(r) => Ok(r.clone().collect()),
        None => Ok((0..len).collect()),
    }
}

/// Trains (or resumes) a network as configured, saving a checkpoint to `cfg.out` after each epoch.
pub fn train(cfg: &TrainConfig, device: &Device) -> Result<TrainReport> {
    if cfg.batch == 0 || cfg.epochs == 0 {
        return Err(Error::Invalid(
            "the batch size and the number of epochs must be at least 1".into(),
        ));
    }
    // An online run resumes with the settings it began with; its validation samples are a file.
    let online = match (cfg.resume, &cfg.online) {
        (true, Some(_)) => match checkpoint::read_config(&cfg.out)?.training.online {
            Some(o) => Some(o),
            None => {
                return Err(Error::Invalid(format!(
                    "{} was trained on files, not online: resume it on files",
                    cfg.out.display()
                )))
            }
        },
        (_, o) => o.clone(),
    };
    let (set, val_data) = match &online {
        Some(o) => {
            o.check()?;
            let human = crate::online::human()?;
            let val = crate::online::validation_file(o, human, &cfg.out, cfg.gen_threads)?;
            let set = DataSet::open(std::slice::from_ref(&val))?;
            let val_data = if cfg.val_data.is_empty() {
                vec![val]
            } else {
                cfg.val_data.clone()
            };
            (set, val_data)
        }
        None => (DataSet::open(&cfg.data)?, cfg.val_data.clone()),
    };
    let meta = set.meta().clone();
    let mut train_items = match &online {
        Some(o) => (0..o.epoch_size.min(set.len())).collect(),
        None => range_items(&cfg.train_range, set.len(), "training range")?,
    };
    let (val_set, val_items) = if !val_data.is_empty() {
        let v = DataSet::open(&val_data)?;
        if (v.meta().width, v.meta().height) != (meta.width, meta.height) {
            return Err(Error::SizeMismatch {
                path: val_data[0].clone(),
                width: v.meta().width,
                height: v.meta().height,
                first: cfg.data[0].clone(),
                first_width: meta.width,
                first_height: meta.height,
            });
        }
        let items = range_items(&cfg.val_range, v.len(), "validation range")?;
        (Some(v), items)
    } else if cfg.val_range.is_some() && online.is_none() {
        let items = range_items(&cfg.val_range, set.len(), "validation range")?;
        train_items.retain(|i| !items.contains(i));
        (Some(set.clone()), items)
    } else {
        (None, Vec::new())
    };
    if train_items.is_empty() {
        return Err(Error::Invalid(
            "no training samples left after the validation split".into(),
        ));
    }

    let config_path = cfg.out.join(checkpoint::CONFIG);
    let (model, mut config, mut opt) = if cfg.resume {
        let ck = Checkpoint::load_arch(&cfg.out, device, cfg.arch)?;
        let mut config = ck.config;
        // Checkpoints from before the camera was recorded learn it from the files they resume on.
        config.camera.get_or_insert(meta.camera());
        if (config.width, config.height) != (meta.width, meta.height) {
            return Err(Error::SizeMismatch {
                path: cfg.data[0].clone(),
                width: meta.width,
                height: meta.height,
                first: config_path,
                first_width: config.width,
                first_height: config.height,
            });
        }
        config.training.epochs = cfg.epochs;
        config.training.mirror |= cfg.mirror;
        if let Some(lr) = cfg.resume_lr {
            config.training.optimiser = config.training.optimiser.clone().with_lr(lr);
        }
        if let Some(scale) = cfg.resume_scale {
            config.factor = prepare::scale_factor(scale)?;
            config.scale = scale;
        }
        let mut opt = State::new(
            config.training.optimiser.clone(),
            config.training.warmup_steps,
            &ck.model.varmap,
        );
        opt.load(&cfg.out.join(checkpoint::OPTIMISER), config.steps_done)?;
        (ck.model, config, opt)
    } else {
        if config_path.exists() && !cfg.force {
            return Err(Error::CheckpointExists { path: config_path });
        }
        // Online samples are drawn at the training size already.
        let scale = if online.is_some() { 1.0 } else { cfg.scale };
        let factor = prepare::scale_factor(scale)?;
        let prep = Prep {
            factor,
            norm: Normalisation::from_max_depth(meta.max_depth),
        };
        let weights = match cfg.class_weights {
            data::ClassWeighting::None => None,
            w => w
                .weights(&set.class_counts(&train_items, &prep, 500)?)
                .map(|w| w.to_vec()),
        };
        let model = Model::new(cfg.arch, device, cfg.seed)?;
        let config = ModelConfig {
            format: checkpoint::FORMAT.into(),
            arch: cfg.arch,
            classes: dataset::CLASSES
                .iter()
                .map(|c| c.name.to_string())
                .collect(),
            width: meta.width,
            height: meta.height,
            camera: Some(meta.camera()),
            scale,
            factor,
            normalisation: prep.norm,
            parameters: model.parameters(),
            training: Settings {
                optimiser: cfg.optimiser.clone(),
                warmup_steps: cfg.warmup_steps,
                batch: cfg.batch,
                epochs: cfg.epochs,
                seed: cfg.seed,
                class_weights: weights,
                mirror: cfg.mirror,
                online: online.clone(),
            },
            epochs_done: 0,
            steps_done: 0,
            history: Vec::new(),
            data: cfg.data.clone(),
        };
        let opt = State::new(cfg.optimiser.clone(), cfg.warmup_steps, &model.varmap);
        (model, config, opt)
    };
    let prep = config.prep();
    let batch = config.training.batch;
    let weights: [f32; NUM_CLASSES] = match &config.training.class_weights {
        Some(w) => w.clone().try_into().map_err(|_| Error::Checkpoint {
            path: cfg.out.join(checkpoint::CONFIG),
            why: "class_weights must hold 13 values".into(),
        })?,
        None => [1.0; NUM_CLASSES],
    };
    let validate_now = |model: &Model| -> Result<Option<Metrics>> {
        match &val_set {
            Some(v) if !val_items.is_empty() => {
                Ok(Some(validate(model, v, &val_items, prep, batch)?.metrics()))
            }
            _ => Ok(None),
        }
    };
    let baseline = validate_now(&model)?;
    let mut report = TrainReport {
        out: cfg.out.clone(),
        parameters: model.parameters(),
        epochs: Vec::new(),
        baseline: baseline.clone(),
        last: baseline,
    };

    for epoch in config.epochs_done..config.training.epochs {
        let order = data::epoch_order(&train_items, config.training.seed, epoch);
        let mirror = config
            .training
            .mirror
            .then_some((config.training.seed, epoch));
        let gen_time = crate::online::GenTime::default();
        let loader = match &online {
            Some(o) => crate::online::loader(
                o,
                epoch,
                batch,
                prep,
                mirror,
                cfg.gen_threads,
                gen_time.clone(),
            )?,
            None => Loader::spawn_mirrored(&set, order, batch, prep, 3, mirror),
        };
        let progress = cfg.progress.as_deref();
        if let Some(p) = progress {
            p.epoch_started(epoch, config.training.epochs, loader.len());
        }
        let start = Instant::now();
        let (mut loss_sum, mut images) = (0f64, 0usize);
        let mut recent = 0f64;
        let mut waited = 0f64;
        let mut loader = loader.enumerate();
        loop {
            let t = Instant::now();
            let Some((k, b)) = loader.next() else { break };
            waited += t.elapsed().as_secs_f64();
            let b = b?;
            let loss = step(&model, &mut opt, &b, &weights)?;
            if !loss.is_finite() {
                return Err(Error::Invalid(format!(
                    "loss became {loss} at step {}: lower the learning rate or lengthen the warm-up",
                    opt.step
                )));
            }
            loss_sum += loss as f64 * b.n as f64;
            images += b.n;
            recent = if k == 0 {
                loss as f64
            } else {
                0.9 * recent + 0.1 * loss as f64
            };
            if let Some(p) = progress {
                p.stepped(&format!(
                    "loss {recent:.4} {:.1} img/s lr {:.4}",
                    images as f64 / start.elapsed().as_secs_f64(),
                    opt.current_lr()
                ));
            }
        }
        if let Some(p) = progress {
            p.steps_done();
        }
        let secs = start.elapsed().as_secs_f64();
        let val = validate_now(&model)?;
        let e = EpochReport {
            epoch: epoch + 1,
            steps: opt.step,
            train_loss: loss_sum / images.max(1) as f64,
            images_per_s: images as f64 / secs,
            val_pixel_accuracy: val.as_ref().map(|m| m.pixel_accuracy),
            val_mean_class_accuracy: val.as_ref().map(|m| m.mean_class_accuracy),
            val_mean_iou: val.as_ref().map(|m| m.mean_iou),
            val_person_iou: val.as_ref().map(|m| m.person_iou),
            lr: Some(opt.current_lr()),
            data: (cfg.data != config.data).then(|| cfg.data.clone()),
            scale: cfg.resume_scale.map(|_| config.scale),
            generation_s: online.as_ref().map(|_| gen_time.seconds()),
            data_wait_s: online.as_ref().map(|_| waited),
        };
        if let Some(p) = progress {
            let v = match &val {
                Some(m) => format!(
                    ", validation: pixel accuracy {:.2} %, mean class accuracy {:.2} %, mean IoU {:.2} %, person IoU {:.2} %",
                    100.0 * m.pixel_accuracy,
                    100.0 * m.mean_class_accuracy,
                    100.0 * m.mean_iou,
                    100.0 * m.person_iou
                ),
                None => String::new(),
            };
            let g = match (e.generation_s, e.data_wait_s) {
                (Some(g), Some(w)) => format!(
                    " (online: the generator drew for {g:.1} s beside the optimiser, which waited {w:.1} s of {secs:.1} s for batches)"
                ),
                _ => String::new(),
            };
            p.epoch_ended(&format!(
                "epoch {}: loss {:.4}, {:.1} img/s{g}{v}",
                e.epoch, e.train_loss, e.images_per_s
            ));
        }
        config.epochs_done = epoch + 1;
        config.steps_done = opt.step;
        config.history.push(e.clone());
        // The epoch's copy first: a kill between the two leaves the run at the last epoch,
        // which a resume trains again and keeps again, so no epoch's copy goes missing.
        if cfg.keep_epochs {
            Checkpoint::save(
                &cfg.out.join(format!("epoch-{}", epoch + 1)),
                &config,
                &model,
            )?;
        }
        // Weights, optimiser state and config as one: a kill here leaves the last epoch's
        // checkpoint or this one, whole (see `checkpoint`).
        Checkpoint::save_with(&cfg.out, &config, &model, Some(&opt))?;
        report.epochs.push(e);
        report.last = val;
    }
    Ok(report)
}
