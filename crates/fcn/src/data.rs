//! Training data: files of the HDF5 contract, splits, class weights, batches and a prefetching
//! mini-batch loader. Every image is prepared for the network as a frame at inference is
//! ([`crate::prepare`]).

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread;

use candle_core::{Device, Tensor};
use dataset::{Meta, Reader, NUM_CLASSES};
use rand::seq::SliceRandom;
use rand::SeedableRng;

use crate::error::{Error, Result};
use crate::prepare::{Normalisation, Prep};

/// Parses an index range with the grammar every stage shares (`dataset::stats::parse_range`).
pub fn parse_range(s: &str) -> Result<Range<usize>> {
    dataset::stats::parse_range(s).map_err(Error::Invalid)
}

/// One or more complete samples files of the same image size, indexed as one sequence.
#[derive(Debug, Clone)]
pub struct DataSet {
    files: Vec<(PathBuf, usize)>,
    meta: Meta,
}

impl DataSet {
    /// Opens and validates every file: present, complete, a samples file, same size and depth range.
    pub fn open(paths: &[PathBuf]) -> Result<Self> {
        let first = paths
            .first()
            .ok_or_else(|| Error::Invalid("no data file given".into()))?;
        let mut files = Vec::new();
        let mut meta: Option<Meta> = None;
        for p in paths {
            let r = Reader::open_samples(p)?;
            let m = r.meta();
            if let Some(m0) = &meta {
                if (m.width, m.height) != (m0.width, m0.height) {
                    return Err(Error::SizeMismatch {
                        path: p.clone(),
                        width: m.width,
                        height: m.height,
                        first: first.clone(),
                        first_width: m0.width,
                        first_height: m0.height,
                    });
                }
                if m.max_depth != m0.max_depth {
                    return Err(Error::DepthMismatch {
                        path: p.clone(),
                        found: m.max_depth,
                        expected: m0.max_depth,
                    });
                }
            } else {
                meta = Some(m.clone());
            }
            files.push((p.clone(), m.len));
        }
        let mut meta = meta.unwrap();
        meta.len = files.iter().map(|f| f.1).sum();
        Ok(Self { files, meta })
    }

    /// Metadata of the first file, with `len` the total over all files.
    pub fn meta(&self) -> &Meta {
        &self.meta
    }
    pub fn len(&self) -> usize {
        self.meta.len
    }
    pub fn is_empty(&self) -> bool {
        self.meta.len == 0
    }
    pub fn paths(&self) -> Vec<&Path> {
        self.files.iter().map(|f| f.0.as_path()).collect()
    }

    /// (file number, index in that file) of global sample `i`.
    pub fn locate(&self, mut i: usize) -> (usize, usize) {
        for (f, (_, n)) in self.files.iter().enumerate() {
            if i < *n {
                return (f, i);
            }
            i -= n;
        }
        panic!("sample {i} beyond the data set");
    }

    /// Readers for all files (one set per thread: HDF5 handles stay on the thread that opened them).
    pub fn readers(&self) -> Result<Vec<Reader>> {
        self.files
            .iter()
            .map(|(p, _)| Ok(Reader::open_samples(p)?))
            .collect()
    }

    /// Reads and prepares the samples `items` (global indices) as one batch.
    pub fn batch(&self, readers: &[Reader], items: &[usize], prep: &Prep) -> Result<Batch> {
        let (w, h) = prep.size(self.meta.width, self.meta.height);
        let mut input = Vec::with_capacity(items.len() * w * h);
        let mut label = Vec::with_capacity(items.len() * w * h);
        for &i in items {
            let (f, j) = self.locate(i);
            let d = readers[f].depth(j)?;
            let l = readers[f].label(j)?;
            let (x, y) = prep.image(&d, Some(&l), self.meta.width, self.meta.height);
            input.extend_from_slice(&x);
            label.extend_from_slice(&y);
        }
        Ok(Batch {
            input,
            label,
            n: items.len(),
            width: w,
            height: h,
            items: items.to_vec(),
        })
    }

