//! Training straight from the generator (`fcn train --online`): every batch is drawn by
//! raycast-gen on worker threads while the optimiser works on the one before, at the training
//! resolution, each sample index once (epoch `e` draws indices `e·N .. (e+1)·N`). Samples
//! depend only on the generator seed and their index, so a run is reproducible whatever the
//! thread timing. The held-out validation samples come from another generator seed and are
//! written once, through the HDF5 contract like any other data, beside the checkpoint.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Instant;

use raycast_gen::generate::{Generator, RunConfig};
use raycast_gen::human::HumanModel;
use raycast_gen::scene::sets::SetDef;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::data::{Batch, Loader};
use crate::error::{Error, Result};
use crate::prepare::Prep;

/// The validation samples' generator seed is the training seed plus this: a different stream.
pub const VALIDATION_SEED_OFFSET: u64 = 1_000_003;

/// File name of the held-out validation samples in the checkpoint folder.
pub const VALIDATION_FILE: &str = "online-validation.h5";

/// What an online run draws from (recorded in the checkpoint; a resume draws on).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OnlineSettings {
    /// The set as named on the command line (a preset or a TOML file), for the record.
    pub set_name: String,
    /// The set as resolved, at the training resolution.
    pub set: SetDef,
    /// Generator seed of the training samples.
    pub seed: u64,
    /// Samples per epoch.
    pub epoch_size: usize,
    /// Held-out validation samples (generator seed `seed + VALIDATION_SEED_OFFSET`).
    pub validation_size: usize,
}

impl OnlineSettings {
    /// Checks the settings and that the generator accepts the set.
    pub fn check(&self) -> Result<()> {
        if self.epoch_size == 0 || self.validation_size == 0 {
            return Err(Error::Invalid(
                "an online run needs at least one sample per epoch and one held-out validation sample".into(),
            ));
        }
        self.set.validate().map_err(gen_error)?;
        Ok(())
    }

    /// The training image size.
    pub fn camera_size(&self) -> (usize, usize) {
        (self.set.camera.width, self.set.camera.height)
    }

    /// The seed of the held-out validation samples.
    pub fn validation_seed(&self) -> u64 {
        self.seed.wrapping_add(VALIDATION_SEED_OFFSET)
    }
}

/// The generator's errors, as this crate's.
fn gen_error(e: raycast_gen::Error) -> Error {
    Error::Invalid(format!("generator: {e}"))
}

/// The human every online sample is drawn with (MakeHuman, embedded in raycast-gen), loaded
/// once per process: the loaders' generators borrow it for the whole run.
pub fn human() -> Result<&'static HumanModel> {
    static HUMAN: OnceLock<HumanModel> = OnceLock::new();
    if let Some(h) = HUMAN.get() {
        return Ok(h);
    }
    let h = HumanModel::default_human().map_err(gen_error)?;
    Ok(HUMAN.get_or_init(|| h))
}

/// Writes (or completes) the held-out validation samples in `dir` and returns the file.
pub fn validation_file(
    s: &OnlineSettings,
    human: &HumanModel,
    dir: &Path,
    threads: usize,
) -> Result<PathBuf> {
    write_samples(
        s,
        human,
        s.validation_seed(),
        s.validation_size,
        &dir.join(VALIDATION_FILE),
        threads,
    )
}

/// Writes (or completes) samples `0..n` of `s`'s set drawn with generator seed `seed` to `out`.
pub fn write_samples(
    s: &OnlineSettings,
    human: &HumanModel,
    seed: u64,
    n: usize,
    out: &Path,
    threads: usize,
) -> Result<PathBuf> {
    let dir = out.parent().unwrap_or(Path::new("."));
    let out = out.to_path_buf();
    std::fs::create_dir_all(dir).map_err(|e| Error::Invalid(format!("{}: {e}", dir.display())))?;
    let g = Generator::new(human, s.set.clone(), seed).map_err(gen_error)?;
    let cfg = RunConfig {
        threads,
        resume: true,
        ..RunConfig::new(out.clone(), n)
    };
    raycast_gen::generate::run(&g, &cfg, |_| {}, None).map_err(gen_error)?;
    Ok(out)
}

/// Time the generator spent drawing batches (nanoseconds, summed over batches).
#[derive(Debug, Default, Clone)]
pub struct GenTime(Arc<AtomicU64>);

impl GenTime {
    pub fn seconds(&self) -> f64 {
        self.0.load(Ordering::Relaxed) as f64 * 1e-9
    }
}

/// The batches of `epoch`: sample indices `epoch·N ..`, drawn `batch` at a time on `threads`
/// workers, prepared as `prep` says (factor 1: drawn at the training size), mirrored as `mirror`
/// picks. `time` accumulates the drawing time.
pub fn loader(
    s: &OnlineSettings,
    epoch: usize,
    batch: usize,
    prep: Prep,
    mirror: Option<(u64, usize)>,
    threads: usize,
    time: GenTime,
) -> Result<Loader> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| Error::Invalid(e.to_string()))?;
    let n = s.epoch_size;
    let (w, h) = (s.set.camera.width, s.set.camera.height);
    let g = Generator::new(human()?, s.set.clone(), s.seed).map_err(gen_error)?;
    let first = epoch as u64 * n as u64;
    let batch = batch.max(1);
    Ok(Loader::from_fn(n.div_ceil(batch), 2, move |k| {
        let t = Instant::now();
        let items: Vec<u64> = (k * batch..((k + 1) * batch).min(n))
            .map(|j| first + j as u64)
            .collect();
        let samples = pool.install(|| {
            items
                .par_iter()
                .map(|&i| g.generate(i).map(|x| x.sample))
                .collect::<raycast_gen::Result<Vec<_>>>()
        });
        let samples = samples.map_err(gen_error)?;
        let mut b = Batch {
            input: Vec::with_capacity(items.len() * w * h),
            label: Vec::with_capacity(items.len() * w * h),
            n: items.len(),
            width: w / prep.factor,
            height: h / prep.factor,
            items: items.iter().map(|&i| i as usize).collect(),
        };
        for x in &samples {
            let (input, label) = prep.image(&x.depth, Some(&x.label), w, h);
            b.input.extend_from_slice(&input);
            b.label.extend_from_slice(&label);
        }
        b.mirror_flipped(mirror);
        time.0
            .fetch_add(t.elapsed().as_nanos() as u64, Ordering::Relaxed);
        Ok(b)
    }))
}
