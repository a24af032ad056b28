//! Joins shard files of one set into a single file: a plain copy that stands alone ([`merge`]),
//! or an HDF5 virtual-dataset file that maps the shards in place ([`merge_virtual`]: instant at
//! any size, but the shards must stay where they are). Either is written under a temporary name
//! and renamed into place once whole ([`crate::atomic`]): a killed merge leaves no `out`, and
//! with `force` an older `out` stays until the new one is complete.

use std::path::{Component, Path, PathBuf};

use hdf5::{Hyperslab, SliceOrIndex};

use crate::error::{Context, Error, Result};
use crate::meta::{Compression, Kind, Meta};
use crate::reader::{layout, Elem};
use crate::{Reader, Sample, Writer};

/// Merges complete sample shards into `out`, ordered by their global sample indices. The shards
/// must come from the same set definition, seed and camera, and cover disjoint index ranges.
pub fn merge(
    inputs: &[&Path],
    out: &Path,
    compression: Compression,
    force: bool,
    mut progress: impl FnMut(usize, usize),
) -> Result<()> {
    let (readers, meta) = shards(inputs, out)?;
    let total = meta.len;
    clear_stale(out);
    let mut w = Writer::create_whole(out, &meta, compression, force)?;
    let mut slot = 0;
    let mut seen = std::collections::BTreeSet::new();
    for r in &readers {
        let digests = r.digests()?;
        for i in 0..r.len() {
            let truth = r.truth(i)?;
            if !seen.insert(truth.index) {
                return Err(Error::Format {
                    path: r.path().into(),
                    why: format!("sample index {} appears in two shards", truth.index),
                });
            }
            let sample = Sample {
                depth: r.depth(i)?,
                label: r.label(i)?,
                instance: r.instance(i)?,
                truth,
            };
            // A damaged shard must not become a merged file that looks whole.
            if let Some(d) = &digests {
                if crate::digest::sample_digest(&sample) != d[i] {
                    return Err(Error::Dataset {
                        path: r.path().into(),
                        dataset: crate::names::DEPTH.into(),
                        why: format!(
                            "sample {} does not match its digest; `raycast-gen verify` lists the bad samples, and resuming the run that wrote the file rewrites them",
                            sample.truth.index
                        ),
                    });
                }
            }
            w.write_sample(slot, &sample)?;
            slot += 1;
            progress(slot, total);
        }
    }
    w.finish()?;
    Ok(())
}

/// Removes what killed merges left beside `out` (their temporaries). Best effort: a folder
/// that cannot be listed fails the merge itself, with a clearer message, when it writes there.
fn clear_stale(out: &Path) {
    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let _ = crate::atomic::remove_stale(dir);
}

/// Opens and checks the shards of one set, ordered by their first global sample index, and the
/// metadata of the file that joins them.
fn shards(inputs: &[&Path], out: &Path) -> Result<(Vec<Reader>, Meta)> {
    if inputs.is_empty() {
        return Err(Error::Format {
            path: out.into(),
            why: "no shard files to merge".into(),
        });
    }
    let readers = inputs
        .iter()
        .map(Reader::open_samples)
        .collect::<Result<Vec<_>>>()?;
    let first = readers[0].meta().clone();
    for r in &readers[1..] {
        let m = r.meta();
        let same = m.width == first.width
            && m.height == first.height
            && m.intrinsics == first.intrinsics
            && m.set_json == first.set_json
            && m.global_seed == first.global_seed
            && m.joint_names == first.joint_names
            && m.shape_names == first.shape_names
            && m.max_people == first.max_people;
        if !same {
            return Err(Error::Format {
                path: r.path().into(),
                why: format!(
                    "not a shard of the same set as {} (set, seed, camera or skeleton differ)",
                    readers[0].path().display()
                ),
            });
        }
    }
    let mut keyed = Vec::with_capacity(readers.len());
    for r in readers {
        let start = r.indices()?.into_iter().min().unwrap_or(0);
        keyed.push((start, r));
    }
    keyed.sort_by_key(|(start, _)| *start);
    let readers: Vec<Reader> = keyed.into_iter().map(|(_, r)| r).collect();
    let mut meta = readers[0].meta().clone();
    meta.len = readers.iter().map(|r| r.len()).sum();
    meta.kind = Kind::Samples;
    Ok((readers, meta))
}

