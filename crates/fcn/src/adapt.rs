//! Adapting a model to one room (`fcn adapt`): a few depth frames of the user's room with
//! nobody in it become training samples, and the model is fine-tuned on them.
//!
//! A network trained on generated rooms alone takes what it has never seen for a person: a
//! real office chair, a shelf of objects, a door frame. Frames of the very room it will watch
//! are the strongest cure, and cheap to get: a few seconds of the camera with nobody in view.
//! From them this module makes three kinds of sample, all at the model's own camera:
//!
//! - **negatives**: the room's frames, augmented (mirrored, zoomed about a random point, depth
//!   scaled), every label background;
//! - **composites**: an augmented room frame with a generated person pasted in where the person
//!   is nearer than the room (or the room has no reading), labelled with the person's parts —
//!   without them the network learns that real sensor texture means background and stops
//!   seeing real people;
//! - **cutouts** (none by default): generated people alone, every other pixel without a
//!   reading, as data sets that remove the background ship their frames (UTD-MHAD, MSR
//!   Action3D); a model fine-tuned on room frames alone learns that a person stands on a
//!   floor and drops the shins and feet of such frames;
//! - **generated** samples of a preset (`room-people` by default), so that what the model knew
//!   of people is kept.
//!
//! They go into one samples file of the data contract (`adapt-samples.h5`) beside the new
//! model, and the model is fine-tuned on it for a few epochs at a low learning rate. The share of
//! valid pixels labelled as a body part, before and after, is measured on frames of the room
//! that took no part in training.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use candle_core::Device;
use dataset::frames::{self, FrameFile};
use dataset::{Camera, Compression, GroundTruth, Intrinsics, Sample, Writer};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use raycast_gen::generate::Generator;
use raycast_gen::scene::sets::SetDef;
use rayon::prelude::*;

use crate::checkpoint::Checkpoint;
use crate::error::{Error, Result};
use crate::infer::{frame_intrinsics, CameraHint, Predictor};
use crate::optim::Optimiser;
use crate::train::{self, Progress, TrainConfig};

/// The samples file written beside the adapted model.
pub const SAMPLES_FILE: &str = "adapt-samples.h5";

/// Readings farther than this (metres) are dropped from augmented room frames: beyond the
/// generated rooms' reach, and where structured-light readings are mostly noise.
pub const FAR_READING_M: f32 = 9.5;

/// How many samples of each kind `fcn adapt` writes (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SampleMix {
    /// Augmented copies of the room frames, all background.
    pub negatives: usize,
    /// Room frames with a generated person pasted in.
    pub composites: usize,
    /// Generated people with no background at all.
    pub cutouts: usize,
    /// Generated samples of the preset, to keep what the model knows of people.
    pub generated: usize,
}

impl SampleMix {
    pub fn total(&self) -> usize {
        self.negatives + self.composites + self.cutouts + self.generated
    }
}

/// Settings of one `fcn adapt` run.
#[derive(Debug, Clone)]
pub struct AdaptConfig {
    /// The model to adapt; `None`: the shipped one.
    pub model: Option<PathBuf>,
    /// Frames of the room with nobody in them (files, folders, globs) to train on.
    pub frames: Vec<PathBuf>,
    /// Frames of the same room, also with nobody in them, to measure on. Empty: the last third
    /// of `frames` (in name order, so later seconds of a recording) is kept out for this.
    pub test: Vec<PathBuf>,
    /// For frames whose file holds no intrinsics.
    pub camera: Option<CameraHint>,
    /// Units per metre of 16-bit PNGs (1000: millimetres).
    pub png_units_per_metre: f32,
    /// The new model's directory.
    pub out: PathBuf,
    /// The samples made of them and of generated people.
    pub mix: SampleMix,
    /// The generator's preset for the composites' people and the generated samples.
    pub preset: String,
    /// More samples files (of the model's camera) to fine-tune on beside the room's.
    pub train_with: Vec<PathBuf>,
    /// Also keep every epoch's weights in `out/epoch-N/`.
    pub keep_epochs: bool,
    /// Fine-tuning epochs on top of the model's own.
    pub epochs: usize,
    /// Fine-tuning learning rate (AdamW).
    pub lr: f64,
    pub seed: u64,
    /// How the share called person is measured: mirror averaging and people-only labels, as
    /// `fcn predict` does by default.
    pub mirror: bool,
    pub people_only: bool,
    pub force: bool,
    pub progress: Option<Arc<dyn Progress>>,
}

