//! Inference: depth images -> predicted masks (and probabilities) at the input's full resolution,
//! written to an HDF5 predictions file, with optional PNG previews in Table 3.1 colours.

use std::path::{Path, PathBuf};
use std::time::Instant;

use candle_core::{Device, Tensor};
use dataset::frames::{self, FrameFailure, FrameFile, FrameFormat, InputFrames};
use dataset::{
    classes::colour, Camera, Compression, Intrinsics, Kind, Meta, Reader, Writer, NUM_CLASSES,
};

use crate::checkpoint::Checkpoint;
use crate::error::{Error, Result};
use crate::model::Model;
use crate::prepare::{clear_holes, depth_guided_sources, gather_cells, Prep};
use crate::resample::Resampler;

/// Argmax labels [n·h·w] of a batch of inputs [n,1,h,w].
pub fn argmax(model: &Model, x: &Tensor) -> Result<Vec<u8>> {
    let y = model.forward(x)?.argmax(1)?.flatten_all()?;
    Ok(y.to_vec1::<u32>()?.into_iter().map(|v| v as u8).collect())
}

/// Mean log-probabilities `[n,13,h,w]` of the network on `n` inputs `[n,h,w]` and on their
/// mirror images (the mirrored scores flipped back, left and right parts swapped). Both run
/// as one batch; the flips and the log-softmax run on the host (candle's index-select and
/// softmax cost as much as the second pass).
fn mirrored_mean(model: &Model, input: &[f32], n: usize, h: usize, w: usize) -> Result<Tensor> {
    use rayon::prelude::*;
    let hw = h * w;
    let mut both = Vec::with_capacity(2 * n * hw);
    for img in input.chunks_exact(hw) {
        both.extend_from_slice(img);
        for row in img.chunks_exact(w) {
            both.extend(row.iter().rev());
        }
    }
    let x = Tensor::from_vec(both, (2 * n, 1, h, w), model.device())?;
    let scores = model.forward(&x)?.flatten_all()?.to_vec1::<f32>()?;
    let sides: [usize; NUM_CLASSES] =
        std::array::from_fn(|c| dataset::classes::mirror(c as u8) as usize);
    let per = NUM_CLASSES * hw;
    // log Σ_c exp(score) of every pixel of every pass.
    let mut lse = vec![0f32; 2 * n * hw];
    lse.par_chunks_mut(hw).enumerate().for_each(|(k, l)| {
        crate::ops::fused::per_pixel_lse(&scores[k * per..][..per], NUM_CLASSES, hw, |q, m, s| {
            l[q] = m + s
        });
    });
    let mut out = vec![0f32; n * per];
    out.par_chunks_mut(hw).enumerate().for_each(|(k, o)| {
        let (i, c) = (k / NUM_CLASSES, k % NUM_CLASSES);
        let a = &scores[2 * i * per + c * hw..][..hw];
        let b = &scores[(2 * i + 1) * per + sides[c] * hw..][..hw];
        let (la, lb) = (&lse[2 * i * hw..][..hw], &lse[(2 * i + 1) * hw..][..hw]);
        for r in 0..h {
            let row = r * w..(r + 1) * w;
            // Pixel x of the frame is pixel w-1-x of its mirror image.
            let mirrored = b[row.clone()].iter().zip(&lb[row.clone()]).rev();
            for ((o, (&a, &la)), (&b, &lb)) in o[row.clone()]
                .iter_mut()
                .zip(a[row.clone()].iter().zip(&la[row]))
                .zip(mirrored)
            {
                *o = 0.5 * ((a - la) + (b - lb));
            }
        }
    });
    Ok(Tensor::from_vec(
        out,
        (n, NUM_CLASSES, h, w),
        model.device(),
    )?)
}

/// Labels `[n,H,W]` and, when asked, probabilities ×255 `[n,13,H,W]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    pub labels: Vec<u8>,
    pub prob: Option<Vec<u8>>,
}

/// A loaded model ready to segment raw depth images (metres).
pub struct Predictor {
    pub checkpoint: Checkpoint,
    /// Averages the network's log-probabilities over the frame and its mirror image (left and
    /// right parts swapped back): twice the network time, and on the shipped model +1 to 2
    /// points of mean class accuracy on every held-out preset and +0.01 person IoU on the real
    /// frame (README). On by default; off for the lowest latency.
    pub mirror: bool,
    /// Keeps the labels of people only ([`people::keep_people`]): labelled blobs too small to
    /// be a person become background. On the shipped model it raised the person IoU of every
    /// held-out preset and of the real frame, for at most 1.4 points of mean class accuracy
    /// (README "People only"). On by default in [`Predictor::predict_camera`], `fcn
    /// predict` and `fcn eval`; [`Predictor::predict`] and [`Predictor::predict_resampled`]
    /// give the network's labels as they are.
    pub people_only: bool,
    /// With [`Predictor::people_only`], people that are no plausible body in 3D are dropped
    /// too ([`people::BodyCheck`]; off by default).
    pub body_check: Option<people::BodyCheck>,
}

