//! Whole-file pose estimation: every frame of a source to a skeleton, written as JSON.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use dataset::frames::FrameFailure;
use dataset::{Intrinsics, Kind, Meta};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::cloud::CloudParams;
use crate::error::{Error, Result};
use crate::fit::{fit_parts, FitParams, Method, PartPose, Skeleton};
use crate::joints::{drop_unseen_guesses, estimate_joints, finish_surface_fit, Convention, Joint};
use crate::persons::{Person, SplitParams};
use crate::source::{shown, Loaded, Source};

/// Settings of the whole stage.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Options {
    pub cloud: CloudParams,
    pub fit: FitParams,
    /// How predicted masks are split into people.
    #[serde(default)]
    pub split: SplitParams,
    /// Visit at most this many frames (quick looks at big sets).
    pub limit: Option<usize>,
    /// Where the joints are put (the project's own convention by default).
    #[serde(default)]
    pub joints: Convention,
}

/// One person's skeleton in a sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PersonPoses {
    /// The ground-truth person (instance id − 1) this is, where the data says.
    pub truth: Option<usize>,
    /// Labelled pixels of this person.
    pub pixels: usize,
    /// Parts 1..=12 in order.
    pub parts: Vec<PartPose>,
    /// The joints of [`crate::joints::JOINTS`], in order.
    #[serde(default)]
    pub joints: Vec<Joint>,
}

/// Skeletons of one sample, one per person found (largest first, or in instance order).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SamplePoses {
    /// Position in the data file.
    pub slot: usize,
    /// Global index in the set.
    pub index: u64,
    pub people: Vec<PersonPoses>,
}

/// A person found in a frame and their skeleton.
#[derive(Debug, Clone, PartialEq)]
pub struct Found {
    pub person: Person,
    pub skeleton: Skeleton,
    pub joints: Vec<Joint>,
}

impl Found {
    pub fn poses(&self) -> PersonPoses {
        PersonPoses {
            truth: self.person.truth,
            pixels: self.person.pixels.len(),
            parts: self.skeleton.parts.clone(),
            joints: self.joints.clone(),
        }
    }
}

/// Every person of a loaded frame with their skeleton.
pub fn people_of(src: &Source, fr: &Loaded, opts: &Options) -> Result<Vec<Found>> {
    let truth_masks = src.pred_path().is_none() && !src.is_frames();
    skeletons(fr, src.meta(), truth_masks, opts)
}

/// Every person of one frame held in memory with their skeleton, as `pose estimate` finds
/// them in a real frame: `label` (class ids, e.g. a prediction) split into people by depth,
/// each fitted. `depth` is in metres (0: no reading), row-major `width`×`height`, taken with
/// intrinsics `k`; depths of `max_depth` and beyond hold no one (the model's normalisation
/// depth for predicted labels, as in fcn's predictions files).
#[allow(clippy::too_many_arguments)]
pub fn people_in_frame(
    depth: &[f32],
    label: &[u8],
    width: usize,
    height: usize,
    k: &Intrinsics,
    max_depth: f32,
    opts: &Options,
) -> Result<Vec<Found>> {
    let px = width * height;
    if depth.len() != px || label.len() != px {
        return Err(Error::input(
            "frame",
            format!(
                "depth holds {} and labels {} pixels, but {width}×{height} is {px}",
                depth.len(),
                label.len()
            ),
        ));
    }
    let meta = Meta {
        kind: Kind::Frames,
        len: 1,
        width,
        height,
        intrinsics: *k,
        max_depth,
        joint_names: Vec::new(),
        shape_names: Vec::new(),
        max_people: 0,
        set_json: "{}".into(),
        generator: String::new(),
        global_seed: 0,
        source: String::new(),
    };
    let frame = Loaded {
        slot: 0,
        index: 0,
        depth: depth.to_vec(),
        label: label.to_vec(),
        instance: None,
        truth: Default::default(),
        context: "frame".into(),
    };
    skeletons(&frame, &meta, false, opts)
}

