//! `pose`: estimate, score and export pose skeletons from a samples file (and predicted masks).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use pose::cloud::CloudParams;
use pose::export::PlyFormat;
use pose::source::Source;
use pose::{FitParams, Method, Options};

#[derive(Parser)]
#[command(
    version,
    about = "Body-part masks + depth -> labelled point clouds -> pose skeleton (thesis ch. 5)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Args)]
struct Common {
    /// Samples file (depth and ground truth).
    #[arg(long, required_unless_present = "input", conflicts_with = "input")]
    data: Option<PathBuf>,
    /// Real depth frames instead (16-bit PNGs in millimetres, organised PCDs, HDF5; files,
    /// folders, globs): segmented with --model, or read with the masks of --pred.
    #[arg(long, num_args = 1..)]
    input: Vec<PathBuf>,
    /// Predictions file (fcn output) whose labels replace the ground-truth masks; with
    /// --input, the one `fcn predict --input` wrote for the same inputs.
    #[arg(long)]
    pred: Option<PathBuf>,
    /// With --input and no --pred: the fcn checkpoint that segments the frames (default: the
    /// shipped model, assets/models/room-skip).
    #[arg(long, conflicts_with = "pred")]
    model: Option<PathBuf>,
    #[command(flatten)]
    frames: depthseg::cli::FrameArgs,
    /// Centre/axis estimator: surface (robust, then each centre moved from the visible surface
    /// onto the part's axis, and limb and torso centres leaned on their joints), robust (reweighted MCD of the visible points) or plain (the
    /// thesis' mean and PCA).
    #[arg(long, default_value = "surface")]
    method: Method,
    /// Parts with fewer points are reported missing.
    #[arg(long, default_value_t = FitParams::robust().min_points)]
    min_points: usize,
    /// Drop points within this many metres of the file's max_depth (§5.1).
    #[arg(long, default_value_t = CloudParams::default().trim_margin)]
    trim_margin: f32,
    /// Visit at most this many samples.
    #[arg(long)]
    limit: Option<usize>,
    /// Where the joints are put: `mesh` (the project's own: the body model's joint centres),
    /// `kinect-sdk` (the Kinect SDK v1 skeleton's: one fixed offset per joint in the body's frame,
    /// crates/pose/data/kinect-sdk.json), or the path of such a file (`pose convention`).
    #[arg(long, default_value = "mesh", value_name = "mesh|kinect-sdk|FILE")]
    joints: String,
}

impl Common {
    /// The frames to fit: a samples file (with --pred's masks when given), or real frames with
    /// their predictions, segmenting them into `masks` first when no --pred names them.
    fn source(&self, masks: &Path) -> anyhow::Result<Source> {
        let Some(data) = &self.data else {
            // Frames the segmentation could not take, with its reasons: the pose stage skips
            // them too and says why.
            let (pred, failed) = match &self.pred {
                Some(p) => (p.clone(), Vec::new()),
                None => {
                    let cfg = self.frames.config(
                        self.model.clone(),
                        self.input.clone(),
                        masks.to_path_buf(),
                        true,
                    )?;
                    let r = fcn::infer::predict_frames(&cfg, &fcn::device(fcn::DeviceKind::Cpu)?)?;
                    eprintln!(
                        "segmented {} frames -> {}",
                        r.frames,
                        r.predictions.display()
                    );
                    (r.predictions, r.failed)
                }
            };
            return Ok(Source::frames(
                &self.input,
                &pred,
                self.frames.png_units_per_metre,
                &failed,
            )?);
        };
        Ok(Source::open(data, self.pred.as_deref())?)
    }

    /// Raw flags to the library's validated options.
    fn options(&self) -> anyhow::Result<Options> {
        anyhow::ensure!(self.min_points >= 1, "--min-points must be at least 1");
        anyhow::ensure!(
            self.trim_margin >= 0.0,
            "--trim-margin must not be negative"
        );
        let fit = FitParams {
            min_points: self.min_points,
            ..FitParams::with_method(self.method)
        };
        let cloud = CloudParams {
            trim_margin: self.trim_margin,
            ..CloudParams::default()
        };
        Ok(Options {
            cloud,
            fit,
            limit: self.limit,
            joints: pose::joints::Convention::parse(&self.joints)?,
            ..Options::default()
        })
    }
}

