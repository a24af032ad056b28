//! Streaming writer: datasets are created at full size, chunked one image per chunk, and filled
//! sample by sample, so memory stays flat however large N grows.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use ndarray::{s, ArrayView1, ArrayView2};

use crate::error::{Context, Error, Result};
use crate::meta::{Compression, Kind, Meta};
use crate::names::*;
use crate::pack::{pack, Packed};
use crate::records::{GroundTruth, Sample};
use crate::{NUM_CLASSES, NUM_PARTS};

/// When a written sample may be marked done.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    /// Samples are committed in batches: their data and chunk index are flushed (and, with
    /// `fsync`, synced to the device) before their `done` marks are written and flushed. A
    /// process killed at any instant leaves no sample marked done whose data is not in the file.
    Ordered { fsync: bool },
    /// `done` is written together with the data and the file is flushed every 2 s, as before
    /// version 0.2. A kill can leave samples marked done whose images never reached the disk;
    /// only the benchmark uses it, to show what the ordering costs.
    Unordered,
}

impl Default for Durability {
    fn default() -> Self {
        Durability::Ordered { fsync: true }
    }
}

/// A batch is committed after this many samples or this long, whichever comes first.
const COMMIT_SAMPLES: usize = 256;
const COMMIT_INTERVAL: Duration = Duration::from_secs(2);

/// Writes one file of the contract. Call [`Writer::finish`] to mark it complete; a writer
/// dropped before that leaves a file every reader refuses (and `--resume` can continue).
pub struct Writer {
    file: hdf5::File,
    path: PathBuf,
    meta: Meta,
    compression: Compression,
    durability: Durability,
    /// Slots whose `done` mark is on disk, or (unordered) written.
    done: Vec<bool>,
    /// Slots written but not yet committed.
    pending: Vec<usize>,
    committed: usize,
    last_commit: Instant,
    /// Samples found damaged on resume (their marks were cleared; they are written again).
    repaired: Vec<usize>,
    /// For [`Writer::create_whole`]: the temporary being written and its final name. Last, so
    /// that the file is closed before an unfinished temporary is removed.
    staged: Option<crate::atomic::Staged>,
}

/// The metadata cache of files written in one go ([`Writer::create_whole`]): 2 MiB, libhdf5's
/// initial size.
const SMALL_METADATA_CACHE: usize = 1 << 21;

impl Writer {
    /// Creates `path` for `meta.len` samples. Refuses an existing file unless `force`.
    pub fn create(path: &Path, meta: &Meta, compression: Compression, force: bool) -> Result<Self> {
        Self::create_with_cache(path, meta, compression, force, false)
    }

    /// The HDF5 file at `path`; with `small_cache`, libhdf5's metadata cache (the chunk indexes
    /// it has touched) is held to [`SMALL_METADATA_CACHE`] instead of growing to its default
    /// 32 MiB bound.
    fn create_file(path: &Path, small_cache: bool) -> Result<hdf5::File> {
        if !small_cache {
            return hdf5::File::create(path).at(path);
        }
        let cache = hdf5::file::MetadataCacheConfig {
            initial_size: SMALL_METADATA_CACHE,
            max_size: SMALL_METADATA_CACHE,
            min_size: SMALL_METADATA_CACHE / 2,
            ..Default::default()
        };
        hdf5::File::with_options()
            .with_fapl(|p| p.mdc_config(&cache))
            .create(path)
            .at(path)
    }

    fn create_with_cache(
        path: &Path,
        meta: &Meta,
        compression: Compression,
        force: bool,
        small_cache: bool,
    ) -> Result<Self> {
        if path.exists() && !force {
            return Err(Error::Exists {
                path: path.to_path_buf(),
            });
        }
        if meta.len == 0 {
            return Err(Error::Format {
                path: path.to_path_buf(),
                why: "a file must hold at least one sample".into(),
            });
        }
        let file = Self::create_file(path, small_cache)?;
        crate::attrs::not_inherited(&file);
        crate::attrs::write_attrs(&file, meta).at(path)?;
        Self::create_datasets(&file, meta, compression).at(path)?;
        file.flush().at(path)?;
        Ok(Self {
            file,
            path: path.to_path_buf(),
            meta: meta.clone(),
            compression,
            durability: Durability::default(),
            done: vec![false; meta.len],
            pending: Vec::new(),
            committed: 0,
            last_commit: Instant::now(),
            repaired: Vec::new(),
            staged: None,
        })
    }

