//! Opens a samples file and, optionally, a predictions file whose labels replace the
//! ground-truth mask, and pairs their samples by global index.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use dataset::frames::{open_frames, FrameFile};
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
}

/// Where the depth images come from.
enum Depths {
    /// A samples file of the contract (depth, labels and ground truth).
    Samples(Reader),
    /// Real frames (PNG, PCD, HDF5; `dataset::frames`), one slot per frame in `fcn predict
    /// --input` order; no labels or ground truth of their own. `meta` is the predictions
    /// file's (size, the intrinsics fcn used, max depth).
    Frames {
        files: Vec<FrameFile>,
        slots: Vec<(usize, usize)>,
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
            Depths::Frames { files, slots, .. } => {
                let (f, i) = slots[slot];
                Ok(files[f].read(i)?.depth)
            }
        }
    }

    /// Ground truth; a real frame has none (its index is its slot).
    fn truth(&self, slot: usize) -> Result<GroundTruth> {
        match self {
            Depths::Samples(r) => Ok(r.truth(slot)?),
            Depths::Frames { .. } => Ok(GroundTruth {
                index: slot as u64,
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
        })
    }

    /// Real depth frames (`inputs`: files, folders, globs, as `fcn predict --input` takes them)
    /// with the predictions file `fcn predict --input` wrote for them: frame k of the inputs
    /// pairs with prediction k, and the predictions file's intrinsics are the camera's. 16-bit
    /// PNGs hold `png_units_per_metre` (1000: millimetres).
    pub fn frames(inputs: &[PathBuf], pred: &Path, png_units_per_metre: f32) -> Result<Self> {
        let pred_r = Reader::open(pred)?;
        let ctx = pred.display().to_string();
        if pred_r.meta().kind != Kind::Predictions {
            return Err(Error::input(
                ctx,
                "is not a predictions file (the output of fcn predict --input)",
            ));
        }
        let files = open_frames(inputs)?
            .iter()
            .map(|p| FrameFile::open_with(p, png_units_per_metre))
            .collect::<std::result::Result<Vec<_>, _>>()?;
        let slots: Vec<(usize, usize)> = files
            .iter()
            .enumerate()
            .flat_map(|(f, file)| (0..file.len()).map(move |i| (f, i)))
            .collect();
        let meta = pred_r.meta().clone();
        if slots.len() != pred_r.len() {
            return Err(Error::input(
                ctx,
                format!(
                    "holds {} predictions but the inputs hold {} frames; use the inputs of the fcn predict run that wrote it",
                    pred_r.len(),
                    slots.len()
                ),
            ));
        }
        for f in &files {
            if (f.width(), f.height()) != (meta.width, meta.height) {
                return Err(Error::input(
                    f.path().display().to_string(),
                    format!(
                        "is {}×{} but the predictions are {}×{}",
                        f.width(),
                        f.height(),
                        meta.width,
                        meta.height
                    ),
                ));
            }
        }
        let shown = match inputs {
            [one] => one.clone(),
            _ => PathBuf::from(format!("{} inputs", inputs.len())),
        };
        let pairs = (0..slots.len()).map(|k| (k, Some(k))).collect();
        Ok(Self {
            data: Depths::Frames {
                files,
                slots,
                meta,
                shown,
            },
            pred: Some(pred_r),
            pairs,
        })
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
