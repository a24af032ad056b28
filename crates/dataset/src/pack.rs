//! Chunk packing: a sample's images filtered exactly as the file's HDF5 filter pipeline would
//! (byte shuffle + deflate 1, or raw), so the costly compression runs on worker threads while
//! one thread does the serial HDF5 writes.

use crate::meta::Compression;
use crate::records::{GroundTruth, Sample};

/// A sample whose image chunks are already filtered (byte shuffle + deflate 1, or raw) exactly
/// as the file's filter pipeline would, so the costly compression can run on worker threads
/// while one thread does the (serial) HDF5 writes. Made by [`pack`].
#[derive(Debug, Clone)]
pub struct Packed {
    pub(crate) depth: Vec<u8>,
    pub(crate) label: Vec<u8>,
    pub(crate) instance: Vec<u8>,
    pub(crate) pixels: usize,
    pub(crate) compression: Compression,
    pub(crate) digest: u64,
    pub truth: GroundTruth,
}

/// HDF5's shuffle filter on 4-byte little-endian elements: byte k of every element, for
/// k = 0..4, as one plane each.
fn shuffle_f32(values: &[f32]) -> Vec<u8> {
    let n = values.len();
    let mut out = vec![0u8; 4 * n];
    // Four disjoint planes written in step, so the loop runs without bounds checks.
    let (b0, rest) = out.split_at_mut(n);
    let (b1, rest) = rest.split_at_mut(n);
    let (b2, b3) = rest.split_at_mut(n);
    for (i, v) in values.iter().enumerate() {
        let [x0, x1, x2, x3] = v.to_le_bytes();
        b0[i] = x0;
        b1[i] = x1;
        b2[i] = x2;
        b3[i] = x3;
    }
    out
}

fn deflate1(bytes: &[u8]) -> Vec<u8> {
    use std::io::Write;
    let mut e = flate2::write::ZlibEncoder::new(
        Vec::with_capacity(bytes.len() / 4 + 64),
        flate2::Compression::new(1),
    );
    e.write_all(bytes).expect("writing to a Vec");
    e.finish().expect("writing to a Vec")
}

/// Filters a sample's chunks for a file written with `compression`. `None` for LZF, whose
/// chunks only HDF5 itself compresses here.
pub fn pack(sample: &Sample, compression: Compression) -> Option<Packed> {
    let (depth, label, instance) = match compression {
        Compression::None => (
            sample.depth.iter().flat_map(|d| d.to_le_bytes()).collect(),
            sample.label.clone(),
            sample.instance.clone(),
        ),
        // Shuffle of 1-byte elements is the identity.
        Compression::Gzip1 => (
            deflate1(&shuffle_f32(&sample.depth)),
            deflate1(&sample.label),
            deflate1(&sample.instance),
        ),
        Compression::Lzf => return None,
    };
    Some(Packed {
        depth,
        label,
        instance,
        pixels: sample.depth.len(),
        compression,
        digest: crate::digest::sample_digest(sample),
        truth: sample.truth.clone(),
    })
}

/// How many chunks of `ds` are stored in the file (`None` where the library cannot say).
pub(crate) fn stored_chunks(ds: &hdf5::Dataset) -> Option<u64> {
    ds.num_chunks().map(|n| n as u64)
}

/// The filter mask and stored size of image `slot`'s chunk, or `None` where none is stored
/// (an unstored chunk reads as the fill value 0).
pub(crate) fn chunk_info(ds: &hdf5::Dataset, slot: usize) -> Option<(u32, u64)> {
    let offset: [u64; 3] = [slot as u64, 0, 0];
    let (mut mask, mut addr, mut size) = (0u32, 0 as hdf5_sys::h5::haddr_t, 0);
    // SAFETY: valid dataset id, an offset of the dataset's rank, valid out pointers.
    let rc = hdf5::sync::sync(|| unsafe {
        hdf5_sys::h5d::H5Dget_chunk_info_by_coord(
            ds.id(),
            offset.as_ptr(),
            &mut mask,
            &mut addr,
            &mut size,
        )
    });
    (rc >= 0 && size > 0 && addr != hdf5_sys::h5::HADDR_UNDEF).then_some((mask, size))
}
