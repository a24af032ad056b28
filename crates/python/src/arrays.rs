//! Depth arrays and camera intrinsics from Python, checked the way the command lines check
//! files: a clear `ValueError` for a wrong shape, dtype or camera, never a crash.

use std::path::PathBuf;

use dataset::frames::DepthFrame;
use dataset::{Camera, Intrinsics};
use fcn::infer::CameraHint;
use numpy::PyReadonlyArray2;
use pyo3::prelude::*;

use crate::errors;

/// A depth frame in metres, row-major (0: no reading).
pub struct Depth {
    pub metres: Vec<f32>,
    pub width: usize,
    pub height: usize,
}

/// What names a depth array in messages and in the intrinsics logic.
const ARRAY: &str = "<depth array>";

/// `depth`: a 2-D array of uint16 (`units_per_metre` per metre: 1000 for millimetres, as a
/// 16-bit PNG frame) or float32/float64 (metres). In float arrays NaN, ±inf and values ≤ 0
/// are no reading (0), as holes are in the frame files.
pub fn depth(obj: &Bound<'_, PyAny>, units_per_metre: f32) -> PyResult<Depth> {
    if !(units_per_metre.is_finite() && units_per_metre > 0.0) {
        return Err(errors::value(format!(
            "units_per_metre must be a positive number (1000 for millimetres), not {units_per_metre}"
        )));
    }
    let float = |d: f32| if d.is_finite() && d > 0.0 { d } else { 0.0 };
    if let Ok(a) = obj.extract::<PyReadonlyArray2<'_, u16>>() {
        // As the 16-bit PNG reader: the same product, bit for bit.
        let m = 1.0 / units_per_metre;
        return metres(&a, |v| v as f32 * m);
    }
    if let Ok(a) = obj.extract::<PyReadonlyArray2<'_, f32>>() {
        return metres(&a, float);
    }
    if let Ok(a) = obj.extract::<PyReadonlyArray2<'_, f64>>() {
        return metres(&a, |v| float(v as f32));
    }
    let what = match obj
        .getattr("dtype")
        .and_then(|d| d.str().map(|s| s.to_string()))
    {
        Ok(dt) => {
            let ndim = obj
                .getattr("ndim")
                .and_then(|n| n.extract::<usize>())
                .unwrap_or(0);
            format!("a {ndim}-D array of {dt}")
        }
        Err(_) => format!(
            "a {}",
            obj.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ),
    };
    Err(errors::value(format!(
        "depth must be a 2-D numpy array of uint16 (millimetres, or units_per_metre) or float32 (metres), not {what}"
    )))
}

/// `a` in metres through `to_metres`, row-major.
fn metres<T: numpy::Element + Copy>(
    a: &PyReadonlyArray2<'_, T>,
    to_metres: impl Fn(T) -> f32,
) -> PyResult<Depth> {
    let (width, height) = match a.as_array().shape() {
        [h, w] if *h > 0 && *w > 0 => (*w, *h),
        s => {
            return Err(errors::value(format!(
                "depth must be a 2-D array (height, width), not of shape {s:?}"
            )))
        }
    };
    // A C-ordered array as one slice: several times faster than the strided walk.
    let metres = match a.as_slice() {
        Ok(s) => s.iter().map(|&v| to_metres(v)).collect(),
        Err(_) => a.as_array().iter().map(|&v| to_metres(v)).collect(),
    };
    Ok(Depth {
        metres,
        width,
        height,
    })
}

/// A depth array ([`depth`]) and its camera ([`intrinsics`]), as every call takes them.
pub fn frame(
    depth_array: &Bound<'_, PyAny>,
    units_per_metre: f32,
    intrinsics_given: Option<(f64, f64, f64, f64)>,
    camera: Option<&str>,
) -> PyResult<(Depth, Intrinsics)> {
    let d = depth(depth_array, units_per_metre)?;
    let k = intrinsics(intrinsics_given, camera, d.width, d.height)?;
    Ok((d, k))
}

/// The intrinsics of a `width`×`height` frame: `intrinsics` (fx, fy, cx, cy in pixels) or a
/// camera preset `camera` (scaled to frames of its aspect ratio), exactly one of them, as
/// `--intrinsics` and `--camera` of the command lines.
pub fn intrinsics(
    intrinsics: Option<(f64, f64, f64, f64)>,
    camera: Option<&str>,
    width: usize,
    height: usize,
) -> PyResult<Intrinsics> {
    let hint = match (intrinsics, camera) {
        (Some((fx, fy, cx, cy)), None) => {
            if !(fx.is_finite()
                && fy.is_finite()
                && cx.is_finite()
                && cy.is_finite()
                && fx > 0.0
                && fy > 0.0)
            {
                return Err(errors::value(format!(
                    "intrinsics must be finite (fx, fy, cx, cy) in pixels with fx, fy > 0, not ({fx}, {fy}, {cx}, {cy})"
                )));
            }
            CameraHint::Intrinsics(Intrinsics { fx, fy, cx, cy })
        }
        (None, Some(name)) => CameraHint::preset(name).map_err(errors::fcn)?,
        (None, None) => {
            return Err(errors::value(format!(
            "a depth array holds no camera: pass intrinsics=(fx, fy, cx, cy) or camera= one of {}",
            Camera::PRESETS.join(", ")
        )))
        }
        (Some(_), Some(_)) => return Err(errors::value("pass intrinsics or camera, not both")),
    };
    let frame = DepthFrame {
        path: PathBuf::from(ARRAY),
        index: None,
        width,
        height,
        depth: Vec::new(),
        intrinsics: None,
    };
    fcn::infer::frame_intrinsics(&frame, &Some(hint))
        .map(|(k, _)| k)
        .map_err(errors::fcn)
}

/// `camera(name)`: a preset's size and intrinsics, as a dict.
#[pyfunction]
pub fn camera(py: Python<'_>, name: &str) -> PyResult<Py<PyAny>> {
    let c = Camera::preset(name).map_err(errors::dataset)?;
    let d = pyo3::types::PyDict::new(py);
    d.set_item("width", c.width)?;
    d.set_item("height", c.height)?;
    d.set_item("intrinsics", (c.fx, c.fy, c.cx, c.cy))?;
    d.set_item("max_depth", c.max_depth)?;
    Ok(d.into_any().unbind())
}
