//! Random-access reader that validates a file against the contract before handing out data.

use std::ops::Range;
use std::path::{Path, PathBuf};

use hdf5::types::VarLenUnicode;
use ndarray::s;

use crate::error::{Context, Error, Result};
use crate::meta::{Intrinsics, Kind, Meta, FORMAT};
use crate::names::*;
use crate::writer::GroundTruth;
use crate::NUM_PARTS;

/// Reads one complete file of the contract.
pub struct Reader {
    file: hdf5::File,
    path: PathBuf,
    meta: Meta,
}

fn get_str(file: &hdf5::File, path: &Path, name: &str) -> Result<String> {
    let v: VarLenUnicode =
        file.attr(name)
            .and_then(|a| a.read_scalar())
            .map_err(|_| Error::Format {
                path: path.into(),
                why: format!("attribute '{name}' missing or not a string"),
            })?;
    Ok(v.as_str().to_string())
}

fn get_strs(file: &hdf5::File, path: &Path, name: &str) -> Result<Vec<String>> {
    let v: Vec<VarLenUnicode> =
        file.attr(name)
            .and_then(|a| a.read_raw())
            .map_err(|_| Error::Format {
                path: path.into(),
                why: format!("attribute '{name}' missing or not a string list"),
            })?;
    Ok(v.iter().map(|s| s.as_str().to_string()).collect())
}

fn get<T: hdf5::H5Type>(file: &hdf5::File, path: &Path, name: &str) -> Result<T> {
    file.attr(name)
        .and_then(|a| a.read_scalar())
        .map_err(|_| Error::Format {
            path: path.into(),
            why: format!("attribute '{name}' missing or of the wrong type"),
        })
}

pub(crate) fn open_file(path: &Path) -> Result<hdf5::File> {
    if !path.exists() {
        return Err(Error::Missing { path: path.into() });
    }
    // Silence libhdf5's own stderr dump; our error names the file instead.
    hdf5::silence_errors(true);
    hdf5::File::open(path).map_err(|e| Error::Format {
        path: path.into(),
        why: format!("not an HDF5 file ({e})"),
    })
}

/// Reads a file's metadata without requiring it to be complete (used by resume).
pub(crate) fn read_meta(path: &Path) -> Result<Meta> {
    let file = open_file(path)?;
    meta_of(&file, path)
}

pub(crate) fn meta_of(file: &hdf5::File, path: &Path) -> Result<Meta> {
    let format = get_str(file, path, A_FORMAT)?;
    if format != FORMAT {
        return Err(Error::Format {
            path: path.into(),
            why: format!("format '{format}', this build reads '{FORMAT}'"),
        });
    }
    let kind_s = get_str(file, path, A_KIND)?;
    let kind = Kind::parse(&kind_s).ok_or_else(|| Error::Format {
        path: path.into(),
        why: format!("unknown kind '{kind_s}'"),
    })?;
    let intr: Vec<f64> = file
        .attr(A_INTRINSICS)
        .and_then(|a| a.read_raw())
        .map_err(|_| Error::Format {
            path: path.into(),
            why: "attribute 'intrinsics' missing".into(),
        })?;
    if intr.len() != 4 {
        return Err(Error::Format {
            path: path.into(),
            why: "attribute 'intrinsics' must hold fx, fy, cx, cy".into(),
        });
    }
    let label = file.dataset(LABEL).map_err(|_| Error::Dataset {
        path: path.into(),
        dataset: LABEL.into(),
        why: "missing".into(),
    })?;
    let shape = label.shape();
    let meta = Meta {
        kind,
        len: shape.first().copied().unwrap_or(0),
        width: get::<u64>(file, path, A_WIDTH)? as usize,
        height: get::<u64>(file, path, A_HEIGHT)? as usize,
        intrinsics: Intrinsics {
            fx: intr[0],
            fy: intr[1],
            cx: intr[2],
            cy: intr[3],
        },
        max_depth: get(file, path, A_MAX_DEPTH)?,
        joint_names: get_strs(file, path, A_JOINT_NAMES)?,
        shape_names: get_strs(file, path, A_SHAPE_NAMES)?,
        set_json: get_str(file, path, A_SET)?,
        generator: get_str(file, path, A_GENERATOR)?,
        global_seed: get(file, path, A_GLOBAL_SEED)?,
        source: get_str(file, path, A_SOURCE)?,
    };
    if shape != [meta.len, meta.height, meta.width] {
        return Err(Error::Dataset {
            path: path.into(),
            dataset: LABEL.into(),
            why: format!(
                "shape {shape:?} does not match width {} × height {}",
                meta.width, meta.height
            ),
        });
    }
    Ok(meta)
}

