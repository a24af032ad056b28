//! Per-sample digests and the check that a file's done samples hold the data they claim.
//!
//! A sample's digest is XXH3-64 over its depth as little-endian f32 bytes followed by its label
//! and instance bytes (labels alone in prediction files, depth alone in frame files). It is
//! computed from the values, not the stored chunks, so it does not depend on the compression.

use std::path::{Path, PathBuf};

use ndarray::s;
use xxhash_rust::xxh3::Xxh3;

use crate::error::{Context, Error, Result};
use crate::meta::Kind;
use crate::names::*;

/// The digest of one sample's images: `depth` (if the kind has it), then each byte image.
pub fn digest(depth: Option<&[f32]>, images: &[&[u8]]) -> u64 {
    let mut h = Xxh3::new();
    if let Some(depth) = depth {
        // Little-endian bytes, in blocks, without one big copy.
        let mut buf = [0u8; 4096];
        for block in depth.chunks(1024) {
            for (b, d) in buf.chunks_exact_mut(4).zip(block) {
                b.copy_from_slice(&d.to_le_bytes());
            }
            h.update(&buf[..block.len() * 4]);
        }
    }
    for im in images {
        h.update(im);
    }
    h.digest()
}

/// The digest of a generated sample (depth, label, instance).
pub fn sample_digest(s: &crate::Sample) -> u64 {
    digest(Some(&s.depth), &[&s.label, &s.instance])
}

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
        write!(
            f,
            "  a run with the same settings and --resume rewrites them"
        )
    }
}

/// How many chunks of `ds` are stored in the file (`None` where the library cannot say).
pub(crate) fn stored_chunks(ds: &hdf5::Dataset) -> Option<u64> {
    ds.num_chunks().map(|n| n as u64)
}

/// The filter mask and stored size of image `slot`'s chunk, or `None` where none is stored
/// (an unstored chunk reads as the fill value 0).
pub(crate) fn chunk_info(ds: &hdf5::Dataset, slot: usize) -> Option<(u32, u64)> {
    let offset: [u64; 3] = [slot as u64, 0, 0];
    let (mut mask, mut addr, mut size) = (0u32, 0 as hdf5_sys::h5::haddr_t, 0);
    // SAFETY: valid dataset id, an offset of the dataset's rank, valid out pointers.
    let rc = hdf5::sync::sync(|| unsafe {
        hdf5_sys::h5d::H5Dget_chunk_info_by_coord(
            ds.id(),
            offset.as_ptr(),
            &mut mask,
            &mut addr,
            &mut size,
        )
    });
    (rc >= 0 && size > 0 && addr != hdf5_sys::h5::HADDR_UNDEF).then_some((mask, size))
}

fn chunk_stored(ds: &hdf5::Dataset, slot: usize) -> bool {
    chunk_info(ds, slot).is_some()
}

/// Checks every sample marked done in `path` (complete or not) without changing the file:
/// its image chunks must be stored, decode, and match the stored digest.
pub fn verify(path: &Path) -> Result<VerifyReport> {
    let file = crate::attrs::open_file(path)?;
    let meta = crate::attrs::meta_of(&file, path)?;
    crate::reader::check_layout(&file, path, &meta)?;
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
