//! The flags that say how to read real depth frames, shared by `fcn predict --input` and
//! `pose estimate --input`.

use std::path::PathBuf;

use fcn::infer::{CameraHint, FramesConfig};

/// The flags that say how to read real frames, shared by `fcn predict --input` and `pose
/// estimate --input`.
#[derive(Debug, Clone, clap::Args)]
pub struct FrameArgs {
    /// Camera of frames whose file holds no intrinsics (PNGs): kinect-v1, kinect-v2,
    /// azure-kinect, realsense-d435 (nominal values; a calibrated camera: --intrinsics).
    #[arg(long, conflicts_with = "intrinsics")]
    pub camera: Option<String>,
    /// fx,fy,cx,cy in pixels, for frames whose file holds no intrinsics.
    #[arg(long)]
    pub intrinsics: Option<String>,
    /// Units per metre of 16-bit depth PNGs (1000: millimetres; the TUM RGB-D set: 5000).
    #[arg(long, default_value_t = 1000.0)]
    pub png_units_per_metre: f32,
    /// One network pass per frame instead of averaging it with its mirror image: half the
    /// network time, about 1 to 2 points less accurate.
    #[arg(long)]
    pub no_mirror: bool,
    /// Keep every label the network gives. By default only people keep theirs: labels on the
    /// frame's floor (a plane found in the frame) and labelled blobs too small to be a person
    /// (0.5 % of the frame, after joining pieces that touch in 3D) become background.
    #[arg(long)]
    pub raw_labels: bool,
    /// Also drop people that are no plausible body in 3D: shorter than 0.45 m or taller than
    /// 2.6 m, wider than 2.2 m, with no head (unless the image cuts it off or raised arms hide it) or the head below
    /// the torso, or, where the frame shows its floor, floating more than 1.2 m above it.
    #[arg(long, conflicts_with = "raw_labels")]
    pub body_check: bool,
}

impl FrameArgs {
    /// The camera hint the flags give, if any.
    pub fn camera_hint(&self) -> fcn::Result<Option<CameraHint>> {
        Ok(match (&self.camera, &self.intrinsics) {
            (Some(name), _) => Some(CameraHint::preset(name)?),
            (None, Some(k)) => Some(CameraHint::parse_intrinsics(k)?),
            (None, None) => None,
        })
    }

    /// The run of [`fcn::infer::predict_frames`] these flags describe.
    pub fn config(
        &self,
        model: Option<PathBuf>,
        inputs: Vec<PathBuf>,
        out: PathBuf,
        force: bool,
    ) -> fcn::Result<FramesConfig> {
        Ok(FramesConfig {
            model,
            inputs,
            out,
            camera: self.camera_hint()?,
            png_units_per_metre: self.png_units_per_metre,
            force,
            mirror: !self.no_mirror,
            people_only: !self.raw_labels,
            body_check: self.body_check.then(people::BodyCheck::default),
        })
    }
}
