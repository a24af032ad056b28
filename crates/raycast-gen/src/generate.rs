//! Sample i = f(seed, i, set): the whole per-sample pipeline, and the parallel run that streams
//! samples into a `dataset::Writer`.
//!
//! Every sample draws from its own generator seeded by (global seed, i), so a sample's bytes do
//! not depend on thread count, shard split, order of completion or restarts.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::sync_channel;
use std::sync::Arc;
use std::time::Instant;

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::human::body::{BodySampler, PosedBody};
use crate::human::clothing::Clothing;
use crate::human::shape::SHAPE_NAMES;
use crate::human::HumanModel;
use crate::scene::sets::{Camera, SetDef};
use crate::scene::{compose_with, Placement};
use dataset::{Compression, Durability, GroundTruth, Kind, Meta, PersonTruth, Sample, Writer};

pub const GENERATOR: &str = concat!("raycast-gen ", env!("CARGO_PKG_VERSION"));

/// SplitMix64 of (seed, i): the seed of sample i.
pub fn sample_seed(global: u64, i: u64) -> u64 {
    dataset::stats::mix64(
        global
            ^ i.wrapping_mul(dataset::stats::GOLDEN_GAMMA)
                .wrapping_add(0xD1B5_4A32_D192_ED03),
    )
}

/// What one sample cost and contained.
#[derive(Debug, Clone, Default)]
pub struct SampleStats {
    pub pose_tries: usize,
    /// Bodies posed (one per person drawn; each took at least one try).
    pub bodies: usize,
    pub rays: usize,
    pub clutter: usize,
    pub occluder_fraction: Option<f32>,
}

/// Generates samples of one set with one human and camera.
pub struct Generator<'m> {
    pub model: &'m HumanModel,
    pub bodies: BodySampler<'m>,
    pub set: SetDef,
    pub seed: u64,
    /// Every body in this pose instead of drawn ones (tests of the pose stage: a T-pose).
    pub fixed_pose: Option<crate::human::body::PoseChoice>,
}

/// One generated sample with its intermediate products, for tests and previews.
pub struct Generated {
    pub sample: Sample,
    /// The scene as composed and rendered.
    pub scene: crate::render::Scene,
    /// The posed bodies, one per placed person.
    pub bodies: Vec<PosedBody>,
    pub placement: Placement,
    pub stats: SampleStats,
}

impl<'m> Generator<'m> {
    pub fn new(model: &'m HumanModel, set: SetDef, seed: u64) -> Result<Self> {
        set.validate()?;
        Ok(Self {
            model,
            bodies: BodySampler::new(model),
            set,
            seed,
            fixed_pose: None,
        })
    }

    pub fn camera(&self) -> &Camera {
        &self.set.camera
    }

    /// The file metadata for `len` samples of this generator.
    pub fn meta(&self, len: usize) -> Meta {
        let c = self.camera();
        Meta {
            kind: Kind::Samples,
            len,
            width: c.width,
            height: c.height,
            intrinsics: c.intrinsics(),
            max_depth: c.max_depth,
            joint_names: self.model.joint_names.clone(),
            shape_names: SHAPE_NAMES.iter().map(|s| s.to_string()).collect(),
            max_people: self.set.people_range().1 as usize,
            set_json: self.set.to_json(),
            generator: GENERATOR.into(),
            global_seed: self.seed,
            source: self.model.source.clone(),
        }
    }

    /// One body of sample `i`, standing or freely posed and dressed or not as the set's
    /// `standing_share` and `clothing_share` draw (no draws without them: sets 1–4 keep their
    /// streams).
    fn body(&self, rng: &mut ChaCha8Rng, i: u64) -> Result<PosedBody> {
        if let Some(pose) = &self.fixed_pose {
            return self.bodies.sample_with(rng, i, pose);
        }
        let mut b = match self.set.standing_share {
            Some(s) if rng.random::<f32>() < s => {
                self.bodies.sample_within(rng, i, &self.bodies.standing)?
            }
            _ => self.bodies.sample(rng, i)?,
        };
        if let Some(s) = self.set.clothing_share {
            if rng.random::<f32>() < s {
                Clothing::sample(rng).apply(self.model, &mut b.vertices);
            }
        }
        Ok(b)
    }