impl Reader {
    /// Opens `path`, refusing files that are missing, foreign or incomplete.
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let file = open_file(path)?;
        let meta = meta_of(&file, path)?;
        let complete: u8 = get(&file, path, A_COMPLETE)?;
        if complete != 1 {
            let done: Vec<u8> = file
                .dataset(DONE)
                .and_then(|d| d.read_raw())
                .unwrap_or_default();
            return Err(Error::Incomplete {
                path: path.into(),
                done: done.iter().filter(|&&d| d == 1).count(),
                total: meta.len,
            });
        }
        // Cheap check that a complete file holds every image: a file cut short or written by a
        // killed older version can say complete while chunks are missing (they read as zeros).
        let images: &[&str] = match meta.kind {
            Kind::Samples => &[DEPTH, LABEL],
            Kind::Predictions => &[LABEL],
        };
        for &name in images {
            let ds = file.dataset(name).map_err(|_| Error::Dataset {
                path: path.into(),
                dataset: name.into(),
                why: "missing".into(),
            })?;
            if let Some(n) = crate::verify::stored_chunks(&ds) {
                if n != meta.len as u64 {
                    return Err(Error::Dataset {
                        path: path.into(),
                        dataset: name.into(),
                        why: format!(
                            "only {n} of {} images are stored although the file says it is complete; `raycast-gen verify` lists the bad samples",
                            meta.len
                        ),
                    });
                }
            }
        }
        if meta.kind == Kind::Samples {
            for name in [
                DEPTH,
                JOINTS,
                PART_CENTRE,
                PART_AXIS,
                CAMERA_FROM_BODY,
                SHAPE,
                POSE,
                SEED,
            ] {
                if file.dataset(name).is_err() {
                    return Err(Error::Dataset {
                        path: path.into(),
                        dataset: name.into(),
                        why: "missing".into(),
                    });
                }
            }
        }
        Ok(Self {
            file,
            path: path.into(),
            meta,
        })
    }

    /// Opens a samples file (depth + ground truth), refusing prediction files.
    pub fn open_samples(path: impl AsRef<Path>) -> Result<Self> {
        let r = Self::open(path)?;
        if r.meta.kind != Kind::Samples {
            return Err(Error::Format { path: r.path, why: "a predictions file, where a samples file (with depth and ground truth) is needed".into() });
        }
        Ok(r)
    }

    pub fn meta(&self) -> &Meta {
        &self.meta
    }
    pub fn path(&self) -> &Path {
        &self.path
    }
    pub fn len(&self) -> usize {
        self.meta.len
    }
    pub fn is_empty(&self) -> bool {
        self.meta.len == 0
    }
    pub fn has_depth(&self) -> bool {
        self.meta.kind == Kind::Samples
    }

    fn check(&self, r: &Range<usize>) -> Result<()> {
        if r.start > r.end || r.end > self.meta.len {
            return Err(Error::OutOfRange {
                path: self.path.clone(),
                index: r.end.saturating_sub(1).max(r.start),
                len: self.meta.len,
            });
        }
        Ok(())
    }

    fn ds(&self, name: &str) -> Result<hdf5::Dataset> {
        self.file.dataset(name).map_err(|_| Error::Dataset {
            path: self.path.clone(),
            dataset: name.into(),
            why: "missing".into(),
        })
    }

    /// Depth of samples `r`, [len(r), H, W] flattened, metres.
    pub fn depth_range(&self, r: Range<usize>) -> Result<Vec<f32>> {
        self.check(&r)?;
        let a = self
            .ds(DEPTH)?
            .read_slice::<f32, _, ndarray::Ix3>(s![r, .., ..])
            .at(&self.path)?;
        Ok(a.into_raw_vec_and_offset().0)
    }

    /// Labels of samples `r`, [len(r), H, W] flattened.
    pub fn label_range(&self, r: Range<usize>) -> Result<Vec<u8>> {
        self.check(&r)?;
        let a = self
            .ds(LABEL)?
            .read_slice::<u8, _, ndarray::Ix3>(s![r, .., ..])
            .at(&self.path)?;
        Ok(a.into_raw_vec_and_offset().0)
    }

    pub fn depth(&self, i: usize) -> Result<Vec<f32>> {
        self.depth_range(i..i + 1)
    }

    pub fn label(&self, i: usize) -> Result<Vec<u8>> {
        self.label_range(i..i + 1)
    }

    /// Per-sample digests (see [`crate::digest`]); `None` for files written before they existed.
    pub fn digests(&self) -> Result<Option<Vec<u64>>> {
        match self.file.dataset(DIGEST) {
            Ok(d) => Ok(Some(d.read_raw().at(&self.path)?)),
            Err(_) => Ok(None),
        }
    }

    /// Global set indices of all samples.
    pub fn indices(&self) -> Result<Vec<u64>> {
        self.ds(INDEX)?.read_raw().at(&self.path)
    }

    /// Ground truth of sample `i`.
    pub fn truth(&self, i: usize) -> Result<GroundTruth> {
        self.check(&(i..i + 1))?;
        if self.meta.kind != Kind::Samples {
            return Err(Error::Format {
                path: self.path.clone(),
                why: "a predictions file holds no ground truth".into(),
            });
        }
        let rows = |name: &str| -> Result<Vec<[f32; 3]>> {
            let a = self
                .ds(name)?
                .read_slice::<f32, _, ndarray::Ix2>(s![i, .., ..])
                .at(&self.path)?;
            Ok(a.as_slice()
                .unwrap()
                .chunks(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect())
        };
        let mut joints = rows(JOINTS)?;
        let mut pose = rows(POSE)?;
        joints.truncate(self.meta.joint_names.len());
        pose.truncate(self.meta.joint_names.len());
        let to12 = |v: Vec<[f32; 3]>| -> [[f32; 3]; NUM_PARTS] {
            let mut out = [[0.0; 3]; NUM_PARTS];
            out.copy_from_slice(&v[..NUM_PARTS]);
            out
        };
        let m = self
            .ds(CAMERA_FROM_BODY)?
            .read_slice::<f32, _, ndarray::Ix2>(s![i, .., ..])
            .at(&self.path)?;
        let mut camera_from_body = [[0.0; 4]; 4];
        for (r, row) in camera_from_body.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = m[[r, c]];
            }
        }
        let mut shape = self
            .ds(SHAPE)?
            .read_slice_1d::<f32, _>(s![i, ..])
            .at(&self.path)?
            .to_vec();
        shape.truncate(self.meta.shape_names.len());
        let seed = self
            .ds(SEED)?
            .read_slice_1d::<u64, _>(s![i..i + 1])
            .at(&self.path)?[0];
        let index = self
            .ds(INDEX)?
            .read_slice_1d::<u64, _>(s![i..i + 1])
            .at(&self.path)?[0];
        Ok(GroundTruth {
            joints,
            part_centre: to12(rows(PART_CENTRE)?),
            part_axis: to12(rows(PART_AXIS)?),
            camera_from_body,
            shape,
            pose,
            seed,
            index,
        })
    }

    /// Whether the `prob` dataset is present (prediction files only).
    pub fn has_prob(&self) -> bool {
        self.file.dataset(PROB).is_ok()
    }

    /// Probabilities ×255 of sample `i`, [13, H, W] flattened.
    pub fn prob(&self, i: usize) -> Result<Vec<u8>> {
        self.check(&(i..i + 1))?;
        let a = self
            .ds(PROB)?
            .read_slice::<u8, _, ndarray::Ix3>(s![i, .., .., ..])
            .at(&self.path)?;
        Ok(a.into_raw_vec_and_offset().0)
    }
}
