//! The command line of `raycast-gen`: flags only; `main.rs` turns them into library calls.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use dataset::Compression;

/// Ray-cast synthetic depth images of a posed MakeHuman body, with per-pixel body-part labels
/// (13 classes, thesis Table 3.1) and 3D ground truth, straight into HDF5.
///
/// Examples:
///   raycast-gen --set 2 --n 100000 --out set2.h5
///   raycast-gen --set 1 --n 1000 --width 160 --height 120 --out small.h5
///   raycast-gen preview set2.h5 --index 0..8 --out previews/
///   raycast-gen merge shard-*.h5 --out set2.h5
///   raycast-gen merge --virtual shard-*.h5 --out set2.h5   (maps the shards, copies nothing)
///
/// On Slurm job arrays --shard defaults to SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT.
#[derive(Parser)]
#[command(version, args_conflicts_with_subcommands = true, verbatim_doc_comment)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub generate: GenerateArgs,
}

#[derive(Subcommand)]
pub enum Command {
    /// Write PNG previews (labels in Table 3.1 colours | colour-mapped depth) of samples.
    Preview {
        /// A complete HDF5 file written by raycast-gen.
        data: PathBuf,
        /// Sample range, "A..B" (end exclusive) or a single index.
        #[arg(long, default_value = "0..8")]
        index: String,
        #[arg(long, default_value = "previews")]
        out: PathBuf,
    },
    /// Join shard files of one set into a single file (a copy, ordered by sample index; --virtual maps them in place).
    Merge {
        /// Shard files (complete, same set, seed and camera).
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        force: bool,
        #[arg(long, default_value = "gzip1")]
        compression: Compression,
        /// Write HDF5 virtual datasets over the shards instead of copying them: instant at any
        /// size, read by every stage and by h5py, but the shards must stay beside it (they are
        /// named relative to --out's folder; readers refuse the file if one is missing).
        #[arg(long = "virtual", conflicts_with = "compression")]
        virtual_: bool,
    },
    /// Pose and shape random bodies and write pictures of them: labels rendered from the front
    /// (PNG) and the posed meshes coloured by part (PLY). Also prints the pose rejection rate.
    Body {
        #[arg(long, default_value_t = 8)]
        n: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// "random" or "t-pose", "rest", or an MPFB pose JSON file.
        #[arg(long, default_value = "random")]
        pose: String,
        #[arg(long, default_value = "bodies")]
        out: PathBuf,
        #[command(flatten)]
        human: HumanArgs,
    },
    /// Release-mode benchmark: poses/s (sample + skin + intersection check) and whole-sample
    /// generation (images/s, Mrays/s) with HDF5 writing, at 640×480 by default.
    Bench {
        /// The set to measure (1–4 or a preset name).
        #[arg(long, default_value = "2")]
        set: String,
        /// A second preset measured in the same run, for the ratio (none: "-").
        #[arg(long, default_value = "room")]
        versus: String,
        #[arg(long, default_value_t = 300)]
        n: usize,
        #[arg(long, default_value_t = 640)]
        width: usize,
        #[arg(long, default_value_t = 480)]
        height: usize,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        #[arg(long, default_value = "gzip1")]
        compression: Compression,
        /// Repetitions; medians are reported.
        #[arg(long, default_value_t = 3)]
        repeat: usize,
    },
    /// Check a file without changing it: every sample marked done must have its images stored,
    /// readable and matching its digest. Exits 1 if any does not (`--resume` rewrites those).
    Verify {
        /// Files to check (complete or interrupted).
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
}

#[derive(Args, Clone)]
pub struct HumanArgs {
    /// A skinned glTF 2.0 human (.glb/.gltf) instead of the embedded MakeHuman model.
    #[arg(long)]
    pub human: Option<PathBuf>,
    /// A TOML bone -> part table for --human (see crates/raycast-gen/src/human/parts.rs).
    #[arg(long)]
    pub parts: Option<PathBuf>,
}

#[derive(Args)]
pub struct GenerateArgs {
    /// Data-set preset: 1 (facing, no clutter), 2 (±15° yaw, 3–5 clutter objects),
    /// 3 (global rotation + occluder), 4 (global rotation + 10–30 clutter objects),
    /// room (standing in a furnished room, mounted Kinect v1), room-tof (the same, ToF sensor),
    /// room-people (1–5 people, often in groups).
    #[arg(long, default_value = "1")]
    pub set: String,
    /// Sensor model, overriding the set's: ideal, kinect-v1 or tof.
    #[arg(long)]
    pub sensor: Option<raycast_gen::sensor::SensorKind>,
    /// A custom set definition (TOML, same fields as the presets; see README). Overrides --set.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Number of samples in the whole set (all shards together).
    #[arg(long, default_value_t = 100)]
    pub n: usize,
    /// Output HDF5 file.
    #[arg(long, default_value = "out.h5")]
    pub out: PathBuf,
    /// Global seed: sample i depends only on (seed, i, set).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Image width (intrinsics scale with it; default 640).
    #[arg(long)]
    pub width: Option<usize>,
    /// Image height (default 480).
    #[arg(long)]
    pub height: Option<usize>,
    /// Write shard I of N ("I/N", 0-based). Default: from SLURM_ARRAY_TASK_ID and
    /// SLURM_ARRAY_TASK_COUNT when set, else the whole set.
    #[arg(long)]
    pub shard: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print the set definition (the preset or --config, after --sensor, --width and
    /// --height) as TOML and exit: a starting point for a custom set's --config.
    #[arg(long)]
    pub print_config: bool,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
    /// Continue an interrupted run of the same settings: checks every sample marked done
    /// against its digest, rewrites damaged ones, and writes the missing ones (gives the same
    /// file an uninterrupted run would).
    #[arg(long)]
    pub resume: bool,
    /// Chunk compression: gzip1 (readable everywhere), lzf (faster, h5py only) or none.
    #[arg(long, default_value = "gzip1")]
    pub compression: Compression,
    #[command(flatten)]
    pub human: HumanArgs,
}