/// Depths beyond which no pixel belongs to a person in [`Predictor::keep_people`].
const PERSON_RANGE: f32 = 20.0;

impl Predictor {
    pub fn new(checkpoint: Checkpoint) -> Self {
        Self {
            checkpoint,
            mirror: true,
            people_only: true,
            body_check: None,
        }
    }

    /// The same predictor with the body check of the people-only cleanup set.
    pub fn with_body_check(mut self, check: Option<people::BodyCheck>) -> Self {
        self.body_check = check;
        self
    }

    /// The same predictor with the people-only cleanup on or off.
    pub fn with_people_only(mut self, on: bool) -> Self {
        self.people_only = on;
        self
    }

    /// With [`Predictor::people_only`], the labels of `n` images `width` pixels wide, taken
    /// with intrinsics `k`, keep only their people; unchanged otherwise. Probabilities stay
    /// the network's.
    pub fn keep_people(
        &self,
        p: &mut Prediction,
        depth: &[f32],
        n: usize,
        width: usize,
        k: &Intrinsics,
    ) {
        if !self.people_only || n == 0 {
            return;
        }
        let px = p.labels.len() / n;
        let params = people::SplitParams {
            body_check: self.body_check,
            ..people::SplitParams::cleanup()
        };
        for (labels, depth) in p.labels.chunks_mut(px).zip(depth.chunks(px)) {
            let kept = people::keep_people(labels, depth, width, k, PERSON_RANGE, &params);
            labels.copy_from_slice(&kept);
        }
    }

    /// The same predictor with mirror averaging on or off.
    pub fn with_mirror(mut self, on: bool) -> Self {
        self.mirror = on;
        self
    }

    pub fn load(dir: &Path, device: &Device) -> Result<Self> {
        Ok(Self::new(Checkpoint::load(dir, device)?))
    }

    /// `dir`, or the shipped model when `None`.
    pub fn load_or_shipped(dir: Option<&Path>, device: &Device) -> Result<Self> {
        Ok(Self::new(Checkpoint::load_or_shipped(dir, device)?))
    }

    /// Segments `n` depth images of `width`×`height` (raw metres, row-major, concatenated; 0 =
    /// no reading). The model runs at its training scale; results are upsampled by depth (each
    /// pixel from the network cell of its own surface, [`depth_guided_sources`]) to
    /// full size, and pixels without a reading are labelled 0. This assumes the images come
    /// from the model's training camera; see [`Predictor::predict_camera`] for any camera.
    pub fn predict(
        &self,
        depth: &[f32],
        n: usize,
        width: usize,
        height: usize,
        with_prob: bool,
    ) -> Result<Prediction> {
        let prep = self.checkpoint.config.prep();
        let (w, h) = prep.size(width, height);
        if w == 0 || h == 0 {
            return Err(Error::Invalid(format!(
                "{width}×{height} images are too small for scale {}",
                self.checkpoint.config.scale
            )));
        }
        let px = width * height;
        let mut input = Vec::with_capacity(n * w * h);
        let mut nearest = Vec::with_capacity(n);
        for frame in depth.chunks_exact(px).take(n) {
            // As `Prep::image`, keeping each block's pixel for the way back.
            let idx = prep.nearest_in_blocks(frame, width, height);
            input.extend(idx.iter().map(|&j| prep.norm.apply(frame[j])));
            nearest.push(idx);
        }
        let (small, q) = self.run(input, n, w, h, with_prob)?;
        // Each pixel takes the cell of its own depth (see `depth_guided_sources`).
        let sources: Vec<Vec<u32>> = nearest
            .iter()
            .enumerate()
            .map(|(i, idx)| {
                let frame = &depth[i * px..(i + 1) * px];
                let cells = &small[i * w * h..(i + 1) * w * h];
                depth_guided_sources(frame, idx, cells, w, h, prep.factor, width, height)
            })
            .collect();
        let up = |v: &[u8], planes: usize| {
            let per = planes * w * h;
            let mut out = Vec::with_capacity(n * planes * px);
            for (i, src) in sources.iter().enumerate() {
                out.extend(gather_cells(&v[i * per..(i + 1) * per], planes, w * h, src));
            }
            out
        };
        let mut labels = up(&small, 1);
        clear_holes(&mut labels, depth);
        Ok(Prediction {
            labels,
            prob: q.map(|q| up(&q, NUM_CLASSES)),
        })
    }

    /// Runs the network on `n` normalised inputs of `w`×`h`: argmax labels and, when asked,
    /// probabilities ×255, both at the input's size.
    fn run(
        &self,
        input: Vec<f32>,
        n: usize,
        w: usize,
        h: usize,
        with_prob: bool,
    ) -> Result<(Vec<u8>, Option<Vec<u8>>)> {
        let model = &self.checkpoint.model;
        let scores = if self.mirror {
            mirrored_mean(model, &input, n, h, w)?
        } else {
            model.forward(&Tensor::from_vec(input, (n, 1, h, w), model.device())?)?
        };
        let small: Vec<u8> = scores
            .argmax(1)?
            .flatten_all()?
            .to_vec1::<u32>()?
            .into_iter()
            .map(|v| v as u8)
            .collect();
        let prob = if with_prob {
            let p = candle_nn::ops::softmax(&scores, 1)?
                .flatten_all()?
                .to_vec1::<f32>()?;
            Some(
                p.iter()
                    .map(|&v| (v * 255.0).round().clamp(0.0, 255.0) as u8)
                    .collect(),
            )
        } else {
            None
        };
        Ok((small, prob))
    }

