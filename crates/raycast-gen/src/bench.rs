//! The release-mode benchmark behind `raycast-gen bench`: poses per second, where one sample's
//! time goes, and whole-sample generation into HDF5 under each durability order.
//!
//! Figures are medians of repeated runs, and every ratio is taken against a baseline measured
//! in the same call, because the machines this runs on are shared and noisy.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::{Error, Result};
use crate::generate::{run, sample_seed, Generator, RunConfig};
use crate::human::HumanModel;
use crate::render::{render, trace, Bvh, Pixels};
use crate::scene::compose;
use crate::scene::sets::SetDef;
use dataset::{Compression, Durability};

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    pub set: SetDef,
    /// A second set whose whole-sample rate is measured in the same run, for the ratio (by
    /// default `room` against set 2).
    pub versus: Option<SetDef>,
    /// Samples per generation run.
    pub n: usize,
    pub threads: usize,
    pub compression: Compression,
    /// Repetitions; medians are reported.
    pub repeat: usize,
}

impl BenchOptions {
    /// Preset `set` (and `versus`, unless "-") at `width`×`height`; `threads` defaults to all
    /// cores and `repeat` to at least one.
    #[allow(clippy::too_many_arguments)]
    pub fn presets(
        set: &str,
        versus: &str,
        width: usize,
        height: usize,
        n: usize,
        threads: Option<usize>,
        compression: Compression,
        repeat: usize,
    ) -> Result<Self> {
        let versus = match versus {
            "-" => None,
            v => Some(SetDef::preset_named(v)?.resized(width, height)),
        };
        Ok(Self {
            set: SetDef::preset_named(set)?.resized(width, height),
            versus,
            n,
            threads: threads.unwrap_or_else(crate::generate::default_threads),
            compression,
            repeat: repeat.max(1),
        })
    }
}

/// The median of a run's figures (never empty here).
fn median(v: &mut [f64]) -> f64 {
    dataset::stats::median(v).unwrap_or(f64::NAN)
}

/// A folder for the benchmark's files, removed on drop.
struct Scratch(PathBuf);