    /// Sample `i` of the set, with everything that went into it.
    pub fn generate(&self, i: u64) -> Result<Generated> {
        let seed = sample_seed(self.seed, i);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // Nobody in this frame? Drawn only where the set asks, so sets 1–4 keep their streams.
        let empty = match self.set.empty_share {
            Some(s) => rng.random::<f32>() < s,
            None => false,
        };
        // An empty frame still poses one body: it aims the camera and the room is laid out
        // around it, but it is never rendered.
        let mut bodies = vec![self.body(&mut rng, i)?];
        // More people only where the set asks for them, so one-person sets keep their streams.
        let (p0, p1) = self.set.people_range();
        if p1 > 1 && !empty {
            let k = rng.random_range(p0..=p1);
            for _ in 1..k {
                bodies.push(self.body(&mut rng, i)?);
            }
        }
        let cam = *self.camera();
        let (scene, placement) = compose_with(
            self.model,
            &self.bodies.hulls,
            &bodies,
            &self.set,
            &cam,
            empty,
            &mut rng,
        );
        // The sensor draws last, from the same stream, so nothing above depends on it.
        let params = self.set.sensor_params.clone().unwrap_or_default();
        let frame =
            crate::sensor::capture(&scene, &cam, self.set.sensor_kind(), &params, &mut rng)?;
        let people: Vec<PersonTruth> = placement
            .people
            .iter()
            .zip(&bodies)
            .map(|(p, body)| self.person_truth(p, body))
            .collect();
        // Ground truth lists the people placed: none in an empty frame, whose labels and
        // instances are all 0.
        let stats = SampleStats {
            pose_tries: bodies.iter().map(|b| b.tries).sum(),
            bodies: bodies.len(),
            rays: frame.rays,
            clutter: placement.clutter.len(),
            occluder_fraction: placement.occluder_fraction,
        };
        let sample = Sample {
            depth: frame.depth,
            label: frame.label,
            instance: frame.instance,
            truth: GroundTruth {
                people,
                seed,
                index: i,
            },
        };
        bodies.truncate(placement.people.len());
        Ok(Generated {
            sample,
            scene,
            bodies,
            placement,
            stats,
        })
    }

    /// One placed person's ground truth in the camera frame.
    fn person_truth(&self, p: &crate::scene::Placed, body: &PosedBody) -> PersonTruth {
        let m = p.camera_from_body;
        let joints: Vec<[f32; 3]> = body
            .posed
            .joint_heads()
            .iter()
            .map(|j| m.transform_point3(*j).to_array())
            .collect();
        let (part_centre, part_axis) = crate::truth::part_frames(
            &p.vertices,
            &self.model.triangles,
            &self.model.triangle_part,
        );
        let m4 = glam::Mat4::from(m);
        PersonTruth {
            joints,
            part_centre,
            part_axis,
            camera_from_body: std::array::from_fn(|r| std::array::from_fn(|c| m4.col(c)[r])),
            shape: body.phenotype.to_vec(),
            pose: body
                .pose
                .euler
                .iter()
                .map(|e: &Vec3| e.to_array())
                .collect(),
        }
    }
}