    /// Class pixel counts over (up to `max_images` evenly spaced of) `items`, at the prepared size.
    pub fn class_counts(
        &self,
        items: &[usize],
        prep: &Prep,
        max_images: usize,
    ) -> Result<[u64; NUM_CLASSES]> {
        let readers = self.readers()?;
        let step = items.len().div_ceil(max_images.max(1)).max(1);
        let mut counts = [0u64; NUM_CLASSES];
        for &i in items.iter().step_by(step) {
            let b = self.batch(&readers, &[i], prep)?;
            for (&l, &x) in b.label.iter().zip(&b.input) {
                if x != Normalisation::NO_READING {
                    counts[(l as usize).min(NUM_CLASSES - 1)] += 1;
                }
            }
        }
        Ok(counts)
    }
}

/// Median-frequency balancing (Eigen & Fergus 2015): `w_c = median(f) / f_c` over classes present.
pub fn median_frequency_weights(counts: &[u64; NUM_CLASSES]) -> [f32; NUM_CLASSES] {
    let total: u64 = counts.iter().sum();
    let mut present: Vec<f64> = counts
        .iter()
        .filter(|&&c| c > 0)
        .map(|&c| c as f64 / total as f64)
        .collect();
    let mut w = [1.0f32; NUM_CLASSES];
    let Some(median) = dataset::stats::median(&mut present) else {
        return w;
    };
    for (c, &cnt) in counts.iter().enumerate() {
        w[c] = if cnt > 0 {
            (median / (cnt as f64 / total as f64)) as f32
        } else {
            1.0
        };
    }
    w
}

/// How training weighs the classes in the loss.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClassWeighting {
    /// Every pixel alike (the thesis). On cluttered scenes the net can retreat to "all
    /// background" (thesis Table 6.4).
    #[default]
    None,
    /// Median-frequency balancing over all 13 classes (Eigen & Fergus 2015). Lifts the parts
    /// far above the background, so short runs paint parts onto furniture and floors.
    MedianFrequency,
    /// Person against background first, then part against part: the background keeps weight
    /// 1, the parts share a total weight of half the background's, split among them by median
    /// frequency.
    PersonBalanced,
}

impl std::str::FromStr for ClassWeighting {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "none" => Ok(Self::None),
            "median-frequency" | "median" => Ok(Self::MedianFrequency),
            "person-balanced" | "balanced" => Ok(Self::PersonBalanced),
            _ => Err(format!(
                "unknown class weighting '{s}' (none, median-frequency, person-balanced)"
            )),
        }
    }
}

impl ClassWeighting {
    /// The 13 weights for these class pixel counts; `None` for unweighted training.
    pub fn weights(self, counts: &[u64; NUM_CLASSES]) -> Option<[f32; NUM_CLASSES]> {
        match self {
            Self::None => None,
            Self::MedianFrequency => Some(median_frequency_weights(counts)),
            Self::PersonBalanced => Some(person_balanced_weights(counts)),
        }
    }
}

/// See [`ClassWeighting::PersonBalanced`].
pub fn person_balanced_weights(counts: &[u64; NUM_CLASSES]) -> [f32; NUM_CLASSES] {
    let mut w = [1.0f32; NUM_CLASSES];
    let (bg, person): (u64, u64) = (counts[0], counts[1..].iter().sum());
    if bg == 0 || person == 0 {
        return w;
    }
    let mut parts = *counts;
    parts[0] = 0;
    let mf = median_frequency_weights(&parts);
    // Scale the part weights so that Σ w_c n_c over parts = bg / 2.
    let mass: f64 = (1..NUM_CLASSES)
        .map(|c| mf[c] as f64 * counts[c] as f64)
        .sum();
    let s = 0.5 * bg as f64 / mass.max(1e-9);
    for c in 1..NUM_CLASSES {
        w[c] = if counts[c] > 0 {
            (mf[c] as f64 * s) as f32
        } else {
            (s as f32).max(1.0)
        };
    }
    w
}

/// A prepared mini-batch: normalised depth `[n,1,h,w]` and labels `[n,h,w]`, row-major.
#[derive(Debug, Clone)]
pub struct Batch {
    pub input: Vec<f32>,
    pub label: Vec<u8>,
    pub n: usize,
    pub width: usize,
    pub height: usize,
    /// Global sample indices, in batch order.
    pub items: Vec<usize>,
}

