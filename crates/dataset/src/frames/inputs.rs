//! The frames of a run's inputs, in order, and the ones that could not be used: a folder with one
//! bad file among good ones still has its good frames read, and the bad one is named with its
//! reason ([`FrameFailure`]) instead of stopping the run.
//!
//! Each frame has a position among the inputs: the frames of each file in input order, a file
//! that cannot be opened counting as one. `fcn predict --input` stores it as a prediction's
//! `index`, and `pose estimate --input --pred` pairs each frame with the prediction of its
//! position, so frames that failed in one run leave the others paired right.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{open_frames, FrameFile};
use crate::Result;

/// A file, or one frame of it, that could not be used, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameFailure {
    pub path: PathBuf,
    /// The frame within the file, for files of several frames (HDF5); `None`: the whole file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<usize>,
    /// Its position among the inputs' frames (see the module).
    pub index: u64,
    /// What is wrong with it, in the reader's words.
    pub why: String,
}

impl FrameFailure {
    /// The failure of `path` (frame `frame`) at input position `index`; `error`'s message,
    /// less a leading `path: ` (every reader names its file), says why.
    pub fn new(path: &Path, frame: Option<usize>, index: u64, error: &dyn fmt::Display) -> Self {
        let text = error.to_string();
        let prefix = format!("{}: ", path.display());
        let why = text.strip_prefix(&prefix).unwrap_or(&text).to_string();
        Self {
            path: path.to_path_buf(),
            frame,
            index,
            why,
        }
    }
}

impl fmt::Display for FrameFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.frame {
            Some(i) => write!(f, "{} frame {i}: {}", self.path.display(), self.why),
            None => write!(f, "{}: {}", self.path.display(), self.why),
        }
    }
}

/// The input files of a run, each opened (its header read) or failed.
pub struct InputFrames {
    /// Per file in input order: the position of its first frame, and the file or its failure.
    files: Vec<(u64, std::result::Result<FrameFile, FrameFailure>)>,
    /// Where in `files` each opened one is.
    opened: Vec<usize>,
    count: u64,
}

impl InputFrames {
    /// Expands `inputs` ([`open_frames`]: files, folders, globs) and opens every file; 16-bit
    /// PNGs hold `png_units_per_metre`. Fails only where the inputs themselves are wrong (a
    /// path that does not exist, a folder without frames); a file that cannot be opened is a
    /// failure of its own.
    pub fn open(inputs: &[PathBuf], png_units_per_metre: f32) -> Result<Self> {
        let mut files = Vec::new();
        let mut count = 0;
        for path in open_frames(inputs)? {
            let opened = FrameFile::open_with(&path, png_units_per_metre)
                .map_err(|e| FrameFailure::new(&path, None, count, &e));
            let first = count;
            count += opened.as_ref().map_or(1, |f| f.len() as u64);
            files.push((first, opened));
        }
        let opened = (0..files.len()).filter(|&i| files[i].1.is_ok()).collect();
        Ok(Self {
            files,
            opened,
            count,
        })
    }

    /// The opened files, each with the position of its first frame.
    pub fn opened(&self) -> impl Iterator<Item = (u64, &FrameFile)> {
        self.files
            .iter()
            .filter_map(|(k, f)| f.as_ref().ok().map(|f| (*k, f)))
    }

    /// The `n`-th of [`InputFrames::opened`].
    pub fn opened_file(&self, n: usize) -> Option<&FrameFile> {
        self.files[*self.opened.get(n)?].1.as_ref().ok()
    }

    /// The files that could not be opened.
    pub fn failed(&self) -> impl Iterator<Item = &FrameFailure> {
        self.files.iter().filter_map(|(_, f)| f.as_ref().err())
    }

    /// Positions in all: every frame of each opened file, and one per file that failed.
    pub fn count(&self) -> u64 {
        self.count
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::scene;
    use super::super::write_png16;
    use super::*;

    #[test]
    fn bad_files_are_failures_of_their_own_and_keep_one_position_each() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let (depth, _, _) = scene();
        write_png16(&d.join("a.png"), &depth, 16, 12).unwrap();
        std::fs::write(d.join("b.png"), b"not a png").unwrap();
        std::fs::write(d.join("c.pcd"), b"VERSION 0.7\nnonsense\n").unwrap();
        write_png16(&d.join("d.png"), &depth, 16, 12).unwrap();
        let inputs = InputFrames::open(&[d.to_path_buf()], 1000.0).unwrap();
        assert_eq!(inputs.count(), 4);
        let opened: Vec<(u64, PathBuf)> = inputs
            .opened()
            .map(|(k, f)| (k, f.path().to_path_buf()))
            .collect();
        assert_eq!(opened, [(0, d.join("a.png")), (3, d.join("d.png"))]);
        assert_eq!(inputs.opened_file(1).unwrap().path(), d.join("d.png"));
        assert!(inputs.opened_file(2).is_none());
        let failed: Vec<&FrameFailure> = inputs.failed().collect();
        assert_eq!(failed.len(), 2);
        assert_eq!((failed[0].index, failed[1].index), (1, 2));
        assert_eq!(failed[0].path, d.join("b.png"));
        // The reason is the reader's, said once with the path in front.
        assert!(
            failed[0].why.starts_with("not a readable PNG"),
            "{}",
            failed[0]
        );
        assert!(!failed[0].why.contains("b.png"), "{}", failed[0]);
        assert!(failed[1]
            .to_string()
            .starts_with(&format!("{}: ", d.join("c.pcd").display())));
        // The inputs themselves wrong: an error, as before.
        assert!(InputFrames::open(&[d.join("absent.png")], 1000.0).is_err());
    }
}
