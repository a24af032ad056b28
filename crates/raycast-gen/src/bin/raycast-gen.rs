//! `raycast-gen`: generate data sets of depth images with body-part labels into HDF5.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use dataset::Compression;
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
        #[arg(long, default_value_t = 2)]
        set: u32,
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
    /// Continue an interrupted run of the same settings (gives the same file an uninterrupted
    /// run would).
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

fn parse_shard(arg: Option<&str>) -> Result<Shard> {
    let (i, n) = match arg {
        Some(s) => {
            let (a, b) = s
                .split_once('/')
                .with_context(|| format!("--shard '{s}': expected I/N, e.g. 0/4"))?;
            (
                a.trim()
                    .parse::<usize>()
                    .with_context(|| format!("--shard '{s}': bad I"))?,
                b.trim()
                    .parse::<usize>()
                    .with_context(|| format!("--shard '{s}': bad N"))?,
            )
        }
        None => match (
            std::env::var("SLURM_ARRAY_TASK_ID"),
            std::env::var("SLURM_ARRAY_TASK_COUNT"),
        ) {
            (Ok(i), Ok(n)) => (
                i.parse().context("SLURM_ARRAY_TASK_ID is not a number")?,
                n.parse()
                    .context("SLURM_ARRAY_TASK_COUNT is not a number")?,
            ),
            _ => (0, 1),
        },
    };
    if n == 0 || i >= n {
        bail!("shard {i}/{n} does not exist: I must be in 0..N");
    }
    Ok(Shard { index: i, count: n })
}

fn parse_range(s: &str) -> Result<std::ops::Range<usize>> {
    if let Some((a, b)) = s.split_once("..") {
        let a: usize = a.parse().with_context(|| format!("--index '{s}'"))?;
        let b: usize = b.parse().with_context(|| format!("--index '{s}'"))?;
        if b <= a {
            bail!("--index '{s}': empty range");
        }
        Ok(a..b)
    } else {
        let a: usize = s
            .parse()
            .with_context(|| format!("--index '{s}': expected A..B or a number"))?;
        Ok(a..a + 1)
    }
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

fn generate(a: GenerateArgs) -> Result<()> {
    let set = resolve_set(&a)?;
    let shard = parse_shard(a.shard.as_deref())?;
    if a.n == 0 {
        bail!("--n must be at least 1");
    }
    if a.out.exists() && !a.force && !a.resume {
        bail!(
            "{}: already exists (pass --force to overwrite or --resume to continue it)",
            a.out.display()
        );
    }
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            bail!(
                "{}: the output folder {} does not exist",
                a.out.display(),
                dir.display()
            );
        }
    }
    let model = load_human(&a.human)?;
    let g = Generator::new(&model, set, a.seed)?;
    let threads = a.threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let cfg = RunConfig {
        out: a.out.clone(),
        n: a.n,
        shard,
        threads,
        force: a.force,
        resume: a.resume,
        compression: a.compression,
    };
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
    let pb = bar(range.len(), "generating");
    let s = run(&g, &cfg, |done, _| pb.set_position(done as u64), None)?;
    pb.finish_and_clear();
    let px = (g.camera().width * g.camera().height) as f64;
    eprintln!(
        "wrote {} samples ({} already present) in {:.1} s: {:.1} images/s, {:.1} Mrays/s traced ({:.1} Mpixels/s), pose rejection {:.1} %, {:.1} clutter objects/sample -> {}",
        s.written,
        s.skipped,
        s.seconds,
        s.images_per_second(),
        s.rays as f64 / s.seconds.max(1e-9) / 1e6,
        s.written as f64 * px / s.seconds.max(1e-9) / 1e6,
        100.0 * s.pose_rejection_rate(),
        s.clutter as f64 / s.written.max(1) as f64,
        a.out.display()
    );
    Ok(())
}