impl AdaptConfig {
    /// The recipe measured on real rooms: 240 negatives, 240 composites and 960 generated
    /// samples an epoch, two epochs at 5e-5.
    pub fn new(frames: Vec<PathBuf>, out: PathBuf) -> Self {
        Self {
            model: None,
            frames,
            test: Vec::new(),
            camera: None,
            png_units_per_metre: 1000.0,
            out,
            mix: SampleMix {
                negatives: 240,
                composites: 240,
                cutouts: 0,
                generated: 960,
            },
            preset: "room-people".into(),
            train_with: Vec::new(),
            keep_epochs: false,
            epochs: 2,
            lr: 5e-5,
            seed: 0,
            mirror: true,
            people_only: true,
            force: false,
            progress: None,
        }
    }
}

/// One frame's share of valid pixels labelled as a body part, before and after.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameShare {
    pub name: String,
    pub before: f64,
    pub after: f64,
}

/// What [`adapt`] did.
#[derive(Debug, Clone)]
pub struct AdaptReport {
    pub model: PathBuf,
    pub samples: PathBuf,
    /// The frames trained on.
    pub trained_on: Vec<String>,
    /// Frames it did not train on.
    pub held_out: Vec<FrameShare>,
    /// The frames it trained on, for comparison.
    pub training_frames: Vec<FrameShare>,
    pub notes: Vec<String>,
}

/// A frame of the room as read, with its intrinsics.
#[derive(Debug, Clone)]
pub struct RoomFrame {
    pub name: String,
    pub depth: Vec<f32>,
    pub width: usize,
    pub height: usize,
    pub intrinsics: Intrinsics,
}

/// Reads every frame of `inputs`.
pub fn read_room_frames(
    inputs: &[PathBuf],
    hint: &Option<CameraHint>,
    png_units_per_metre: f32,
    notes: &mut Vec<String>,
) -> Result<Vec<RoomFrame>> {
    let mut out = Vec::new();
    for path in frames::open_frames(inputs)? {
        let f = FrameFile::open_with(&path, png_units_per_metre)?;
        for i in 0..f.len() {
            let frame = f.read(i)?;
            let (k, note) = frame_intrinsics(&frame, hint)?;
            notes.extend(note);
            let stem = path
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            out.push(RoomFrame {
                name: if f.len() > 1 {
                    format!("{stem}[{i}]")
                } else {
                    stem
                },
                depth: frame.depth,
                width: frame.width,
                height: frame.height,
                intrinsics: k,
            });
        }
    }
    Ok(out)
}

/// `depth` (of a `width`×`height` frame with intrinsics `k`) as the camera `to` would see it
/// from the same point: each of `to`'s pixels takes the reading its ray meets in the frame
/// (nearest pixel), no reading outside the frame. A change of intrinsics about one optical
/// centre needs no depth: it only moves the pixels.
pub fn to_camera(
    depth: &[f32],
    width: usize,
    height: usize,
    k: &Intrinsics,
    to: &Camera,
) -> Vec<f32> {
    let mut out = vec![0f32; to.width * to.height];
    for v in 0..to.height {
        let y = (v as f64 - to.cy) / to.fy;
        let sv = (k.cy + y * k.fy).round();
        if sv < 0.0 || sv >= height as f64 {
            continue;
        }
        for u in 0..to.width {
            let x = (u as f64 - to.cx) / to.fx;
            let su = (k.cx + x * k.fx).round();
            if su < 0.0 || su >= width as f64 {
                continue;
            }
            out[v * to.width + u] = depth[sv as usize * width + su as usize];
        }
    }
    out
}

/// One random change of a room frame: mirror, zoom about a point, depth scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Augment {
    pub mirror: bool,
    /// 1.0–1.35: the frame magnified about `centre`.
    pub zoom: f32,
    /// The fixed point of the zoom, in pixels.
    pub centre: (f32, f32),
    /// 0.85–1.15: every reading times this (the same room nearer or farther).
    pub depth_scale: f32,
}

impl Augment {
    pub fn draw(rng: &mut impl Rng, width: usize, height: usize) -> Self {
        Self {
            mirror: rng.random_bool(0.5),
            zoom: rng.random_range(1.0..1.35),
            centre: (
                rng.random_range(0.0..width as f32),
                rng.random_range(0.0..height as f32),
            ),
            depth_scale: rng.random_range(0.85..1.15),
        }
    }

