//! Generated samples from Python: read from a file of the data contract (`SamplesFile`), or
//! drawn by the generator (`Generator`), both as the same dict of numpy arrays.

use std::path::PathBuf;
use std::sync::OnceLock;

use dataset::{Meta, Reader, Sample};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use raycast_gen::human::HumanModel;
use raycast_gen::scene::sets::SetDef;

use crate::errors;

/// A sample as a dict: `depth` float32 [H, W] (metres, 0: no reading), `label` and
/// `instance` uint8 [H, W], `people` (one dict per person: `joints` [J, 3], `part_centre` and
/// `part_axis` [12, 3], `camera_from_body` [4, 4], `shape` [S], `pose` [J, 3], float32),
/// `seed`, `index`.
fn sample_dict<'py>(py: Python<'py>, s: Sample, meta: &Meta) -> PyResult<Bound<'py, PyDict>> {
    let (w, h) = (meta.width, meta.height);
    let d = PyDict::new(py);
    d.set_item("depth", PyArray1::from_vec(py, s.depth).reshape([h, w])?)?;
    d.set_item("label", PyArray1::from_vec(py, s.label).reshape([h, w])?)?;
    d.set_item(
        "instance",
        PyArray1::from_vec(py, s.instance).reshape([h, w])?,
    )?;
    let rows = |v: Vec<f32>, cols: usize| -> PyResult<Bound<'py, PyAny>> {
        let n = v.len() / cols;
        Ok(PyArray1::from_vec(py, v).reshape([n, cols])?.into_any())
    };
    let people = PyList::empty(py);
    for p in s.truth.people {
        let q = PyDict::new(py);
        q.set_item("joints", rows(p.joints.concat(), 3)?)?;
        q.set_item("part_centre", rows(p.part_centre.concat(), 3)?)?;
        q.set_item("part_axis", rows(p.part_axis.concat(), 3)?)?;
        q.set_item("camera_from_body", rows(p.camera_from_body.concat(), 4)?)?;
        q.set_item("shape", PyArray1::from_vec(py, p.shape))?;
        q.set_item("pose", rows(p.pose.concat(), 3)?)?;
        people.append(q)?;
    }
    d.set_item("people", people)?;
    d.set_item("seed", s.truth.seed)?;
    d.set_item("index", s.truth.index)?;
    Ok(d)
}

/// The camera and names of a file or generator, as a dict.
fn meta_dict<'py>(py: Python<'py>, m: &Meta) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("width", m.width)?;
    d.set_item("height", m.height)?;
    let k = m.intrinsics;
    d.set_item("intrinsics", (k.fx, k.fy, k.cx, k.cy))?;
    d.set_item("max_depth", m.max_depth)?;
    d.set_item("joint_names", m.joint_names.clone())?;
    d.set_item("shape_names", m.shape_names.clone())?;
    d.set_item("max_people", m.max_people)?;
    d.set_item("set", m.set_json.clone())?;
    d.set_item("generator", m.generator.clone())?;
    d.set_item("seed", m.global_seed)?;
    Ok(d)
}

/// The child interpreter's part in opening a samples file: open it as `SamplesFile` does and
/// read its first sample; an error is the parent's to raise, only a crash is news.
const CHILD: &str = "import sys\ntry:\n    from depthseg import _native\n    _native._open_samples_file(sys.argv[1])\nexcept Exception:\n    pass\n";

/// Opens a samples file and reads its first sample (the child of `SamplesFile`'s check).
#[pyfunction]
pub fn _open_samples_file(path: PathBuf) -> PyResult<()> {
    let r = Reader::open_samples(&path).map_err(errors::dataset)?;
    if !r.is_empty() {
        r.depth(0)
            .and_then(|_| r.truth(0))
            .map_err(errors::dataset)?;
    }
    Ok(())
}

/// A samples file of the data contract, read sample by sample (`len()`, `f[i]`).
#[pyclass(module = "depthseg._native", frozen)]
pub struct SamplesFile {
    reader: Reader,
}

#[pymethods]
impl SamplesFile {
    /// Opens `path` after a child interpreter has (libhdf5 crashes on a few damaged files,
    /// which would take this interpreter down: such a file raises `OSError` instead).
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        if path.exists() {
            let python: PathBuf = py.import("sys")?.getattr("executable")?.extract()?;
            let mut child = std::process::Command::new(python);
            child.args(["-c", CHILD]).arg(&path);
            py.detach(|| dataset::child_check::survives(child))
                .map_err(|why| {
                    pyo3::exceptions::PyOSError::new_err(format!("{}: {why}", path.display()))
                })?;
        }
        let reader = py
            .detach(|| Reader::open_samples(&path))
            .map_err(errors::dataset)?;
        Ok(Self { reader })
    }

    fn __len__(&self) -> usize {
        self.reader.len()
    }

    fn __getitem__<'py>(&self, py: Python<'py>, i: isize) -> PyResult<Bound<'py, PyDict>> {
        let n = self.reader.len();
        let j = if i < 0 { i + n as isize } else { i };
        if j < 0 || j as usize >= n {
            return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                "sample {i} of a file of {n} samples"
            )));
        }
        let j = j as usize;
        let s = py
            .detach(|| -> dataset::Result<Sample> {
                Ok(Sample {
                    depth: self.reader.depth(j)?,
                    label: self.reader.label(j)?,
                    instance: self.reader.instance(j)?,
                    truth: self.reader.truth(j)?,
                })
            })
            .map_err(errors::dataset)?;
        sample_dict(py, s, self.reader.meta())
    }

    /// The file's camera, names and set.
    #[getter]
    fn meta<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        meta_dict(py, self.reader.meta())
    }
}

/// The MakeHuman body embedded in the package, loaded once per process.
fn human() -> PyResult<&'static HumanModel> {
    static HUMAN: OnceLock<HumanModel> = OnceLock::new();
    if let Some(h) = HUMAN.get() {
        return Ok(h);
    }
    let h = HumanModel::default_human().map_err(errors::generator)?;
    Ok(HUMAN.get_or_init(|| h))
}

/// The generator of a set (a preset such as "2", "room", "room-people", or a TOML file) and a
/// seed: `g.sample(i)` is sample i of `raycast-gen --set SET --seed SEED`, bit for bit.
#[pyclass(module = "depthseg._native", frozen)]
pub struct Generator {
    generator: raycast_gen::generate::Generator<'static>,
}

#[pymethods]
impl Generator {
    #[new]
    #[pyo3(signature = (set="room", seed=0))]
    fn new(set: &str, seed: u64) -> PyResult<Self> {
        let path = std::path::Path::new(set);
        let config = (set.ends_with(".toml") || path.exists()).then_some(path);
        let def = SetDef::resolve(set, config, None, None, None).map_err(errors::generator)?;
        let generator = raycast_gen::generate::Generator::new(human()?, def, seed)
            .map_err(errors::generator)?;
        Ok(Self { generator })
    }

    /// Sample `i` (any index: the stream is endless and each sample its own seed's).
    fn sample<'py>(&self, py: Python<'py>, i: u64) -> PyResult<Bound<'py, PyDict>> {
        let g = py
            .detach(|| self.generator.generate(i))
            .map_err(errors::generator)?;
        sample_dict(py, g.sample, &self.generator.meta(1))
    }

    /// The set's camera, names and definition.
    #[getter]
    fn meta<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        meta_dict(py, &self.generator.meta(0))
    }
}
