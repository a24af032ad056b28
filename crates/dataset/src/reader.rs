//! Random-access reader that validates a file against the contract before handing out data.

use std::ops::Range;
use std::path::{Path, PathBuf};

use ndarray::s;

use crate::attrs::{get, meta_of, open_file};
use crate::error::{Context, Error, Result};
use crate::meta::{Kind, Meta};
use crate::names::*;
use crate::records::{GroundTruth, PersonTruth};
use crate::{NUM_CLASSES, NUM_PARTS};

/// The element type a dataset must hold.
#[derive(Clone, Copy)]
pub(crate) enum Elem {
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

/// One dataset of the contract: its name, element type, exact shape and whether every file of
/// its kind must hold it.
pub(crate) struct Layout {
    pub name: &'static str,
    pub elem: Elem,
    pub shape: Vec<usize>,
    pub required: bool,
}

/// Every dataset the contract names for the kind of file `m` describes, with its exact shape.
pub(crate) fn layout(m: &Meta) -> Vec<Layout> {
    let (n, h, w) = (m.len, m.height, m.width);
    let (pp, j) = (m.max_people.max(1), m.joint_names.len().max(1));
    let sdim = m.shape_names.len().max(1);
    let mut want: Vec<(&'static str, Elem, Vec<usize>, bool)> = vec![
        (INDEX, Elem::U64, vec![n], true),
        (DONE, Elem::U8, vec![n], true),
        (DIGEST, Elem::U64, vec![n], false),
    ];
    if m.kind != Kind::Predictions {
        want.push((DEPTH, Elem::F32, vec![n, h, w], true));
    }
    if m.kind != Kind::Frames {
        want.push((LABEL, Elem::U8, vec![n, h, w], true));
    }
    match m.kind {
        Kind::Samples => want.extend([
            (INSTANCE, Elem::U8, vec![n, h, w], true),
            (PEOPLE, Elem::U8, vec![n], true),
            (JOINTS, Elem::F32, vec![n, pp, j, 3], true),
            (PART_CENTRE, Elem::F32, vec![n, pp, NUM_PARTS, 3], true),
            (PART_AXIS, Elem::F32, vec![n, pp, NUM_PARTS, 3], true),
            (CAMERA_FROM_BODY, Elem::F32, vec![n, pp, 4, 4], true),
            (SHAPE, Elem::F32, vec![n, pp, sdim], true),
            (POSE, Elem::F32, vec![n, pp, j, 3], true),
            (SEED, Elem::U64, vec![n], true),
        ]),
        Kind::Predictions => want.push((PROB, Elem::U8, vec![n, NUM_CLASSES, h, w], false)),
        Kind::Frames => {}
    }
    want.into_iter()
        .map(|(name, elem, shape, required)| Layout {
            name,
            elem,
            shape,
            required,
        })
        .collect()
}

/// Checks that every dataset the contract names for this kind of file is there, with its dtype
/// and its exact shape, so no later read can index past what is stored.
pub(crate) fn check_layout(file: &hdf5::File, path: &Path, m: &Meta) -> Result<()> {
    for Layout {
        name,
        elem,
        shape,
        required,
    } in layout(m)
    {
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

/// A file of virtual datasets (`merge --virtual`) reads zeros where a shard it maps is gone;
/// refuse it instead, naming the shard. HDF5 looks for a relative shard name next to the file.
pub(crate) fn check_virtual_sources(file: &hdf5::File, path: &Path, m: &Meta) -> Result<()> {
    let Some(first) = layout(m).into_iter().find(|l| l.required) else {
        return Ok(());
    };
    let ds = file.dataset(first.name).at(path)?;
    if ds.layout() != hdf5::plist::dataset_create::Layout::Virtual {
        return Ok(());
    }
    let dir = path.parent().unwrap_or(Path::new(""));
    for name in virtual_sources(&ds).at(path)? {
        let src = Path::new(&name);
        let found = if src.is_absolute() {
            src.to_path_buf()
        } else {
            dir.join(src)
        };
        if !found.is_file() {
            return Err(Error::Format {
                path: path.into(),
                why: format!(
                    "a virtual merge whose shard {} is missing (looked for {}); put the shards back beside it or merge again",
                    name,
                    found.display()
                ),
            });
        }
    }
    Ok(())
}

/// The source file names of virtual dataset `ds`, in mapping order. (hdf5-metno's
/// `virtual_map()` reads the selections too and gives nothing when one fails to convert.)
fn virtual_sources(ds: &hdf5::Dataset) -> hdf5::Result<Vec<String>> {
    use hdf5_sys::h5p::{H5Pget_virtual_count, H5Pget_virtual_filename};
    let dcpl = ds.dcpl()?;
    let failed = || hdf5::Error::from("cannot read the virtual dataset's mappings");
    hdf5::sync::sync(|| {
        let mut n = 0;
        // SAFETY: a valid dataset creation property list and out pointer.
        if unsafe { H5Pget_virtual_count(dcpl.id(), &mut n) } < 0 {
            return Err(failed());
        }
        (0..n)
            .map(|i| {
                // SAFETY: a null buffer asks for the length; then a buffer one longer (the NUL).
                let len = unsafe { H5Pget_virtual_filename(dcpl.id(), i, std::ptr::null_mut(), 0) };
                if len < 0 {
                    return Err(failed());
                }
                let mut buf = vec![0u8; len as usize + 1];
                let got = unsafe {
                    H5Pget_virtual_filename(dcpl.id(), i, buf.as_mut_ptr().cast(), buf.len())
                };
                if got < 0 {
                    return Err(failed());
                }
                buf.truncate(len as usize);
                Ok(String::from_utf8_lossy(&buf).into_owned())
            })
            .collect()
    })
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
        check_virtual_sources(&file, path, &meta)?;
        // Cheap check that a complete file holds every image: a file cut short or written by a
        // killed older version can say complete while chunks are missing (they read as zeros).
        let images: &[&str] = match meta.kind {
            Kind::Samples => &[DEPTH, LABEL, INSTANCE],
            Kind::Predictions => &[LABEL],
            Kind::Frames => &[DEPTH],
        };
        for &name in images {
            let ds = file.dataset(name).map_err(|_| Error::Dataset {
                path: path.into(),
                dataset: name.into(),
                why: "missing".into(),
            })?;
            if let Some(n) = crate::pack::stored_chunks(&ds) {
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
            return Err(Error::Format {
                path: r.path,
                why: format!(
                    "a {} file, where a samples file (with depth, labels and ground truth) is needed",
                    r.meta.kind.as_str()
                ),
            });
        }
        Ok(r)
    }

    /// Whether the file holds dataset `name` (an optional one of the contract, e.g. the digests).
    pub fn has_dataset(&self, name: &str) -> bool {
        self.file.dataset(name).is_ok()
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
        self.meta.kind != Kind::Predictions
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

    /// Person instance map of sample `i` (0 = no person, k = person k), [H, W] flattened.
    pub fn instance(&self, i: usize) -> Result<Vec<u8>> {
        self.check(&(i..i + 1))?;
        let v = self
            .ds(INSTANCE)?
            .read_slice::<u8, _, ndarray::Ix2>(s![i, .., ..])
            .at(&self.path)?
            .as_standard_layout()
            .iter()
            .copied()
            .collect::<Vec<u8>>();
        if let Some(k) = v.iter().position(|&p| p as usize > self.meta.max_people) {
            return Err(Error::Dataset {
                path: self.path.clone(),
                dataset: INSTANCE.into(),
                why: format!(
                    "sample {i} pixel {k} names person {}; the file holds at most {}",
                    v[k], self.meta.max_people
                ),
            });
        }
        Ok(v)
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
                why: format!("a {} file holds no ground truth", self.meta.kind.as_str()),
            });
        }
        let pp = self.meta.max_people.max(1);
        let people = self
            .ds(PEOPLE)?
            .read_slice_1d::<u8, _>(s![i..i + 1])
            .at(&self.path)?[0] as usize;
        // 0 is a frame with nobody in it: its labels and instances are all 0.
        if people > pp {
            return Err(Error::Dataset {
                path: self.path.clone(),
                dataset: PEOPLE.into(),
                why: format!("sample {i} says {people} people; the file holds 0 to {pp}"),
            });
        }
        let read = |name: &str| -> Result<Vec<f32>> {
            let ds = self.ds(name)?;
            let shape = ds.shape();
            let sel: Vec<ndarray::SliceInfoElem> = std::iter::once(i.into())
                .chain((1..shape.len()).map(|_| (..).into()))
                .collect();
            let sel = ndarray::SliceInfo::<_, ndarray::IxDyn, ndarray::IxDyn>::try_from(sel)
                .expect("one selector per dimension");
            let a = ds
                .read_slice::<f32, _, ndarray::IxDyn>(sel)
                .at(&self.path)?;
            Ok(a.as_standard_layout().iter().copied().collect())
        };
        let (joints, pose) = (read(JOINTS)?, read(POSE)?);
        let (centre, axis) = (read(PART_CENTRE)?, read(PART_AXIS)?);
        let (cfb, shape) = (read(CAMERA_FROM_BODY)?, read(SHAPE)?);
        let (j, jn) = (
            self.meta.joint_names.len().max(1),
            self.meta.joint_names.len(),
        );
        let sdim = self.meta.shape_names.len().max(1);
        let triples = |v: &[f32]| -> Vec<[f32; 3]> {
            v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
        };
        let parts = |v: &[f32]| -> [[f32; 3]; NUM_PARTS] {
            std::array::from_fn(|k| [v[3 * k], v[3 * k + 1], v[3 * k + 2]])
        };
        let people = (0..people)
            .map(|k| {
                let m = &cfb[16 * k..16 * (k + 1)];
                PersonTruth {
                    joints: triples(&joints[k * j * 3..][..jn * 3]),
                    pose: triples(&pose[k * j * 3..][..jn * 3]),
                    part_centre: parts(&centre[k * NUM_PARTS * 3..]),
                    part_axis: parts(&axis[k * NUM_PARTS * 3..]),
                    camera_from_body: std::array::from_fn(|r| {
                        std::array::from_fn(|c| m[4 * r + c])
                    }),
                    shape: shape[k * sdim..][..self.meta.shape_names.len()].to_vec(),
                }
            })
            .collect();
        let one = |name: &str| -> Result<u64> {
            Ok(self
                .ds(name)?
                .read_slice_1d::<u64, _>(s![i..i + 1])
                .at(&self.path)?[0])
        };
        Ok(GroundTruth {
            people,
            seed: one(SEED)?,
            index: one(INDEX)?,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A complete frames file whose attributes and datasets claim `n` frames of `w`×`h`, with
    /// only frame 0's first 16×16 chunk stored: a few KB on disk however large the claim.
    fn claimed_frames(path: &Path, n: usize, w: usize, h: usize) {
        let m = Meta {
            kind: Kind::Frames,
            ..crate::test_util::meta(n, w, h)
        };
        let file = hdf5::File::create(path).unwrap();
        crate::attrs::write_attrs(&file, &m).unwrap();
        file.new_dataset::<u64>().shape(n).create(INDEX).unwrap();
        let done = file.new_dataset::<u8>().shape(n).create(DONE).unwrap();
        done.write(&vec![1u8; n]).unwrap();
        let depth = file
            .new_dataset::<f32>()
            .chunk((1, 16, 16))
            .deflate(1)
            .shape((n, h, w))
            .create(DEPTH)
            .unwrap();
        depth
            .write_slice(
                &ndarray::Array3::<f32>::ones((1, 16, 16)),
                s![0..1, 0..16, 0..16],
            )
            .unwrap();
        file.attr(A_COMPLETE).unwrap().write_scalar(&1u8).unwrap();
    }

    #[test]
    fn a_frame_size_beyond_the_frame_limit_is_refused_before_any_read() {
        let dir = tempfile::tempdir().unwrap();
        // The same file at a size the readers take opens, and its unstored pixels read 0.
        let ok = dir.path().join("small.h5");
        claimed_frames(&ok, 1, 32, 24);
        assert_eq!(Reader::open(&ok).unwrap().depth(0).unwrap().len(), 32 * 24);
        // 100000×100000 f32 would be a 40 GB buffer for one frame; the file is a few KB.
        let big = dir.path().join("big.h5");
        claimed_frames(&big, 1, 100_000, 100_000);
        assert!(std::fs::metadata(&big).unwrap().len() < 100_000);
        let e = Reader::open(&big).err().expect("refused").to_string();
        assert!(
            e.contains("big.h5")
                && e.contains("'depth'")
                && e.contains("100000×100000")
                && e.contains("DEPTHSEG_MAX_FRAME_SIDE"),
            "{e}"
        );
        let e = crate::frames::FrameFile::open(&big)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("big.h5") && e.contains("100000×100000"), "{e}");
    }

    #[test]
    fn more_people_than_u8_instance_maps_hold_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("crowd.h5");
        let m = Meta {
            max_people: 1000,
            ..crate::test_util::meta(1, 8, 6)
        };
        let mut w = crate::Writer::create(&p, &m, crate::Compression::Gzip1, false).unwrap();
        w.write_sample(0, &crate::test_util::sample(&m, 0)).unwrap();
        w.finish().unwrap();
        let e = Reader::open(&p).err().expect("refused").to_string();
        assert!(
            e.contains("crowd.h5") && e.contains("'max_people' is 1000"),
            "{e}"
        );
    }
}
