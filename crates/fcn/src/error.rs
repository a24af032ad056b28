//! The fcn crate's one error type; messages name the file (HDF5 input, checkpoint, output) at fault.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Anything the HDF5 data contract refused (missing, incomplete or foreign files).
    #[error(transparent)]
    Data(#[from] dataset::Error),
    #[error("{path}: images are {width}×{height}, but {first} holds {first_width}×{first_height}; all files of one run must share a size")]
    SizeMismatch {
        path: PathBuf,
        width: usize,
        height: usize,
        first: PathBuf,
        first_width: usize,
        first_height: usize,
    },
    #[error("{path}: max_depth {found} m differs from {expected} m in the other files")]
    DepthMismatch {
        path: PathBuf,
        found: f32,
        expected: f32,
    },
    #[error("{path}: {why}")]
    Checkpoint { path: PathBuf, why: String },
    /// A fresh training run whose output already holds a checkpoint.
    #[error("{path}: a checkpoint is already there")]
    CheckpointExists { path: PathBuf },
    #[error(
        "{path}: checkpoint holds a '{found}' network, but a '{expected}' network was asked for"
    )]
    ArchMismatch {
        path: PathBuf,
        found: String,
        expected: String,
    },
    /// An input (a frame, a file of another camera) that cannot be predicted, and why.
    #[error("{path}: {why}")]
    Input { path: PathBuf, why: String },
    /// Not one input frame could be predicted: each failed, for the reason it names.
    #[error("{}", no_frames(failed))]
    NoFrames {
        failed: Vec<dataset::frames::FrameFailure>,
    },
    /// A file that could not be read or written, with the operating system's, the image
    /// codec's or the parser's reason.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("the CUDA device: this build has no CUDA support; rebuild with `cargo build -p fcn --release --features cuda`")]
    CudaUnavailable,
    #[error("invalid setting: {0}")]
    Invalid(String),
    #[error("tensor error: {0}")]
    Candle(#[from] candle_core::Error),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// One input: its failure as it is; several: each, on one line.
fn no_frames(failed: &[dataset::frames::FrameFailure]) -> String {
    /// Failures named in the message; a folder of thousands would make a line of pages.
    const NAMED: usize = 10;
    match failed {
        [one] => one.to_string(),
        all => {
            let named: Vec<String> = all.iter().take(NAMED).map(|f| f.to_string()).collect();
            let more = match all.len().saturating_sub(NAMED) {
                0 => String::new(),
                n => format!("; and {n} more"),
            };
            format!(
                "none of the {} input frames could be predicted: {}{more}",
                all.len(),
                named.join("; ")
            )
        }
    }
}

impl Error {
    pub(crate) fn io<E: Into<Box<dyn std::error::Error + Send + Sync>>>(
        path: impl Into<PathBuf>,
    ) -> impl FnOnce(E) -> Error {
        let path = path.into();
        move |source| Error::Io {
            path,
            source: source.into(),
        }
    }
}
