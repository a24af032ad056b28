//! `raycast-gen`: generate data sets of depth images with body-part labels into HDF5.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Result};
use clap::Parser;

use raycast_gen::bench::BenchOptions;
use raycast_gen::generate::{default_threads, run, Generator, RunConfig, Shard, Stop};
use raycast_gen::human::body::PoseChoice;
use raycast_gen::human::HumanModel;
use raycast_gen::scene::sets::SetDef;

mod args;
use args::{Cli, Command, GenerateArgs, HumanArgs};
use depthseg::cli::progress::bar;

impl HumanArgs {
    fn load(&self) -> raycast_gen::Result<HumanModel> {
        HumanModel::load_or_default(self.human.as_deref(), self.parts.as_deref())
    }
}

fn generate(a: GenerateArgs) -> Result<()> {
    let set = SetDef::resolve(&a.set, a.config.as_deref(), a.sensor, a.width, a.height)?;
    if a.print_config {
        print!("{}", set.to_toml());
        return Ok(());
    }
    let shard = match &a.shard {
        Some(s) => s.parse::<Shard>()?,
        None => Shard::from_env()?,
    };
    let threads = a.threads.unwrap_or_else(default_threads);
    let stop = Stop::on_signals()?;
    let cfg = RunConfig {
        shard,
        threads,
        force: a.force,
        resume: a.resume,
        compression: a.compression,
        stop: Some(stop.flag.clone()),
        ..RunConfig::new(a.out.clone(), a.n)
    };
    cfg.check()?;
    let model = a.human.load()?;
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
        let sig = stop.signal();
        eprintln!(
            "interrupted by signal {sig}: {} of {} samples are safely done in {}; run the same command with --resume to continue",
            s.committed,
            s.len,
            a.out.display()
        );
        std::process::exit(128 + sig);
    }
    eprintln!("{} -> {}", s.describe(g.camera().pixels()), a.out.display());
    Ok(())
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
    let model = human.load()?;
    let choice = PoseChoice::parse(&model, pose)?;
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        None => generate(cli.generate),
        Some(Command::Preview { data, index, out }) => dataset::stats::parse_range(&index)
            .map_err(|e| anyhow::anyhow!(raycast_gen::Error::Invalid(format!("--index: {e}"))))
            .and_then(|r| {
                let files = raycast_gen::preview::preview_file(&data, r, &out)?;
                println!("wrote {} previews to {}", files.len(), out.display());
                Ok(())
            }),
        Some(Command::Merge {
            shards,
            out,
            force,
            compression,
            virtual_,
        }) => {
            let paths: Vec<&Path> = shards.iter().map(|p| p.as_path()).collect();
            if virtual_ {
                dataset::merge_virtual(&paths, &out, force)
                    .map(|_| {
                        println!(
                            "mapped {} shards -> {} (virtual: keep the shards beside it)",
                            shards.len(),
                            out.display()
                        )
                    })
                    .map_err(Into::into)
            } else {
                let pb = bar(0, "merging");
                let r = dataset::merge(&paths, &out, compression, force, |d, t| {
                    pb.set_length(t as u64);
                    pb.set_position(d as u64)
                });
                pb.finish_and_clear();
                r.map(|_| println!("merged {} shards -> {}", shards.len(), out.display()))
                    .map_err(Into::into)
            }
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
        }) => BenchOptions::presets(
            &set,
            &versus,
            width,
            height,
            n,
            threads,
            compression,
            repeat,
        )
        .and_then(|o| {
            let model = HumanModel::default_human()?;
            raycast_gen::bench::bench(&model, &o, &mut std::io::stdout().lock())
        })
        .map_err(Into::into),
        Some(Command::Verify { files }) => verify(&files),
    };
    depthseg::cli::exit::finish_with::<raycast_gen::Error>(r, hint)
}

/// This binary's advice, naming its flags, for errors the library reports in its own words.
fn hint(e: &anyhow::Error) -> Option<&'static str> {
    let data = match e.downcast_ref::<raycast_gen::Error>() {
        Some(raycast_gen::Error::Dataset(d)) => Some(d),
        _ => e.downcast_ref::<dataset::Error>(),
    };
    match data? {
        dataset::Error::Exists { .. } => {
            Some("pass --force to overwrite it, or --resume to continue it")
        }
        dataset::Error::Incomplete { .. } => {
            Some("run the command that began it again with --resume to finish it")
        }
        dataset::Error::DiskFull { .. } => Some(
            "free some space (or choose another --out), then run the same command with --resume",
        ),
        _ => None,
    }
}