/// The people of `fr` (by its instance map where `truth_masks`, else split by depth), each
/// with their skeleton and joints.
fn skeletons(fr: &Loaded, meta: &Meta, truth_masks: bool, opts: &Options) -> Result<Vec<Found>> {
    fr.people(meta, truth_masks, &opts.split)
        .into_par_iter()
        .map(|person| {
            let clouds = fr.person_clouds(meta, &person, &opts.cloud)?;
            let mut skeleton = fit_parts(&clouds, &opts.fit);
            let mut joints = estimate_joints(&clouds, &skeleton);
            if opts.fit.method == Method::Surface {
                finish_surface_fit(&mut skeleton, &mut joints);
            }
            opts.joints.apply(&skeleton, &mut joints);
            drop_unseen_guesses(&mut joints, &meta.intrinsics, meta.width, meta.height);
            Ok(Found {
                joints,
                skeleton,
                person,
            })
        })
        .collect()
}

/// Contents of `poses.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseFile {
    pub data: String,
    pub pred: Option<String>,
    /// "ground truth" or "predicted".
    pub masks: String,
    /// Camera frame of every position: OpenCV (x right, y down, z forward), metres.
    pub frame: String,
    /// fx, fy, cx, cy in pixels.
    pub intrinsics: [f64; 4],
    pub options: Options,
    pub samples: Vec<SamplePoses>,
}

impl PoseFile {
    /// Writes the JSON whole: under a temporary name, synced and renamed over `path`
    /// ([`dataset::atomic`]), so a killed run leaves the old file or the new one.
    pub fn write(&self, path: &Path) -> Result<()> {
        let s = serde_json::to_string_pretty(self).map_err(Error::io(path))?;
        dataset::atomic::write(path, s.as_bytes()).map_err(Error::io(path))
    }

    /// Reads a `poses.json` (its `failed` list, where it has one, is left out).
    pub fn read(path: &Path) -> Result<Self> {
        let s = std::fs::read_to_string(path).map_err(Error::io(path))?;
        serde_json::from_str(&s).map_err(Error::io(PathBuf::from(path)))
    }
}

/// What [`estimate_source`] found: the poses, and the real frames that could not be estimated.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    pub poses: PoseFile,
    /// Real frames not estimated (unreadable, or without a prediction), each with its path
    /// and reason, in input order; the others are in `poses`. Empty for a samples file.
    pub failed: Vec<FrameFailure>,
}

impl Estimate {
    /// Writes `poses.json` whole, as [`estimate_to_file`] writes it.
    pub fn write(&self, path: &Path) -> Result<()> {
        let mut w = PosesWriter::create(path, &self.poses)?;
        for s in &self.poses.samples {
            w.sample(s)?;
        }
        w.finish(&self.failed)
    }
}

/// `poses.json` written one sample at a time, so that a folder of any length costs the memory
/// of one frame: the [`PoseFile`]'s fields, its `samples` one to a line, and a `failed` list
/// (path, reason, position among the inputs) beside them. Written under a temporary name and
/// renamed over the path when finished ([`dataset::atomic`]): a killed run leaves the old file
/// or the new one.
struct PosesWriter {
    out: std::io::BufWriter<std::fs::File>,
    staged: dataset::atomic::Staged,
    samples: usize,
}

impl PosesWriter {
    fn create(path: &Path, head: &PoseFile) -> Result<Self> {
        let staged = dataset::atomic::Staged::new(path);
        let file = std::fs::File::create(staged.path()).map_err(Error::io(path))?;
        let mut out = std::io::BufWriter::new(file);
        let fields = PoseFile {
            samples: Vec::new(),
            ..head.clone()
        };
        let text = serde_json::to_string_pretty(&fields).map_err(Error::io(path))?;
        // The fields without the empty samples list and the closing brace.
        let open = text
            .strip_suffix("\n}")
            .and_then(|t| t.strip_suffix(",\n  \"samples\": []"))
            .expect("a PoseFile's JSON ends with its samples");
        write!(out, "{open},\n  \"samples\": [").map_err(Error::io(path))?;
        Ok(Self {
            out,
            staged,
            samples: 0,
        })
    }

    fn sample(&mut self, s: &SamplePoses) -> Result<()> {
        let path = self.staged.dest().to_path_buf();
        let sep = if self.samples == 0 { "" } else { "," };
        write!(self.out, "{sep}\n    ").map_err(Error::io(&path))?;
        serde_json::to_writer(&mut self.out, s).map_err(Error::io(&path))?;
        self.samples += 1;
        Ok(())
    }

