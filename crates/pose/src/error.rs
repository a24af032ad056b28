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
    /// A file that could not be read or written, with the operating system's, the image
    /// codec's or the parser's reason.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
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

    pub(crate) fn io<E: Into<Box<dyn std::error::Error + Send + Sync>>>(
        path: impl Into<PathBuf>,
    ) -> impl FnOnce(E) -> Self {
        let path = path.into();
        move |source| Error::Io {
            path,
            source: source.into(),
        }
    }
}