impl Scratch {
    fn new() -> Result<Self> {
        let d = std::env::temp_dir().join(format!("raycast-gen-bench-{}", std::process::id()));
        std::fs::create_dir_all(&d).map_err(|source| Error::Io {
            path: d.clone(),
            source,
        })?;
        Ok(Self(d))
    }
    fn file(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn out_err(e: std::io::Error) -> Error {
    Error::Io {
        path: Path::new("<stdout>").into(),
        source: e,
    }
}

/// Runs the whole benchmark and writes its report to `out`.
pub fn bench(model: &HumanModel, o: &BenchOptions, out: &mut dyn Write) -> Result<()> {
    let c = &o.set.camera;
    writeln!(
        out,
        "raycast-gen bench: {} , {} samples, {}×{}, {} threads, {:?}, median of {}",
        o.set.name, o.n, c.width, c.height, o.threads, o.compression, o.repeat
    )
    .map_err(out_err)?;
    poses(model, o.repeat, out)?;
    let g = Generator::new(model, o.set.clone(), 1)?;
    stages(&g, o.compression, out)?;
    generation(&g, o, out)
}

/// Poses per second on one thread: shape + pose draws + skin + self-intersection check.
fn poses(model: &HumanModel, repeat: usize, out: &mut dyn Write) -> Result<()> {
    let sampler = crate::human::body::BodySampler::new(model);
    let (mut rates, mut rejection) = (Vec::new(), 0.0);
    for r in 0..repeat {
        let t = Instant::now();
        let (k, mut tries) = (200u64, 0);
        for i in 0..k {
            let mut rng = ChaCha8Rng::seed_from_u64(sample_seed(r as u64, i));
            tries += sampler.sample(&mut rng, i)?.tries;
        }
        rates.push(k as f64 / t.elapsed().as_secs_f64());
        rejection = (tries - k as usize) as f64 / tries as f64;
    }
    writeln!(
        out,
        "poses (sample + skin + self-intersection, 1 thread): {:.1} poses/s, rejection {:.1} %",
        median(&mut rates),
        100.0 * rejection
    )
    .map_err(out_err)
}

/// Where one sample's time goes on one thread (medians over 60 samples), with the same frames
/// traced at every pixel, as a general renderer would, for the ratio.
fn stages(g: &Generator, compression: Compression, out: &mut dyn Write) -> Result<()> {
    let cam = *g.camera();
    let k = 60;
    let mut t = vec![Vec::new(); 7];
    let mut rays = Vec::new();
    let mut samples = Vec::new();
    for i in 0..k {
        let mut rng = ChaCha8Rng::seed_from_u64(sample_seed(9, i));
        let t0 = Instant::now();
        let body = g.bodies.sample(&mut rng, i)?;
        let t1 = Instant::now();
        let (scene, placement) = compose(
            g.model,
            &g.bodies.hulls,
            std::slice::from_ref(&body),
            &g.set,
            &cam,
            &mut rng,
        );
        let t2 = Instant::now();
        let frame = render(&scene, &cam);
        let t3 = Instant::now();
        let bvh = Bvh::build(&scene);
        let t4 = Instant::now();
        let _bvh_covered = trace(&scene, &cam, &bvh, Pixels::Covered);
        let t5 = Instant::now();
        let _full = trace(&scene, &cam, &bvh, Pixels::All);
        let t6 = Instant::now();
        let _ = crate::truth::part_frames(
            &placement.people[0].vertices,
            &g.model.triangles,
            &g.model.triangle_part,
        );
        let t7 = Instant::now();
        let spans = [
            (t0, t1),
            (t1, t2),
            (t2, t3),
            (t3, t4),
            (t4, t5),
            (t5, t6),
            (t6, t7),
        ];
        for (v, (a, b)) in t.iter_mut().zip(spans) {
            v.push(1e3 * (b - a).as_secs_f64());
        }
        rays.push(frame.rays as f64);
        samples.push(g.generate(i)?.sample);
    }
    // The HDF5 write with compression, alone, on one thread.
    let dir = Scratch::new()?;
    let path = dir.file("write.h5");
    let mut w = dataset::Writer::create(&path, &g.meta(k as usize), compression, true)?;
    let mut wt = Vec::new();
    for (slot, s) in samples.iter().enumerate() {
        let t0 = Instant::now();
        w.write_sample(slot, s)?;
        wt.push(1e3 * t0.elapsed().as_secs_f64());
    }
    w.finish()?;
    let m: Vec<f64> = t.iter_mut().map(|v| median(v)).collect();
    let px = (cam.width * cam.height) as f64;
    let lines = [
        format!("per sample, 1 thread, median of {k}:"),
        format!("  body (shape, pose draws, self-intersection, skin) {:6.2} ms", m[0]),
        format!("  scene (placement, clutter, occluder)             {:6.2} ms", m[1]),
        format!(
            "  primary rays, primitive by primitive ({:.0} rays, {:.1} Mrays/s) {:6.2} ms",
            median(&mut rays),
            median(&mut rays) / m[2] / 1e3,
            m[2]
        ),
        format!("  ground truth (part centres and axes)             {:6.2} ms", m[6]),
        format!(
            "  HDF5 write ({compression:?}: shuffle, deflate, store)      {:6.2} ms (compression runs on the workers in a run)",
            median(&mut wt)
        ),
        "  baselines, same image:".to_string(),
        format!("    BVH build                                      {:6.2} ms", m[3]),
        format!(
            "    BVH traversal of the covered pixels            {:6.2} ms (+ build: {:.1}× the cast)",
            m[4],
            (m[3] + m[4]) / m[2]
        ),
        format!(
            "    BVH traversal of every pixel ({px:.0} rays)     {:6.2} ms (+ build: {:.1}× the cast)",
            m[5],
            (m[3] + m[5]) / m[2]
        ),
    ];
    for l in lines {
        writeln!(out, "{l}").map_err(out_err)?;
    }
    Ok(())
}

/// Whole-sample generation into HDF5 on all threads: the set under each durability order, and
/// the `versus` set under the default one. The runs take turns within each repetition so that
/// a change in machine load hits all of them alike.
fn generation(g: &Generator, o: &BenchOptions, out: &mut dyn Write) -> Result<()> {
    let versus = o
        .versus
        .as_ref()
        .map(|s| Generator::new(g.model, s.clone(), 1))
        .transpose()?;
    let mut runs: Vec<(String, &Generator, Durability)> = vec![
        (
            format!("{}, ordered commits + fsync (default)", g.set.name),
            g,
            Durability::Ordered { fsync: true },
        ),
        (
            format!("{}, ordered commits, no fsync", g.set.name),
            g,
            Durability::Ordered { fsync: false },
        ),
        (
            format!("{}, unordered (before 0.2; unsafe on a kill)", g.set.name),
            g,
            Durability::Unordered,
        ),
    ];
    if let Some(v) = &versus {
        runs.push((
            format!("{}, ordered commits + fsync", v.set.name),
            v,
            Durability::default(),
        ));
    }
    let dir = Scratch::new()?;
    let mut ips = vec![Vec::new(); runs.len()];
    for r in 0..o.repeat {
        for (k, (name, g, durability)) in runs.iter().enumerate() {
            let path = dir.file(&format!("bench{r}-{k}.h5"));
            let cfg = RunConfig {
                threads: o.threads,
                force: true,
                compression: o.compression,
                durability: *durability,
                ..RunConfig::new(path.clone(), o.n)
            };
            let s = run(g, &cfg, |_| {}, None)?;
            ips[k].push(s.images_per_second());
            let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
            writeln!(
                out,
                "  run {r}, {name}: {:.1} images/s, {:.2} MB/image on disk",
                s.images_per_second(),
                size as f64 / s.written as f64 / 1e6
            )
            .map_err(out_err)?;
            let _ = std::fs::remove_file(&path);
        }
    }
    let c = &o.set.camera;
    let base = median(&mut ips[0].clone());
    writeln!(
        out,
        "generation (pose, skin, checks, scene, BVH, cast, sensor, HDF5 write), {}×{}, {} threads, medians; ratios against the first line:",
        c.width, c.height, o.threads
    )
    .map_err(out_err)?;
    for (k, (name, _, _)) in runs.iter().enumerate() {
        let m = median(&mut ips[k]);
        writeln!(
            out,
            "  {name:58} {m:7.1} images/s, {:6.2} ms/image, {:.3}×",
            1e3 / m,
            m / base
        )
        .map_err(out_err)?;
    }
    Ok(())
}
