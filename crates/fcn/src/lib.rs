//! A candle fully convolutional network that labels every pixel of a depth image with one of the
//! 13 body-part classes of the thesis (Table 3.1), re-creating its §4 network and training.
//!
//! * [`data`]: files of the HDF5 contract, splits, downscaling, normalisation, prefetching batches.
//! * [`model`]: the `thesis` network (Figure 4.1) and a `skip` variant.
//! * [`train`], [`optim`]: the training loop, Torch7 SGD and AdamW.
//! * [`online`]: training batches drawn by the generator on the fly (`fcn train --online`).
//! * [`eval`]: confusion matrix, per-class table (Tables 6.1–6.4), mean IoU.
//! * [`infer`]: masks (and probabilities) into an HDF5 predictions file, PNG previews.
//! * [`resample`]: frames of other cameras at the model's pixel size, labels mapped back.
//! * [`checkpoint`]: safetensors weights + JSON config.
//! * [`export`]: the network as an ONNX graph.
//! * [`ops`]: the hot CPU operations.
//! * [`bench`]: training and inference throughput.

pub mod adapt;
pub mod bench;
pub mod checkpoint;
pub mod config;
pub mod data;
pub mod device;
pub mod error;
pub mod eval;
pub mod export;
pub mod infer;
pub mod metrics;
pub mod model;
pub mod online;
pub mod ops;
pub mod optim;
pub mod prepare;
pub mod resample;
pub mod train;

pub use device::{device, DeviceKind};
pub use error::{Error, Result};
pub use model::{Arch, Model};