    /// The augmented depth of a `width`×`height` frame (nearest pixel; readings beyond
    /// [`FAR_READING_M`] dropped).
    pub fn apply(&self, depth: &[f32], width: usize, height: usize) -> Vec<f32> {
        let mut out = vec![0f32; width * height];
        let (cx, cy) = self.centre;
        for v in 0..height {
            let sy = (cy + (v as f32 + 0.5 - cy) / self.zoom).floor();
            if sy < 0.0 || sy >= height as f32 {
                continue;
            }
            for u in 0..width {
                let uu = if self.mirror { width - 1 - u } else { u };
                let sx = (cx + (uu as f32 + 0.5 - cx) / self.zoom).floor();
                if sx < 0.0 || sx >= width as f32 {
                    continue;
                }
                let d = depth[sy as usize * width + sx as usize] * self.depth_scale;
                out[v * width + u] = if d.is_finite() && d > 0.0 && d <= FAR_READING_M {
                    d
                } else {
                    0.0
                };
            }
        }
        out
    }
}

/// Pastes the people of `person` (a generated sample at the same camera) into `room`: each
/// person pixel whose reading is nearer than the room's, or where the room has none, takes the
/// person's depth and label; everything else keeps the room, labelled background.
pub fn composite(room: &[f32], person: &Sample) -> Sample {
    let mut depth = room.to_vec();
    let mut label = vec![0u8; room.len()];
    let mut instance = vec![0u8; room.len()];
    for i in 0..room.len() {
        let (d, l) = (person.depth[i], person.label[i]);
        if l > 0 && d > 0.0 && (room[i] <= 0.0 || d < room[i]) {
            depth[i] = d;
            label[i] = l;
            instance[i] = person.instance[i];
        }
    }
    Sample {
        depth,
        label,
        instance,
        truth: person.truth.clone(),
    }
}

/// The share of valid pixels (a reading, within the model's range) labelled as a body part.
pub fn person_share(depth: &[f32], labels: &[u8]) -> f64 {
    let (mut valid, mut person) = (0usize, 0usize);
    for (&d, &l) in depth.iter().zip(labels) {
        if d > 0.0 && d.is_finite() {
            valid += 1;
            person += (l > 0) as usize;
        }
    }
    person as f64 / valid.max(1) as f64
}

/// Each frame's share labelled as a body part by `p`.
fn shares(p: &Predictor, frames: &[RoomFrame]) -> Result<Vec<f64>> {
    frames
        .iter()
        .map(|f| {
            let (pred, _) =
                p.predict_camera(&f.depth, 1, f.width, f.height, &f.intrinsics, false)?;
            Ok(person_share(&f.depth, &pred.labels))
        })
        .collect()
}

/// A generator of the preset, at the model's camera.
fn generator<'m>(
    human: &'m raycast_gen::human::HumanModel,
    preset: &str,
    camera: &Camera,
    seed: u64,
) -> Result<Generator<'m>> {
    let bad = |e: raycast_gen::Error| Error::Invalid(format!("generator: {e}"));
    let mut set = SetDef::preset_named(preset).map_err(bad)?;
    set.camera = *camera;
    Generator::new(human, set, seed).map_err(bad)
}