#[derive(Subcommand)]
enum Cmd {
    /// Fit every sample's skeleton and write them as JSON.
    ///
    /// With --input, a frame that cannot be read or segmented does not stop the run: every
    /// other frame is estimated, each failed one is named on stderr with its reason and in the
    /// JSON's `failed` list, and the exit code is 3 (0: all done; 2: refused). The JSON is
    /// written under a temporary name and renamed into place once whole.
    Estimate {
        #[command(flatten)]
        common: Common,
        #[arg(long)]
        out: PathBuf,
    },
    /// Score skeletons against ground truth: per-part centre and axis errors, and per-joint
    /// average precision at 0.1 m as Kinect's joints are scored (hidden joints are not misses;
    /// the last column and line count them as misses too).
    Score {
        #[command(flatten)]
        common: Common,
        /// Print the report as JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Release-mode latency of one frame through the network and the pose stage (per-stage
    /// medians; a camera delivers a frame every 33 ms).
    Bench {
        /// A real frame: a PCD or HDF5 frame with its intrinsics, or a 16-bit PNG with
        /// --intrinsics.
        #[arg(long, default_value = "../shared/real/five_people.pcd")]
        input: PathBuf,
        /// fx,fy,cx,cy of a PNG --input, in pixels.
        #[arg(long)]
        intrinsics: Option<String>,
        /// Model directory (default: the shipped model).
        #[arg(long)]
        model: Option<PathBuf>,
        #[arg(long, default_value_t = 20)]
        repeat: usize,
        /// One network pass per frame (the live, camera-rate setting) instead of averaging it
        /// with its mirror image, as `pose estimate` does by default.
        #[arg(long)]
        no_mirror: bool,
    },
    /// Recompute the joints' measured constants (the surface fit's residual offsets and the limb
    /// centres' shares) from calibration files and write the table that
    /// crates/pose/src/joints/constants.rs would hold; prints the lines that differ from this
    /// build's table. tools/pose-calibration.sh makes the seeded files and runs it.
    Calibrate {
        /// A calibration row: a samples file (ground-truth masks), or DATA:PRED for the masks of
        /// a predictions file of it. Give each row once.
        #[arg(long, required = true, num_args = 1..)]
        row: Vec<String>,
        /// Where to write the recomputed table.
        #[arg(long)]
        out: PathBuf,
    },
    /// Fit a joint convention: one offset per joint, in the body's frame, that carries this
    /// project's joints onto another skeleton's (the median over the frames of POSES, estimated
    /// with `--joints mesh`, of truth minus estimate, errors over 0.3 m left out). The result is
    /// what `--joints FILE` reads; crates/pose/data/kinect-sdk.json was fitted this way on
    /// ../shared/real/utd-dev.
    Convention {
        /// Poses written by `pose estimate` (the project's own convention).
        #[arg(long)]
        poses: PathBuf,
        /// The other skeleton: JSON `{"entries": [{"joints": {NAME: [x, y, z]}, "subject": N}]}`,
        /// one entry per sample of POSES, the same camera frame and metres.
        #[arg(long)]
        truth: PathBuf,
        /// Fit on these subjects' frames only (comma-separated; all when absent).
        #[arg(long, value_delimiter = ',')]
        subjects: Option<Vec<i64>>,
        /// The convention's name, stored in the file.
        #[arg(long, default_value = "kinect-sdk")]
        name: String,
        #[arg(long)]
        out: PathBuf,
    },
    /// Write one sample's cloud (PLY, PCD), skeleton (PLY, JSON) and pictures (PNG: the parts' axes over the labels, the joints over the depth)
    Export {
        #[command(flatten)]
        common: Common,
        /// Position of the sample in the data file (0-based).
        #[arg(long, default_value_t = 0)]
        index: usize,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Write PLY as ASCII instead of binary little-endian.
        #[arg(long)]
        ascii: bool,
    },
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.cmd {
        Cmd::Estimate { common, out } => {
            let src = common.source(&out.with_extension("masks"))?;
            let w = pose::estimate::estimate_to_file(&src, &common.options()?, &out)?;
            eprintln!(
                "{}: {} samples, {} people, {} missing parts",
                out.display(),
                w.samples,
                w.people,
                w.missing_parts
            );
            depthseg::cli::exit::some_failed(&w.failed, w.samples, &out)?;
        }
        Cmd::Score { common, json } => {
            let Some(data) = &common.data else {
                anyhow::bail!(pose::Error::Input {
                    context: "--input".into(),
                    why: "real frames carry no ground truth to score against; pose score takes a samples file (--data)".into(),
                });
            };
            let report = pose::score_file(data, common.pred.as_deref(), &common.options()?)?;
            if json {
                depthseg::outln!("{}", serde_json::to_string_pretty(&report)?)?;
            } else {
                depthseg::out!("{report}")?;
            }
        }
        Cmd::Bench {
            input,
            intrinsics,
            model,
            repeat,
            no_mirror,
        } => {
            let k = match intrinsics
                .as_deref()
                .map(fcn::infer::CameraHint::parse_intrinsics)
            {
                Some(Ok(fcn::infer::CameraHint::Intrinsics(k))) => Some(k),
                Some(Err(e)) => return Err(e.into()),
                _ => None,
            };
            depthseg::out!(
                "{}",
                depthseg::frame_latency::frame_latency(
                    &input,
                    model.as_deref(),
                    k,
                    repeat,
                    !no_mirror
                )?
            )?;
        }
        Cmd::Calibrate { row, out } => {
            use pose::joints::calibrate;
            let rows: Vec<calibrate::Row> = row
                .iter()
                .map(|r| match r.split_once(':') {
                    Some((d, p)) => calibrate::Row {
                        data: d.into(),
                        pred: Some(p.into()),
                    },
                    None => calibrate::Row {
                        data: r.into(),
                        pred: None,
                    },
                })
                .collect();
            let m = calibrate::measure(&rows, &Options::default())?;
            let (want, have) = (
                calibrate::render(&m),
                calibrate::render(&calibrate::Measured::current()),
            );
            std::fs::write(&out, &want).with_context(|| format!("writing {}", out.display()))?;
            let mut differ = 0;
            for (a, b) in have.lines().zip(want.lines()) {
                if a != b {
                    differ += 1;
                    depthseg::outln!("- {a}\n+ {b}")?;
                }
            }
            depthseg::outln!(
                "{differ} lines differ from this build's table; the recomputed table is in {}",
                out.display()
            )?;
        }
        Cmd::Convention {
            poses,
            truth,
            subjects,
            name,
            out,
        } => {
            use pose::joints::convention::{self, TruthFile};
            let fitted_by = std::env::args()
                .skip(1)
                .fold(String::from("pose"), |s, a| s + " " + &a);
            let f = convention::fit(
                &pose::PoseFile::read(&poses)?,
                &TruthFile::read(&truth)?,
                subjects.as_deref(),
                &name,
                &fitted_by,
                &truth.display().to_string(),
            )?;
            f.write(&out)?;
            for j in &f.joints {
                let [u, l, fw] = j.up_left_forward.map(|v| v * 1e3);
                depthseg::outln!(
                    "{:15} up {u:+5.0} mm  left {l:+5.0} mm  forward {fw:+5.0} mm  ({} frames)",
                    j.name,
                    j.frames
                )?;
            }
            depthseg::outln!("{} frames -> {}", f.frames, out.display())?;
        }
        Cmd::Export {
            common,
            index,
            out,
            ascii,
        } => {
            let fmt = if ascii {
                PlyFormat::Ascii
            } else {
                PlyFormat::BinaryLittleEndian
            };
            let src = common.source(&out.join("masks"))?;
            let paths = pose::export::export_source(&src, index, &out, &common.options()?, fmt)
                .with_context(|| format!("exporting sample {index}"))?;
            for p in paths {
                depthseg::outln!("{}", p.display())?;
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    depthseg::cli::hdf5_probe::install();
    // The network's buffers come and go every frame: keep freed memory instead of faulting
    // fresh pages in again, as `fcn` does.
    fcn::ops::tune_allocator();
    depthseg::cli::exit::finish::<pose::Error>(run(Cli::parse()))
}
