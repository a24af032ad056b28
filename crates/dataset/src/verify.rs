//! The check that a file's done samples hold the data they claim (their [`digest`]s and
//! stored chunks).

use std::path::{Path, PathBuf};

use ndarray::s;

use crate::digest::digest;
use crate::error::{Context, Error, Result};
use crate::meta::Kind;
use crate::names::*;

/// One sample marked done whose data does not check out.
#[derive(Debug, Clone, PartialEq)]
pub struct BadSample {
    /// Position in the file.
    pub slot: usize,
    pub why: String,
}

/// What [`verify`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct VerifyReport {
    pub path: PathBuf,
    pub len: usize,
    /// Samples marked done.
    pub done: usize,
    /// Whether the file's `complete` attribute is 1.
    pub complete: bool,
    /// Whether the file stores digests (files from before version 0.2 do not; then only the
    /// presence of every done sample's chunks is checked).
    pub has_digests: bool,
    pub bad: Vec<BadSample>,
}

impl VerifyReport {
    pub fn is_ok(&self) -> bool {
        self.bad.is_empty()
    }
}

impl std::fmt::Display for VerifyReport {
    /// One line when all is well; else the bad samples (the first 20), one a line.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let state = if self.complete {
            "complete"
        } else {
            "incomplete"
        };
        let p = self.path.display();
        if self.is_ok() {
            let how = if self.has_digests {
                "stored, readable and matching their digests"
            } else {
                "stored (an older file without digests: contents not checked)"
            };
            return write!(
                f,
                "{p}: ok, {state}: all {} samples marked done are {how}",
                self.done
            );
        }
        writeln!(
            f,
            "{p}: BAD, {state}: {} of {} samples marked done fail the check:",
            self.bad.len(),
            self.done
        )?;
        for b in self.bad.iter().take(20) {
            writeln!(f, "  slot {}: {}", b.slot, b.why)?;
        }
        if self.bad.len() > 20 {
            writeln!(f, "  … and {} more", self.bad.len() - 20)?;
        }
        write!(f, "  resuming the run with the same settings rewrites them")
    }
}

/// Whether image `slot` of `ds` is stored. A virtual dataset (`merge --virtual`) stores no
/// chunks of its own: its shards are there (checked first), and the digests check what they hold.
fn chunk_stored(ds: &hdf5::Dataset, slot: usize) -> bool {
    ds.layout() == hdf5::plist::dataset_create::Layout::Virtual
        || crate::pack::chunk_info(ds, slot).is_some()
}

/// Checks every sample marked done in `path` (complete or not) without changing the file:
/// its image chunks must be stored, decode, and match the stored digest.
pub fn verify(path: &Path) -> Result<VerifyReport> {
    let file = crate::attrs::open_file(path)?;
    let meta = crate::attrs::meta_of(&file, path)?;
    crate::reader::check_layout(&file, path, &meta)?;
    crate::reader::check_virtual_sources(&file, path, &meta)?;
    let complete: u8 = crate::attrs::get(&file, path, A_COMPLETE)?;
    let ds = |name: &str| {
        file.dataset(name).map_err(|_| Error::Dataset {
            path: path.into(),
            dataset: name.into(),
            why: "missing".into(),
        })
    };
    let done: Vec<u8> = ds(DONE)?.read_raw().at(path)?;
    if done.len() != meta.len {
        return Err(Error::Dataset {
            path: path.into(),
            dataset: DONE.into(),
            why: format!("{} entries for {} samples", done.len(), meta.len),
        });
    }
    let digests: Option<Vec<u64>> = match file.dataset(DIGEST) {
        Ok(d) => Some(d.read_raw().at(path)?),
        Err(_) => None,
    };
    // The images each kind stores, depth first.
    let depth = (meta.kind != Kind::Predictions)
        .then(|| ds(DEPTH))
        .transpose()?;
    let bytes: Vec<(&str, hdf5::Dataset)> = match meta.kind {
        Kind::Samples => vec![(LABEL, ds(LABEL)?), (INSTANCE, ds(INSTANCE)?)],
        Kind::Predictions => vec![(LABEL, ds(LABEL)?)],
        Kind::Frames => vec![],
    };
    let mut bad = Vec::new();
    for slot in (0..meta.len).filter(|&i| done[i] == 1) {
        let missing: Vec<&str> = depth
            .iter()
            .map(|d| (DEPTH, d))
            .chain(bytes.iter().map(|(n, d)| (*n, d)))
            .filter(|(_, d)| !chunk_stored(d, slot))
            .map(|(n, _)| n)
            .collect();
        if !missing.is_empty() {
            bad.push(BadSample {
                slot,
                why: format!(
                    "marked done, but no {} chunk is stored",
                    missing.join(" or ")
                ),
            });
            continue;
        }
        let Some(digests) = &digests else { continue };
        let read = || -> hdf5::Result<u64> {
            let d = match &depth {
                Some(d) => Some(
                    d.read_slice::<f32, _, ndarray::Ix2>(s![slot, .., ..])?
                        .as_standard_layout()
                        .into_owned(),
                ),
                None => None,
            };
            let b: Vec<ndarray::Array2<u8>> = bytes
                .iter()
                .map(|(_, ds)| {
                    ds.read_slice::<u8, _, ndarray::Ix2>(s![slot, .., ..])
                        .map(|a| a.as_standard_layout().into_owned())
                })
                .collect::<hdf5::Result<_>>()?;
            let b: Vec<&[u8]> = b
                .iter()
                .map(|a| a.as_slice().expect("standard layout"))
                .collect();
            Ok(digest(
                d.as_ref().map(|d| d.as_slice().expect("standard layout")),
                &b,
            ))
        };
        match read() {
            Ok(h) if h == digests.get(slot).copied().unwrap_or(!h) => {}
            Ok(_) => bad.push(BadSample {
                slot,
                why: "its images do not match the stored digest".into(),
            }),
            Err(e) => bad.push(BadSample {
                slot,
                why: format!("its chunks cannot be read ({e})"),
            }),
        }
    }
    Ok(VerifyReport {
        path: path.into(),
        len: meta.len,
        done: done.iter().filter(|&&d| d == 1).count(),
        complete: complete == 1,
        has_digests: digests.is_some(),
        bad,
    })
}
