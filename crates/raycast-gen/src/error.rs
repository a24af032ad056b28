//! raycast-gen's one error type; messages name the file or setting at fault.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{path}: {why}")]
    Human { path: PathBuf, why: String },
    #[error("{path}: {why}")]
    Config { path: PathBuf, why: String },
    #[error("invalid setting: {0}")]
    Invalid(String),
    /// A set definition (preset or TOML) whose values cannot work, and why.
    #[error("set '{set}': {why}")]
    Set { set: String, why: String },
    #[error(transparent)]
    Dataset(#[from] dataset::Error),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("could not find a valid pose for sample {index} in {tries} tries (self-intersection); loosen the joint limits")]
    NoValidPose { index: u64, tries: usize },
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
