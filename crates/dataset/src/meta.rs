//! File-level metadata: image size, intrinsics, depth range, set definition, provenance.

use serde::{Deserialize, Serialize};

/// Value of the `format` attribute; bumped whenever the layout changes.
pub const FORMAT: &str = "depthseg-1";

/// Pinhole intrinsics in pixels (OpenCV convention, pixel centres at integer coordinates).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// Kinect-like intrinsics (fx = fy = 525 at 640×480), scaled to `width`×`height`.
    pub fn kinect(width: usize, height: usize) -> Self {
        let s = width as f64 / 640.0;
        let t = height as f64 / 480.0;
        Self {
            fx: 525.0 * s,
            fy: 525.0 * t,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
        }
    }

    /// The same camera at another resolution (pixel centres stay consistent).
    pub fn scaled(&self, from: (usize, usize), to: (usize, usize)) -> Self {
        let sx = to.0 as f64 / from.0 as f64;
        let sy = to.1 as f64 / from.1 as f64;
        Self {
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: (self.cx + 0.5) * sx - 0.5,
            cy: (self.cy + 0.5) * sy - 0.5,
        }
    }

    pub fn as_array(&self) -> [f64; 4] {
        [self.fx, self.fy, self.cx, self.cy]
    }

    /// Direction of the ray through pixel (`u` = column, `v` = row), scaled to z = 1.
    #[inline]
    pub fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        [(u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0]
    }

    /// The camera-frame point pixel (u, v) sees at depth `z` (metres).
    #[inline]
    pub fn back_project(&self, u: f64, v: f64, z: f64) -> [f64; 3] {
        let [x, y, _] = self.ray(u, v);
        [x * z, y * z, z]
    }

    /// Pixel (u, v) of a camera-frame point; `None` at or behind the camera plane.
    #[inline]
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        (p[2] > 1e-9).then(|| {
            [
                self.fx * p[0] / p[2] + self.cx,
                self.fy * p[1] / p[2] + self.cy,
            ]
        })
    }
}

/// The one camera type of every stage: image size, pinhole intrinsics and the depth cap.
/// Serialised flat (`width`, `height`, `fx`, `fy`, `cx`, `cy`, `max_depth`), as set files
/// write it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    pub width: usize,
    pub height: usize,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Ideal depth where nothing is hit, and the cap for anything farther (thesis §3.2).
    pub max_depth: f32,
}

impl Default for Camera {
    /// Kinect v1: 640×480, fx = fy = 525, principal point at the image centre, 10 m cap.
    fn default() -> Self {
        Self::new(640, 480, Intrinsics::kinect(640, 480), 10.0)
    }
}

impl Camera {
    pub fn new(width: usize, height: usize, k: Intrinsics, max_depth: f32) -> Self {
        Self {
            width,
            height,
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            max_depth,
        }
    }

    pub fn intrinsics(&self) -> Intrinsics {
        Intrinsics {
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
        }
    }

    /// The same camera at another resolution (field of view kept).
    pub fn resized(&self, width: usize, height: usize) -> Self {
        let k = self
            .intrinsics()
            .scaled((self.width, self.height), (width, height));
        Self::new(width, height, k, self.max_depth)
    }

    pub fn pixels(&self) -> usize {
        self.width * self.height
    }
}

/// What a file holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Generated samples: depth, labels and ground truth.
    Samples,
    /// Predicted labels for the samples of another file.
    Predictions,
}

impl Kind {
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::Samples => "samples",
            Kind::Predictions => "predictions",
        }
    }
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "samples" => Some(Kind::Samples),
            "predictions" => Some(Kind::Predictions),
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