    /// As [`Writer::create`], for a file that appears at `path` only whole: it is written under
    /// a temporary name beside `path` ([`crate::atomic`]) and [`Writer::finish`] renames it
    /// over `path`. Until then `path` keeps what it held (with `force`, an older file), and a
    /// writer dropped unfinished removes its temporary. For files made in one go (merges,
    /// predictions), not for generation, which resumes in place.
    pub fn create_whole(
        path: &Path,
        meta: &Meta,
        compression: Compression,
        force: bool,
    ) -> Result<Self> {
        if path.exists() && !force {
            return Err(Error::Exists {
                path: path.to_path_buf(),
            });
        }
        let staged = crate::atomic::Staged::new(path);
        // Files made in one go are written front to back: their metadata's working set is the
        // last chunks', and a prediction run over 10,000 frames must not grow with its file.
        let mut w = Self::create_with_cache(staged.path(), meta, compression, true, true)?;
        w.staged = Some(staged);
        Ok(w)
    }

    /// Chooses when samples count as done (default: ordered, with fsync).
    pub fn set_durability(&mut self, d: Durability) {
        self.durability = d;
    }

    /// Reopens an interrupted file. `meta` must match the one it was created with; returns the
    /// writer and which samples are already written.
    pub fn resume(path: &Path, meta: &Meta) -> Result<Self> {
        if !path.exists() {
            return Err(Error::Missing {
                path: path.to_path_buf(),
            });
        }
        let found = crate::attrs::read_meta(path)?;
        if &found != meta {
            return Err(Error::Format {
                path: path.to_path_buf(),
                why: "it was created with other settings (set, seed, size or range); cannot resume it with these".into(),
            });
        }
        // Every sample marked done is checked against its digest first; damaged ones (a kill
        // by an older version, a disk fault, a hand edit) are cleared and written again.
        let report = crate::verify::verify(path)?;
        if !report.has_digests {
            return Err(Error::Format {
                path: path.to_path_buf(),
                why: "written by an older version without per-sample digests, so its done marks cannot be trusted; regenerate it".into(),
            });
        }
        let file = hdf5::File::open_rw(path).at(path)?;
        crate::attrs::not_inherited(&file);
        let mut done: Vec<u8> = file.dataset(DONE).at(path)?.read_raw().at(path)?;
        let repaired: Vec<usize> = report.bad.iter().map(|b| b.slot).collect();
        for &slot in &repaired {
            done[slot] = 0;
            file.dataset(DONE)
                .at(path)?
                .write_slice(ArrayView1::from(&[0u8][..]), s![slot..slot + 1])
                .at(path)?;
        }
        file.attr(A_COMPLETE)
            .at(path)?
            .write_scalar(&0u8)
            .at(path)?;
        file.flush().at(path)?;
        // The file's own filters say how its chunks are compressed.
        let images = if meta.kind == Kind::Predictions {
            LABEL
        } else {
            DEPTH
        };
        let filters = file.dataset(images).at(path)?.filters();
        let compression = if filters
            .iter()
            .any(|f| matches!(f, hdf5::filters::Filter::Deflate(_)))
        {
            Compression::Gzip1
        } else if filters.is_empty() {
            Compression::None
        } else {
            Compression::Lzf
        };
        let done: Vec<bool> = done.iter().map(|&d| d == 1).collect();
        Ok(Self {
            file,
            path: path.to_path_buf(),
            meta: meta.clone(),
            compression,
            durability: Durability::default(),
            committed: done.iter().filter(|&&d| d).count(),
            done,
            pending: Vec::new(),
            last_commit: Instant::now(),
            repaired,
            staged: None,
        })
    }

