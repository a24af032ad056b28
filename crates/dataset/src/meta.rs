//! File-level metadata: image size, intrinsics, depth range, set definition, provenance.

use serde::{Deserialize, Serialize};

pub use crate::camera::{Camera, Intrinsics};

/// Value of the `format` attribute; bumped whenever the layout changes.
pub const FORMAT: &str = "depthseg-2";
/// Earlier formats this build recognises, to name them when it refuses them.
pub const OLDER_FORMATS: [(&str, &str); 1] = [(
    "depthseg-1",
    "one person per sample, no instance map; written before version 0.2",
)];

/// What a file holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Generated samples: depth, labels and ground truth.
    Samples,
    /// Predicted labels for the samples of another file.
    Predictions,
    /// Depth frames from a real camera: depth only, no labels and no ground truth.
    Frames,
}

impl Kind {
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::Samples => "samples",
            Kind::Predictions => "predictions",
            Kind::Frames => "frames",
        }
    }
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "samples" => Some(Kind::Samples),
            "predictions" => Some(Kind::Predictions),
            "frames" => Some(Kind::Frames),
            _ => None,
        }
    }
}

/// Chunk filter for the image datasets. Measured in the raycast-gen benchmark (see README).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Compression {
    None,
    /// Byte shuffle + deflate level 1: readable by every HDF5 build (h5py, h5dump).
    #[default]
    Gzip1,
    /// Byte shuffle + LZF: faster, readable by h5py (bundled filter) but not plain h5dump.
    Lzf,
}

impl std::str::FromStr for Compression {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(Self::None),
            "gzip1" | "gzip" => Ok(Self::Gzip1),
            "lzf" => Ok(Self::Lzf),
            _ => Err(format!("unknown compression '{s}' (none, gzip1, lzf)")),
        }
    }
}

/// Everything a file says about itself, besides its per-sample datasets.
#[derive(Debug, Clone, PartialEq)]
pub struct Meta {
    pub kind: Kind,
    /// Number of samples the file holds (fixed at creation).
    pub len: usize,
    pub width: usize,
    pub height: usize,
    pub intrinsics: Intrinsics,
    /// Depth written where no surface was hit or beyond (thesis §3.2: 10 m).
    pub max_depth: f32,
    pub joint_names: Vec<String>,
    pub shape_names: Vec<String>,
    /// Most people one sample can hold (the `P` of the per-person datasets); 1 for sets 1–4.
    pub max_people: usize,
    /// The set definition that generated the samples, as JSON.
    pub set_json: String,
    /// Generator name and version, e.g. "raycast-gen 0.1.0".
    pub generator: String,
    pub global_seed: u64,
    /// For prediction files: the samples file they were predicted from.
    pub source: String,
}

impl Meta {
    pub fn pixels(&self) -> usize {
        self.width * self.height
    }

    /// The camera the file's images were taken with.
    pub fn camera(&self) -> Camera {
        Camera::new(self.width, self.height, self.intrinsics, self.max_depth)
    }
}
