//! Inference: depth images -> predicted masks (and probabilities) at the input's full resolution,
//! written to an HDF5 predictions file, with optional PNG previews in Table 3.1 colours.

use std::path::{Path, PathBuf};
use std::time::Instant;

use candle_core::{Device, Tensor};
use dataset::{classes::colour, Compression, Kind, Meta, Reader, Writer, NUM_CLASSES};

use crate::checkpoint::Checkpoint;
use crate::data::upsample_nearest;
use crate::error::{Error, Result};
use crate::model::Model;

/// Argmax labels [n·h·w] of a batch of inputs [n,1,h,w].
pub fn argmax(model: &Model, x: &Tensor) -> Result<Vec<u8>> {
    let y = model.forward(x)?.argmax(1)?.flatten_all()?;
    Ok(y.to_vec1::<u32>()?.into_iter().map(|v| v as u8).collect())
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
}

impl Predictor {
    pub fn new(checkpoint: Checkpoint) -> Self {
        Self { checkpoint }
    }

    pub fn load(dir: &Path, device: &Device) -> Result<Self> {
        Ok(Self::new(Checkpoint::load(dir, device)?))
    }

    /// Segments `n` depth images of `width`×`height` (raw metres, row-major, concatenated; 0 =
    /// no reading). The model runs at its training scale; results are upsampled (nearest) to
    /// full size, and pixels without a reading are labelled 0.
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
        for i in 0..n {
            input.extend(
                prep.image(&depth[i * px..(i + 1) * px], None, width, height)
                    .0,
            );
        }
        let model = &self.checkpoint.model;
        let x = Tensor::from_vec(input, (n, 1, h, w), model.device())?;
        let scores = model.forward(&x)?;
        let small: Vec<u8> = scores
            .argmax(1)?
            .flatten_all()?
            .to_vec1::<u32>()?
            .into_iter()
            .map(|v| v as u8)
            .collect();
        let mut labels = Vec::with_capacity(n * px);
        for i in 0..n {
            labels.extend(upsample_nearest(
                &small[i * w * h..(i + 1) * w * h],
                1,
                w,
                h,
                prep.factor,
                width,
                height,
            ));
        }
        // No reading, no label: a pixel without depth is no point of any person.
        for (l, &d) in labels.iter_mut().zip(depth) {
            if d == 0.0 {
                *l = 0;
            }
        }
        let prob = if with_prob {
            let p = candle_nn::ops::softmax(&scores, 1)?
                .flatten_all()?
                .to_vec1::<f32>()?;
            let q: Vec<u8> = p
                .iter()
                .map(|&v| (v * 255.0).round().clamp(0.0, 255.0) as u8)
                .collect();
            let per = NUM_CLASSES * w * h;
            let mut out = Vec::with_capacity(n * NUM_CLASSES * px);
            for i in 0..n {
                out.extend(upsample_nearest(
                    &q[i * per..(i + 1) * per],
                    NUM_CLASSES,
                    w,
                    h,
                    prep.factor,
                    width,
                    height,
                ));
            }
            Some(out)
        } else {
            None
        };
        Ok(Prediction { labels, prob })
    }
}

/// Settings of one `fcn predict` run.
#[derive(Debug, Clone)]
pub struct PredictConfig {
    pub model: PathBuf,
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
}

#[derive(Debug, Clone)]
pub struct PredictReport {
    pub out: PathBuf,
    pub images: usize,
    pub seconds: f64,
    pub previews: Vec<PathBuf>,
}

/// Predicts every sample of `cfg.data` into the predictions file `cfg.out`.
pub fn predict(cfg: &PredictConfig, device: &Device) -> Result<PredictReport> {
    let predictor = Predictor::load(&cfg.model, device)?;
    let reader = Reader::open_samples(&cfg.data)?;
    let meta = reader.meta().clone();
    let out_meta = Meta {
        kind: Kind::Predictions,
        source: cfg.data.display().to_string(),
        ..meta.clone()
    };
    let mut writer = Writer::create(&cfg.out, &out_meta, Compression::Gzip1, cfg.force)?;
    let indices = reader.indices()?;
    let (w, h) = (meta.width, meta.height);
    let start = Instant::now();
    let mut previews = Vec::new();
    let batch = cfg.batch.max(1);
    for s in (0..meta.len).step_by(batch) {
        let e = (s + batch).min(meta.len);
        let depth = reader.depth_range(s..e)?;
        let p = predictor.predict(&depth, e - s, w, h, cfg.prob)?;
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
    })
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
    img.save(path).map_err(|source| Error::Image {
        path: path.into(),
        source,
    })
}
