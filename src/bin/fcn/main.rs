//! `fcn`: train, evaluate and run the body-part segmentation network (thin CLI over the library).

use std::process::ExitCode;

use clap::Parser;
use depthseg::cli::online::online_settings;
use depthseg::cli::progress::TrainBar;
use fcn::{adapt, bench, data, eval, infer, optim::Optimiser, train};

mod args;
use args::{Cli, Cmd};

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.cmd {
        Cmd::Train {
            data,
            online,
            set,
            epoch_size,
            val_size,
            size,
            gen_threads,
            out,
            arch,
            epochs,
            batch,
            scale,
            seed,
            optimiser,
            lr,
            warmup,
            class_weights,
            train_range,
            val_data,
            val_range,
            resume,
            mirror,
            keep_epochs,
            force,
            device,
        } => {
            let dev = fcn::device(device.device)?;
            let scale_arg = scale;
            let online = match (online, set) {
                (true, Some(name)) => Some(online_settings(
                    &name,
                    size.as_deref(),
                    seed,
                    epoch_size,
                    val_size,
                )?),
                _ => None,
            };
            let scale = match scale {
                Some(s) => s,
                None if resume || online.is_some() => 0.25, // the checkpoint's, or drawn at size
                None => {
                    let first = data.first().cloned().unwrap_or_default();
                    let m = dataset::Reader::open_samples(&first)?.meta().clone();
                    let s = train::default_scale(m.width);
                    let k = (1.0 / s).round() as usize;
                    eprintln!(
                        "note: --scale {s:.4} (1/{k}: {}×{} files -> {}×{} network input); pass --scale to choose",
                        m.width,
                        m.height,
                        m.width / k,
                        m.height / k
                    );
                    s
                }
            };
            let mut opt = Optimiser::named(&optimiser)?;
            if let Some(lr) = lr {
                opt = opt.with_lr(lr);
            }
            let cfg = train::TrainConfig {
                train_range: train_range.as_deref().map(data::parse_range).transpose()?,
                val_range: val_range.as_deref().map(data::parse_range).transpose()?,
                val_data,
                arch,
                epochs,
                batch,
                scale,
                seed,
                optimiser: opt,
                warmup_steps: warmup,
                class_weights,
                resume,
                resume_lr: lr.filter(|_| resume),
                resume_scale: scale_arg.filter(|_| resume),
                online,
                gen_threads,
                mirror,
                keep_epochs,
                force,
                progress: Some(std::sync::Arc::new(TrainBar::default())),
                ..train::TrainConfig::thesis(data, out)
            };
            let r = train::train(&cfg, &dev)?;
            depthseg::outln!(
                "{} parameters; checkpoint in {}",
                r.parameters,
                r.out.display()
            )?;
            if let (Some(b), Some(l)) = (&r.baseline, &r.last) {
                depthseg::outln!(
                    "validation pixel accuracy {:.2} % (untrained {:.2} %), mean class accuracy {:.2} % (untrained {:.2} %)",
                    100.0 * l.pixel_accuracy,
                    100.0 * b.pixel_accuracy,
                    100.0 * l.mean_class_accuracy,
                    100.0 * b.mean_class_accuracy
                )?;
            }
        }
        Cmd::Eval {
            model,
            data,
            range,
            confusion,
            batch,
            json,
            no_mirror,
            raw_labels,
            device,
        } => {
            let dev = fcn::device(device.device)?;
            let cfg = eval::EvalConfig {
                mirror: !no_mirror,
                people_only: !raw_labels,
                confusion_out: confusion.or_else(|| model.clone()),
                range: range.as_deref().map(data::parse_range).transpose()?,
                model,
                data,
                batch,
            };
            let r = eval::evaluate(&cfg, &dev)?;
            if json {
                depthseg::outln!("{}", serde_json::to_string_pretty(&r)?)?;
            } else {
                depthseg::outln!("{} images, {} pixels", r.images, r.metrics.pixels)?;
                depthseg::out!("{}", fcn::metrics::table(&r.metrics))?;
                // The shipped model has no folder to write into unless --confusion names one.
                if let Some(dir) = &cfg.confusion_out {
                    depthseg::outln!("confusion matrix: {}", dir.join("confusion.csv").display())?;
                }
            }
        }
        Cmd::Predict {
            model,
            data,
            input,
            out,
            frames,
            prob,
            preview,
            preview_count,
            batch,
            force,
            device,
        } => {
            let dev = fcn::device(device.device)?;
            let Some(data) = data else {
                let cfg = frames.config(model, input, out, force)?;
                let r = infer::predict_frames(&cfg, &dev)?;
                let mut t = r.predict_seconds.clone();
                let median = dataset::stats::median(&mut t).unwrap_or(0.0);
                depthseg::outln!(
                    "{} frames in {:.2} s ({:.1} ms/frame in the network, median; {:.1} ms/frame with reading and writing) -> {}, and {} files in {} (per frame: .labels.png, .classes.png, .overlay.png, .cloud.ply)",
                    r.frames,
                    r.seconds,
                    1e3 * median,
                    1e3 * r.seconds / r.frames.max(1) as f64,
                    r.predictions.display(),
                    r.per_frame_files,
                    cfg.out.display()
                )?;
                return depthseg::cli::exit::some_failed(&r.failed, r.frames, &cfg.out);
            };
            let cfg = infer::PredictConfig {
                model,
                data,
                out,
                prob,
                preview,
                preview_count,
                batch,
                force,
                mirror: !frames.no_mirror,
                people_only: !frames.raw_labels,
            };
            let r = infer::predict(&cfg, &dev)?;
            depthseg::outln!(
                "{} images in {:.1} s ({:.1} ms/image) -> {}",
                r.images,
                r.seconds,
                1e3 * r.seconds / r.images.max(1) as f64,
                r.out.display()
            )?;
            if !r.previews.is_empty() {
                depthseg::outln!(
                    "{} previews in {}",
                    r.previews.len(),
                    r.previews[0].parent().unwrap().display()
                )?;
            }
        }
        Cmd::Adapt {
            input,
            test,
            model,
            out,
            frames,
            negatives,
            composites,
            cutouts,
            generated,
            preset,
            train_with,
            keep_epochs,
            epochs,
            lr,
            seed,
            force,
            device,
        } => {
            let dev = fcn::device(device.device)?;
            let cfg = adapt::AdaptConfig {
                train_with,
                keep_epochs,
                model,
                test,
                camera: frames.camera_hint()?,
                png_units_per_metre: frames.png_units_per_metre,
                mix: adapt::SampleMix {
                    negatives,
                    composites,
                    cutouts,
                    generated,
                },
                preset,
                epochs,
                lr,
                seed,
                mirror: !frames.no_mirror,
                people_only: !frames.raw_labels,
                force,
                progress: Some(std::sync::Arc::new(TrainBar::default())),
                ..adapt::AdaptConfig::new(input, out)
            };
            let r = adapt::adapt(&cfg, &dev)?;
            for n in &r.notes {
                eprintln!("note: {n}");
            }
            let table = |rows: &[adapt::FrameShare]| -> anyhow::Result<()> {
                for f in rows {
                    depthseg::outln!(
                        "  {:<32} {:>7.2} % -> {:>7.2} %",
                        f.name,
                        100.0 * f.before,
                        100.0 * f.after
                    )?;
                }
                let mean = |v: &dyn Fn(&adapt::FrameShare) -> f64| {
                    rows.iter().map(v).sum::<f64>() / rows.len().max(1) as f64
                };
                depthseg::outln!(
                    "  {:<32} {:>7.2} % -> {:>7.2} %",
                    "mean",
                    100.0 * mean(&|f| f.before),
                    100.0 * mean(&|f| f.after)
                )?;
                Ok(())
            };
            depthseg::outln!(
                "share of valid pixels called person, before -> after, on {} frames it did not train on:",
                r.held_out.len()
            )?;
            table(&r.held_out)?;
            depthseg::outln!("on the {} frames it trained on:", r.training_frames.len())?;
            table(&r.training_frames)?;
            depthseg::outln!(
                "adapted model in {} (use it with --model); its samples: {}",
                r.model.display(),
                r.samples.display()
            )?;
        }
        Cmd::Export { model, onnx } => {
            let c = fcn::checkpoint::Checkpoint::load_or_shipped(
                model.as_deref(),
                &fcn::device(fcn::DeviceKind::Cpu)?,
            )?;
            fcn::export::write_onnx(&c, &onnx)?;
            let what =
                model.map_or_else(|| "the shipped model".into(), |m| m.display().to_string());
            depthseg::outln!(
                "{}: the '{}' network of {what} as ONNX (opset {})",
                onnx.display(),
                c.model.arch,
                fcn::export::OPSET
            )?;
        }
        Cmd::Bench {
            arch,
            runs,
            quick,
            candle_ops,
            im2col,
            online,
            online_n,
            gen_threads,
            device,
        } => {
            let dev = fcn::device(device.device)?;
            fcn::ops::set_fast_cpu_ops(!candle_ops);
            fcn::ops::winograd::set_enabled(!im2col);
            if cfg!(debug_assertions) {
                eprintln!("warning: a debug build; run `cargo run --release --bin fcn -- bench` for real numbers");
            }
            if let Some(name) = online {
                let set = online_settings(&name, None, 0, online_n, 8)?;
                depthseg::outln!(
                    "training images/s, {name}, one epoch of {online_n} samples each, {} runs",
                    runs
                )?;
                for a in arch {
                    let (on, file) = bench::online_vs_file(a, &set, 8, gen_threads, runs, &dev)?;
                    depthseg::outln!("{on}\n{file}")?;
                    depthseg::outln!(
                        "{:<7} online / file: {:.2}",
                        a.as_str(),
                        on.median() / file.median()
                    )?;
                }
                return Ok(());
            }
            let base = bench::Baseline::pytorch_cpu();
            depthseg::outln!(
                "PyTorch figures: {} CPU, {} threads, measured {} ({}); from crates/fcn/baselines/pytorch-cpu.toml",
                base.torch, base.threads, base.measured, base.machine
            )?;
            depthseg::outln!(
                "{:<7} {:<13} {:>5} {:>9} {:>10} {:>9} {:>8} {:>9} {:>9}  runs",
                "arch",
                "measure",
                "batch",
                "size",
                "median",
                "pytorch",
                "ratio",
                "rss MB",
                "torch MB"
            )?;
            for a in arch {
                let mut cases = vec![bench::train_speed(a, 8, 160, 120, 3, runs, &dev)?];
                if !quick {
                    cases.push(bench::train_speed(a, 2, 640, 480, 1, runs, &dev)?);
                }
                cases.push(bench::infer_speed(a, 160, 120, runs.max(5), &dev)?);
                cases.push(bench::infer_speed(a, 640, 480, runs, &dev)?);
                for m in cases {
                    depthseg::outln!("{}", m.compared(base.case_of(&m)))?;
                }
            }
            depthseg::outln!("ratio: above 1 is fcn ahead (training images/s over PyTorch's; inference PyTorch's ms over fcn's)")?;
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    depthseg::cli::hdf5_probe::install();
    fcn::ops::tune_allocator();
    let cli = Cli::parse();
    depthseg::cli::exit::finish_with::<fcn::Error>(run(cli), hint)
}

/// This binary's advice, naming flags, for errors the library reports in its own words.
fn hint(e: &anyhow::Error) -> Option<&'static str> {
    let data = match e.downcast_ref::<fcn::Error>() {
        Some(fcn::Error::CheckpointExists { .. }) => {
            return Some("pass --force to start over (or, to fcn train, --resume to continue it)")
        }
        Some(fcn::Error::Data(d)) => Some(d),
        _ => e.downcast_ref::<dataset::Error>(),
    };
    match data? {
        dataset::Error::Exists { .. } => Some("pass --force to overwrite it"),
        dataset::Error::Incomplete { .. } => {
            Some("finish it with the raycast-gen command that began it and --resume")
        }
        _ => None,
    }
}