impl Batch {
    pub fn input_tensor(&self, dev: &Device) -> Result<Tensor> {
        Ok(Tensor::from_slice(
            &self.input,
            (self.n, 1, self.height, self.width),
            dev,
        )?)
    }

    /// Per-pixel loss targets `[n,13,h,w]`: one-hot labels times the class weight, and their sum
    /// (the weighted-mean denominator, as PyTorch's weighted NLL). Pixels without a reading
    /// weigh 0: the network is never asked what it cannot see (its output there is set to 0).
    pub fn target_tensor(
        &self,
        weights: &[f32; NUM_CLASSES],
        dev: &Device,
    ) -> Result<(Tensor, f32)> {
        let hw = self.width * self.height;
        let mut t = vec![0f32; self.n * NUM_CLASSES * hw];
        let mut total = 0f64;
        for b in 0..self.n {
            for p in 0..hw {
                if self.input[b * hw + p] == Normalisation::NO_READING {
                    continue;
                }
                let c = (self.label[b * hw + p] as usize).min(NUM_CLASSES - 1);
                t[(b * NUM_CLASSES + c) * hw + p] = weights[c];
                total += weights[c] as f64;
            }
        }
        Ok((
            Tensor::from_vec(t, (self.n, NUM_CLASSES, self.height, self.width), dev)?,
            total as f32,
        ))
    }
}

/// Shuffled order of `items` for one epoch, reproducible from (seed, epoch).
pub fn epoch_order(items: &[usize], seed: u64, epoch: usize) -> Vec<usize> {
    let mut order = items.to_vec();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
        seed ^ dataset::stats::GOLDEN_GAMMA.wrapping_mul(epoch as u64 + 1),
    );
    order.shuffle(&mut rng);
    order
}

/// Whether sample `item` is mirrored in epoch `epoch` of a run seeded `seed` (half of them are).
pub fn flipped(seed: u64, epoch: usize, item: usize) -> bool {
    let h = dataset::stats::mix64(
        seed ^ (epoch as u64).wrapping_mul(0xA24B_AED4_963E_E407)
            ^ (item as u64).wrapping_mul(dataset::stats::GOLDEN_GAMMA),
    );
    h >> 63 == 1
}

impl Batch {
    /// Mirrors the images that [`flipped`] picks for `(seed, epoch)` (by their `items`).
    pub fn mirror_flipped(&mut self, mirror: Option<(u64, usize)>) {
        let Some((seed, epoch)) = mirror else { return };
        for k in 0..self.n {
            if flipped(seed, epoch, self.items[k]) {
                self.mirror(k);
            }
        }
    }

    /// Mirrors sample `b` left to right: its pixels and its part labels (a person's left arm
    /// seen in a mirror is a right arm). Pixels without a reading stay without one.
    pub fn mirror(&mut self, b: usize) {
        let (w, hw) = (self.width, self.width * self.height);
        for row in self.input[b * hw..(b + 1) * hw].chunks_exact_mut(w) {
            row.reverse();
        }
        for row in self.label[b * hw..(b + 1) * hw].chunks_exact_mut(w) {
            row.reverse();
            for l in row {
                *l = dataset::classes::mirror(*l);
            }
        }
    }
}

/// Mini-batches of `order`, read and prepared on a background thread a few batches ahead.
pub struct Loader {
    rx: mpsc::Receiver<Result<Batch>>,
    handle: Option<thread::JoinHandle<()>>,
    batches: usize,
}

impl Loader {
    /// Starts the prefetch thread; the last batch may be smaller than `batch`.
    pub fn spawn(set: &DataSet, order: Vec<usize>, batch: usize, prep: Prep, ahead: usize) -> Self {
        Self::spawn_mirrored(set, order, batch, prep, ahead, None)
    }