    /// Slots that resume found damaged and cleared for rewriting.
    pub fn repaired(&self) -> &[usize] {
        &self.repaired
    }

    /// Samples whose done mark is committed to the file.
    pub fn committed(&self) -> usize {
        self.committed
    }

    fn create_datasets(file: &hdf5::File, m: &Meta, compression: Compression) -> hdf5::Result<()> {
        let (n, h, w) = (m.len, m.height, m.width);
        let image = |b: hdf5::DatasetBuilder| match compression {
            Compression::None => b,
            Compression::Gzip1 => b.shuffle().deflate(1),
            Compression::Lzf => b.shuffle().lzf(),
        };
        // Small per-sample records: chunks of many samples, no filter.
        let rows = n.min(1024);
        if m.kind != Kind::Predictions {
            image(file.new_dataset_builder())
                .chunk((1, h, w))
                .empty::<f32>()
                .shape((n, h, w))
                .create(DEPTH)?;
        }
        if m.kind != Kind::Frames {
            image(file.new_dataset_builder())
                .chunk((1, h, w))
                .empty::<u8>()
                .shape((n, h, w))
                .create(LABEL)?;
        }
        if m.kind == Kind::Samples {
            image(file.new_dataset_builder())
                .chunk((1, h, w))
                .empty::<u8>()
                .shape((n, h, w))
                .create(INSTANCE)?;
            file.new_dataset::<u8>()
                .chunk(rows)
                .shape(n)
                .create(PEOPLE)?;
            let (pp, j) = (m.max_people.max(1), m.joint_names.len().max(1));
            let sdim = m.shape_names.len().max(1);
            let per_person: [(&str, Vec<usize>); 6] = [
                (JOINTS, vec![j, 3]),
                (PART_CENTRE, vec![NUM_PARTS, 3]),
                (PART_AXIS, vec![NUM_PARTS, 3]),
                (CAMERA_FROM_BODY, vec![4, 4]),
                (SHAPE, vec![sdim]),
                (POSE, vec![j, 3]),
            ];
            for (name, tail) in per_person {
                let shape: Vec<usize> = [n, pp].into_iter().chain(tail).collect();
                let mut chunk = shape.clone();
                chunk[0] = rows;
                file.new_dataset::<f32>()
                    .chunk(chunk)
                    .shape(shape)
                    .create(name)?;
            }
            file.new_dataset::<u64>()
                .chunk(rows)
                .shape(n)
                .create(SEED)?;
        }
        file.new_dataset::<u64>()
            .chunk(rows)
            .shape(n)
            .create(INDEX)?;
        file.new_dataset::<u64>()
            .chunk(rows)
            .shape(n)
            .create(DIGEST)?;
        file.new_dataset::<u8>().chunk(rows).shape(n).create(DONE)?;
        Ok(())
    }

    pub fn meta(&self) -> &Meta {
        &self.meta
    }

