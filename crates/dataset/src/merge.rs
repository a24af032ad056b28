//! Joins shard files of one set into a single file (a plain copy, so the result stands alone).

use std::path::Path;

use crate::error::{Error, Result};
use crate::meta::{Compression, Kind};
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
    let total: usize = readers.iter().map(|r| r.len()).sum();
    let mut meta = first.clone();
    meta.len = total;
    meta.kind = Kind::Samples;
    let mut w = Writer::create(out, &meta, compression, force)?;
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
