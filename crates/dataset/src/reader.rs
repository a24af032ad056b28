//! Random-access reader that validates a file against the contract before handing out data.

use std::ops::Range;
use std::path::{Path, PathBuf};

use ndarray::s;

use crate::attrs::{get, meta_of, open_file};
use crate::error::{Context, Error, Result};
use crate::meta::{Kind, Meta};
use crate::names::*;
use crate::records::GroundTruth;
use crate::{NUM_CLASSES, NUM_PARTS};

/// The element type a dataset must hold.
#[derive(Clone, Copy)]
enum Elem {
    F32,
    U8,
    U64,
}

impl Elem {
    fn matches(self, t: &hdf5::types::TypeDescriptor) -> bool {
        use hdf5::types::{FloatSize, IntSize, TypeDescriptor as T};
        matches!(
            (self, t),
            (Elem::F32, T::Float(FloatSize::U4))
                | (Elem::U8, T::Unsigned(IntSize::U1))
                | (Elem::U64, T::Unsigned(IntSize::U8))
        )
    }
    fn name(self) -> &'static str {
        match self {
            Elem::F32 => "f32",
            Elem::U8 => "u8",
            Elem::U64 => "u64",
        }
    }
}

/// Checks that every dataset the contract names for this kind of file is there, with its dtype
/// and its exact shape, so no later read can index past what is stored.
pub(crate) fn check_layout(file: &hdf5::File, path: &Path, m: &Meta) -> Result<()> {
    let (n, h, w) = (m.len, m.height, m.width);
    let j = m.joint_names.len().max(1);
    let sdim = m.shape_names.len().max(1);
    let mut want: Vec<(&str, Elem, Vec<usize>, bool)> = vec![
        (LABEL, Elem::U8, vec![n, h, w], true),
        (INDEX, Elem::U64, vec![n], true),
        (DONE, Elem::U8, vec![n], true),
        (DIGEST, Elem::U64, vec![n], false),
    ];
    match m.kind {
        Kind::Samples => want.extend([
            (DEPTH, Elem::F32, vec![n, h, w], true),
            (JOINTS, Elem::F32, vec![n, j, 3], true),
            (PART_CENTRE, Elem::F32, vec![n, NUM_PARTS, 3], true),
            (PART_AXIS, Elem::F32, vec![n, NUM_PARTS, 3], true),
            (CAMERA_FROM_BODY, Elem::F32, vec![n, 4, 4], true),
            (SHAPE, Elem::F32, vec![n, sdim], true),
            (POSE, Elem::F32, vec![n, j, 3], true),
            (SEED, Elem::U64, vec![n], true),
        ]),
        Kind::Predictions => want.push((PROB, Elem::U8, vec![n, NUM_CLASSES, h, w], false)),
    }
    for (name, elem, shape, required) in want {
        let bad = |why: String| Error::Dataset {
            path: path.into(),
            dataset: name.into(),
            why,
        };
        let ds = match file.dataset(name) {
            Ok(ds) => ds,
            Err(_) if !required => continue,
            Err(_) => return Err(bad("missing".into())),
        };
        let found = ds.shape();
        if found != shape {
            return Err(bad(format!(
                "shape {found:?}, the contract needs {shape:?}"
            )));
        }
        let t = ds
            .dtype()
            .and_then(|t| t.to_descriptor())
            .map_err(|e| bad(format!("unreadable dtype ({e})")))?;
        if !elem.matches(&t) {
            return Err(bad(format!(
                "dtype {t}, the contract needs {}",
                elem.name()
            )));
        }
    }
    Ok(())
}

/// Reads one complete file of the contract.
pub struct Reader {
    file: hdf5::File,
    path: PathBuf,
    meta: Meta,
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
        check_layout(&file, path, &meta)?;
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
            .read_slice::<f32, _, ndarray::Ix3>(s![r.clone(), .., ..])
            .at(&self.path)?;
        let v = a.into_raw_vec_and_offset().0;
        // 0 is "no reading" (real sensors); negative, NaN or infinite depth is damage.
        if let Some(k) = v.iter().position(|d| !(d.is_finite() && *d >= 0.0)) {
            return Err(Error::Dataset {
                path: self.path.clone(),
                dataset: DEPTH.into(),
                why: format!(
                    "sample {} holds depth {} (pixel {}); depth must be finite and ≥ 0",
                    r.start + k / self.meta.pixels().max(1),
                    v[k],
                    k % self.meta.pixels().max(1)
                ),
            });
        }
        Ok(v)
    }

    /// Labels of samples `r`, [len(r), H, W] flattened.
    pub fn label_range(&self, r: Range<usize>) -> Result<Vec<u8>> {
        self.check(&r)?;
        let a = self
            .ds(LABEL)?
            .read_slice::<u8, _, ndarray::Ix3>(s![r.clone(), .., ..])
            .at(&self.path)?;
        let v = a.into_raw_vec_and_offset().0;
        if let Some(k) = v.iter().position(|&l| l as usize >= NUM_CLASSES) {
            return Err(Error::Dataset {
                path: self.path.clone(),
                dataset: LABEL.into(),
                why: format!(
                    "sample {} holds class {} (pixel {}); classes are 0..={}",
                    r.start + k / self.meta.pixels().max(1),
                    v[k],
                    k % self.meta.pixels().max(1),
                    NUM_CLASSES - 1
                ),
            });
        }
        Ok(v)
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
