//! Pose estimation stage (thesis chapter 5): fuses a body-part mask with its depth image into
//! one point cloud per part, reduces each cloud to a centre and an axis (the pose skeleton), and
//! scores skeletons against the ground truth of a samples file.
//!
//! ```no_run
//! use std::path::Path;
//! let opts = pose::Options::default(); // surface fit, §5.1 depth trim
//! let gt = pose::score::score_file(Path::new("set1.h5"), None, &opts)?;
//! let sys = pose::score::score_file(Path::new("set1.h5"), Some(Path::new("pred.h5")), &opts)?;
//! println!("{gt}\n{sys}");
//! assert!(gt.overall.centre_median_mm.unwrap() < 100.0);
//! # Ok::<(), pose::Error>(())
//! ```

/// Back-projection of a labelled depth image into per-part clouds (eqs 5.1–5.2, §5.1 trim).
pub mod cloud;
/// One error enum whose messages name the file and sample.
mod error;
/// Whole-file estimation and the `poses.json` format.
pub mod estimate;
/// PLY, PCD and PNG output of a frame's cloud and skeleton.
pub mod export;
/// Centre and PCA axis per part (eq 5.3): plain, robust (reweighted MCD), or surface (robust,
/// centres moved from the visible surface onto the axis).
pub mod fit;
/// The fourteen Kinect-style joints from a person's labelled cloud.
pub mod joints;
/// Splits a frame's labelled pixels into people (instance map, or depth continuity): the
/// `people` crate, which fcn shares.
pub use people as persons;
/// Centre and axis errors against ground truth, per part and summarised.
pub mod score;
/// Pairs a samples file with an optional predictions file.
pub mod source;
/// Seeded synthetic cylinders for tests and benches.
pub mod synth;

pub use error::{Error, Result};
pub use estimate::{estimate_file, Options, PoseFile};
pub use fit::{fit_parts, FitParams, Method, Skeleton};
pub use score::{score_file, ScoreReport};
