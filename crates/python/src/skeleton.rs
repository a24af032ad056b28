//! `pose()`: the people of one frame with their joints and part frames, as `pose estimate`
//! finds them in a real frame.

use numpy::PyReadonlyArray2;
use pyo3::prelude::*;

use crate::{arrays, errors};

/// The people of `depth` (as `Segmenter.segment` takes it) labelled by `labels` (uint8 class
/// ids of the same shape), each a dict of poses.json's fields: `pixels`, `parts` (centre,
/// axis, half length, confidence per part) and `joints` (name, position or None, support,
/// confidence), largest first. `max_depth`: depths there and beyond hold no one (default:
/// the shipped model's, as in its predictions). `joints`: "mesh" (the project's own),
/// "kinect-sdk", or the path of a convention file.
#[pyfunction]
#[pyo3(signature = (depth, labels, intrinsics=None, camera=None, units_per_metre=1000.0, max_depth=None, joints="mesh"))]
#[allow(clippy::too_many_arguments)]
pub fn pose<'py>(
    py: Python<'py>,
    depth: &Bound<'py, PyAny>,
    labels: &Bound<'py, PyAny>,
    intrinsics: Option<(f64, f64, f64, f64)>,
    camera: Option<&str>,
    units_per_metre: f32,
    max_depth: Option<f32>,
    joints: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let (d, k) = arrays::frame(depth, units_per_metre, intrinsics, camera)?;
    let labels: PyReadonlyArray2<'py, u8> = labels.extract().map_err(|_| {
        errors::value("labels must be a 2-D numpy array of uint8 class ids (0..=12)")
    })?;
    if labels.as_array().shape() != [d.height, d.width] {
        return Err(errors::value(format!(
            "labels are {:?} but depth is [{}, {}]",
            labels.as_array().shape(),
            d.height,
            d.width
        )));
    }
    let label: Vec<u8> = labels.as_array().iter().copied().collect();
    if let Some(&bad) = label.iter().find(|&&l| l as usize >= dataset::NUM_CLASSES) {
        return Err(errors::value(format!(
            "labels hold class id {bad}; the classes are 0..=12"
        )));
    }
    let max_depth = match max_depth {
        Some(m) if m.is_finite() && m > 0.0 => m,
        Some(m) => {
            return Err(errors::value(format!(
                "max_depth must be a positive number of metres, not {m}"
            )))
        }
        None => {
            fcn::checkpoint::shipped_config()
                .map_err(errors::fcn)?
                .normalisation
                .max_depth
        }
    };
    let opts = ::pose::Options {
        joints: ::pose::joints::Convention::parse(joints).map_err(errors::pose)?,
        ..::pose::Options::default()
    };
    let found = py
        .detach(|| {
            ::pose::estimate::people_in_frame(
                &d.metres, &label, d.width, d.height, &k, max_depth, &opts,
            )
        })
        .map_err(errors::pose)?;
    let people: Vec<::pose::estimate::PersonPoses> = found.iter().map(|f| f.poses()).collect();
    pythonize::pythonize(py, &people).map_err(|e| errors::value(e.to_string()))
}
