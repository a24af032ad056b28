//! Tiny files of the contract for tests in every crate (synthetic content, real HDF5).

use std::path::Path;

use crate::{Compression, GroundTruth, Intrinsics, Kind, Meta, Result, Sample, Writer, NUM_PARTS};

/// Metadata of a small synthetic samples file.
pub fn meta(len: usize, width: usize, height: usize) -> Meta {
    Meta {
        kind: Kind::Samples,
        len,
        width,
        height,
        intrinsics: Intrinsics::kinect(width, height),
        max_depth: 10.0,
        joint_names: vec!["root".into(), "head".into()],
        shape_names: vec!["height".into()],
        set_json: "{\"name\":\"test\"}".into(),
        generator: "test_util".into(),
        global_seed: 7,
        source: String::new(),
    }
}

/// A synthetic sample: a rectangle of one class per sample at 2 m on a 10 m background.
pub fn sample(m: &Meta, index: usize) -> Sample {
    let (w, h) = (m.width, m.height);
    let mut depth = vec![m.max_depth; w * h];
    let mut label = vec![0u8; w * h];
    let class = (index % 12) as u8 + 1;
    for y in h / 4..3 * h / 4 {
        for x in w / 4..3 * w / 4 {
            depth[y * w + x] = 2.0 + 0.001 * x as f32;
            label[y * w + x] = class;
        }
    }
    let truth = GroundTruth {
        joints: vec![[0.0, 0.0, 2.0]; m.joint_names.len()],
        part_centre: [[0.1, 0.2, 2.0]; NUM_PARTS],
        part_axis: [[0.0, 1.0, 0.0]; NUM_PARTS],
        camera_from_body: [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 2.0],
            [0.0, 0.0, 0.0, 1.0],
        ],
        shape: vec![1.7; m.shape_names.len()],
        pose: vec![[0.0; 3]; m.joint_names.len()],
        seed: 1000 + index as u64,
        index: index as u64,
    };
    Sample {
        depth,
        label,
        truth,
    }
}

/// Writes a complete synthetic file of `len` samples.
pub fn write_file(path: &Path, len: usize, width: usize, height: usize) -> Result<Meta> {
    let m = meta(len, width, height);
    let mut w = Writer::create(path, &m, Compression::Gzip1, true)?;
    for i in 0..len {
        w.write_sample(i, &sample(&m, i))?;
    }
    w.finish()?;
    Ok(m)
}
