//! `raycast-gen`: generate data sets of depth images with body-part labels into HDF5.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

use anyhow::{bail, Result};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use dataset::{Compression, Durability};
use raycast_gen::generate::{run, Generator, RunConfig, Shard};
use raycast_gen::human::{HumanModel, PartTable};
use raycast_gen::scene::sets::SetDef;

/// Ray-cast synthetic depth images of a posed MakeHuman body, with per-pixel body-part labels
/// (13 classes, thesis Table 3.1) and 3D ground truth, straight into HDF5.
///
/// Examples:
///   raycast-gen --set 2 --n 100000 --out set2.h5
///   raycast-gen --set 1 --n 1000 --width 160 --height 120 --out small.h5
///   raycast-gen preview set2.h5 --index 0..8 --out previews/
///   raycast-gen merge shard-*.h5 --out set2.h5
///
/// On Slurm job arrays --shard defaults to SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT.
#[derive(Parser)]
#[command(version, args_conflicts_with_subcommands = true, verbatim_doc_comment)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    generate: GenerateArgs,
}

#[derive(Subcommand)]
enum Command {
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
    /// Join shard files of one set into a single file (a copy, ordered by sample index).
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
struct HumanArgs {
    /// A skinned glTF 2.0 human (.glb/.gltf) instead of the embedded MakeHuman model.
    #[arg(long)]
    human: Option<PathBuf>,
    /// A TOML bone -> part table for --human (see crates/raycast-gen/src/human/parts.rs).
    #[arg(long)]
    parts: Option<PathBuf>,
}

#[derive(Args)]
struct GenerateArgs {
    /// Data-set preset: 1 (facing, no clutter), 2 (±15° yaw, 3–5 clutter objects),
    /// 3 (global rotation + occluder), 4 (global rotation + 10–30 clutter objects),
    /// room (standing in a furnished room, mounted Kinect v1), room-tof (the same, ToF sensor).
    #[arg(long, default_value = "1")]
    set: String,
    /// Sensor model, overriding the set's: ideal, kinect-v1 or tof.
    #[arg(long)]
    sensor: Option<raycast_gen::sensor::SensorKind>,
    /// A custom set definition (TOML, same fields as the presets; see README). Overrides --set.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Number of samples in the whole set (all shards together).
    #[arg(long, default_value_t = 100)]
    n: usize,
    /// Output HDF5 file.
    #[arg(long, default_value = "out.h5")]
    out: PathBuf,
    /// Global seed: sample i depends only on (seed, i, set).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Image width (intrinsics scale with it; default 640).
    #[arg(long)]
    width: Option<usize>,
    /// Image height (default 480).
    #[arg(long)]
    height: Option<usize>,
    /// Write shard I of N ("I/N", 0-based). Default: from SLURM_ARRAY_TASK_ID and
    /// SLURM_ARRAY_TASK_COUNT when set, else the whole set.
    #[arg(long)]
    shard: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Overwrite an existing output file.
    #[arg(long)]
    force: bool,
    /// Continue an interrupted run of the same settings: checks every sample marked done
    /// against its digest, rewrites damaged ones, and writes the missing ones (gives the same
    /// file an uninterrupted run would).
    #[arg(long)]
    resume: bool,
    /// Chunk compression: gzip1 (readable everywhere), lzf (faster, h5py only) or none.
    #[arg(long, default_value = "gzip1")]
    compression: Compression,
    #[command(flatten)]
    human: HumanArgs,
}

fn load_human(h: &HumanArgs) -> Result<HumanModel> {
    Ok(match &h.human {
        None => HumanModel::default_human()?,
        Some(p) => {
            let parts = match &h.parts {
                Some(t) => PartTable::from_file(t)?,
                None => PartTable::game_engine(),
            };
            HumanModel::load(p, &parts)?
        }
    })
}

fn parse_range(s: &str) -> Result<std::ops::Range<usize>> {
    dataset::stats::parse_range(s).map_err(|e| anyhow::anyhow!("--index: {e}"))
}

fn resolve_set(a: &GenerateArgs) -> Result<SetDef> {
    let mut set = match &a.config {
        Some(p) => SetDef::from_file(p)?,
        None => SetDef::preset_named(&a.set)?,
    };
    if let Some(k) = a.sensor {
        set.sensor = Some(k);
    }
    if a.width.is_some() || a.height.is_some() {
        let w = a.width.unwrap_or(set.camera.width);
        let h = a.height.unwrap_or(set.camera.height);
        if w == 0 || h == 0 {
            bail!("--width and --height must be positive");
        }
        set.camera = set.camera.resized(w, h);
    }
    Ok(set)
}

fn bar(total: usize, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(total as u64);
    pb.set_style(
        ProgressStyle::with_template(&format!("{{spinner}} {what} [{{elapsed_precise}}] {{wide_bar}} {{pos}}/{{len}} {{per_sec}} ETA {{eta}}"))
            .expect("valid template"),
    );
    pb
}

/// SIGINT and SIGTERM (what Slurm sends at the time limit) set the flag, so the run stops
/// cleanly; a second signal ends the process at once. Returns the flag and the last signal.
fn stop_on_signals() -> Result<(Arc<AtomicBool>, Arc<AtomicUsize>)> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let stop = Arc::new(AtomicBool::new(false));
    let which = Arc::new(AtomicUsize::new(0));
    for sig in [SIGINT, SIGTERM] {
        // Registered first, so it sees the flag as it was before this signal set it.
        signal_hook::flag::register_conditional_shutdown(sig, 128 + sig as i32, stop.clone())?;
        signal_hook::flag::register(sig, stop.clone())?;
        signal_hook::flag::register_usize(sig, which.clone(), sig as usize)?;
    }
    Ok((stop, which))
}