    /// As [`Loader::spawn`], mirroring the samples that [`flipped`] picks for `(seed, epoch)`.
    pub fn spawn_mirrored(
        set: &DataSet,
        order: Vec<usize>,
        batch: usize,
        prep: Prep,
        ahead: usize,
        mirror: Option<(u64, usize)>,
    ) -> Self {
        let set = set.clone();
        let chunks: Vec<Vec<usize>> = order.chunks(batch.max(1)).map(|c| c.to_vec()).collect();
        let mut readers = None;
        Self::from_fn(chunks.len(), ahead, move |k| {
            // Readers are opened on the loader's own thread, once.
            if readers.is_none() {
                readers = Some(set.readers()?);
            }
            let mut b = set.batch(readers.as_deref().unwrap_or_default(), &chunks[k], &prep)?;
            b.mirror_flipped(mirror);
            Ok(b)
        })
    }

    /// `batches` batches made by `make(0)`, `make(1)`, ... on a background thread, up to
    /// `ahead` of the consumer; the first error ends the sequence.
    pub fn from_fn(
        batches: usize,
        ahead: usize,
        mut make: impl FnMut(usize) -> Result<Batch> + Send + 'static,
    ) -> Self {
        let (tx, rx) = mpsc::sync_channel(ahead.max(1));
        let handle = thread::spawn(move || {
            for k in 0..batches {
                let b = make(k);
                let stop = b.is_err();
                if tx.send(b).is_err() || stop {
                    return;
                }
            }
        });
        Self {
            rx,
            handle: Some(handle),
            batches,
        }
    }

    /// Number of batches this loader yields.
    pub fn len(&self) -> usize {
        self.batches
    }
    pub fn is_empty(&self) -> bool {
        self.batches == 0
    }
}

impl Iterator for Loader {
    type Item = Result<Batch>;
    fn next(&mut self) -> Option<Self::Item> {
        self.rx.recv().ok()
    }
}

impl Drop for Loader {
    fn drop(&mut self) {
        // Unblock the producer (its send fails once the receiver is gone), then join it.
        let (_, rx) = mpsc::sync_channel(1);
        drop(std::mem::replace(&mut self.rx, rx));
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_reading_is_its_own_input_value_never_wins_a_block_and_weighs_nothing() {
        let prep = Prep {
            factor: 2,
            norm: Normalisation::from_max_depth(10.0),
        };
        // 4×2: block 0 holds a hole and two readings, block 1 only holes.
        let depth = [0.0, 3.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0];
        let label = [9, 4, 7, 7, 5, 1, 7, 7];
        let (x, y) = prep.image(&depth, Some(&label), 4, 2);
        assert_eq!(
            y,
            vec![5, 7],
            "the nearest reading's label; a hole block keeps its own"
        );
        assert_eq!(x[0], prep.norm.apply(2.0));
        assert_eq!(x[1], Normalisation::NO_READING);
        assert!(x[0] >= 0.0 && x[0] <= 2.0, "readings map into [0, 2]");
        let b = Batch {
            input: x,
            label: y,
            n: 1,
            width: 2,
            height: 1,
            items: vec![0],
        };
        let (t, norm) = b.target_tensor(&[1.0; NUM_CLASSES], &Device::Cpu).unwrap();
        let t = t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(norm, 1.0, "only the pixel with a reading counts");
        assert_eq!(t.iter().sum::<f32>(), 1.0);
    }

    #[test]
    fn ranges_are_ordered() {
        assert_eq!(parse_range("10..20").unwrap(), 10..20);
        assert!(parse_range("20..10").is_err());
    }

    /// A person's edge inside a 4×4 block: the wall pixels of the block behind it take the
    /// wall's cell beside it, the person's pixels and a pixel without a reading keep their own.

    #[test]
    fn person_balanced_weights_give_the_parts_half_the_background_mass() {
        let mut counts = [0u64; NUM_CLASSES];
        counts[0] = 90_000;
        for (c, n) in counts.iter_mut().enumerate().skip(1) {
            *n = 100 * c as u64;
        }
        let w = person_balanced_weights(&counts);
        assert_eq!(w[0], 1.0);
        let mass: f64 = (1..NUM_CLASSES)
            .map(|c| w[c] as f64 * counts[c] as f64)
            .sum();
        assert!((mass - 45_000.0).abs() < 1.0, "{mass}");
        assert!(w[1] > w[12], "rarer parts weigh more");
        assert_eq!(
            "person-balanced".parse::<ClassWeighting>(),
            Ok(ClassWeighting::PersonBalanced)
        );
        assert!("fancy".parse::<ClassWeighting>().is_err());
    }

    #[test]
    fn median_frequency_weights_balance_classes() {
        let mut c = [0u64; NUM_CLASSES];
        c[0] = 80;
        c[1] = 10;
        c[2] = 10;
        let w = median_frequency_weights(&c);
        assert!((w[0] - 0.125).abs() < 1e-6 && (w[1] - 1.0).abs() < 1e-6 && w[3] == 1.0);
    }

    #[test]
    fn mirrored_loader_flips_half_the_samples_pixels_and_sides() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.h5");
        dataset::test_util::write_file(&a, 8, 16, 12).unwrap();
        let set = DataSet::open(&[a]).unwrap();
        let prep = Prep {
            factor: 1,
            norm: Normalisation::from_max_depth(10.0),
        };
        let order: Vec<usize> = (0..8).collect();
        let plain: Vec<Batch> = Loader::spawn(&set, order.clone(), 8, prep, 1)
            .map(|b| b.unwrap())
            .collect();
        let seeded = |seed| -> Batch {
            Loader::spawn_mirrored(&set, order.clone(), 8, prep, 1, Some((seed, 3)))
                .next()
                .unwrap()
                .unwrap()
        };
        let m = seeded(7);
        assert_eq!(m.input, seeded(7).input, "reproducible");
        let (p, hw, w) = (&plain[0], 16 * 12, 16);
        let mut flips = 0;
        for b in 0..8 {
            let flip = flipped(7, 3, b);
            flips += flip as usize;
            for px in 0..hw {
                let (r, c) = (px / w, px % w);
                let src = if flip { r * w + (w - 1 - c) } else { px };
                assert_eq!(m.input[b * hw + px], p.input[b * hw + src]);
                let l = p.label[b * hw + src];
                let want = if flip { dataset::classes::mirror(l) } else { l };
                assert_eq!(m.label[b * hw + px], want);
            }
        }
        assert!((1..8).contains(&flips), "{flips} of 8 mirrored");
        assert!(p.label.iter().any(|&l| l > 0), "the test file has parts");
        let mut twice = m.clone();
        for b in 0..8 {
            twice.mirror(b);
            twice.mirror(b);
        }
        assert_eq!((twice.input, twice.label), (m.input, m.label));
    }