fn body(n: usize, seed: u64, pose: &str, out: &Path, human: &HumanArgs) -> Result<()> {
    use rand::SeedableRng;
    use raycast_gen::human::body::BodySampler;
    use raycast_gen::human::{shape, skeleton, Pose};
    let model = load_human(human)?;
    let sampler = BodySampler::new(&model);
    std::fs::create_dir_all(out)
        .with_context(|| format!("{}: cannot create folder", out.display()))?;
    let mut tries = 0;
    let mut set = SetDef::preset(1)?;
    set.camera = set.camera.resized(320, 240);
    for i in 0..n {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(raycast_gen::generate::sample_seed(
            seed, i as u64,
        ));
        let b = if pose == "random" {
            sampler.sample(&mut rng, i as u64)?
        } else {
            let p = match pose {
                "t-pose" => Pose::t_pose(&model)?,
                "rest" => Pose::rest(&model),
                file => Pose::load(&model, Path::new(file))?,
            };
            let phenotype = sampler.sample_phenotype(&mut rng);
            let shaped = shape::apply(&model, &phenotype.target_weights(&model));
            let posed = sampler.check(&shaped, &p).map_err(|c| {
                anyhow::anyhow!("pose {pose} is self-intersecting: {} through {}", c.a, c.b)
            })?;
            let vertices = skeleton::skin(&model, &shaped, &posed);
            raycast_gen::human::body::PosedBody {
                phenotype,
                pose: p,
                posed,
                vertices,
                tries: 1,
            }
        };
        tries += b.tries;
        let (scene, _) =
            raycast_gen::scene::compose(&model, &sampler.hulls, &b, &set, &set.camera, &mut rng);
        let f = raycast_gen::render::render(&scene, &set.camera);
        let img = raycast_gen::preview::side_by_side(
            &raycast_gen::preview::label_image(&f.label, f.width, f.height),
            &raycast_gen::preview::depth_image(&f.depth, f.width, f.height, set.camera.max_depth),
        );
        raycast_gen::preview::save(&img, &out.join(format!("body_{i:03}.png")))?;
        raycast_gen::preview::write_ply(
            &out.join(format!("body_{i:03}.ply")),
            &b.vertices,
            &model.triangles,
            &model.vertex_part,
        )?;
        let st =
            shape::stature(&shape::apply(&model, &b.phenotype.target_weights(&model)).positions);
        println!(
            "body {i}: stature {st:.2} m, gender {:.2}, age {:.2}, {} pose draws",
            b.phenotype.gender, b.phenotype.age, b.tries
        );
    }
    println!(
        "{n} bodies, {tries} poses drawn, rejection rate {:.1} % -> {}",
        100.0 * (tries - n) as f64 / tries.max(1) as f64,
        out.display()
    );
    Ok(())
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn bench(
    set: u32,
    n: usize,
    width: usize,
    height: usize,
    threads: Option<usize>,
    compression: Compression,
    repeat: usize,
) -> Result<()> {
    use rand::SeedableRng;
    use raycast_gen::human::body::BodySampler;
    let model = HumanModel::default_human()?;
    let threads = threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    println!("raycast-gen bench: set {set}, {n} samples, {width}×{height}, {threads} threads, {compression:?}, median of {repeat}");
    // Poses: shape + pose sample + skin + self-intersection check, single thread.
    let sampler = BodySampler::new(&model);
    let mut pose_rates = Vec::new();
    let mut rejection = 0.0;
    for r in 0..repeat {
        let t = Instant::now();
        let mut tries = 0;
        let k = 200;
        for i in 0..k {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
                raycast_gen::generate::sample_seed(r as u64, i),
            );
            tries += sampler.sample(&mut rng, i)?.tries;
        }
        pose_rates.push(k as f64 / t.elapsed().as_secs_f64());
        rejection = (tries - k as usize) as f64 / tries as f64;
    }
    println!(
        "poses (sample + skin + self-intersection, 1 thread): {:.1} poses/s, rejection {:.1} %",
        median(&mut pose_rates),
        100.0 * rejection
    );
    let mut s = SetDef::preset(set)?;
    s.camera = s.camera.resized(width, height);
    let g = Generator::new(&model, s, 1)?;
    stage_breakdown(&g, compression)?;
    let dir = tempfile_dir()?;
    let (mut ips, mut mrays, mut ms) = (Vec::new(), Vec::new(), Vec::new());
    for r in 0..repeat {
        let out = dir.join(format!("bench{r}.h5"));
        let cfg = RunConfig {
            out: out.clone(),
            n,
            shard: Shard::WHOLE,
            threads,
            force: true,
            resume: false,
            compression,
        };
        let s = run(&g, &cfg, |_, _| {}, None)?;
        ips.push(s.images_per_second());
        mrays.push((s.written * width * height) as f64 / s.seconds / 1e6);
        ms.push(1e3 * s.seconds / s.written as f64);
        let size = std::fs::metadata(&out).map(|m| m.len()).unwrap_or(0);
        println!(
            "  run {r}: {:.1} images/s, {:.1} MB/image on disk",
            s.images_per_second(),
            size as f64 / s.written as f64 / 1e6
        );
        let _ = std::fs::remove_file(&out);
    }
    println!(
        "generation (pose, skin, checks, clutter, BVH, cast, HDF5 write): {:.1} images/s, {:.1} Mrays/s (one ray per pixel), {:.2} ms per image wall-clock on {threads} threads",
        median(&mut ips),
        median(&mut mrays),
        median(&mut ms)
    );
    // The room preset (room, mount, Kinect v1) in the same run, for its ≥ 0.5× set-2 rule.
    let mut room = SetDef::preset_named("room")?;
    room.camera = room.camera.resized(width, height);
    let gr = Generator::new(&model, room, 1)?;
    let mut rips = Vec::new();
    for r in 0..repeat {
        let out = dir.join(format!("bench-room{r}.h5"));
        let cfg = RunConfig {
            out: out.clone(),
            n,
            shard: Shard::WHOLE,
            threads,
            force: true,
            resume: false,
            compression,
        };
        let s = run(&gr, &cfg, |_, _| {}, None)?;
        rips.push(s.images_per_second());
        let _ = std::fs::remove_file(&out);
    }
    let (base, roomr) = (median(&mut ips), median(&mut rips));
    println!(
        "room preset (room, mount, kinect-v1), whole samples, same settings: {roomr:.1} images/s (runs {rips:.1?}) = {:.2}× set {set}'s {base:.1}",
        roomr / base
    );
    Ok(())
}

