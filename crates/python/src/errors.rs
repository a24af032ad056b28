//! Rust errors as Python exceptions, with the Rust message: what the caller passed wrong is a
//! `ValueError` (an index out of range an `IndexError`), a file that is missing or cannot be
//! written an `OSError` (`FileNotFoundError`), anything else a `RuntimeError`.

use pyo3::exceptions::{
    PyFileNotFoundError, PyIndexError, PyOSError, PyRuntimeError, PyValueError,
};
use pyo3::PyErr;

pub fn dataset(e: dataset::Error) -> PyErr {
    use dataset::Error as E;
    let msg = e.to_string();
    match e {
        E::Missing { .. } => PyFileNotFoundError::new_err(msg),
        E::OutOfRange { .. } => PyIndexError::new_err(msg),
        E::DiskFull { .. } => PyOSError::new_err(msg),
        _ => PyValueError::new_err(msg),
    }
}

pub fn fcn(e: fcn::Error) -> PyErr {
    use fcn::Error as E;
    match e {
        E::Data(e) => dataset(e),
        E::Io { .. } => PyOSError::new_err(e.to_string()),
        E::Candle(_) | E::CudaUnavailable => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

pub fn pose(e: pose::Error) -> PyErr {
    use pose::Error as E;
    match e {
        E::Dataset(e) => dataset(e),
        E::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

pub fn generator(e: raycast_gen::Error) -> PyErr {
    use raycast_gen::Error as E;
    match e {
        E::Dataset(e) => dataset(e),
        E::Io { .. } => PyOSError::new_err(e.to_string()),
        E::NoValidPose { .. } => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

pub fn value(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}