/// Which part of the set a run writes: shard `index` of `count` (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// The disjoint index range of this shard within `n` samples.
    pub fn range(&self, n: usize) -> std::ops::Range<usize> {
        (n * self.index / self.count)..(n * (self.index + 1) / self.count)
    }

    fn new(index: usize, count: usize) -> Result<Self> {
        if count == 0 || index >= count {
            return Err(Error::Invalid(format!(
                "shard {index}/{count} does not exist: I must be in 0..N"
            )));
        }
        Ok(Shard { index, count })
    }

    /// The shard of a Slurm job-array task (SLURM_ARRAY_TASK_ID of SLURM_ARRAY_TASK_COUNT), or
    /// the whole set outside one.
    pub fn from_env() -> Result<Self> {
        match (
            std::env::var("SLURM_ARRAY_TASK_ID"),
            std::env::var("SLURM_ARRAY_TASK_COUNT"),
        ) {
            (Ok(i), Ok(n)) => {
                let num = |v: &str, name: &str| {
                    v.trim()
                        .parse::<usize>()
                        .map_err(|_| Error::Invalid(format!("{name}='{v}' is not a number")))
                };
                Self::new(
                    num(&i, "SLURM_ARRAY_TASK_ID")?,
                    num(&n, "SLURM_ARRAY_TASK_COUNT")?,
                )
            }
            _ => Ok(Self::WHOLE),
        }
    }
}

impl std::str::FromStr for Shard {
    type Err = Error;
    /// "I/N", 0-based.
    fn from_str(s: &str) -> Result<Self> {
        let bad = || Error::Invalid(format!("shard '{s}': expected I/N, e.g. 0/4"));
        let (a, b) = s.split_once('/').ok_or_else(bad)?;
        let (i, n) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        Self::new(i, n)
    }
}

/// How a run writes its file.
#[derive(Debug, Clone)]
pub struct RunConfig {
    pub out: PathBuf,
    /// Samples in the whole set (all shards).
    pub n: usize,
    pub shard: Shard,
    pub threads: usize,
    pub force: bool,
    pub resume: bool,
    pub compression: Compression,
    /// When samples count as done; the default never marks a sample whose data is not on disk.
    pub durability: Durability,
    /// Set (by a signal handler, say) to end the run cleanly: no new samples are started, the
    /// written ones are committed, and the file stays incomplete for `--resume`.
    pub stop: Option<Arc<AtomicBool>>,
}

impl RunConfig {
    /// `n` samples into a new file `out`: the whole set, all cores, gzip level 1, ordered
    /// commits with fsync, no stop flag.
    pub fn new(out: PathBuf, n: usize) -> Self {
        Self {
            out,
            n,
            shard: Shard::WHOLE,
            threads: default_threads(),
            force: false,
            resume: false,
            compression: Compression::Gzip1,
            durability: Durability::default(),
            stop: None,
        }
    }

    /// Refuses settings a run could only fail on later: no samples, an output that exists
    /// (unless forced or resumed), an output folder that does not.
    pub fn check(&self) -> Result<()> {
        if self.n == 0 {
            return Err(Error::Invalid("a run needs at least one sample".into()));
        }
        if self.out.exists() && !self.force && !self.resume {
            return Err(dataset::Error::Exists {
                path: self.out.clone(),
            }
            .into());
        }
        if let Some(dir) = self.out.parent().filter(|d| !d.as_os_str().is_empty()) {
            if !dir.is_dir() {
                return Err(Error::Invalid(format!(
                    "{}: the output folder {} does not exist",
                    self.out.display(),
                    dir.display()
                )));
            }
        }
        Ok(())
    }
}

/// Where a run stands, passed to the progress callback after every written sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Samples written by this run.
    pub written: usize,
    /// Samples this run has to write.
    pub todo: usize,
    /// Samples of the file durably marked done (including earlier runs').
    pub committed: usize,
    /// Samples in the file.
    pub len: usize,
}

/// A sample on its way to the writer.
enum Ready {
    Packed(dataset::Packed),
    Raw(Sample),
}

/// What a run did.
#[derive(Debug, Clone, Default)]
pub struct RunSummary {
    pub written: usize,
    pub skipped: usize,
    /// Samples marked done that resume found damaged and wrote again.
    pub repaired: usize,
    /// Samples of the file durably done when the run ended.
    pub committed: usize,
    /// Samples in the file.
    pub len: usize,
    /// The run was stopped (`RunConfig::stop`) before the file was complete.
    pub interrupted: bool,
    pub seconds: f64,
    pub rays: usize,
    pub pose_tries: usize,
    pub bodies: usize,
    pub clutter: usize,
}

