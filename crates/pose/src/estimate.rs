//! Whole-file pose estimation: every frame of a source to a skeleton, written as JSON.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::cloud::CloudParams;
use crate::error::{Error, Result};
use crate::fit::{fit_parts, FitParams, PartPose};
use crate::source::{shown, Source};

/// Settings of the whole stage.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Options {
    pub cloud: CloudParams,
    pub fit: FitParams,
    /// Visit at most this many frames (quick looks at big sets).
    pub limit: Option<usize>,
}

/// Skeleton of one sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SamplePoses {
    /// Position in the data file.
    pub slot: usize,
    /// Global index in the set.
    pub index: u64,
    /// Parts 1..=12 in order.
    pub parts: Vec<PartPose>,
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
    pub fn write(&self, path: &Path) -> Result<()> {
        let s = serde_json::to_string_pretty(self).map_err(|source| Error::Json {
            path: path.into(),
            source,
        })?;
        std::fs::write(path, s).map_err(Error::io(path))
    }

    pub fn read(path: &Path) -> Result<Self> {
        let s = std::fs::read_to_string(path).map_err(Error::io(path))?;
        serde_json::from_str(&s).map_err(|source| Error::Json {
            path: PathBuf::from(path),
            source,
        })
    }
}

/// Calls `f` with every visited frame's skeleton (and its truth), in file order.
pub fn for_each_frame(
    src: &Source,
    opts: &Options,
    mut f: impl FnMut(&crate::source::Loaded, crate::fit::Skeleton) -> Result<()>,
) -> Result<()> {
    let n = opts.limit.map_or(src.len(), |l| l.min(src.len()));
    for k in 0..n {
        let frame = src.load(k)?;
        let clouds = frame.clouds(src.meta(), &opts.cloud)?;
        let skel = fit_parts(&clouds, &opts.fit);
        f(&frame, skel)?;
    }
    Ok(())
}

/// Estimates the skeleton of every sample of `data` (with `pred`'s masks when given).
pub fn estimate_file(data: &Path, pred: Option<&Path>, opts: &Options) -> Result<PoseFile> {
    estimate_source(&Source::open(data, pred)?, opts)
}

/// Every frame of an open source (a samples file, or real frames with their predictions).
pub fn estimate_source(src: &Source, opts: &Options) -> Result<PoseFile> {
    let mut samples = Vec::new();
    for_each_frame(src, opts, |fr, skel| {
        samples.push(SamplePoses {
            slot: fr.slot,
            index: fr.index,
            parts: skel.parts,
        });
        Ok(())
    })?;
    Ok(PoseFile {
        data: shown(src.data_path()),
        pred: src.pred_path().map(shown),
        masks: src.masks().into(),
        frame: "opencv camera: x right, y down, z forward; metres".into(),
        intrinsics: src.meta().intrinsics.as_array(),
        options: *opts,
        samples,
    })
}