    fn finish(mut self, failed: &[FrameFailure]) -> Result<()> {
        let path = self.staged.dest().to_path_buf();
        let end = if self.samples == 0 { "" } else { "\n  " };
        write!(self.out, "{end}],\n  \"failed\": ").map_err(Error::io(&path))?;
        serde_json::to_writer(&mut self.out, failed).map_err(Error::io(&path))?;
        writeln!(self.out, "\n}}").map_err(Error::io(&path))?;
        self.out
            .into_inner()
            .map_err(|e| Error::io(&path)(e.into_error()))?;
        self.staged.commit().map_err(Error::io(&path))
    }
}

/// What [`estimate_to_file`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    pub samples: usize,
    pub people: usize,
    /// Parts reported missing over every person.
    pub missing_parts: usize,
    /// As [`Estimate::failed`].
    pub failed: Vec<FrameFailure>,
}

/// As [`estimate_source`], writing each frame's poses to `path` as it is estimated (a
/// `poses.json` as [`Estimate::write`] writes it), so that no more than one frame's poses are
/// held.
pub fn estimate_to_file(src: &Source, opts: &Options, path: &Path) -> Result<Written> {
    let mut w = PosesWriter::create(path, &head(src, opts))?;
    let (mut people, mut missing_parts) = (0, 0);
    let failed = each_frame(src, opts, |s| {
        people += s.people.len();
        missing_parts += s
            .people
            .iter()
            .map(|p| p.parts.iter().filter(|p| p.missing).count())
            .sum::<usize>();
        w.sample(&s)
    })?;
    let samples = w.samples;
    w.finish(&failed)?;
    Ok(Written {
        samples,
        people,
        missing_parts,
        failed,
    })
}

/// Calls `f` with every visited frame and the people found in it, in file order.
pub fn for_each_frame(
    src: &Source,
    opts: &Options,
    mut f: impl FnMut(&Loaded, Vec<Found>) -> Result<()>,
) -> Result<()> {
    let n = opts.limit.map_or(src.len(), |l| l.min(src.len()));
    for k in 0..n {
        let frame = src.load(k)?;
        let found = people_of(src, &frame, opts)?;
        f(&frame, found)?;
    }
    Ok(())
}

/// Estimates the skeleton of every sample of `data` (with `pred`'s masks when given).
pub fn estimate_file(data: &Path, pred: Option<&Path>, opts: &Options) -> Result<PoseFile> {
    Ok(estimate_source(&Source::open(data, pred)?, opts)?.poses)
}

/// Every frame of an open source (a samples file, or real frames with their predictions). A
/// real frame that cannot be read is listed in [`PoseFile::failed`] beside those the source
/// could not pair, and the others are estimated; in a samples file any error stops the run.
pub fn estimate_source(src: &Source, opts: &Options) -> Result<Estimate> {
    let mut samples = Vec::new();
    let failed = each_frame(src, opts, |s| {
        samples.push(s);
        Ok(())
    })?;
    let poses = PoseFile {
        samples,
        ..head(src, opts)
    };
    Ok(Estimate { poses, failed })
}

/// A [`PoseFile`] of `src` and `opts` with no samples yet.
fn head(src: &Source, opts: &Options) -> PoseFile {
    PoseFile {
        data: shown(src.data_path()),
        pred: src.pred_path().map(shown),
        masks: src.masks().into(),
        frame: "opencv camera: x right, y down, z forward; metres".into(),
        intrinsics: src.meta().intrinsics.as_array(),
        options: *opts,
        samples: Vec::new(),
    }
}

/// Calls `f` with every frame's poses in order and returns the frames that failed (as
/// [`Estimate::failed`]).
fn each_frame(
    src: &Source,
    opts: &Options,
    mut f: impl FnMut(SamplePoses) -> Result<()>,
) -> Result<Vec<FrameFailure>> {
    let mut failed = src.failed().to_vec();
    let n = opts.limit.map_or(src.len(), |l| l.min(src.len()));
    for k in 0..n {
        let fr = match src.load(k) {
            Ok(fr) => fr,
            // The frame's file (changed or gone since it was opened); not the predictions file.
            Err(Error::Dataset(
                e @ (dataset::Error::Frame { .. } | dataset::Error::Missing { .. }),
            )) if src.is_frames() => {
                let (path, frame, index) = src.frame_of(k);
                failed.push(FrameFailure::new(&path, frame, index, &e));
                continue;
            }
            Err(e) => return Err(e),
        };
        let found = people_of(src, &fr, opts)?;
        f(SamplePoses {
            slot: fr.slot,
            index: fr.index,
            people: found.iter().map(Found::poses).collect(),
        })?;
    }
    failed.sort_by_key(|f| f.index);
    Ok(failed)
}