/// Writes the adaptation samples of `mix` for `rooms` at `camera` into `path`, in the order
/// negatives, composites, cutouts, generated. Deterministic in `seed`.
pub fn write_samples(
    rooms: &[Vec<f32>],
    camera: &Camera,
    preset: &str,
    mix: SampleMix,
    seed: u64,
    path: &Path,
    force: bool,
) -> Result<PathBuf> {
    if rooms.is_empty() {
        return Err(Error::Invalid(
            "no room frame to adapt to: give frames of the room with nobody in them".into(),
        ));
    }
    let human = crate::online::human()?;
    let g = generator(human, preset, camera, seed)?;
    let SampleMix {
        negatives,
        composites,
        cutouts,
        generated,
    } = mix;
    let mut meta = g.meta(mix.total());
    meta.source = format!(
        "fcn adapt: {negatives} augmented room frames, {composites} composites with {preset} people, {cutouts} {preset} people with no background, {generated} {preset} samples (from {} frames)",
        rooms.len()
    );
    let mut w = Writer::create(path, &meta, Compression::Gzip1, force)?;
    let (cw, ch) = (camera.width, camera.height);
    // People for the composites: generated samples that show someone, in index order.
    let mut next_person = 0u64;
    let mut people = |n: usize| -> Result<Vec<Sample>> {
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            let batch: Vec<u64> = (next_person..next_person + n as u64).collect();
            next_person += n as u64;
            let got = batch
                .par_iter()
                .map(|&i| g.generate(1_000_000 + i).map(|x| x.sample))
                .collect::<raycast_gen::Result<Vec<_>>>()
                .map_err(|e| Error::Invalid(format!("generator: {e}")))?;
            out.extend(
                got.into_iter()
                    .filter(|s| s.label.iter().any(|&l| l > 0))
                    .take(n - out.len()),
            );
        }
        Ok(out)
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xada9_7000);
    let mut slot = 0;
    const CHUNK: usize = 16;
    for k in 0..negatives {
        let a = Augment::draw(&mut rng, cw, ch);
        let room = &rooms[k % rooms.len()];
        let depth = a.apply(room, cw, ch);
        let n = depth.len();
        w.write_sample(
            slot,
            &Sample {
                depth,
                label: vec![0; n],
                instance: vec![0; n],
                truth: GroundTruth {
                    people: Vec::new(),
                    seed,
                    index: slot as u64,
                },
            },
        )?;
        slot += 1;
    }
    let mut left = composites;
    while left > 0 {
        let n = left.min(CHUNK);
        for person in people(n)? {
            let a = Augment {
                mirror: false,
                ..Augment::draw(&mut rng, cw, ch)
            };
            let room = a.apply(&rooms[rng.random_range(0..rooms.len())], cw, ch);
            let mut s = composite(&room, &person);
            s.truth.index = slot as u64;
            w.write_sample(slot, &s)?;
            slot += 1;
        }
        left -= n;
    }
    // A cutout is a composite into a room with no reading anywhere.
    let nothing = vec![0f32; cw * ch];
    let mut left = cutouts;
    while left > 0 {
        let n = left.min(CHUNK);
        for person in people(n)? {
            let mut s = composite(&nothing, &person);
            s.truth.index = slot as u64;
            w.write_sample(slot, &s)?;
            slot += 1;
        }
        left -= n;
    }
    for first in (0..generated).step_by(CHUNK) {
        let items: Vec<u64> = (first..(first + CHUNK).min(generated))
            .map(|i| i as u64)
            .collect();
        let samples = items
            .par_iter()
            .map(|&i| g.generate(i).map(|x| x.sample))
            .collect::<raycast_gen::Result<Vec<_>>>()
            .map_err(|e| Error::Invalid(format!("generator: {e}")))?;
        for s in samples {
            w.write_sample(slot, &s)?;
            slot += 1;
        }
        w.commit()?;
    }
    Ok(w.finish()?)
}

