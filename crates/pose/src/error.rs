//! The pose crate's one error type; messages name the file (and sample) they are about.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Anything the data contract refuses (missing file, wrong kind, incomplete, ...).
    #[error(transparent)]
    Dataset(#[from] dataset::Error),
    /// Inputs that do not fit together: sizes, sample sets, kinds, label ids.
    #[error("{context}: {why}")]
    Input { context: String, why: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Image {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    #[error("{path}: {source}")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub fn input(context: impl Into<String>, why: impl Into<String>) -> Self {
        Error::Input {
            context: context.into(),
            why: why.into(),
        }
    }

    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| Error::Io { path, source }
    }
}
