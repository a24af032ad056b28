//! `fcn`'s command line: the subcommands and their flags.

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use depthseg::cli::FrameArgs;
use fcn::{Arch, DeviceKind};

#[derive(Parser)]
#[command(
    name = "fcn",
    version,
    about = "FCN body-part segmentation of depth images (thesis §4)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub cmd: Cmd,
}

#[derive(clap::Args)]
pub struct DeviceArg {
    /// cpu, or cuda (needs a build with `--features cuda`).
    #[arg(long, default_value = "cpu")]
    pub device: DeviceKind,
}

#[derive(Subcommand)]
pub enum Cmd {
    /// Train a network; writes model.safetensors + config.json into --out after every epoch.
    Train {
        /// Samples files (HDF5); several are read as one sequence.
        #[arg(long, required_unless_present = "online", conflicts_with = "online", num_args = 1..)]
        data: Vec<PathBuf>,
        /// Train on samples the generator draws on the fly (a preset or TOML set: --set),
        /// at the training resolution, never the same sample twice; held-out validation
        /// samples from another seed are written once to OUT/online-validation.h5.
        #[arg(long, requires = "set")]
        online: bool,
        /// With --online: the set to draw from (a preset such as 2 or room, or a TOML file).
        #[arg(long)]
        set: Option<String>,
        /// With --online: samples per epoch.
        #[arg(long, default_value_t = 10_000)]
        epoch_size: usize,
        /// With --online: held-out validation samples.
        #[arg(long, default_value_t = 200)]
        val_size: usize,
        /// With --online: the training image size, WxH (default: the set's camera at the
        /// 1/k nearest to 160 pixels wide, e.g. 160x120 for 640×480 sets).
        #[arg(long)]
        size: Option<String>,
        /// With --online: generator threads beside the optimiser.
        #[arg(long, default_value_t = 1)]
        gen_threads: usize,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value = "thesis")]
        arch: Arch,
        #[arg(long, default_value_t = 3)]
        epochs: usize,
        #[arg(long, default_value_t = 8)]
        batch: usize,
        /// Input scale, 1/k (0.25 trains 640×480 files at 160×120). Default: follows the
        /// files, the 1/k that brings their width nearest to 160 network pixels. With --resume:
        /// the checkpoint's scale, or this one from now on (fine-tuning at a finer resolution).
        #[arg(long)]
        scale: Option<f32>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// sgd (thesis: lr 0.1, decay 1e-3, wd 1e-4, momentum 0.5) or adamw (lr 1e-3).
        #[arg(long, default_value = "sgd")]
        optimiser: String,
        /// Override the optimiser's learning rate (with --resume: from now on, e.g. to
        /// fine-tune a model on new data at a lower rate).
        #[arg(long)]
        lr: Option<f64>,
        /// Steps of linear learning-rate warm-up.
        #[arg(long, default_value_t = 100)]
        warmup: u64,
        /// Class weighting in the loss: none (the thesis), median-frequency (all 13 classes;
        /// `--class-weights` alone), or person-balanced (person against background, then part
        /// against part; for room scenes).
        #[arg(long, num_args = 0..=1, default_value = "none", default_missing_value = "median-frequency")]
        class_weights: fcn::data::ClassWeighting,
        /// Train only on samples START..END of --data.
        #[arg(long)]
        train_range: Option<String>,
        /// Validation files (else --val-range of --data, else no validation).
        #[arg(long, num_args = 1..)]
        val_data: Vec<PathBuf>,
        /// Validation samples START..END (of --val-data, or held out of --data).
        #[arg(long)]
        val_range: Option<String>,
        /// Continue the checkpoint in --out up to --epochs (--data may name other files: the
        /// epochs on them are recorded in the history).
        #[arg(long)]
        resume: bool,
        /// Mirror half the training images left to right each epoch, swapping the labels' sides
        /// (recorded in the checkpoint; with --resume it turns mirroring on from now).
        #[arg(long)]
        mirror: bool,
        /// Also keep every epoch's weights in OUT/epoch-N/ (each a model directory for --model).
        #[arg(long)]
        keep_epochs: bool,
        /// Overwrite a checkpoint already in --out.
        #[arg(long)]
        force: bool,
        #[command(flatten)]
        device: DeviceArg,
    },
    /// Evaluate: pixel accuracy, per-class accuracy (Tables 6.1–6.4), mean IoU, confusion matrix.
    ///
    /// Counted on the pixels with a sensor reading (depth > 0): a pixel without one is labelled
    /// background by design, so it is left out and its share reported (ideal sets have none).
    Eval {
        /// Checkpoint directory written by `fcn train` (default: the shipped model,
        /// assets/models/room-skip, embedded in this binary).
        #[arg(long)]
        model: Option<PathBuf>,
        /// Samples files with ground truth (HDF5, the data contract) to evaluate on.
        #[arg(long, required = true, num_args = 1..)]
        data: Vec<PathBuf>,
        /// Only samples START..END.
        #[arg(long)]
        range: Option<String>,
        /// Directory for confusion.csv / confusion.json (default: the model directory; none
        /// for the shipped model).
        #[arg(long)]
        confusion: Option<PathBuf>,
        #[arg(long, default_value_t = 8)]
        batch: usize,
        /// Print the report as JSON instead of the table.
        #[arg(long)]
        json: bool,
        /// One network pass per image instead of averaging it with its mirror image, as
        /// `fcn predict` does by default (training's validation makes one pass).
        #[arg(long)]
        no_mirror: bool,
        /// Score every label the network gives, instead of only the people's, as `fcn
        /// predict --raw-labels` gives them.
        #[arg(long)]
        raw_labels: bool,
        #[command(flatten)]
        device: DeviceArg,
    },
    /// Predict masks: of a samples file (--data; --out is an HDF5 predictions file) or of real
    /// depth frames (--input; --out is a folder: predictions.h5 and per frame
    /// <stem>.labels.png and <stem>.classes.png).
    ///
    /// With --input, a file that cannot be read or predicted does not stop the run: every other
    /// frame is predicted and written, each failed file is named on stderr with its reason, and
    /// the exit code is 3 (0: all done; 2: refused, or no frame could be predicted). Every
    /// output is written under a temporary name and renamed into place once whole.
    Predict {
        /// Checkpoint directory written by `fcn train` (default: the shipped model,
        /// assets/models/room-skip, embedded in this binary).
        #[arg(long)]
        model: Option<PathBuf>,
        /// A samples file (HDF5) of the contract.
        #[arg(long, conflicts_with_all = ["input", "camera", "intrinsics"], required_unless_present = "input")]
        data: Option<PathBuf>,
        /// Depth frames: 16-bit PNGs (millimetres, 0 = no reading), organised PCDs, HDF5
        /// samples files, folders of them, glob patterns ('frames/*.png').
        #[arg(long, num_args = 1..)]
        input: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        frames: FrameArgs,
        /// Also store per-class probabilities (u8, ×255).
        #[arg(long)]
        prob: bool,
        /// Write PNG previews (depth | truth | prediction) here.
        #[arg(long)]
        preview: Option<PathBuf>,
        #[arg(long, default_value_t = 16)]
        preview_count: usize,
        #[arg(long, default_value_t = 8)]
        batch: usize,
        #[arg(long)]
        force: bool,
        #[command(flatten)]
        device: DeviceArg,
    },
    /// Adapt a model to your room: fine-tune it on a few depth frames of the room with nobody
    /// in it (augmented, as background, and with generated people pasted in), then print the
    /// share of pixels called person before and after on frames it did not train on.
    ///
    /// A few seconds of the camera suffice (say 10-30 frames); the run takes minutes on a CPU.
    /// The new model directory works with every --model flag.
    Adapt {
        /// Depth frames of the room with nobody in view (16-bit PNGs, PCDs, HDF5; files,
        /// folders, globs).
        #[arg(long, required = true, num_args = 1..)]
        input: Vec<PathBuf>,
        /// Frames of the same room (nobody in view) to measure on; default: the last third of
        /// --input in name order is kept out of training for this.
        #[arg(long, num_args = 1..)]
        test: Vec<PathBuf>,
        /// The model to adapt (default: the shipped model).
        #[arg(long)]
        model: Option<PathBuf>,
        /// Directory of the adapted model (and its training samples, adapt-samples.h5).
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        frames: FrameArgs,
        /// Augmented copies of the room frames, all background.
        #[arg(long, default_value_t = 240)]
        negatives: usize,
        /// Room frames with a generated person pasted in (keeps the model seeing people).
        #[arg(long, default_value_t = 240)]
        composites: usize,
        /// Generated people with no background at all: keeps the model seeing people in
        /// frames whose background a tool removed (UTD-MHAD, MSR Action3D ship them so).
        #[arg(long, default_value_t = 0)]
        cutouts: usize,
        /// Generated samples of --preset (keeps what the model knew).
        #[arg(long, default_value_t = 960)]
        generated: usize,
        /// The generator preset of the pasted people and the generated samples.
        #[arg(long, default_value = "room-people")]
        preset: String,
        /// More samples files (HDF5, the model's camera) to fine-tune on beside the room's.
        #[arg(long, num_args = 1..)]
        train_with: Vec<PathBuf>,
        /// Also keep every epoch's weights in OUT/epoch-N/.
        #[arg(long)]
        keep_epochs: bool,
        /// Fine-tuning epochs.
        #[arg(long, default_value_t = 2)]
        epochs: usize,
        /// Fine-tuning learning rate.
        #[arg(long, default_value_t = 5e-5)]
        lr: f64,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Overwrite a model already in --out.
        #[arg(long)]
        force: bool,
        #[command(flatten)]
        device: DeviceArg,
    },
    /// Training and inference throughput on synthetic data (build with --release).
    Bench {
        #[arg(long, default_values_t = [Arch::Thesis, Arch::Skip], num_args = 1..)]
        arch: Vec<Arch>,
        /// Timed runs per case (the median is reported).
        #[arg(long, default_value_t = 5)]
        runs: usize,
        /// Skip the slow 640×480 training case.
        #[arg(long)]
        quick: bool,
        /// Use candle's own CPU kernels instead of fcn::ops (for comparison).
        #[arg(long)]
        candle_ops: bool,
        /// 3×3 convolutions by im2col + gemm instead of Winograd F(2×2, 3×3) (for comparison).
        #[arg(long)]
        im2col: bool,
        /// Instead: training from the generator on the fly against training from a file of
        /// the same samples (one epoch of --online-n samples of this set each, alternating).
        #[arg(long)]
        online: Option<String>,
        #[arg(long, default_value_t = 96)]
        online_n: usize,
        /// Generator threads of the online case.
        #[arg(long, default_value_t = 1)]
        gen_threads: usize,
        #[command(flatten)]
        device: DeviceArg,
    },
    /// Export a model's network as an ONNX graph (opset 17), for onnxruntime, TensorRT or
    /// OpenVINO: input `depth` [N,1,H,W] (normalised depth at the model's scale), output
    /// `logits` [N,13,H,W]. The graph's metadata says how a depth frame becomes its input
    /// (docs/deploying.md).
    Export {
        /// Checkpoint directory (default: the shipped model).
        #[arg(long)]
        model: Option<PathBuf>,
        /// The ONNX file to write (replaced whole).
        #[arg(long, value_name = "FILE")]
        onnx: PathBuf,
    },
}
