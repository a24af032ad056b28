//! What a checkpoint records about its network and its training: architecture, classes, input
//! preparation, the settings it was trained with and its epoch history (`config.json`).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use dataset::{Camera, Intrinsics};

use crate::model::Arch;
use crate::optim::Optimiser;
use crate::prepare::{Normalisation, Prep};

/// Everything needed to rebuild the network and prepare its inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    pub format: String,
    pub arch: Arch,
    /// Class names in id order (must equal `dataset::CLASSES`).
    pub classes: Vec<String>,
    /// Image size of the training files (full resolution).
    pub width: usize,
    pub height: usize,
    /// The training files' camera at their full resolution (from their metadata). `None` in
    /// checkpoints from before it was recorded: [`ModelConfig::camera`] then assumes Kinect v1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<Camera>,
    /// Network input scale (0.25: 640×480 files are seen at 160×120).
    pub scale: f32,
    pub factor: usize,
    pub normalisation: Normalisation,
    pub parameters: usize,
    pub training: Settings,
    pub epochs_done: usize,
    pub steps_done: u64,
    pub history: Vec<EpochReport>,
    /// The training files.
    pub data: Vec<PathBuf>,
}

impl ModelConfig {
    pub fn prep(&self) -> Prep {
        Prep {
            factor: self.factor,
            norm: self.normalisation,
        }
    }

    /// The camera the model was trained for: the recorded one, else (older checkpoints) the
    /// Kinect v1 camera at the recorded width×height.
    pub fn camera(&self) -> Camera {
        self.camera.unwrap_or_else(|| {
            Camera::new(
                self.width,
                self.height,
                Intrinsics::kinect(self.width, self.height),
                self.normalisation.max_depth,
            )
        })
    }

    /// Focal lengths (px) of one network input pixel: the training camera's over the factor.
    pub fn net_focal(&self) -> (f64, f64) {
        let c = self.camera();
        (c.fx / self.factor as f64, c.fy / self.factor as f64)
    }
}

/// Training settings stored in the checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    pub optimiser: Optimiser,
    /// Steps of linear learning-rate warm-up (0: none).
    pub warmup_steps: u64,
    pub batch: usize,
    pub epochs: usize,
    pub seed: u64,
    /// Median-frequency class weights, when enabled.
    pub class_weights: Option<Vec<f32>>,
    /// Mirror half the training samples left to right (labels swap sides), drawn per epoch.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub mirror: bool,
    /// Trained on samples drawn on the fly (`fcn train --online`), from these settings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub online: Option<crate::online::OnlineSettings>,
}

/// One epoch's numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochReport {
    pub epoch: usize,
    pub steps: u64,
    pub train_loss: f64,
    pub images_per_s: f64,
    pub val_pixel_accuracy: Option<f64>,
    pub val_mean_class_accuracy: Option<f64>,
    pub val_mean_iou: Option<f64>,
    /// Person-vs-background IoU on the validation data.
    #[serde(default)]
    pub val_person_iou: Option<f64>,
    /// Learning rate at the epoch's end (a resume may lower it).
    #[serde(default)]
    pub lr: Option<f64>,
    /// The training files of this epoch (when they differ from the run's first `data`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data: Option<Vec<std::path::PathBuf>>,
    /// The input scale of this epoch (when a resume changed it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f32>,
    /// Online runs: seconds the generator spent drawing this epoch's samples (beside the
    /// optimiser), and seconds the optimiser waited for a batch.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generation_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data_wait_s: Option<f64>,
}
