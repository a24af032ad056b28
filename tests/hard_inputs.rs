//! No input file makes a stage panic: a valid file is mutated in many ways (truncated
//! datasets, wrong dtypes and ranks, missing attributes, NaN/Inf depth, labels > 12, the file
//! cut at byte offsets) and every reader (dataset, fcn, pose, preview) must return an error
//! that names the file.

use crate::common;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use dataset::names::*;
use dataset::test_util;

/// Every reader of the workspace, reading every sample of `path`. Each result is Ok or a
/// message; a panic fails the test.
fn readers(path: &Path, scratch: &Path) -> Vec<(&'static str, Result<(), String>)> {
    type Read = Box<dyn Fn(&Path, &Path) -> Result<(), String>>;
    let all: Vec<(&'static str, Read)> = vec![
        (
            "dataset",
            Box::new(|p, _| {
                let r = dataset::Reader::open_samples(p).map_err(|e| e.to_string())?;
                for i in 0..r.len() {
                    r.depth(i).map_err(|e| e.to_string())?;
                    r.label(i).map_err(|e| e.to_string())?;
                    r.truth(i).map_err(|e| e.to_string())?;
                }
                Ok(())
            }),
        ),
        (
            "verify",
            Box::new(|p, _| {
                let r = dataset::verify(p).map_err(|e| e.to_string())?;
                if r.is_ok() {
                    Ok(())
                } else {
                    Err(format!("{}: {:?}", p.display(), r.bad))
                }
            }),
        ),
        (
            "fcn",
            Box::new(|p, _| {
                let set =
                    fcn::data::DataSet::open(&[p.to_path_buf()]).map_err(|e| e.to_string())?;
                let rs = set.readers().map_err(|e| e.to_string())?;
                let prep = fcn::prepare::Prep {
                    factor: 1,
                    norm: fcn::prepare::Normalisation::from_max_depth(set.meta().max_depth),
                };
                let items: Vec<usize> = (0..set.len()).collect();
                set.batch(&rs, &items, &prep).map_err(|e| e.to_string())?;
                Ok(())
            }),
        ),
        (
            "pose",
            Box::new(|p, _| {
                let s = pose::source::Source::open(p, None).map_err(|e| e.to_string())?;
                for k in 0..s.len() {
                    s.load(k).map_err(|e| e.to_string())?;
                }
                Ok(())
            }),
        ),
        (
            "preview",
            Box::new(|p, out| {
                let n = dataset::Reader::open(p).map(|r| r.len()).unwrap_or(1);
                raycast_gen::preview::preview_file(p, 0..n, out)
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            }),
        ),
    ];
    all.into_iter()
        .map(|(name, read)| {
            let r = catch_unwind(AssertUnwindSafe(|| read(path, scratch)))
                .unwrap_or_else(|_| panic!("{name} panicked on {}", path.display()));
            (name, r)
        })
        .collect()
}

/// Rewrites dataset `name` of `path` with `data` of `shape` (the old one is unlinked).
fn replace<T: hdf5::H5Type>(path: &Path, name: &str, shape: &[usize], data: &[T]) {
    let f = hdf5::File::open_rw(path).unwrap();
    f.unlink(name).unwrap();
    f.new_dataset::<T>()
        .shape(shape)
        .create(name)
        .unwrap()
        .write_raw(data)
        .unwrap();
}

fn copy_of(valid: &Path, dir: &Path, tag: &str) -> PathBuf {
    let p = dir.join(format!("{tag}.h5"));
    std::fs::copy(valid, &p).unwrap();
    p
}

