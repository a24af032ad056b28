//! Opens a samples file and, optionally, a predictions file whose labels replace the
//! ground-truth mask, and pairs their samples by global index.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use dataset::frames::{FrameFailure, InputFrames};
use dataset::{GroundTruth, Kind, Meta, Reader};

use crate::cloud::{part_clouds, part_clouds_of, CloudParams, Frame, PartClouds};
use crate::error::{Error, Result};
use crate::persons::{self, Person, SplitParams};

/// Data file plus optional predictions, validated against each other.
pub struct Source {
    data: Depths,
    pred: Option<Reader>,
    /// (data slot, pred slot) per frame, in the order frames are visited.
    pairs: Vec<(usize, Option<usize>)>,
    /// Real frames that cannot be visited (unreadable, or without a prediction), in input order.
    failed: Vec<FrameFailure>,
}

/// Where the depth images come from.
enum Depths {
    /// A samples file of the contract (depth, labels and ground truth).
    Samples(Reader),
    /// Real frames (PNG, PCD, HDF5; `dataset::frames`) that have a prediction, one slot each
    /// in input order; no labels or ground truth of their own. `meta` is the predictions
    /// file's (size, the intrinsics fcn used, max depth).
    Frames {
        inputs: InputFrames,
        /// Per slot: the file (among the opened ones), its frame and its input position.
        slots: Vec<(usize, usize, u64)>,
        meta: Meta,
        shown: PathBuf,
    },
}

impl Depths {
    fn meta(&self) -> &Meta {
        match self {
            Depths::Samples(r) => r.meta(),
            Depths::Frames { meta, .. } => meta,
        }
    }

    fn path(&self) -> &Path {
        match self {
            Depths::Samples(r) => r.path(),
            Depths::Frames { shown, .. } => shown,
        }
    }

    fn len(&self) -> usize {
        match self {
            Depths::Samples(r) => r.len(),
            Depths::Frames { slots, .. } => slots.len(),
        }
    }

    fn depth(&self, slot: usize) -> Result<Vec<f32>> {
        match self {
            Depths::Samples(r) => Ok(r.depth(slot)?),
            Depths::Frames { inputs, slots, .. } => {
                let (f, i, _) = slots[slot];
                let file = inputs.opened_file(f).expect("slots name opened files");
                Ok(file.read(i)?.depth)
            }
        }
    }

    /// Ground truth; a real frame has none (its index is its position among the inputs).
    fn truth(&self, slot: usize) -> Result<GroundTruth> {
        match self {
            Depths::Samples(r) => Ok(r.truth(slot)?),
            Depths::Frames { slots, .. } => Ok(GroundTruth {
                index: slots[slot].2,
                ..GroundTruth::default()
            }),
        }
    }
}

/// One frame ready to fit: depth, the mask in use and the ground truth.
pub struct Loaded {
    /// Position in the data file.
    pub slot: usize,
    /// Global index in the set.
    pub index: u64,
    pub depth: Vec<f32>,
    pub label: Vec<u8>,
    /// The ground truth's instance map (samples files; real frames have none).
    pub instance: Option<Vec<u8>>,
    pub truth: GroundTruth,
    /// Names the frame in messages ("pred.h5 sample 3").
    pub context: String,
}