    /// The camera the model was trained for (training files' size and intrinsics).
    pub fn camera(&self) -> Camera {
        self.checkpoint.config.camera()
    }

    /// Whether `width`×`height` images with intrinsics `k` are what the model was trained on:
    /// the training files' size and focal lengths (within 0.1 %).
    pub fn is_native(&self, width: usize, height: usize, k: &Intrinsics) -> bool {
        let c = self.camera();
        let near = |a: f64, b: f64| (a - b).abs() <= 1e-3 * b.abs();
        (width, height) == (c.width, c.height) && near(k.fx, c.fx) && near(k.fy, c.fy)
    }

    /// The mapping of `width`×`height` frames with intrinsics `k` onto the model's pixel size,
    /// or why such frames cannot be predicted.
    pub fn resampler(
        &self,
        width: usize,
        height: usize,
        k: &Intrinsics,
    ) -> std::result::Result<Resampler, String> {
        let (fx, fy) = self.checkpoint.config.net_focal();
        Resampler::new(width, height, k, fx, fy)
    }

    /// Segments `n` images of any camera: the model's own camera as in training
    /// ([`Predictor::predict`]), any other resampled to the model's pixel size
    /// ([`Predictor::predict_resampled`]), then with [`Predictor::people_only`] the people
    /// alone kept. The second value says which camera path, for the user.
    pub fn predict_camera(
        &self,
        depth: &[f32],
        n: usize,
        width: usize,
        height: usize,
        k: &Intrinsics,
        with_prob: bool,
    ) -> Result<(Prediction, Option<String>)> {
        let (mut p, note) = if self.is_native(width, height, k) {
            (self.predict(depth, n, width, height, with_prob)?, None)
        } else {
            let r = self
                .resampler(width, height, k)
                .map_err(|why| Error::Invalid(format!("{width}×{height} images: {why}")))?;
            let note = self.resample_note(&r, k);
            (self.predict_resampled(&r, depth, n, with_prob)?, Some(note))
        };
        self.keep_people(&mut p, depth, n, width, k);
        Ok((p, note))
    }

    /// What happens to frames of `r`'s camera, in one line.
    pub fn resample_note(&self, r: &Resampler, k: &Intrinsics) -> String {
        let c = self.camera();
        format!(
            "the model was trained on {}×{} images (fx {:.1}, fy {:.1}); these are {}×{} (fx {:.1}, fy {:.1}): {}",
            c.width, c.height, c.fx, c.fy, r.width, r.height, k.fx, k.fy, r.describe()
        )
    }

    /// One frame of `r`'s camera (intrinsics `k`) as `fcn predict --input` labels it: through
    /// `r` to the network and back ([`Predictor::predict_resampled`]), then with
    /// [`Predictor::people_only`] the people alone kept.
    pub fn predict_frame(
        &self,
        r: &Resampler,
        depth: &[f32],
        k: &Intrinsics,
        with_prob: bool,
    ) -> Result<Prediction> {
        let mut p = self.predict_resampled(r, depth, 1, with_prob)?;
        self.keep_people(&mut p, depth, 1, r.width, k);
        Ok(p)
    }

    /// What the network sees of one frame taken through `r`: its normalised input
    /// (`r.net_width`×`r.net_height`, the input of [`crate::model::Model::forward`] and of the
    /// ONNX graph, [`crate::export`]) and the resampled depth it was made from.
    pub fn resampled_input(&self, r: &Resampler, depth: &[f32]) -> (Vec<f32>, Vec<f32>) {
        // The grid already is the network's: normalise only.
        let prep = Prep {
            factor: 1,
            ..self.checkpoint.config.prep()
        };
        let d = r.depth(depth);
        let x = prep.image(&d, None, r.net_width, r.net_height).0;
        (x, d)
    }

