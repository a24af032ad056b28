//! `depthseg._native`: the pipeline's stages for Python, numpy arrays in and out.
//!
//! * [`segment`]: [`segment::Segmenter`], a model that labels depth frames (and its network
//!   alone, and its ONNX export).
//! * [`skeleton`]: `pose()`, people with their joints and part frames from depth and labels.
//! * [`samples`]: generated samples, from a file of the data contract or from the generator.
//! * [`arrays`], [`errors`]: numpy arrays and intrinsics in, Rust errors out as Python's.
//!
//! Every call that works for long releases the GIL (`Python::detach`); the package's Python
//! layer (python/depthseg) holds the documentation users read and the type stubs.

mod arrays;
mod errors;
mod samples;
mod segment;
mod skeleton;

use pyo3::prelude::*;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    let classes: Vec<&str> = dataset::CLASSES.iter().map(|c| c.name).collect();
    m.add("CLASSES", classes)?;
    m.add("CAMERAS", dataset::Camera::PRESETS.to_vec())?;
    m.add_class::<segment::Segmenter>()?;
    m.add_function(wrap_pyfunction!(skeleton::pose, m)?)?;
    m.add_function(wrap_pyfunction!(arrays::camera, m)?)?;
    m.add_class::<samples::SamplesFile>()?;
    m.add_function(wrap_pyfunction!(samples::_open_samples_file, m)?)?;
    m.add_class::<samples::Generator>()?;
    Ok(())
}