impl Source {
    /// Opens `data` (a samples file) and `pred` (a predictions file of the same image size).
    /// With `pred`, only the samples it predicts are visited, matched by their `index`.
    pub fn open(data: &Path, pred: Option<&Path>) -> Result<Self> {
        let data = Depths::Samples(Reader::open_samples(data)?);
        let Some(pred_path) = pred else {
            let pairs = (0..data.len()).map(|i| (i, None)).collect();
            return Ok(Self {
                data,
                pred: None,
                pairs,
                failed: Vec::new(),
            });
        };
        let pred = Reader::open(pred_path)?;
        let ctx = pred_path.display().to_string();
        if pred.meta().kind != Kind::Predictions {
            return Err(Error::input(ctx, "is a samples file, not a predictions file (the output of fcn), whose labels would replace the ground truth"));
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
        let Depths::Samples(reader) = &data else {
            unreachable!("opened as samples above")
        };
        let slot_of: HashMap<u64, usize> = reader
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
            failed: Vec::new(),
        })
    }

    /// Real depth frames (`inputs`: files, folders, globs, as `fcn predict --input` takes them)
    /// with the predictions file `fcn predict --input` wrote for them: each frame pairs with
    /// the prediction of its position among the inputs (its `index`), and the predictions
    /// file's intrinsics are the camera's. 16-bit PNGs hold `png_units_per_metre` (1000:
    /// millimetres).
    ///
    /// A frame that cannot be read, or has no prediction (fcn could not predict it), is not
    /// visited and is listed in [`Source::failed`], with its reason from `known` (what the fcn
    /// run said of it) where that names it.
    pub fn frames(
        inputs: &[PathBuf],
        pred: &Path,
        png_units_per_metre: f32,
        known: &[FrameFailure],
    ) -> Result<Self> {
        let pred_r = Reader::open(pred)?;
        let ctx = pred.display().to_string();
        if pred_r.meta().kind != Kind::Predictions {
            return Err(Error::input(
                ctx,
                "is not a predictions file (the output of fcn predict --input)",
            ));
        }
        let shown = match inputs {
            [one] => one.clone(),
            _ => PathBuf::from(format!("{} inputs", inputs.len())),
        };
        let inputs = InputFrames::open(inputs, png_units_per_metre)?;
        let meta = pred_r.meta().clone();
        let mut slot_of: HashMap<u64, usize> = HashMap::with_capacity(pred_r.len());
        for (ps, idx) in pred_r.indices()?.into_iter().enumerate() {
            if idx >= inputs.count() || slot_of.insert(idx, ps).is_some() {
                return Err(Error::input(
                    ctx,
                    format!(
                        "holds {} predictions, one for frame {idx} of its inputs, but these inputs hold {} frames; use the inputs of the fcn predict run that wrote it",
                        pred_r.len(),
                        inputs.count()
                    ),
                ));
            }
        }
        let reason = |index: u64, own: Option<String>| {
            known
                .iter()
                .find(|f| f.index == index)
                .map(|f| f.why.clone())
                .or(own)
                .unwrap_or_else(|| format!("has no prediction in {ctx}"))
        };
        let mut failed: Vec<FrameFailure> = inputs
            .failed()
            .map(|f| FrameFailure {
                why: reason(f.index, Some(f.why.clone())),
                ..f.clone()
            })
            .collect();
        let mut slots = Vec::new();
        let mut pairs = Vec::new();
        for (f, (first, file)) in inputs.opened().enumerate() {
            for i in 0..file.len() {
                let index = first + i as u64;
                let frame = (file.len() > 1).then_some(i);
                let Some(&ps) = slot_of.get(&index) else {
                    // Without fcn's word on it, the frame's own read error where it has one.
                    let own = match known.iter().any(|f| f.index == index) {
                        true => None,
                        false => file
                            .read(i)
                            .err()
                            .map(|e| FrameFailure::new(file.path(), frame, index, &e).why),
                    };
                    failed.push(FrameFailure {
                        path: file.path().into(),
                        frame,
                        index,
                        why: reason(index, own),
                    });
                    continue;
                };
                if (file.width(), file.height()) != (meta.width, meta.height) {
                    return Err(Error::input(
                        file.path().display().to_string(),
                        format!(
                            "is {}×{} but the predictions are {}×{}",
                            file.width(),
                            file.height(),
                            meta.width,
                            meta.height
                        ),
                    ));
                }
                pairs.push((slots.len(), Some(ps)));
                slots.push((f, i, index));
            }
        }
        failed.sort_by_key(|f| f.index);
        if pairs.is_empty() {
            return Err(Error::input(
                ctx,
                "holds a prediction for none of these inputs' frames; use the inputs of the fcn predict run that wrote it",
            ));
        }
        Ok(Self {
            data: Depths::Frames {
                inputs,
                slots,
                meta,
                shown,
            },
            pred: Some(pred_r),
            pairs,
            failed,
        })
    }

    /// Real frames that are not visited (unreadable, or without a prediction), in input order;
    /// none for a samples file.
    pub fn failed(&self) -> &[FrameFailure] {
        &self.failed
    }

    /// The `k`-th visited frame's file, frame within it (files of several frames) and position
    /// among the inputs; for a samples file, the file, its slot and the slot.
    pub fn frame_of(&self, k: usize) -> (PathBuf, Option<usize>, u64) {
        let (ds, _) = self.pairs[k];
        match &self.data {
            Depths::Samples(r) => (r.path().into(), Some(ds), ds as u64),
            Depths::Frames { inputs, slots, .. } => {
                let (f, i, index) = slots[ds];
                let file = inputs.opened_file(f).expect("slots name opened files");
                (file.path().into(), (file.len() > 1).then_some(i), index)
            }
        }
    }

    /// Whether the depth comes from real frames (no ground truth to score against).
    pub fn is_frames(&self) -> bool {
        matches!(self.data, Depths::Frames { .. })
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
            _ => match &self.data {
                Depths::Samples(r) => (r.label(ds)?, format!("{} sample {ds}", r.path().display())),
                Depths::Frames { .. } => unreachable!("frames always come with predictions"),
            },
        };
        let instance = match &self.data {
            Depths::Samples(r) => Some(r.instance(ds)?),
            Depths::Frames { .. } => None,
        };
        Ok(Loaded {
            slot: ds,
            index: truth.index,
            depth,
            label,
            instance,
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

    /// The people of this frame: by the instance map where the mask is the ground truth's,
    /// else split by depth continuity (and matched to the ground truth where there is one).
    pub fn people(&self, meta: &Meta, truth_masks: bool, params: &SplitParams) -> Vec<Person> {
        match (&self.instance, truth_masks) {
            (Some(inst), true) => {
                persons::by_instance(&self.label, inst, params.min_pixels(inst.len()))
            }
            (inst, _) => {
                let mut people = persons::by_depth(
                    &self.label,
                    &self.depth,
                    meta.width,
                    &meta.intrinsics,
                    meta.max_depth,
                    params,
                );
                if let Some(inst) = inst {
                    persons::match_truth(&mut people, inst);
                }
                people
            }
        }
    }

    /// Back-projects one person's pixels.
    pub fn person_clouds(
        &self,
        meta: &Meta,
        person: &Person,
        params: &CloudParams,
    ) -> Result<PartClouds> {
        part_clouds_of(
            &self.frame(meta),
            &meta.intrinsics,
            meta.max_depth,
            params,
            &self.context,
            person.pixels.iter().copied(),
        )
    }
}

/// Path as shown in reports.
pub(crate) fn shown(p: &Path) -> String {
    PathBuf::from(p).display().to_string()
}
