//! `pose`: estimate, score and export pose skeletons from a samples file (and predicted masks).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use pose::cloud::CloudParams;
use pose::export::PlyFormat;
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
    #[arg(long)]
    data: PathBuf,
    /// Predictions file (fcn output) whose labels replace the ground-truth masks.
    #[arg(long)]
    pred: Option<PathBuf>,
    /// Centre/axis estimator: robust (reweighted MCD) or plain (the thesis' mean and PCA).
    #[arg(long, default_value = "robust")]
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
}

impl Common {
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
        })
    }
}

#[derive(Subcommand)]
enum Cmd {
    /// Fit every sample's skeleton and write them as JSON.
    Estimate {
        #[command(flatten)]
        common: Common,
        #[arg(long)]
        out: PathBuf,
    },
    /// Score skeletons against ground truth: per-part table and summary.
    Score {
        #[command(flatten)]
        common: Common,
        /// Print the report as JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Write one sample's cloud (PLY, PCD), skeleton (PLY, JSON) and overlay (PNG).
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
            let poses =
                pose::estimate_file(&common.data, common.pred.as_deref(), &common.options()?)?;
            poses.write(&out)?;
            let missing: usize = poses
                .samples
                .iter()
                .map(|s| s.parts.iter().filter(|p| p.missing).count())
                .sum();
            eprintln!(
                "{}: {} samples, {missing} missing parts",
                out.display(),
                poses.samples.len()
            );
        }
        Cmd::Score { common, json } => {
            let report =
                pose::score_file(&common.data, common.pred.as_deref(), &common.options()?)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{report}");
            }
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
            let paths = pose::export::export_sample(
                &common.data,
                common.pred.as_deref(),
                index,
                &out,
                &common.options()?,
                fmt,
            )
            .with_context(|| format!("exporting sample {index}"))?;
            for p in paths {
                println!("{}", p.display());
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    dataset::exit::finish::<pose::Error>(run(Cli::parse()))
}
