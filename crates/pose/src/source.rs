//! Opens a samples file and, optionally, a predictions file whose labels replace the
//! ground-truth mask, and pairs their samples by global index.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use dataset::{GroundTruth, Kind, Meta, Reader};

use crate::cloud::{part_clouds, CloudParams, Frame, PartClouds};
use crate::error::{Error, Result};

/// Data file plus optional predictions, validated against each other.
pub struct Source {
    data: Reader,
    pred: Option<Reader>,
    /// (data slot, pred slot) per frame, in the order frames are visited.
    pairs: Vec<(usize, Option<usize>)>,
}

/// One frame ready to fit: depth, the mask in use and the ground truth.
pub struct Loaded {
    /// Position in the data file.
    pub slot: usize,
    /// Global index in the set.
    pub index: u64,
    pub depth: Vec<f32>,
    pub label: Vec<u8>,
    pub truth: GroundTruth,
    /// Names the frame in messages ("pred.h5 sample 3").
    pub context: String,
}

impl Source {
    /// Opens `data` (a samples file) and `pred` (a predictions file of the same image size).
    /// With `pred`, only the samples it predicts are visited, matched by their `index`.
    pub fn open(data: &Path, pred: Option<&Path>) -> Result<Self> {
        let data = Reader::open_samples(data)?;
        let Some(pred_path) = pred else {
            let pairs = (0..data.len()).map(|i| (i, None)).collect();
            return Ok(Self {
                data,
                pred: None,
                pairs,
            });
        };
        let pred = Reader::open(pred_path)?;
        let ctx = pred_path.display().to_string();
        if pred.meta().kind != Kind::Predictions {
            return Err(Error::input(ctx, "is a samples file; --pred takes a predictions file (the output of fcn), whose labels replace the ground truth"));
        }
        let (dm, pm) = (data.meta(), pred.meta());
        if (dm.width, dm.height) != (pm.width, pm.height) {
            return Err(Error::input(
                ctx,
                format!(
                    "masks are {}×{} but the depth images of {} are {}×{}",
                    pm.width,
                    pm.height,
                    data.path().display(),
                    dm.width,
                    dm.height
                ),
            ));
        }
        let slot_of: HashMap<u64, usize> = data
            .indices()?
            .into_iter()
            .enumerate()
            .map(|(s, i)| (i, s))
            .collect();
        let mut pairs = Vec::with_capacity(pred.len());
        for (ps, idx) in pred.indices()?.into_iter().enumerate() {
            let ds = *slot_of.get(&idx).ok_or_else(|| {
                Error::input(
                    &ctx,
                    format!(
                        "sample {ps} predicts set index {idx}, which {} does not hold",
                        data.path().display()
                    ),
                )
            })?;
            pairs.push((ds, Some(ps)));
        }
        Ok(Self {
            data,
            pred: Some(pred),
            pairs,
        })
    }

    /// Metadata of the data file (intrinsics, size, max depth).
    pub fn meta(&self) -> &Meta {
        self.data.meta()
    }

    pub fn data_path(&self) -> &Path {
        self.data.path()
    }

    pub fn pred_path(&self) -> Option<&Path> {
        self.pred.as_ref().map(Reader::path)
    }

    /// "ground truth" or "predicted".
    pub fn masks(&self) -> &'static str {
        if self.pred.is_some() {
            "predicted"
        } else {
            "ground truth"
        }
    }

    /// Frames this source visits.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// Loads the `k`-th visited frame.
    pub fn load(&self, k: usize) -> Result<Loaded> {
        let (ds, ps) = self.pairs[k];
        self.load_pair(ds, ps)
    }

    /// Loads data slot `slot` with its prediction, if a predictions file is open.
    pub fn load_slot(&self, slot: usize) -> Result<Loaded> {
        if slot >= self.data.len() {
            return Err(Error::input(
                self.data.path().display().to_string(),
                format!(
                    "sample {slot} out of range (file holds {})",
                    self.data.len()
                ),
            ));
        }
        match &self.pred {
            None => self.load_pair(slot, None),
            Some(p) => {
                let ps = self
                    .pairs
                    .iter()
                    .find(|(d, _)| *d == slot)
                    .and_then(|(_, p)| *p)
                    .ok_or_else(|| {
                        Error::input(
                            p.path().display().to_string(),
                            format!(
                                "holds no prediction for sample {slot} of {}",
                                self.data.path().display()
                            ),
                        )
                    })?;
                self.load_pair(slot, Some(ps))
            }
        }
    }

    fn load_pair(&self, ds: usize, ps: Option<usize>) -> Result<Loaded> {
        let truth = self.data.truth(ds)?;
        let depth = self.data.depth(ds)?;
        let (label, context) = match (ps, &self.pred) {
            (Some(ps), Some(p)) => (p.label(ps)?, format!("{} sample {ps}", p.path().display())),
            _ => (
                self.data.label(ds)?,
                format!("{} sample {ds}", self.data.path().display()),
            ),
        };
        Ok(Loaded {
            slot: ds,
            index: truth.index,
            depth,
            label,
            truth,
            context,
        })
    }
}

impl Loaded {
    pub fn frame<'a>(&'a self, meta: &Meta) -> Frame<'a> {
        Frame {
            width: meta.width,
            height: meta.height,
            depth: &self.depth,
            label: &self.label,
        }
    }

    /// Back-projects this frame with the file's intrinsics and depth threshold.
    pub fn clouds(&self, meta: &Meta, params: &CloudParams) -> Result<PartClouds> {
        part_clouds(
            &self.frame(meta),
            &meta.intrinsics,
            meta.max_depth,
            params,
            &self.context,
        )
    }
}

/// Path as shown in reports.
pub(crate) fn shown(p: &Path) -> String {
    PathBuf::from(p).display().to_string()
}