    #[test]
    fn loader_yields_every_sample_once_and_checks_sizes() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b, c) = (
            dir.path().join("a.h5"),
            dir.path().join("b.h5"),
            dir.path().join("c.h5"),
        );
        dataset::test_util::write_file(&a, 3, 16, 12).unwrap();
        dataset::test_util::write_file(&b, 2, 16, 12).unwrap();
        dataset::test_util::write_file(&c, 2, 8, 6).unwrap();
        let set = DataSet::open(&[a.clone(), b.clone()]).unwrap();
        assert_eq!(set.len(), 5);
        assert_eq!(set.locate(3), (1, 0));
        let prep = Prep {
            factor: 2,
            norm: Normalisation::from_max_depth(10.0),
        };
        let order = epoch_order(&(0..5).collect::<Vec<_>>(), 1, 0);
        assert_eq!(order, epoch_order(&(0..5).collect::<Vec<_>>(), 1, 0));
        let loader = Loader::spawn(&set, order.clone(), 2, prep, 2);
        assert_eq!(loader.len(), 3);
        let batches: Vec<Batch> = loader.map(|b| b.unwrap()).collect();
        let seen: Vec<usize> = batches.iter().flat_map(|b| b.items.clone()).collect();
        assert_eq!(seen, order);
        assert_eq!(
            (batches[0].width, batches[0].height, batches[2].n),
            (8, 6, 1)
        );
        let e = DataSet::open(&[a, c.clone()]).unwrap_err();
        assert!(
            matches!(e, Error::SizeMismatch { .. }) && e.to_string().contains("c.h5"),
            "{e}"
        );
        let e = DataSet::open(&[dir.path().join("missing.h5")]).unwrap_err();
        assert!(e.to_string().contains("missing.h5"), "{e}");
    }
}
