//! Tiny files of the contract for tests in every crate (synthetic content, real HDF5).

use std::path::Path;

use crate::{
    Compression, GroundTruth, Intrinsics, Kind, Meta, PersonTruth, Reader, Result, Sample, Writer,
    NUM_PARTS,
};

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
        max_people: 1,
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
    let instance: Vec<u8> = label.iter().map(|&l| (l > 0) as u8).collect();
    let person = PersonTruth {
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
    };
    let truth = GroundTruth {
        people: vec![person],
        seed: 1000 + index as u64,
        index: index as u64,
    };
    Sample {
        depth,
        label,
        instance,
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

/// Ways a test damages one stored image, as a crash, a disk or a hand edit might.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Damage {
    /// The depth image's values replaced by zeros (a valid chunk with the wrong content).
    Zeroed,
    /// The depth chunk's stored bytes cut to half their length (it no longer decodes).
    Truncated,
}

/// Damages the depth image of `slot` in `path` in place. For tests of verify and resume.
pub fn damage(path: &Path, slot: usize, how: Damage) -> Result<()> {
    use crate::error::Context;
    let file = hdf5::File::open_rw(path).at(path)?;
    let ds = file.dataset(crate::names::DEPTH).at(path)?;
    let shape = ds.shape();
    match how {
        Damage::Zeroed => {
            let zeros = ndarray::Array3::<f32>::zeros((1, shape[1], shape[2]));
            ds.write_slice(&zeros, ndarray::s![slot..slot + 1, .., ..])
                .at(path)?;
        }
        Damage::Truncated => {
            let offset: [u64; 3] = [slot as u64, 0, 0];
            let Some((mut mask, size)) = crate::pack::chunk_info(&ds, slot) else {
                return Ok(());
            };
            let mut buf = vec![0u8; size as usize];
            // SAFETY: valid dataset id and out pointers; `buf` is sized from the chunk's own
            // stored size before it is read, and the shorter write passes its true length.
            unsafe {
                hdf5::sync::sync(|| {
                    hdf5_sys::h5d::H5Dread_chunk(
                        ds.id(),
                        hdf5_sys::h5p::H5P_DEFAULT,
                        offset.as_ptr(),
                        &mut mask,
                        buf.as_mut_ptr().cast(),
                    )
                });
                buf.truncate(buf.len() / 2);
                hdf5::sync::sync(|| {
                    hdf5_sys::h5d::H5Dwrite_chunk(
                        ds.id(),
                        hdf5_sys::h5p::H5P_DEFAULT,
                        mask,
                        offset.as_ptr(),
                        buf.len(),
                        buf.as_ptr().cast(),
                    )
                });
            }
        }
    }
    file.flush().at(path)?;
    Ok(())
}

/// Panics unless two complete sample files hold the same metadata and the same values in every
/// dataset (digests included).
pub fn assert_same_samples(a: &Path, b: &Path) {
    let (ra, rb) = (
        Reader::open_samples(a).unwrap(),
        Reader::open_samples(b).unwrap(),
    );
    assert_eq!(ra.meta(), rb.meta(), "{} vs {}", a.display(), b.display());
    let n = ra.len();
    assert_eq!(ra.depth_range(0..n).unwrap(), rb.depth_range(0..n).unwrap());
    assert_eq!(ra.label_range(0..n).unwrap(), rb.label_range(0..n).unwrap());
    assert_eq!(ra.indices().unwrap(), rb.indices().unwrap());
    assert_eq!(ra.digests().unwrap(), rb.digests().unwrap());
    for i in 0..n {
        assert_eq!(ra.truth(i).unwrap(), rb.truth(i).unwrap(), "sample {i}");
    }
}

/// `name` in the real frames kept beside the repository, ../shared/real/ (CI has them). A test
/// that needs one fails, saying where it looked, when the file is missing: it never passes
/// without having checked.
pub fn shared_real(name: &str) -> std::path::PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/real");
    let p = dir.join(name);
    assert!(
        p.exists(),
        "{} is missing: this test needs the real frames of ../shared/real/ beside the repository",
        p.display()
    );
    p
}