    /// Segments `n` frames through `r`: each resampled (min of the valid readings) to the
    /// network grid, labels (and probabilities) mapped back to the frame's pixels.
    pub fn predict_resampled(
        &self,
        r: &Resampler,
        depth: &[f32],
        n: usize,
        with_prob: bool,
    ) -> Result<Prediction> {
        let px = r.width * r.height;
        let (w, h) = (r.net_width, r.net_height);
        let mut input = Vec::with_capacity(n * w * h);
        let mut grids = Vec::with_capacity(n);
        for i in 0..n {
            let (x, d) = self.resampled_input(r, &depth[i * px..(i + 1) * px]);
            input.extend(x);
            grids.push(d);
        }
        let (small, q) = self.run(input, n, w, h, with_prob)?;
        // Each pixel takes the cell of its own surface, as in `predict`.
        let sources: Vec<Vec<u32>> = grids
            .iter()
            .enumerate()
            .map(|(i, d)| {
                let cells = &small[i * w * h..(i + 1) * w * h];
                r.back_sources(&depth[i * px..(i + 1) * px], d, cells)
            })
            .collect();
        let back = |v: &[u8], planes: usize| {
            let per = planes * w * h;
            let mut out = Vec::with_capacity(n * planes * px);
            for (i, src) in sources.iter().enumerate() {
                out.extend(gather_cells(&v[i * per..(i + 1) * per], planes, w * h, src));
            }
            out
        };
        let mut labels = back(&small, 1);
        clear_holes(&mut labels, depth);
        Ok(Prediction {
            labels,
            prob: q.map(|q| back(&q, NUM_CLASSES)),
        })
    }
}

/// Settings of one `fcn predict` run.
#[derive(Debug, Clone)]
pub struct PredictConfig {
    /// Checkpoint directory; `None`: the shipped model.
    pub model: Option<PathBuf>,
    pub data: PathBuf,
    pub out: PathBuf,
    /// Also write per-class probabilities (`prob`, u8 ×255).
    pub prob: bool,
    /// Directory for PNG previews (depth | truth | prediction).
    pub preview: Option<PathBuf>,
    /// At most this many previews.
    pub preview_count: usize,
    pub batch: usize,
    pub force: bool,
    /// Mirror averaging ([`Predictor::mirror`]).
    pub mirror: bool,
    /// People-only labels ([`Predictor::people_only`]).
    pub people_only: bool,
}

#[derive(Debug, Clone)]
pub struct PredictReport {
    pub out: PathBuf,
    pub images: usize,
    pub seconds: f64,
    pub previews: Vec<PathBuf>,
    /// What was said on stderr (e.g. that images were resampled to the model's pixel size).
    pub notes: Vec<String>,
}

/// Predicts every sample of `cfg.data` into the predictions file `cfg.out`.
pub fn predict(cfg: &PredictConfig, device: &Device) -> Result<PredictReport> {
    let predictor = Predictor::load_or_shipped(cfg.model.as_deref(), device)?
        .with_mirror(cfg.mirror)
        .with_people_only(cfg.people_only);
    let reader = Reader::open_samples(&cfg.data)?;
    let meta = reader.meta().clone();
    let out_meta = Meta {
        kind: Kind::Predictions,
        source: cfg.data.display().to_string(),
        ..meta.clone()
    };
    // Whole or not at all: a killed run leaves no half-written predictions file (an older one
    // stays until the new one is complete).
    let mut writer = Writer::create_whole(&cfg.out, &out_meta, Compression::Gzip1, cfg.force)?;
    let indices = reader.indices()?;
    let (w, h) = (meta.width, meta.height);
    let start = Instant::now();
    let mut previews = Vec::new();
    let mut notes = Vec::new();
    let batch = cfg.batch.max(1);
    let resampler = if predictor.is_native(w, h, &meta.intrinsics) {
        None
    } else {
        let r = predictor
            .resampler(w, h, &meta.intrinsics)
            .map_err(|why| Error::Input {
                path: cfg.data.clone(),
                why,
            })?;
        let note = format!(
            "{}: {}",
            cfg.data.display(),
            predictor.resample_note(&r, &meta.intrinsics)
        );
        eprintln!("note: {note}");
        notes.push(note);
        Some(r)
    };
    for s in (0..meta.len).step_by(batch) {
        let e = (s + batch).min(meta.len);
        let depth = reader.depth_range(s..e)?;
        let mut p = match &resampler {
            None => predictor.predict(&depth, e - s, w, h, cfg.prob)?,
            Some(r) => predictor.predict_resampled(r, &depth, e - s, cfg.prob)?,
        };
        predictor.keep_people(&mut p, &depth, e - s, w, &meta.intrinsics);
        let truth = if cfg.preview.is_some() && previews.len() < cfg.preview_count {
            Some(reader.label_range(s..e)?)
        } else {
            None
        };
        for i in 0..e - s {
            let labels = &p.labels[i * w * h..(i + 1) * w * h];
            let prob = p
                .prob
                .as_ref()
                .map(|q| &q[i * NUM_CLASSES * w * h..(i + 1) * NUM_CLASSES * w * h]);
            writer.write_prediction(s + i, indices[s + i], labels, prob)?;
            if let (Some(dir), Some(t)) = (&cfg.preview, &truth) {
                if previews.len() < cfg.preview_count {
                    let path = dir.join(format!("{:06}.png", indices[s + i]));
                    let d = &depth[i * w * h..(i + 1) * w * h];
                    write_preview(
                        &path,
                        d,
                        &t[i * w * h..(i + 1) * w * h],
                        labels,
                        w,
                        h,
                        meta.max_depth,
                    )?;
                    previews.push(path);
                }
            }
        }
    }
    let out = writer.finish()?;
    Ok(PredictReport {
        out,
        images: meta.len,
        seconds: start.elapsed().as_secs_f64(),
        previews,
        notes,
    })
}