/// Fine-tunes the model on frames of one room with nobody in it (see the module doc) into
/// `cfg.out`, and measures the share of pixels called person before and after on frames it
/// did not train on.
pub fn adapt(cfg: &AdaptConfig, device: &Device) -> Result<AdaptReport> {
    let mut notes = Vec::new();
    let mut frames = read_room_frames(
        &cfg.frames,
        &cfg.camera,
        cfg.png_units_per_metre,
        &mut notes,
    )?;
    let test = if cfg.test.is_empty() {
        if frames.len() < 2 {
            return Err(Error::Invalid(format!(
                "{} room frame given: adapting needs at least two (a third of them, at least one, is kept out to measure on), or frames to measure on",
                frames.len()
            )));
        }
        let keep = frames.len() - frames.len().div_ceil(3);
        frames.split_off(keep)
    } else {
        read_room_frames(&cfg.test, &cfg.camera, cfg.png_units_per_metre, &mut notes)?
    };
    if frames.is_empty() {
        return Err(Error::Invalid("no room frame to train on".into()));
    }
    let base = Checkpoint::load_or_shipped(cfg.model.as_deref(), device)?;
    let camera = base.config.camera();
    let config_path = cfg.out.join(crate::checkpoint::CONFIG);
    if config_path.exists() && !cfg.force {
        return Err(Error::CheckpointExists { path: config_path });
    }
    std::fs::create_dir_all(&cfg.out).map_err(Error::io(&cfg.out))?;
    let rooms: Vec<Vec<f32>> = frames
        .iter()
        .map(|f| to_camera(&f.depth, f.width, f.height, &f.intrinsics, &camera))
        .collect();
    let samples = write_samples(
        &rooms,
        &camera,
        &cfg.preset,
        cfg.mix,
        cfg.seed,
        &cfg.out.join(SAMPLES_FILE),
        true,
    )?;
    // The base model becomes the checkpoint the fine-tune resumes (with fresh moments).
    Checkpoint::save(&cfg.out, &base.config, &base.model)?;
    let _ = std::fs::remove_file(cfg.out.join(crate::checkpoint::OPTIMISER));
    let (arch, epochs_done, batch, scale) = (
        base.config.arch,
        base.config.epochs_done,
        base.config.training.batch,
        base.config.scale,
    );
    let before = Predictor::new(base)
        .with_mirror(cfg.mirror)
        .with_people_only(cfg.people_only);
    let (before_test, before_train) = (shares(&before, &test)?, shares(&before, &frames)?);
    let tc = TrainConfig {
        arch,
        epochs: epochs_done + cfg.epochs,
        batch,
        scale,
        seed: cfg.seed,
        optimiser: Optimiser::adamw().with_lr(cfg.lr),
        resume: true,
        resume_lr: Some(cfg.lr),
        mirror: true,
        keep_epochs: cfg.keep_epochs,
        progress: cfg.progress.clone(),
        ..TrainConfig::thesis(
            std::iter::once(samples.clone())
                .chain(cfg.train_with.iter().cloned())
                .collect(),
            cfg.out.clone(),
        )
    };
    train::train(&tc, device)?;
    let after = Predictor::load(&cfg.out, device)?
        .with_mirror(cfg.mirror)
        .with_people_only(cfg.people_only);
    let (after_test, after_train) = (shares(&after, &test)?, shares(&after, &frames)?);
    let rows = |fs: &[RoomFrame], b: Vec<f64>, a: Vec<f64>| {
        fs.iter()
            .zip(b.into_iter().zip(a))
            .map(|(f, (before, after))| FrameShare {
                name: f.name.clone(),
                before,
                after,
            })
            .collect()
    };
    Ok(AdaptReport {
        model: cfg.out.clone(),
        samples,
        trained_on: frames.iter().map(|f| f.name.clone()).collect(),
        held_out: rows(&test, before_test, after_test),
        training_frames: rows(&frames, before_train, after_train),
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam(w: usize, h: usize, f: f64) -> Camera {
        Camera {
            width: w,
            height: h,
            fx: f,
            fy: f,
            cx: (w as f64 - 1.0) / 2.0,
            cy: (h as f64 - 1.0) / 2.0,
            max_depth: 10.0,
        }
    }

    #[test]
    fn the_same_camera_sees_the_same_frame_and_a_wider_one_sees_it_smaller() {
        let c = cam(8, 6, 10.0);
        let depth: Vec<f32> = (0..48).map(|i| 1.0 + i as f32).collect();
        assert_eq!(to_camera(&depth, 8, 6, &c.intrinsics(), &c), depth);
        // Half the focal length: the frame fills the middle half, no reading around it.
        let wide = to_camera(&depth, 8, 6, &c.intrinsics(), &cam(8, 6, 5.0));
        assert_eq!(wide[0], 0.0);
        assert!(wide[3 * 8 + 4] > 0.0);
    }

    #[test]
    fn augments_mirror_zoom_scale_and_drop_far_readings() {
        let (w, h) = (4, 2);
        let depth = vec![1.0, 2.0, 3.0, 9.0, 1.0, 2.0, 3.0, 4.0];
        let plain = Augment {
            mirror: false,
            zoom: 1.0,
            centre: (0.0, 0.0),
            depth_scale: 1.1,
        };
        let out = plain.apply(&depth, w, h);
        assert!((out[0] - 1.1).abs() < 1e-6 && (out[2] - 3.3).abs() < 1e-6);
        assert_eq!(out[3], 0.0, "9.9 m is beyond the far cut");
        let m = Augment {
            mirror: true,
            depth_scale: 1.0,
            ..plain
        };
        assert_eq!(m.apply(&depth, w, h)[4..], [4.0, 3.0, 2.0, 1.0]);
        let z = Augment {
            zoom: 2.0,
            centre: (2.0, 1.0),
            depth_scale: 1.0,
            ..m
        };
        // Magnified twice about the middle: the middle two columns fill the row.
        assert_eq!(z.apply(&depth, w, h)[4..], [3.0, 3.0, 2.0, 2.0]);
    }

    #[test]
    fn a_person_is_pasted_only_where_nearer_than_the_room() {
        let room = vec![2.0, 2.0, 0.0, 1.0];
        let person = Sample {
            depth: vec![1.5, 3.0, 1.5, 1.5],
            label: vec![3, 3, 4, 0],
            instance: vec![1, 1, 1, 0],
            truth: GroundTruth::default(),
        };
        let s = composite(&room, &person);
        assert_eq!(s.depth, vec![1.5, 2.0, 1.5, 1.0]);
        assert_eq!(s.label, vec![3, 0, 4, 0]);
        assert_eq!(s.instance, vec![1, 0, 1, 0]);
        assert_eq!(person_share(&s.depth, &s.label), 0.5);
    }
}