fn generate(a: GenerateArgs) -> Result<()> {
    let set = resolve_set(&a)?;
    let shard = match &a.shard {
        Some(s) => s.parse::<Shard>()?,
        None => Shard::from_env()?,
    };
    let threads = a.threads.unwrap_or_else(default_threads);
    let (stop, signal) = stop_on_signals()?;
    let cfg = RunConfig {
        out: a.out.clone(),
        n: a.n,
        shard,
        threads,
        force: a.force,
        resume: a.resume,
        compression: a.compression,
        durability: Durability::default(),
        stop: Some(stop),
    };
    cfg.check()?;
    let model = load_human(&a.human)?;
    let g = Generator::new(&model, set, a.seed)?;
    let range = shard.range(a.n);
    eprintln!(
        "raycast-gen: {} samples {}..{} of {} ({}×{}, seed {}, {} threads) -> {}",
        g.set.name,
        range.start,
        range.end,
        a.n,
        g.camera().width,
        g.camera().height,
        a.seed,
        threads,
        a.out.display()
    );
    // A terminal gets a bar; a log (a batch job's) gets one line per commit.
    let tty = std::io::stderr().is_terminal();
    let pb = bar(range.len(), "generating");
    let mut logged = 0;
    let s = run(
        &g,
        &cfg,
        |p| {
            if tty {
                pb.set_length(p.todo as u64);
                pb.set_position(p.written as u64);
            } else if p.committed != logged {
                logged = p.committed;
                eprintln!("committed {} of {} samples", p.committed, p.len);
            }
        },
        None,
    )?;
    pb.finish_and_clear();
    if s.interrupted {
        let sig = signal.load(Ordering::Relaxed);
        eprintln!(
            "interrupted by signal {sig}: {} of {} samples are safely done in {}; run the same command with --resume to continue",
            s.committed,
            s.len,
            a.out.display()
        );
        std::process::exit(128 + sig as i32);
    }
    eprintln!("{} -> {}", s.describe(g.camera().pixels()), a.out.display());
    Ok(())
}

fn default_threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

fn verify(files: &[PathBuf]) -> Result<()> {
    let mut failed = 0;
    for f in files {
        let r = dataset::verify(f)?;
        failed += !r.is_ok() as usize;
        println!("{r}");
    }
    if failed > 0 {
        bail!("{failed} of {} files failed verification", files.len());
    }
    Ok(())
}

fn body(n: usize, seed: u64, pose: &str, out: &Path, human: &HumanArgs) -> Result<()> {
    use raycast_gen::human::{body::PoseChoice, Pose};
    let model = load_human(human)?;
    let choice = match pose {
        "random" => PoseChoice::Random,
        "t-pose" => PoseChoice::Given(Pose::t_pose(&model)?),
        "rest" => PoseChoice::Given(Pose::rest(&model)),
        file => PoseChoice::Given(Pose::load(&model, Path::new(file))?),
    };
    let pictures = raycast_gen::preview::body_pictures(&model, n, seed, &choice, out)?;
    for (i, b) in pictures.iter().enumerate() {
        println!(
            "body {i}: stature {:.2} m, gender {:.2}, age {:.2}, {} pose draws",
            b.stature_m, b.gender, b.age, b.pose_draws
        );
    }
    let tries: usize = pictures.iter().map(|b| b.pose_draws).sum();
    println!(
        "{n} bodies, {tries} poses drawn, rejection rate {:.1} % -> {}",
        100.0 * (tries - n) as f64 / tries.max(1) as f64,
        out.display()
    );
    Ok(())
}

fn main() {
    let cli = Cli::parse();
    let r = match cli.command {
        None => generate(cli.generate),
        Some(Command::Preview { data, index, out }) => parse_range(&index).and_then(|r| {
            let files = raycast_gen::preview::preview_file(&data, r, &out)?;
            println!("wrote {} previews to {}", files.len(), out.display());
            Ok(())
        }),
        Some(Command::Merge {
            shards,
            out,
            force,
            compression,
        }) => {
            let paths: Vec<&Path> = shards.iter().map(|p| p.as_path()).collect();
            let pb = bar(0, "merging");
            let r = dataset::merge(&paths, &out, compression, force, |d, t| {
                pb.set_length(t as u64);
                pb.set_position(d as u64)
            });
            pb.finish_and_clear();
            r.map(|_| println!("merged {} shards -> {}", shards.len(), out.display()))
                .map_err(Into::into)
        }
        Some(Command::Body {
            n,
            seed,
            pose,
            out,
            human,
        }) => body(n, seed, &pose, &out, &human),
        Some(Command::Bench {
            set,
            versus,
            n,
            width,
            height,
            threads,
            compression,
            repeat,
        }) => SetDef::preset_named(&set)
            .map_err(Into::into)
            .and_then(|s| {
                let versus = match versus.as_str() {
                    "-" => None,
                    v => Some(SetDef::preset_named(v)?.resized(width, height)),
                };
                let o = raycast_gen::bench::BenchOptions {
                    set: s.resized(width, height),
                    versus,
                    n,
                    threads: threads.unwrap_or_else(default_threads),
                    compression,
                    repeat: repeat.max(1),
                };
                let model = HumanModel::default_human()?;
                raycast_gen::bench::bench(&model, &o, &mut std::io::stdout().lock())?;
                Ok(())
            }),
        Some(Command::Verify { files }) => verify(&files),
    };
    if let Err(e) = r {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