/// Writes `img` as a PNG at `path`, whole: under a temporary name, renamed once written
/// ([`dataset::atomic`]; not synced: there is one of these per frame).
pub fn save_png(path: &Path, img: &image::RgbImage) -> Result<()> {
    let staged = dataset::atomic::Staged::new(path);
    img.save_with_format(staged.path(), image::ImageFormat::Png)
        .map_err(Error::io(path))?;
    staged.commit_unsynced().map_err(Error::io(path))
}

/// Writes a PNG of three panels side by side: depth (near = bright), ground truth, prediction.
pub fn write_preview(
    path: &Path,
    depth: &[f32],
    truth: &[u8],
    pred: &[u8],
    w: usize,
    h: usize,
    max_depth: f32,
) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(Error::io(dir))?;
    }
    let mut img = image::RgbImage::new(3 * w as u32, h as u32);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let g = (255.0 * (1.0 - (depth[i] / max_depth).clamp(0.0, 1.0))) as u8;
            img.put_pixel(x as u32, y as u32, image::Rgb([g, g, g]));
            img.put_pixel((w + x) as u32, y as u32, image::Rgb(colour(truth[i])));
            img.put_pixel((2 * w + x) as u32, y as u32, image::Rgb(colour(pred[i])));
        }
    }
    save_png(path, &img)
}

/// Where the intrinsics of frames whose file holds none (PNGs) come from.
#[derive(Debug, Clone, PartialEq)]
pub enum CameraHint {
    /// `--camera NAME`: a preset, at its own size or scaled to frames of the same aspect ratio.
    Preset(String, Camera),
    /// `--intrinsics fx,fy,cx,cy`: for frames of any size.
    Intrinsics(Intrinsics),
}

impl CameraHint {
    /// `--camera NAME`.
    pub fn preset(name: &str) -> Result<Self> {
        Ok(Self::Preset(name.into(), Camera::preset(name)?))
    }

    /// `--intrinsics fx,fy,cx,cy` (pixels).
    pub fn parse_intrinsics(s: &str) -> Result<Self> {
        let bad = || {
            Error::Invalid(format!(
                "--intrinsics '{s}': expected fx,fy,cx,cy in pixels, e.g. 525,525,319.5,239.5"
            ))
        };
        let v: Vec<f64> = s
            .split(',')
            .map(|w| w.trim().parse::<f64>().map_err(|_| bad()))
            .collect::<Result<_>>()?;
        match v[..] {
            [fx, fy, cx, cy] if fx > 0.0 && fy > 0.0 && cx.is_finite() && cy.is_finite() => {
                Ok(Self::Intrinsics(Intrinsics { fx, fy, cx, cy }))
            }
            _ => Err(bad()),
        }
    }
}

/// Settings of one `fcn predict --input` run.
#[derive(Debug, Clone)]
pub struct FramesConfig {
    /// Checkpoint directory; `None`: the shipped model.
    pub model: Option<PathBuf>,
    /// Files, folders (their *.png, *.pcd, *.h5) and glob patterns.
    pub inputs: Vec<PathBuf>,
    /// Output folder: predictions.h5 and per frame `<stem>.labels.png`, `<stem>.classes.png`,
    /// `<stem>.overlay.png` (labels over depth) and `<stem>.cloud.ply` (labelled points).
    pub out: PathBuf,
    /// For frames whose file holds no intrinsics.
    pub camera: Option<CameraHint>,
    /// Units per metre of 16-bit PNGs (1000: millimetres).
    pub png_units_per_metre: f32,
    pub force: bool,
    /// Mirror averaging ([`Predictor::mirror`]).
    pub mirror: bool,
    /// People-only labels ([`Predictor::people_only`]).
    pub people_only: bool,
    /// The body check of the people-only labels ([`Predictor::body_check`]).
    pub body_check: Option<people::BodyCheck>,
}

/// What [`predict_frames`] did.
#[derive(Debug, Clone)]
pub struct FramesReport {
    pub predictions: PathBuf,
    /// Frames predicted (each in the predictions file and with its per-frame files).
    pub frames: usize,
    /// The files, or frames of them, that could not be predicted, in input order. The others
    /// were; the caller decides what the run's outcome is.
    pub failed: Vec<FrameFailure>,
    /// Files written beside the predictions file: per frame the labels, class-id and overlay
    /// PNGs and the labelled cloud (PLY), named after the frame's file. (A count, not a list:
    /// a run over a long folder holds nothing per frame it does not need.)
    pub per_frame_files: usize,
    /// Wall-clock of the whole run (reading, predicting, writing).
    pub seconds: f64,
    /// Per frame: resampling, network and mapping back only.
    pub predict_seconds: Vec<f64>,
    /// What was said on stderr.
    pub notes: Vec<String>,
}