#[test]
fn no_mutated_file_makes_a_reader_panic() {
    let _hdf5 = common::hdf5_in_process();
    hdf5::silence_errors(true);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (n, w, h) = (3, 16, 12);
    let valid = d.join("valid.h5");
    let m = test_util::write_file(&valid, n, w, h).unwrap();
    for (name, r) in readers(&valid, d) {
        assert!(r.is_ok(), "{name} refuses the valid file: {r:?}");
    }
    let j = m.joint_names.len();
    let zeros = |k: usize| vec![0f32; k];
    type Mutation = Box<dyn Fn(&Path)>;
    let mutations: Vec<(&str, Mutation)> = vec![
        (
            "part_centre with 11 rows",
            Box::new(move |p| replace(p, PART_CENTRE, &[n, 11, 3], &zeros(n * 33))),
        ),
        (
            "part_axis with 2 columns",
            Box::new(move |p| replace(p, PART_AXIS, &[n, 12, 2], &zeros(n * 24))),
        ),
        (
            "camera_from_body 3×4",
            Box::new(move |p| replace(p, CAMERA_FROM_BODY, &[n, 3, 4], &zeros(n * 12))),
        ),
        (
            "joints with last dimension 2",
            Box::new(move |p| replace(p, JOINTS, &[n, j, 2], &zeros(n * j * 2))),
        ),
        (
            "pose of another rank",
            Box::new(move |p| replace(p, POSE, &[n, j * 3], &zeros(n * j * 3))),
        ),
        (
            "depth shorter than label",
            Box::new(move |p| replace(p, DEPTH, &[n - 1, h, w], &zeros((n - 1) * h * w))),
        ),
        (
            "depth of rank 2",
            Box::new(move |p| replace(p, DEPTH, &[n, h * w], &zeros(n * h * w))),
        ),
        (
            "depth as f64",
            Box::new(move |p| replace(p, DEPTH, &[n, h, w], &vec![2f64; n * h * w])),
        ),
        (
            "label as u16",
            Box::new(move |p| replace(p, LABEL, &[n, h, w], &vec![1u16; n * h * w])),
        ),
        (
            "seed missing",
            Box::new(|p| hdf5::File::open_rw(p).unwrap().unlink(SEED).unwrap()),
        ),
        (
            "shape with no columns",
            Box::new(move |p| replace(p, SHAPE, &[n, 0], &zeros(0))),
        ),
        (
            "index shorter",
            Box::new(move |p| replace(p, INDEX, &[n - 1], &vec![0u64; n - 1])),
        ),
        (
            "NaN depth",
            Box::new(move |p| {
                let mut v = zeros(n * h * w);
                v[5] = f32::NAN;
                replace(p, DEPTH, &[n, h, w], &v)
            }),
        ),
        (
            "Inf depth",
            Box::new(move |p| {
                let mut v = vec![3f32; n * h * w];
                v[h * w + 7] = f32::INFINITY;
                replace(p, DEPTH, &[n, h, w], &v)
            }),
        ),
        (
            "negative depth",
            Box::new(move |p| replace(p, DEPTH, &[n, h, w], &vec![-1f32; n * h * w])),
        ),
        (
            "label 13",
            Box::new(move |p| {
                let mut v = vec![0u8; n * h * w];
                v[2 * h * w + 3] = 13;
                replace(p, LABEL, &[n, h, w], &v)
            }),
        ),
    ];
    let attrs = [
        A_FORMAT,
        A_KIND,
        A_COMPLETE,
        A_WIDTH,
        A_HEIGHT,
        A_INTRINSICS,
        A_MAX_DEPTH,
        A_JOINT_NAMES,
        A_SHAPE_NAMES,
        A_SET,
        A_GENERATOR,
        A_GLOBAL_SEED,
        A_SOURCE,
    ];
    let mut cases: Vec<(String, PathBuf)> = Vec::new();
    for (i, (what, mutate)) in mutations.iter().enumerate() {
        let p = copy_of(&valid, d, &format!("m{i}"));
        mutate(&p);
        cases.push((what.to_string(), p));
    }
    for a in attrs {
        let p = copy_of(&valid, d, &format!("attr-{a}"));
        hdf5::File::open_rw(&p).unwrap().delete_attr(a).unwrap();
        cases.push((format!("attribute {a} missing"), p));
    }
    // Attributes of the wrong type.
    for a in [A_WIDTH, A_INTRINSICS, A_FORMAT] {
        let p = copy_of(&valid, d, &format!("attr-type-{a}"));
        let f = hdf5::File::open_rw(&p).unwrap();
        f.delete_attr(a).unwrap();
        f.new_attr::<f32>()
            .shape(2)
            .create(a)
            .unwrap()
            .write_raw(&[1f32, 2.0])
            .unwrap();
        cases.push((format!("attribute {a} of the wrong type"), p));
    }
    // The file cut at byte offsets across its whole length.
    let bytes = std::fs::read(&valid).unwrap();
    for k in 1..=12 {
        let cut = bytes.len() * k / 13;
        let p = d.join(format!("cut{k}.h5"));
        std::fs::write(&p, &bytes[..cut]).unwrap();
        cases.push((format!("cut at byte {cut} of {}", bytes.len()), p));
    }
    for (what, p) in &cases {
        for (reader, r) in readers(p, d) {
            let e = r
                .err()
                .unwrap_or_else(|| panic!("{reader} accepted a file with {what}"));
            let file = p.file_name().unwrap().to_string_lossy().into_owned();
            assert!(
                e.contains(&file),
                "{reader} on {what}: the error does not name the file: {e}"
            );
        }
    }
}
