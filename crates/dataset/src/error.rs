//! The dataset crate's one error type; every message names the file and, where known, the dataset.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{path}: {source}")]
    Hdf5 {
        path: PathBuf,
        #[source]
        source: hdf5::Error,
    },
    #[error("{path}: no such file")]
    Missing { path: PathBuf },
    #[error("{path}: already exists")]
    Exists { path: PathBuf },
    #[error("{path}: incomplete file ({done} of {total} samples written); resume the run that writes it, or regenerate it")]
    Incomplete {
        path: PathBuf,
        done: usize,
        total: usize,
    },
    #[error("{path}: not a file of this pipeline's format: {why}")]
    Format { path: PathBuf, why: String },
    #[error("{path}: dataset '{dataset}': {why}")]
    Dataset {
        path: PathBuf,
        dataset: String,
        why: String,
    },
    /// A depth frame (PNG, PCD, HDF5 input of `fcn predict`) that cannot be read as one, or a
    /// frame file that cannot be written; `why` says what failed (the I/O or codec error's
    /// text where one failed).
    #[error("{path}: {why}")]
    Frame { path: PathBuf, why: String },
    /// A setting that names no known thing (e.g. an unknown camera preset).
    #[error("{0}")]
    Unknown(String),
    /// The file's disk is (nearly) full: writing stopped before HDF5 ran out of space, so what
    /// was committed stays readable and a resume goes on from there.
    #[error("{path}: its disk is full ({free} bytes free, {need} needed to write sample {slot} safely); every committed sample is safe")]
    DiskFull {
        path: PathBuf,
        slot: usize,
        free: u64,
        need: u64,
    },
    #[error("{path}: sample {index} out of range (file holds {len})")]
    OutOfRange {
        path: PathBuf,
        index: usize,
        len: usize,
    },
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Attaches the file path to an hdf5 error.
pub(crate) trait Context<T> {
    fn at(self, path: &std::path::Path) -> Result<T>;
}

impl<T> Context<T> for hdf5::Result<T> {
    fn at(self, path: &std::path::Path) -> Result<T> {
        self.map_err(|source| Error::Hdf5 {
            path: path.to_path_buf(),
            source,
        })
    }
}
