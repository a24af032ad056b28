//! The depth of the contract's HDF5 files (samples or bare frames) as frames, with the file's
//! intrinsics and each sample's index.

use std::path::Path;

use super::err;
use crate::{Intrinsics, Reader, Result};

/// An opened HDF5 file that holds depth, and its samples' indices.
pub(super) struct Hdf5Frames {
    reader: Reader,
    indices: Vec<u64>,
}

impl Hdf5Frames {
    /// Opens `path`, refusing a predictions file (it holds labels, no depth).
    pub fn open(path: &Path) -> Result<Self> {
        let reader = Reader::open(path)?;
        if !reader.has_depth() {
            return Err(err(
                path,
                "a predictions file holds no depth; give the samples file it was predicted from",
            ));
        }
        // Reader::open refused a frame size beyond the frame readers' limit
        // (super::frame_claim), before this reads anything sized by it.
        let indices = reader.indices()?;
        Ok(Self { reader, indices })
    }

    /// Width, height and number of frames.
    pub fn size(&self) -> (usize, usize, usize) {
        let m = self.reader.meta();
        (m.width, m.height, m.len)
    }

    /// Frame `i`'s depth, the file's intrinsics and the sample's index.
    pub fn read(&self, i: usize) -> Result<(Vec<f32>, Intrinsics, u64)> {
        Ok((
            self.reader.depth(i)?,
            self.reader.meta().intrinsics,
            self.indices[i],
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::super::FrameFile;

    #[test]
    fn hdf5_samples_give_their_depth_and_intrinsics_and_predictions_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.h5");
        let m = crate::test_util::write_file(&p, 2, 16, 12).unwrap();
        let f = FrameFile::open(&p).unwrap();
        assert_eq!((f.len(), f.width(), f.height()), (2, 16, 12));
        let fr = f.read(1).unwrap();
        assert_eq!(fr.depth, crate::test_util::sample(&m, 1).depth);
        assert_eq!((fr.index, fr.intrinsics), (Some(1), Some(m.intrinsics)));
        assert!(f.read(2).is_err());
        let pred = dir.path().join("p.h5");
        let pm = crate::Meta {
            kind: crate::Kind::Predictions,
            ..m.clone()
        };
        let mut w = crate::Writer::create(&pred, &pm, crate::Compression::Gzip1, false).unwrap();
        for i in 0..2 {
            w.write_prediction(i, i as u64, &[0u8; 16 * 12], None)
                .unwrap();
        }
        w.finish().unwrap();
        let e = FrameFile::open(&pred).err().unwrap().to_string();
        assert!(e.contains("p.h5") && e.contains("no depth"), "{e}");
    }
}