impl RunSummary {
    /// One line for people: what was written, how fast, and what it held.
    pub fn describe(&self, pixels_per_image: usize) -> String {
        let t = self.seconds.max(1e-9);
        format!(
            "wrote {} samples ({} already present{}) in {:.1} s: {:.1} images/s, {:.1} Mrays/s traced ({:.1} Mpixels/s), pose rejection {:.1} %, {:.1} clutter objects/sample",
            self.written,
            self.skipped,
            if self.repaired > 0 {
                format!(", {} damaged ones rewritten", self.repaired)
            } else {
                String::new()
            },
            self.seconds,
            self.images_per_second(),
            self.rays as f64 / t / 1e6,
            (self.written * pixels_per_image) as f64 / t / 1e6,
            100.0 * self.pose_rejection_rate(),
            self.clutter as f64 / self.written.max(1) as f64,
        )
    }

    pub fn images_per_second(&self) -> f64 {
        self.written as f64 / self.seconds.max(1e-9)
    }
    pub fn pose_rejection_rate(&self) -> f64 {
        if self.pose_tries == 0 {
            0.0
        } else {
            // Per body, not per sample: a sample of several people poses several bodies.
            (self.pose_tries - self.bodies) as f64 / self.pose_tries as f64
        }
    }
}

/// What stops a run from outside: the flag [`RunConfig::stop`] watches and the signal that set it.
pub struct Stop {
    pub flag: Arc<AtomicBool>,
    signal: Arc<std::sync::atomic::AtomicUsize>,
}

impl Stop {
    /// SIGINT and SIGTERM (what Slurm sends at the time limit) set the flag, so the run stops
    /// cleanly and commits what it wrote; a second signal ends the process at once.
    pub fn on_signals() -> Result<Self> {
        use signal_hook::consts::{SIGINT, SIGTERM};
        let flag = Arc::new(AtomicBool::new(false));
        let signal = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let cannot = |e: std::io::Error| Error::Invalid(format!("cannot watch for signals: {e}"));
        for sig in [SIGINT, SIGTERM] {
            // Registered first, so it sees the flag as it was before this signal set it.
            signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, flag.clone())
                .map_err(cannot)?;
            signal_hook::flag::register(sig, flag.clone()).map_err(cannot)?;
            signal_hook::flag::register_usize(sig, signal.clone(), sig as usize).map_err(cannot)?;
        }
        Ok(Self { flag, signal })
    }

    /// The last signal received (0: none).
    pub fn signal(&self) -> i32 {
        self.signal.load(Ordering::Relaxed) as i32
    }
}