    /// The image filter this file was created with.
    pub fn compression(&self) -> Compression {
        self.compression
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Which slots hold a fully written sample (committed, or written and awaiting commit).
    pub fn done(&self) -> &[bool] {
        &self.done
    }

    fn check_slot(&self, slot: usize, pixels: usize, dataset: &str) -> Result<()> {
        if slot >= self.meta.len {
            return Err(Error::OutOfRange {
                path: self.path.clone(),
                index: slot,
                len: self.meta.len,
            });
        }
        if pixels != self.meta.pixels() {
            return Err(Error::Dataset {
                path: self.path.clone(),
                dataset: dataset.into(),
                why: format!(
                    "image has {pixels} pixels, the file expects {}×{}",
                    self.meta.width, self.meta.height
                ),
            });
        }
        Ok(())
    }

    /// Refuses to write `bytes` more for `slot` unless the disk keeps room to spare. libhdf5
    /// does not survive running out of space: its failed writes and the flush at close leave
    /// a superblock whose end-of-file address no longer covers the data, and the file cannot be
    /// opened again. Stopping first keeps the last commit intact (see [`Error::DiskFull`]).
    fn check_space(&self, slot: usize, bytes: usize) -> Result<()> {
        let Some(free) = free_bytes(&self.path) else {
            return Ok(());
        };
        // Twice the sample (HDF5 may place a chunk anew) and room for the commit's metadata.
        let need = 2 * bytes as u64 + SPACE_RESERVE;
        if free < need {
            return Err(Error::DiskFull {
                path: self.path.clone(),
                slot,
                free,
                need,
            });
        }
        Ok(())
    }

    /// Writes one whole, already filtered chunk of image dataset `name` for `slot`.
    fn write_chunk(&self, name: &str, slot: usize, bytes: &[u8]) -> Result<()> {
        let ds = self.file.dataset(name).at(&self.path)?;
        let offset: [u64; 3] = [slot as u64, 0, 0];
        // SAFETY: the dataset is open and chunked one image per chunk; `bytes` is one whole
        // chunk filtered by the dataset's own pipeline (filter mask 0 = all applied).
        let rc = hdf5::sync::sync(|| unsafe {
            hdf5_sys::h5d::H5Dwrite_chunk(
                ds.id(),
                hdf5_sys::h5p::H5P_DEFAULT,
                0,
                offset.as_ptr(),
                bytes.len(),
                bytes.as_ptr().cast(),
            )
        });
        if rc < 0 {
            return Err(Error::Dataset {
                path: self.path.clone(),
                dataset: name.into(),
                why: format!("direct chunk write of sample {slot} failed"),
            });
        }
        Ok(())
    }

    /// Writes image `slot` of dataset `name` through HDF5's own filters.
    fn write_image<T: hdf5::H5Type>(&self, name: &str, slot: usize, v: &[T]) -> Result<()> {
        let (h, w, p) = (self.meta.height, self.meta.width, &self.path);
        let view = ArrayView2::from_shape((h, w), v).map_err(|e| Error::Dataset {
            path: p.clone(),
            dataset: name.into(),
            why: e.to_string(),
        })?;
        self.file
            .dataset(name)
            .at(p)?
            .write_slice(view, s![slot, .., ..])
            .at(p)
    }

    /// Writes a [`pack`]ed sample: its chunks go to the file as they are.
    pub fn write_packed(&mut self, slot: usize, p: &Packed) -> Result<()> {
        if p.compression != self.compression {
            return Err(Error::Format {
                path: self.path.clone(),
                why: format!(
                    "sample packed for {:?}, the file uses {:?}",
                    p.compression, self.compression
                ),
            });
        }
        self.check_sample(slot, p.pixels, &p.truth)?;
        self.check_space(slot, p.depth.len() + p.label.len() + p.instance.len())?;
        for (name, bytes) in [
            (DEPTH, &p.depth),
            (LABEL, &p.label),
            (INSTANCE, &p.instance),
        ] {
            self.write_chunk(name, slot, bytes)?;
        }
        self.write_truth(slot, &p.truth, p.digest)
    }

    /// Writes sample `slot` (0-based position in this file).
    pub fn write_sample(&mut self, slot: usize, sample: &Sample) -> Result<()> {
        self.check_slot(slot, sample.label.len(), LABEL)?;
        self.check_slot(slot, sample.instance.len(), INSTANCE)?;
        match pack(sample, self.compression) {
            Some(packed) => self.write_packed(slot, &packed),
            None => {
                self.check_sample(slot, sample.depth.len(), &sample.truth)?;
                self.check_space(slot, 6 * sample.depth.len())?;
                self.write_image(DEPTH, slot, &sample.depth)?;
                self.write_image(LABEL, slot, &sample.label)?;
                self.write_image(INSTANCE, slot, &sample.instance)?;
                let digest = crate::digest::sample_digest(sample);
                self.write_truth(slot, &sample.truth, digest)
            }
        }
    }

    /// Writes depth frame `slot` of a frames file (a real camera's depth, 0 = no reading).
    pub fn write_frame(&mut self, slot: usize, index: u64, depth: &[f32]) -> Result<()> {
        if self.meta.kind != Kind::Frames {
            return Err(Error::Format {
                path: self.path.clone(),
                why: format!("a {} file holds no bare frames", self.meta.kind.as_str()),
            });
        }
        self.check_slot(slot, depth.len(), DEPTH)?;
        self.check_space(slot, 4 * depth.len())?;
        self.write_image(DEPTH, slot, depth)?;
        self.mark_done(slot, index, crate::digest::digest(Some(depth), &[]))
    }

    /// Refuses a sample that does not fit this file: wrong kind, size, skeleton or head count.
    fn check_sample(&self, slot: usize, pixels: usize, t: &GroundTruth) -> Result<()> {
        let p = self.path.clone();
        if self.meta.kind != Kind::Samples {
            return Err(Error::Format {
                path: p,
                why: format!("a {} file holds no samples", self.meta.kind.as_str()),
            });
        }
        self.check_slot(slot, pixels, DEPTH)?;
        // A room frame with nobody in it (raycast-gen's `empty_share`) holds no person.
        if t.people.len() > self.meta.max_people {
            return Err(Error::Dataset {
                path: p,
                dataset: PEOPLE.into(),
                why: format!(
                    "{} people given, the file holds 0 to {} per sample",
                    t.people.len(),
                    self.meta.max_people
                ),
            });
        }
        let joints = self.meta.joint_names.len();
        for person in &t.people {
            if person.joints.len() != joints || person.pose.len() != joints {
                return Err(Error::Dataset {
                    path: p,
                    dataset: JOINTS.into(),
                    why: format!(
                        "{} joints given, the file names {joints}",
                        person.joints.len()
                    ),
                });
            }
            if person.shape.len() != self.meta.shape_names.len() {
                return Err(Error::Dataset {
                    path: p,
                    dataset: SHAPE.into(),
                    why: format!(
                        "{} shape values given, the file names {}",
                        person.shape.len(),
                        self.meta.shape_names.len()
                    ),
                });
            }
        }
        Ok(())
    }

    fn write_truth(&mut self, slot: usize, t: &GroundTruth, digest: u64) -> Result<()> {
        let p = self.path.clone();
        let (pp, j) = (
            self.meta.max_people.max(1),
            self.meta.joint_names.len().max(1),
        );
        let sdim = self.meta.shape_names.len().max(1);
        // Rows of every person slot, flattened; slots past `people` stay zero.
        let rows = |per: usize, f: &dyn Fn(&crate::PersonTruth) -> Vec<f32>| -> Vec<f32> {
            let mut v = vec![0f32; pp * per];
            for (k, person) in t.people.iter().enumerate() {
                let x = f(person);
                v[k * per..k * per + x.len().min(per)].copy_from_slice(&x[..x.len().min(per)]);
            }
            v
        };
        let flat = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<f32>>();
        let put = |name: &str, tail: &[usize], v: Vec<f32>| -> Result<()> {
            let shape: Vec<usize> = [1, pp].iter().chain(tail).copied().collect();
            let a = ndarray::ArrayViewD::from_shape(shape, &v).map_err(|e| Error::Dataset {
                path: p.clone(),
                dataset: name.into(),
                why: e.to_string(),
            })?;
            let ds = self.file.dataset(name).at(&p)?;
            let sel: Vec<ndarray::SliceInfoElem> = std::iter::once((slot..slot + 1).into())
                .chain((0..tail.len() + 1).map(|_| (..).into()))
                .collect();
            let sel = ndarray::SliceInfo::<_, ndarray::IxDyn, ndarray::IxDyn>::try_from(sel)
                .expect("one selector per dimension");
            ds.write_slice(&a, sel).at(&p)
        };
        put(JOINTS, &[j, 3], rows(j * 3, &|q| flat(&q.joints)))?;
        put(POSE, &[j, 3], rows(j * 3, &|q| flat(&q.pose)))?;
        put(
            PART_CENTRE,
            &[NUM_PARTS, 3],
            rows(NUM_PARTS * 3, &|q| flat(&q.part_centre)),
        )?;
        put(
            PART_AXIS,
            &[NUM_PARTS, 3],
            rows(NUM_PARTS * 3, &|q| flat(&q.part_axis)),
        )?;
        put(
            CAMERA_FROM_BODY,
            &[4, 4],
            rows(16, &|q| q.camera_from_body.concat()),
        )?;
        put(SHAPE, &[sdim], rows(sdim, &|q| q.shape.clone()))?;
        let f = &self.file;
        f.dataset(PEOPLE)
            .at(&p)?
            .write_slice(
                ArrayView1::from(&[t.people.len() as u8][..]),
                s![slot..slot + 1],
            )
            .at(&p)?;
        f.dataset(SEED)
            .at(&p)?
            .write_slice(ArrayView1::from(&[t.seed][..]), s![slot..slot + 1])
            .at(&p)?;
        self.mark_done(slot, t.index, digest)
    }

    /// Writes predicted labels (and optionally probabilities ×255, [13,H,W]) for slot `slot`.
    pub fn write_prediction(
        &mut self,
        slot: usize,
        index: u64,
        label: &[u8],
        prob: Option<&[u8]>,
    ) -> Result<()> {
        let p = self.path.clone();
        if self.meta.kind != Kind::Predictions {
            return Err(Error::Format {
                path: p,
                why: format!("a {} file holds no predictions", self.meta.kind.as_str()),
            });
        }
        self.check_slot(slot, label.len(), LABEL)?;
        self.check_space(slot, label.len() + prob.map_or(0, |p| p.len()))?;
        let (h, w) = (self.meta.height, self.meta.width);
        self.write_image(LABEL, slot, label)?;
        if let Some(prob) = prob {
            let ds = match self.file.dataset(PROB) {
                Ok(ds) => ds,
                Err(_) => self
                    .file
                    .new_dataset_builder()
                    .chunk((1, NUM_CLASSES, h, w))
                    .shuffle()
                    .deflate(1)
                    .empty::<u8>()
                    .shape((self.meta.len, NUM_CLASSES, h, w))
                    .create(PROB)
                    .at(&p)?,
            };
            let view = ndarray::ArrayView3::from_shape((NUM_CLASSES, h, w), prob).map_err(|e| {
                Error::Dataset {
                    path: p.clone(),
                    dataset: PROB.into(),
                    why: e.to_string(),
                }
            })?;
            ds.write_slice(view, s![slot, .., .., ..]).at(&p)?;
        }
        self.mark_done(slot, index, crate::digest::digest(None, &[label]))
    }

    fn mark_done(&mut self, slot: usize, index: u64, digest: u64) -> Result<()> {
        let p = &self.path;
        for (name, v) in [(INDEX, index), (DIGEST, digest)] {
            self.file
                .dataset(name)
                .at(p)?
                .write_slice(ArrayView1::from(&[v][..]), s![slot..slot + 1])
                .at(p)?;
        }
        if !self.done[slot] {
            self.pending.push(slot);
        }
        self.done[slot] = true;
        match self.durability {
            Durability::Unordered => {
                self.write_done_marks()?;
                if self.last_commit.elapsed() > COMMIT_INTERVAL {
                    self.file.flush().at(&self.path)?;
                    self.last_commit = Instant::now();
                }
            }
            Durability::Ordered { .. } => {
                if self.pending.len() >= COMMIT_SAMPLES
                    || self.last_commit.elapsed() > COMMIT_INTERVAL
                {
                    self.commit()?;
                }
            }
        }
        Ok(())
    }

    fn write_done_marks(&mut self) -> Result<()> {
        let ds = self.file.dataset(DONE).at(&self.path)?;
        for &slot in &self.pending {
            ds.write_slice(ArrayView1::from(&[1u8][..]), s![slot..slot + 1])
                .at(&self.path)?;
        }
        self.committed += self.pending.len();
        self.pending.clear();
        Ok(())
    }

    /// Makes every written sample durable and marks it done: flush data and chunk index,
    /// sync, then write the marks and flush again. Returns the committed count.
    pub fn commit(&mut self) -> Result<usize> {
        if self.pending.is_empty() {
            return Ok(self.committed);
        }
        let p = self.path.clone();
        self.file.flush().at(&p)?;
        if self.durability == (Durability::Ordered { fsync: true }) {
            sync(&p)?;
        }
        self.write_done_marks()?;
        self.file.flush().at(&p)?;
        self.last_commit = Instant::now();
        Ok(self.committed)
    }

    /// The labels written to `slot` of a predictions file, read back from the open file.
    pub fn label(&self, slot: usize) -> Result<Vec<u8>> {
        self.check_slot(slot, self.meta.pixels(), LABEL)?;
        let p = &self.path;
        let img: ndarray::Array2<u8> = self
            .file
            .dataset(LABEL)
            .at(p)?
            .read_slice(s![slot, .., ..])
            .at(p)?;
        Ok(img.into_raw_vec_and_offset().0)
    }

    /// Commits what is pending and marks the file complete. Fails if any slot is still missing.
    /// Returns the file's path: for [`Writer::create_whole`], its final one, once renamed there.
    pub fn finish(mut self) -> Result<PathBuf> {
        self.commit()?;
        let done = self.done.iter().filter(|&&d| d).count();
        if done != self.meta.len {
            return Err(Error::Incomplete {
                path: self.path.clone(),
                done,
                total: self.meta.len,
            });
        }
        self.file
            .attr(A_COMPLETE)
            .at(&self.path)?
            .write_scalar(&1u8)
            .at(&self.path)?;
        self.file.flush().at(&self.path)?;
        if let Durability::Ordered { fsync: true } = self.durability {
            sync(&self.path)?;
        }
        let Some(staged) = self.staged.take() else {
            return Ok(self.path.clone());
        };
        // Closed first: HDF5 writes nothing more to a file renamed in place.
        drop(self);
        let dest = staged.dest().to_path_buf();
        staged.commit().map_err(|e| Error::Format {
            path: dest.clone(),
            why: format!("cannot put the finished file in place: {e}"),
        })?;
        Ok(dest)
    }
}

impl Drop for Writer {
    /// A writer dropped early (an error, a stop) still commits what it wrote completely, so a
    /// resume does not redo it. A killed process runs no destructor; the order keeps it safe.
    fn drop(&mut self) {
        let _ = self.commit();
    }
}

/// Free space every write leaves on the disk beyond twice the sample itself (commit metadata).
const SPACE_RESERVE: u64 = 1 << 20;

/// Bytes available to this user on the file system holding `path` (`None` where unknown).
fn free_bytes(path: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(path.as_os_str().as_bytes()).ok()?;
    // SAFETY: a NUL-terminated path and a zeroed out struct for statvfs to fill.
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    (unsafe { libc::statvfs(c.as_ptr(), &mut st) } == 0)
        .then(|| st.f_bavail as u64 * st.f_frsize as u64)
}

/// fsync: what HDF5 handed to the kernel reaches the device (a node crash, not only a killed
/// process, then loses nothing committed). Any descriptor of the file syncs its pages.
fn sync(path: &Path) -> Result<()> {
    std::fs::File::open(path)
        .and_then(|f| f.sync_data())
        .map_err(|e| Error::Format {
            path: path.to_path_buf(),
            why: format!("cannot sync to disk: {e}"),
        })
}
