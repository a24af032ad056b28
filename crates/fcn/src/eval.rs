//! `fcn eval`: runs a checkpoint over samples files at their full resolution and counts the
//! confusion matrix (metrics and tables in [`crate::metrics`]).

use std::path::PathBuf;

use candle_core::Device;
use serde::Serialize;

use crate::checkpoint::Checkpoint;
use crate::data::DataSet;
use crate::error::{Error, Result};
use crate::infer::Predictor;
use crate::metrics::{write_confusion, ConfusionMatrix, Metrics};

/// What [`evaluate`] measured.
#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    pub model: PathBuf,
    pub data: Vec<PathBuf>,
    pub images: usize,
    pub metrics: Metrics,
    pub confusion: ConfusionMatrix,
}

/// Evaluation settings.
#[derive(Debug, Clone)]
pub struct EvalConfig {
    /// Checkpoint directory; `None`: the shipped model.
    pub model: Option<PathBuf>,
    pub data: Vec<PathBuf>,
    /// Only these samples of the (concatenated) files; all when `None`.
    pub range: Option<std::ops::Range<usize>>,
    pub batch: usize,
    /// Writes `confusion.csv` and `confusion.json` here when set.
    pub confusion_out: Option<PathBuf>,
    /// Mirror averaging ([`Predictor::mirror`]).
    pub mirror: bool,
    /// People-only labels ([`Predictor::people_only`]).
    pub people_only: bool,
}

/// Runs the model over the data at the files' full resolution (predictions of a scaled model
/// are upsampled, nearest; files of another camera are resampled to the model's pixel size)
/// and counts the confusion matrix.
pub fn evaluate(cfg: &EvalConfig, device: &Device) -> Result<EvalReport> {
    let ck = Checkpoint::load_or_shipped(cfg.model.as_deref(), device)?;
    let set = DataSet::open(&cfg.data)?;
    let predictor = Predictor::new(ck)
        .with_mirror(cfg.mirror)
        .with_people_only(cfg.people_only);
    let items: Vec<usize> = match &cfg.range {
        Some(r) if r.end > set.len() => {
            return Err(Error::Invalid(format!(
                "range {r:?} beyond the {} samples of the data",
                set.len()
            )));
        }
        Some(r) => r.clone().collect(),
        None => (0..set.len()).collect(),
    };
    let readers = set.readers()?;
    let (w, h) = (set.meta().width, set.meta().height);
    // Files of another camera than the model's are resampled to its pixel size; say so.
    let k = set.meta().intrinsics;
    if !predictor.is_native(w, h, &k) {
        let r = predictor.resampler(w, h, &k).map_err(|why| Error::Input {
            path: cfg.data[0].clone(),
            why,
        })?;
        eprintln!(
            "note: {}: {}",
            cfg.data[0].display(),
            predictor.resample_note(&r, &k)
        );
    }
    let mut cm = ConfusionMatrix::default();
    for chunk in items.chunks(cfg.batch.max(1)) {
        let mut depth = Vec::with_capacity(chunk.len() * w * h);
        let mut truth = Vec::with_capacity(chunk.len() * w * h);
        for &i in chunk {
            let (f, j) = set.locate(i);
            depth.extend(readers[f].depth(j)?);
            truth.extend(readers[f].label(j)?);
        }
        let (pred, _) = predictor.predict_camera(&depth, chunk.len(), w, h, &k, false)?;
        cm.add_readings(&truth, &pred.labels, depth.iter().map(|&d| d != 0.0));
    }
    if let Some(dir) = &cfg.confusion_out {
        write_confusion(dir, &cm)?;
    }
    Ok(EvalReport {
        model: predictor.checkpoint.dir.clone(),
        data: cfg.data.clone(),
        images: items.len(),
        metrics: cm.metrics(),
        confusion: cm,
    })
}