/// Worker threads when none are asked for: all cores.
pub fn default_threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Generates the run's samples in parallel and streams them into the output file. `progress`
/// is called after each written sample. `stop_after` ends the run early without finishing the
/// file (used to test resume).
pub fn run(
    g: &Generator,
    cfg: &RunConfig,
    mut progress: impl FnMut(Progress),
    stop_after: Option<usize>,
) -> Result<RunSummary> {
    cfg.check()?;
    if cfg.shard.count == 0 || cfg.shard.index >= cfg.shard.count {
        return Err(Error::Invalid(format!(
            "shard {}/{} does not exist (shards are 0..{})",
            cfg.shard.index, cfg.shard.count, cfg.shard.count
        )));
    }
    let range = cfg.shard.range(cfg.n);
    if range.is_empty() {
        return Err(Error::Invalid(format!(
            "shard {}/{} of {} samples is empty",
            cfg.shard.index, cfg.shard.count, cfg.n
        )));
    }
    let meta = g.meta(range.len());
    let mut writer = if cfg.resume && cfg.out.exists() {
        Writer::resume(&cfg.out, &meta)?
    } else {
        Writer::create(&cfg.out, &meta, cfg.compression, cfg.force)?
    };
    writer.set_durability(cfg.durability);
    let todo: Vec<usize> = (0..range.len()).filter(|&s| !writer.done()[s]).collect();
    let mut summary = RunSummary {
        skipped: range.len() - todo.len(),
        repaired: writer.repaired().len(),
        len: range.len(),
        ..Default::default()
    };
    let stopped = || cfg.stop.as_ref().is_some_and(|s| s.load(Ordering::Relaxed));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(cfg.threads.max(1))
        .build()
        .map_err(|e| Error::Invalid(e.to_string()))?;
    let start = Instant::now();
    let abort = AtomicBool::new(false);
    let (tx, rx) = sync_channel::<(usize, Result<(Ready, SampleStats)>)>(cfg.threads.max(1) * 2);
    let compression = writer.compression();
    let limit = stop_after.unwrap_or(usize::MAX);
    let result = std::thread::scope(|s| -> Result<()> {
        let abort = &abort;
        let todo = &todo;
        // Owned here so an early return drops it, and blocked producers see a closed channel.
        let rx = rx;
        let base = range.start;
        s.spawn(move || {
            pool.install(|| {
                todo.par_iter().for_each_with(tx, |tx, &slot| {
                    if abort.load(Ordering::Relaxed) || stopped() {
                        return;
                    }
                    // Compression runs here, in parallel; the writer only stores chunks.
                    let r = g.generate((base + slot) as u64).map(|x| {
                        let ready = match dataset::pack(&x.sample, compression) {
                            Some(p) => Ready::Packed(p),
                            None => Ready::Raw(x.sample),
                        };
                        (ready, x.stats)
                    });
                    if tx.send((slot, r)).is_err() {
                        abort.store(true, Ordering::Relaxed);
                    }
                })
            })
        });
        for (slot, r) in rx.iter() {
            // Samples still in flight when a stop arrives are dropped; resume makes them.
            if stopped() {
                abort.store(true, Ordering::Relaxed);
                break;
            }
            let r = match r {
                Ok(r) => r,
                Err(e) => {
                    abort.store(true, Ordering::Relaxed);
                    return Err(e);
                }
            };
            let (ready, stats) = r;
            let written = match &ready {
                Ready::Packed(p) => writer.write_packed(slot, p),
                Ready::Raw(s) => writer.write_sample(slot, s),
            };
            if let Err(e) = written {
                abort.store(true, Ordering::Relaxed);
                return Err(e.into());
            }
            summary.written += 1;
            summary.rays += stats.rays;
            summary.pose_tries += stats.pose_tries;
            summary.bodies += stats.bodies;
            summary.clutter += stats.clutter;
            progress(Progress {
                written: summary.written,
                todo: todo.len(),
                committed: writer.committed(),
                len: range.len(),
            });
            if summary.written >= limit {
                abort.store(true, Ordering::Relaxed);
                break;
            }
        }
        Ok(())
    });
    result?;
    summary.committed = writer.commit()?;
    // The last commit, reported before the file is marked complete.
    progress(Progress {
        written: summary.written,
        todo: todo.len(),
        committed: summary.committed,
        len: range.len(),
    });
    if summary.committed == range.len() {
        writer.finish()?;
    } else {
        summary.interrupted = stopped();
    }
    summary.seconds = start.elapsed().as_secs_f64();
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_split_a_set_into_disjoint_ranges_that_cover_it() {
        for n in [0, 1, 7, 100, 101] {
            for count in 1..=6 {
                let mut next = 0;
                for index in 0..count {
                    let r = format!("{index}/{count}")
                        .parse::<Shard>()
                        .unwrap()
                        .range(n);
                    assert_eq!(r.start, next, "n {n}, shard {index}/{count}");
                    next = r.end;
                }
                assert_eq!(next, n);
            }
        }
        for bad in ["4/4", "1/0", "x/2", "3", "-1/2"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn sample_seeds_differ_per_sample_and_per_run() {
        let a: Vec<u64> = (0..1000).map(|i| sample_seed(0, i)).collect();
        let mut b = a.clone();
        b.sort_unstable();
        b.dedup();
        assert_eq!(b.len(), a.len());
        assert_ne!(sample_seed(0, 5), sample_seed(1, 5));
    }
}