/// Labels over depth, for a person to look at: body parts in their Table 3.1 colours, every
/// other pixel in grey by depth (near bright), no reading dark red.
pub fn overlay(depth: &[f32], labels: &[u8], w: usize, h: usize) -> image::RgbImage {
    let far = depth
        .iter()
        .copied()
        .filter(|d| d.is_finite() && *d > 0.0)
        .fold(0.0f32, f32::max)
        .max(1e-3);
    image::RgbImage::from_fn(w as u32, h as u32, |x, y| {
        let i = y as usize * w + x as usize;
        let (d, l) = (depth[i], labels[i]);
        if l > 0 {
            image::Rgb(colour(l))
        } else if d <= 0.0 {
            image::Rgb([70, 0, 0])
        } else {
            let g = (40.0 + 200.0 * (1.0 - d / far).clamp(0.0, 1.0)) as u8;
            image::Rgb([g, g, g])
        }
    })
}

/// The frame as a labelled point cloud (PLY, camera frame, metres; holes left out).
pub fn write_cloud(
    path: &Path,
    depth: &[f32],
    labels: &[u8],
    w: usize,
    k: &Intrinsics,
) -> Result<()> {
    let (mut points, mut class) = (Vec::new(), Vec::new());
    for (i, (&d, &l)) in depth.iter().zip(labels).enumerate() {
        if d > 0.0 && d.is_finite() {
            let p = k.back_project((i % w) as f64, (i / w) as f64, d as f64);
            points.push(p.map(|x| x as f32));
            class.push(l);
        }
    }
    dataset::ply::Ply {
        comment: "fcn predict: labelled cloud, OpenCV camera frame, metres",
        vertices: &points,
        class: &class,
        edges: &[],
        triangles: &[],
        binary: true,
    }
    .write(path)
    .map_err(Error::io(path))
}

/// The predictions file of a `--input` run, inside `out`.
pub const PREDICTIONS: &str = "predictions.h5";

/// The intrinsics of `frame`: the file's (PCD points, HDF5 attributes), else the hint's, else
/// an error. The second value is a note for the user, where there is something to say.
pub fn frame_intrinsics(
    frame: &frames::DepthFrame,
    hint: &Option<CameraHint>,
) -> Result<(Intrinsics, Option<String>)> {
    let (w, h) = (frame.width, frame.height);
    if let Some(k) = frame.intrinsics {
        let note = hint.as_ref().map(|_| {
            format!(
                "{}: intrinsics from the file (fx {:.2}, fy {:.2}, cx {:.2}, cy {:.2}); --camera/--intrinsics apply only to files without them",
                frame.path.display(), k.fx, k.fy, k.cx, k.cy
            )
        });
        return Ok((k, note));
    }
    match hint {
        Some(CameraHint::Intrinsics(k)) => Ok((*k, None)),
        Some(CameraHint::Preset(name, c)) if (c.width, c.height) == (w, h) => {
            Ok((c.intrinsics(), None))
        }
        Some(CameraHint::Preset(name, c)) if w * c.height == h * c.width => {
            let k = c.intrinsics().scaled((c.width, c.height), (w, h));
            let note = format!(
                "{}: {w}×{h}, camera preset {name} ({}×{}) scaled to it: fx {:.2}, fy {:.2}",
                frame.path.display(),
                c.width,
                c.height,
                k.fx,
                k.fy
            );
            Ok((k, Some(note)))
        }
        Some(CameraHint::Preset(name, c)) => Err(Error::Input {
            path: frame.path.clone(),
            why: format!(
                "the frame is {w}×{h} but camera preset {name} is {}×{} (another aspect ratio); pass this camera's --intrinsics fx,fy,cx,cy",
                c.width, c.height
            ),
        }),
        None => Err(Error::Input {
            path: frame.path.clone(),
            why: format!(
                "{}; pass --camera PRESET ({}) or --intrinsics fx,fy,cx,cy",
                match FrameFormat::of(&frame.path) {
                    Some(FrameFormat::Pcd) => "its points imply no pinhole intrinsics (fewer than 10 valid points, or a pinhole fit misses them by over 1 px RMS)",
                    _ => "the file holds no camera intrinsics",
                },
                Camera::PRESETS.join(", ")
            ),
        }),
    }
}

/// Output name stems, one per file: the file stem, or the whole file name where two inputs
/// share a stem (a.png and a.pcd).
fn stems(files: &[&FrameFile]) -> Vec<String> {
    let stem = |f: &&FrameFile| {
        f.path()
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "frame".into())
    };
    let all: Vec<String> = files.iter().map(stem).collect();
    let mut count: std::collections::HashMap<&str, usize> = std::collections::HashMap::new();
    for s in &all {
        *count.entry(s.as_str()).or_default() += 1;
    }
    files
        .iter()
        .zip(&all)
        .map(|(f, s)| {
            if count[s.as_str()] > 1 {
                f.path()
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_else(|| s.clone())
            } else {
                s.clone()
            }
        })
        .collect()
}