/// Where one sample's time goes, single-threaded (medians over 60 samples), and the same frames
/// traced at every pixel as a general renderer would, for the ratio.
fn stage_breakdown(g: &Generator, compression: Compression) -> Result<()> {
    use rand::SeedableRng;
    use raycast_gen::render::{trace, Bvh, Pixels};
    let cam = *g.camera();
    let k = 60;
    let mut t = vec![Vec::new(); 7];
    let mut samples = Vec::new();
    for i in 0..k {
        let mut rng =
            rand_chacha::ChaCha8Rng::seed_from_u64(raycast_gen::generate::sample_seed(9, i));
        let t0 = Instant::now();
        let body = g.bodies.sample(&mut rng, i)?;
        let t1 = Instant::now();
        let (scene, placement) =
            raycast_gen::scene::compose(g.model, &g.bodies.hulls, &body, &g.set, &cam, &mut rng);
        let t2 = Instant::now();
        let bvh = Bvh::build(&scene);
        let t3 = Instant::now();
        let frame = trace(&scene, &cam, &bvh, Pixels::Covered);
        let t4 = Instant::now();
        let full = trace(&scene, &cam, &bvh, Pixels::All);
        let t5 = Instant::now();
        let _ = raycast_gen::truth::part_frames(
            &placement.vertices,
            &g.model.triangles,
            &g.model.triangle_part,
        );
        let t6 = Instant::now();
        if full.depth != frame.depth || full.label != frame.label {
            bail!("sample {i}: tracing every pixel gave another image than tracing covered pixels");
        }
        for (v, (a, b)) in
            t.iter_mut()
                .zip([(t0, t1), (t1, t2), (t2, t3), (t3, t4), (t4, t5), (t5, t6)])
        {
            v.push(1e3 * (b - a).as_secs_f64());
        }
        t[6].push(frame.rays as f64);
        samples.push(g.generate(i)?.sample);
    }
    // HDF5 write with compression, alone.
    let dir = tempfile_dir()?;
    let out = dir.join("write.h5");
    let mut w = dataset::Writer::create(&out, &g.meta(k as usize), compression, true)?;
    let mut wt = Vec::new();
    for (slot, s) in samples.iter().enumerate() {
        let t0 = Instant::now();
        w.write_sample(slot, s)?;
        wt.push(1e3 * t0.elapsed().as_secs_f64());
    }
    w.finish()?;
    let _ = std::fs::remove_file(&out);
    let m: Vec<f64> = t.iter_mut().map(|v| median(v)).collect();
    let wm = median(&mut wt);
    println!("per sample, 1 thread, median of {k}:");
    println!(
        "  body (shape, pose draws, self-intersection, skin) {:6.2} ms",
        m[0]
    );
    println!(
        "  scene (placement, clutter, occluder)             {:6.2} ms",
        m[1]
    );
    println!(
        "  BVH build                                        {:6.2} ms",
        m[2]
    );
    println!(
        "  trace covered pixels ({:.0} rays)              {:6.2} ms",
        m[6], m[3]
    );
    println!(
        "  ground truth (part centres and axes)             {:6.2} ms",
        m[5]
    );
    println!(
        "  HDF5 write ({compression:?}: shuffle, deflate, store)      {:6.2} ms (compression runs on the workers in a run)",
        wm
    );
    let px = (cam.width * cam.height) as f64;
    println!(
        "  baseline: tracing every pixel ({px:.0} rays, same image) {:6.2} ms = {:.1}× the covered-pixel trace; build + full trace {:.2} ms per frame ({:.1} Mrays/s)",
        m[4],
        m[4] / m[3],
        m[2] + m[4],
        px / (m[2] + m[4]) / 1e3
    );
    Ok(())
}

fn tempfile_dir() -> Result<PathBuf> {
    let d = std::env::temp_dir().join(format!("raycast-gen-bench-{}", std::process::id()));
    std::fs::create_dir_all(&d)?;
    Ok(d)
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
            n,
            width,
            height,
            threads,
            compression,
            repeat,
        }) => bench(set, n, width, height, threads, compression, repeat.max(1)),
    };
    if let Err(e) = r {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