/// Writes `out` as a file of HDF5 virtual datasets over the complete sample shards `inputs`
/// (ordered by their global sample indices): every dataset of the contract maps each shard's
/// rows in place, so nothing is copied and the file is read like any other (h5py included).
/// Shards are named relative to `out`'s folder, so the folder can move as a whole. Readers
/// refuse the file while any shard it maps is missing (HDF5 itself would read zeros).
pub fn merge_virtual(inputs: &[&Path], out: &Path, force: bool) -> Result<()> {
    let (readers, meta) = shards(inputs, out)?;
    let mut seen = std::collections::HashSet::with_capacity(meta.len);
    for r in &readers {
        if let Some(dup) = r.indices()?.into_iter().find(|&i| !seen.insert(i)) {
            return Err(Error::Format {
                path: r.path().into(),
                why: format!("sample index {dup} appears in two shards"),
            });
        }
    }
    if out.exists() && !force {
        return Err(Error::Exists { path: out.into() });
    }
    let dir = absolute(
        out.parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new(".")),
    )?;
    let sources = readers
        .iter()
        .map(|r| {
            let src = absolute(r.path())?;
            if src == dir.join(out.file_name().unwrap_or_default()) {
                return Err(Error::Format {
                    path: out.into(),
                    why: "the output is one of the shards".into(),
                });
            }
            Ok(relative_to(&dir, &src).to_string_lossy().into_owned())
        })
        .collect::<Result<Vec<_>>>()?;
    clear_stale(out);
    let staged = crate::atomic::Staged::new(out);
    let tmp = staged.path();
    let file = hdf5::File::create(tmp).at(tmp)?;
    crate::attrs::not_inherited(&file);
    crate::attrs::write_attrs(&file, &meta).at(tmp)?;
    for l in layout(&meta) {
        // An optional dataset (the digests) is mapped only where every shard has it.
        let mut present = readers.iter().map(|r| r.has_dataset(l.name));
        if !l.required && !present.all(|p| p) {
            continue;
        }
        let mut b = file.new_dataset_builder();
        let mut start = 0;
        for (r, src) in readers.iter().zip(&sources) {
            let mut shard_shape = l.shape.clone();
            shard_shape[0] = r.len();
            let rows: Hyperslab = std::iter::once(SliceOrIndex::from(start..start + r.len()))
                .chain(l.shape[1..].iter().map(|&d| SliceOrIndex::from(0..d)))
                .collect::<Vec<_>>()
                .into();
            b = b.virtual_map(src, l.name, shard_shape, .., l.shape.clone(), rows);
            start += r.len();
        }
        let b = match l.elem {
            Elem::F32 => b.empty::<f32>(),
            Elem::U8 => b.empty::<u8>(),
            Elem::U64 => b.empty::<u64>(),
        };
        b.shape(l.shape.clone()).create(l.name).at(tmp)?;
    }
    file.attr(crate::names::A_COMPLETE)
        .at(tmp)?
        .write_scalar(&1u8)
        .at(tmp)?;
    file.flush().at(tmp)?;
    drop(file);
    staged.commit().map_err(|e| Error::Format {
        path: out.into(),
        why: format!("cannot put the merged file in place: {e}"),
    })
}

/// `p` made absolute against the working directory, `.` and `..` resolved by name.
fn absolute(p: &Path) -> Result<PathBuf> {
    let p = std::path::absolute(p).map_err(|e| Error::Format {
        path: p.into(),
        why: format!("cannot resolve the path: {e}"),
    })?;
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    Ok(out)
}

/// The path of `target` as seen from the folder `base` (both absolute).
fn relative_to(base: &Path, target: &Path) -> PathBuf {
    let (b, t): (Vec<_>, Vec<_>) = (base.components().collect(), target.components().collect());
    let common = b.iter().zip(&t).take_while(|(x, y)| x == y).count();
    let mut out: PathBuf = b[common..].iter().map(|_| Component::ParentDir).collect();
    out.extend(&t[common..]);
    out
}