/// Predicts real depth frames (16-bit PNGs, organised PCDs, HDF5 samples files) into
/// `out/predictions.h5` (a predictions file of the contract) and, per frame,
/// `<stem>.labels.png` (Table 3.1 colours) and `<stem>.classes.png` (16-bit class ids).
/// Frames of another camera than the model's are resampled to its pixel size, and stderr says
/// so.
///
/// A file or frame that cannot be read or predicted (a broken file, a frame of another size
/// than the first, one whose camera cannot be brought to the model's pixels) does not stop the
/// run: the others are predicted and written, and the report names each failure. Only when
/// no frame at all could be predicted does it fail ([`Error::NoFrames`]). Each prediction's
/// `index` is its frame's position among the inputs ([`InputFrames`]), so files that failed
/// leave the others paired with their frames. Every file is written whole, under a temporary
/// name renamed into place.
pub fn predict_frames(cfg: &FramesConfig, device: &Device) -> Result<FramesReport> {
    let start = Instant::now();
    let predictor = Predictor::load_or_shipped(cfg.model.as_deref(), device)?
        .with_mirror(cfg.mirror)
        .with_people_only(cfg.people_only)
        .with_body_check(cfg.body_check);
    let inputs = InputFrames::open(&cfg.inputs, cfg.png_units_per_metre)?;
    let mut failed: Vec<FrameFailure> = inputs.failed().cloned().collect();
    // The run's size is the first readable file's: one predictions file holds one size.
    let Some((_, first)) = inputs.opened().next() else {
        return Err(Error::NoFrames { failed });
    };
    let (w, h) = (first.width(), first.height());
    let mut files: Vec<(u64, &FrameFile)> = Vec::new();
    for (k, f) in inputs.opened() {
        if (f.width(), f.height()) == (w, h) {
            files.push((k, f));
            continue;
        }
        let e = Error::SizeMismatch {
            path: f.path().into(),
            width: f.width(),
            height: f.height(),
            first: first.path().into(),
            first_width: w,
            first_height: h,
        };
        failed.push(FrameFailure::new(f.path(), None, k, &e));
    }
    // A missing flag, not a bad file: every PNG would fail alike.
    if cfg.camera.is_none() {
        if let Some((_, f)) = files
            .iter()
            .find(|(_, f)| FrameFormat::of(f.path()) == Some(FrameFormat::Png16))
        {
            return Err(Error::Input {
                path: f.path().into(),
                why: format!(
                    "a depth PNG holds no camera intrinsics; pass --camera PRESET ({}) or --intrinsics fx,fy,cx,cy",
                    Camera::PRESETS.join(", ")
                ),
            });
        }
    }
    let pred_path = cfg.out.join(PREDICTIONS);
    // Before any work: an existing predictions file is kept unless --force.
    if pred_path.exists() && !cfg.force {
        return Err(dataset::Error::Exists { path: pred_path }.into());
    }
    std::fs::create_dir_all(&cfg.out).map_err(Error::io(&cfg.out))?;
    // What runs killed while writing here left behind (their temporaries).
    dataset::atomic::remove_stale(&cfg.out).map_err(Error::io(&cfg.out))?;
    let total: usize = files.iter().map(|(_, f)| f.len()).sum();
    let names = stems(&files.iter().map(|(_, f)| *f).collect::<Vec<_>>());

    let mut notes: Vec<String> = Vec::new();
    let note = |n: String, notes: &mut Vec<String>| {
        if !notes.contains(&n) {
            eprintln!("note: {n}");
            notes.push(n);
        }
    };
    let mut writer: Option<Writer> = None;
    // Frames of `files` that failed so far.
    let mut skipped = 0;
    // The input position of the frame in each slot written.
    let mut indices: Vec<u64> = Vec::with_capacity(total);
    let mut per_frame_files = 0;
    let mut predict_seconds = Vec::with_capacity(total);
    for ((k0, file), stem) in files.iter().zip(&names) {
        for i in 0..file.len() {
            let index = k0 + i as u64;
            let frame_no = (file.len() > 1).then_some(i);
            // Reading the frame and finding its camera: what can go wrong with an input.
            let prepared = file.read(i).map_err(Error::from).and_then(|frame| {
                let (k, n) = frame_intrinsics(&frame, &cfg.camera)?;
                let r = predictor.resampler(w, h, &k).map_err(|why| Error::Input {
                    path: frame.path.clone(),
                    why: format!("cannot be brought to the model's pixel size: {why}"),
                })?;
                Ok((frame, k, n, r))
            });
            let (frame, k, n, r) = match prepared {
                Ok(p) => p,
                Err(e) => {
                    failed.push(FrameFailure::new(file.path(), frame_no, index, &e));
                    skipped += 1;
                    continue;
                }
            };
            if let Some(n) = n {
                note(n, &mut notes);
            }
            if !predictor.is_native(w, h, &k) {
                note(predictor.resample_note(&r, &k), &mut notes);
            }
            if writer.is_none() {
                let meta = Meta {
                    kind: Kind::Predictions,
                    // At most this many: frames that fail later leave slots to drop.
                    len: total - skipped,
                    width: w,
                    height: h,
                    intrinsics: k,
                    max_depth: predictor.checkpoint.config.normalisation.max_depth,
                    joint_names: Vec::new(),
                    shape_names: Vec::new(),
                    max_people: 0,
                    set_json: "{}".into(),
                    generator: format!("fcn {} predict", env!("CARGO_PKG_VERSION")),
                    global_seed: 0,
                    source: cfg
                        .inputs
                        .iter()
                        .map(|p| p.display().to_string())
                        .collect::<Vec<_>>()
                        .join(" "),
                };
                writer = Some(Writer::create_whole(
                    &pred_path,
                    &meta,
                    Compression::Gzip1,
                    cfg.force,
                )?);
            }
            let wr = writer.as_mut().expect("created above");
            let t = Instant::now();
            let p = predictor.predict_frame(&r, &frame.depth, &k, false)?;
            predict_seconds.push(t.elapsed().as_secs_f64());
            wr.write_prediction(indices.len(), index, &p.labels, None)?;
            indices.push(index);
            let name = match frame.index {
                Some(ix) if file.len() > 1 => format!("{stem}-{ix:06}"),
                _ => stem.clone(),
            };
            let labels_png = cfg.out.join(format!("{name}.labels.png"));
            save_png(&labels_png, &dataset::label_image(&p.labels, w, h))?;
            let classes_png = cfg.out.join(format!("{name}.classes.png"));
            let ids: Vec<u16> = p.labels.iter().map(|&l| l as u16).collect();
            frames::write_grey16(&classes_png, &ids, w, h)?;
            let overlay_png = cfg.out.join(format!("{name}.overlay.png"));
            save_png(&overlay_png, &overlay(&frame.depth, &p.labels, w, h))?;
            let cloud = cfg.out.join(format!("{name}.cloud.ply"));
            write_cloud(&cloud, &frame.depth, &p.labels, w, &k)?;
            per_frame_files += 4;
        }
    }
    failed.sort_by_key(|f| f.index);
    let Some(writer) = writer else {
        return Err(Error::NoFrames { failed });
    };
    let predictions = if indices.len() == writer.meta().len {
        writer.finish()?
    } else {
        // Frames failed after the file was sized: the predictions written move to a file of
        // their own count (a file of the contract has every slot filled).
        let meta = Meta {
            len: indices.len(),
            ..writer.meta().clone()
        };
        let mut whole = Writer::create_whole(&pred_path, &meta, Compression::Gzip1, cfg.force)?;
        for (slot, &index) in indices.iter().enumerate() {
            whole.write_prediction(slot, index, &writer.label(slot)?, None)?;
        }
        drop(writer);
        whole.finish()?
    };
    Ok(FramesReport {
        predictions,
        frames: indices.len(),
        failed,
        per_frame_files,
        seconds: start.elapsed().as_secs_f64(),
        predict_seconds,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Arch;

    /// Mirror averaging is itself mirror-symmetric: the averaged scores of a mirrored frame
    /// are those of the frame, flipped back with left and right swapped (up to the rounding of
    /// the softmax's sums in another order).
    #[test]
    fn mirror_averaging_of_a_mirrored_frame_is_the_mirrored_average() {
        let dev = Device::Cpu;
        let model = Model::new(Arch::Skip, &dev, 3).unwrap();
        let (h, w) = (32, 48);
        let x: Vec<f32> = (0..h * w)
            .map(|i| ((i as f32 * 0.61).sin() + (i / w) as f32 * 0.05).clamp(-1.0, 1.0))
            .collect();
        let flip = |v: &[f32], planes: usize| -> Vec<f32> {
            let mut out = v.to_vec();
            for p in 0..planes {
                for r in 0..h {
                    out[(p * h + r) * w..][..w].reverse();
                }
            }
            out
        };
        let t = |v: Vec<f32>| Tensor::from_vec(v, (1, 1, h, w), &dev).unwrap();
        let scores = |v: Vec<f32>| {
            let s = mirrored_mean(&model, &v, 1, h, w).unwrap();
            s.flatten_all().unwrap().to_vec1::<f32>().unwrap()
        };
        let (a, b) = (scores(x.clone()), scores(flip(&x, 1)));
        let b = flip(&b, NUM_CLASSES);
        let plane = h * w;
        let mut worst = 0f32;
        for c in 0..NUM_CLASSES {
            let m = dataset::classes::mirror(c as u8) as usize;
            for q in 0..plane {
                worst = worst.max((a[c * plane + q] - b[m * plane + q]).abs());
            }
        }
        assert!(worst < 1e-5, "largest difference {worst}");
        // And the averaged scores differ from one pass (the mirror pass was counted).
        let one = model.forward(&t(x)).unwrap();
        let one = candle_nn::ops::log_softmax(&one, 1).unwrap();
        let one = one.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let moved = one
            .iter()
            .zip(&a)
            .map(|(p, q)| (p - q).abs())
            .fold(0f32, f32::max);
        assert!(moved > 1e-3, "mirror averaging changed nothing ({moved})");
    }
}
