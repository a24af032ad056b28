//! `Segmenter`: a model that labels depth frames, as `fcn predict --input` labels frame files.

use std::path::PathBuf;
use std::time::Instant;

use candle_core::{Device, Tensor};
use fcn::checkpoint::Checkpoint;
use fcn::infer::{Prediction, Predictor};
use fcn::model::Arch;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray4};
use pyo3::prelude::*;

use crate::arrays::{self, Depth};
use crate::errors;

/// A loaded model (the shipped one unless a checkpoint directory is named) and how it is run:
/// mirror averaging, people-only labels and the optional body check, as `fcn predict`'s flags.
#[pyclass(module = "depthseg._native", frozen)]
pub struct Segmenter {
    predictor: Predictor,
}

#[pymethods]
impl Segmenter {
    #[new]
    #[pyo3(signature = (model=None, *, mirror=true, people_only=true, body_check=false))]
    fn new(
        py: Python<'_>,
        model: Option<PathBuf>,
        mirror: bool,
        people_only: bool,
        body_check: bool,
    ) -> PyResult<Self> {
        let predictor = py
            .detach(|| Predictor::load_or_shipped(model.as_deref(), &Device::Cpu))
            .map_err(errors::fcn)?;
        Ok(Self::with(predictor, mirror, people_only, body_check))
    }

    /// An untrained network of `arch` ("thesis" or "skip"), weights from `seed`, with the
    /// shipped model's input preparation (to check an export against any weights).
    #[staticmethod]
    #[pyo3(signature = (arch, seed=0))]
    fn untrained(arch: &str, seed: u64) -> PyResult<Self> {
        let arch: Arch = arch.parse().map_err(errors::value)?;
        let c = Checkpoint::untrained(arch, seed, &Device::Cpu).map_err(errors::fcn)?;
        Ok(Self::with(Predictor::new(c), true, true, false))
    }

    /// Labels of one depth frame: (labels uint8 [H, W], prob uint8 [13, H, W] or None).
    #[pyo3(signature = (depth, intrinsics=None, camera=None, units_per_metre=1000.0, prob=false))]
    fn segment<'py>(
        &self,
        py: Python<'py>,
        depth: &Bound<'py, PyAny>,
        intrinsics: Option<(f64, f64, f64, f64)>,
        camera: Option<&str>,
        units_per_metre: f32,
        prob: bool,
    ) -> PyResult<(Bound<'py, PyAny>, Option<Bound<'py, PyAny>>)> {
        let (d, k) = arrays::frame(depth, units_per_metre, intrinsics, camera)?;
        let p = py.detach(|| self.run(&d, &k, prob))?;
        let (w, h) = (d.width, d.height);
        let labels = PyArray1::from_vec(py, p.labels).reshape([h, w])?.into_any();
        let prob = match p.prob {
            Some(q) => Some(
                PyArray1::from_vec(py, q)
                    .reshape([dataset::NUM_CLASSES, h, w])?
                    .into_any(),
            ),
            None => None,
        };
        Ok((labels, prob))
    }

    /// What the network sees of one frame: its normalised input, float32 [1, 1, h, w] at the
    /// model's pixel size (the input of `logits` and of the exported ONNX graph).
    #[pyo3(signature = (depth, intrinsics=None, camera=None, units_per_metre=1000.0))]
    fn network_input<'py>(
        &self,
        py: Python<'py>,
        depth: &Bound<'py, PyAny>,
        intrinsics: Option<(f64, f64, f64, f64)>,
        camera: Option<&str>,
        units_per_metre: f32,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (d, k) = arrays::frame(depth, units_per_metre, intrinsics, camera)?;
        let r = self.resampler(&d, &k)?;
        let (x, _) = py.detach(|| self.predictor.resampled_input(&r, &d.metres));
        Ok(PyArray1::from_vec(py, x)
            .reshape([1, 1, r.net_height, r.net_width])?
            .into_any())
    }

    /// The network alone: normalised depth float32 [N, 1, H, W] -> class scores float32
    /// [N, 13, H, W] before softmax (one pass, no mirror).
    fn logits<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray4<'py, f32>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let dims = x.as_array().shape().to_vec();
        let [n, c, h, w] = dims[..] else {
            unreachable!("a 4-D array")
        };
        if c != 1 || n == 0 || h == 0 || w == 0 {
            return Err(errors::value(format!(
                "logits takes float32 [N, 1, H, W] with N, H, W > 0, not {dims:?}"
            )));
        }
        let v: Vec<f32> = x.as_array().iter().copied().collect();
        let model = &self.predictor.checkpoint.model;
        let out = py
            .detach(|| -> fcn::Result<Vec<f32>> {
                let t = Tensor::from_vec(v, (n, 1, h, w), model.device())?;
                Ok(model.forward(&t)?.flatten_all()?.to_vec1::<f32>()?)
            })
            .map_err(errors::fcn)?;
        Ok(PyArray1::from_vec(py, out)
            .reshape([n, dataset::NUM_CLASSES, h, w])?
            .into_any())
    }

    /// Writes the network as an ONNX model file (as `fcn export --onnx`).
    fn export_onnx(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| fcn::export::write_onnx(&self.predictor.checkpoint, &path))
            .map_err(errors::fcn)
    }

    /// The checkpoint's config.json as a dict (arch, classes, camera, scale, normalisation, ...).
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pythonize::pythonize(py, &self.predictor.checkpoint.config)
            .map_err(|e| errors::value(e.to_string()))
    }

    /// Seconds of each of `runs` calls of the library's own segmentation of `depth`, timed
    /// inside Rust (no Python in the loop): the reference of the package's overhead bench.
    #[pyo3(signature = (depth, runs, intrinsics=None, camera=None, units_per_metre=1000.0))]
    fn time_library(
        &self,
        py: Python<'_>,
        depth: &Bound<'_, PyAny>,
        runs: usize,
        intrinsics: Option<(f64, f64, f64, f64)>,
        camera: Option<&str>,
        units_per_metre: f32,
    ) -> PyResult<Vec<f64>> {
        let (d, k) = arrays::frame(depth, units_per_metre, intrinsics, camera)?;
        py.detach(|| {
            (0..runs)
                .map(|_| {
                    let t = Instant::now();
                    self.run(&d, &k, false).map(|_| t.elapsed().as_secs_f64())
                })
                .collect()
        })
    }
}

impl Segmenter {
    fn with(p: Predictor, mirror: bool, people_only: bool, body_check: bool) -> Self {
        let check = body_check.then(people::BodyCheck::default);
        Self {
            predictor: p
                .with_mirror(mirror)
                .with_people_only(people_only)
                .with_body_check(check),
        }
    }

    fn resampler(&self, d: &Depth, k: &dataset::Intrinsics) -> PyResult<fcn::resample::Resampler> {
        self.predictor
            .resampler(d.width, d.height, k)
            .map_err(|why| {
                errors::value(format!(
                    "a {}×{} frame cannot be brought to the model's pixel size: {why}",
                    d.width, d.height
                ))
            })
    }

    /// As `fcn predict --input` does each frame ([`Predictor::predict_frame`]).
    fn run(&self, d: &Depth, k: &dataset::Intrinsics, prob: bool) -> PyResult<Prediction> {
        let r = self.resampler(d, k)?;
        self.predictor
            .predict_frame(&r, &d.metres, k, prob)
            .map_err(errors::fcn)
    }
}
