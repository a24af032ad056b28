//! Per-sample digests.
//!
//! A sample's digest is XXH3-64 over its depth as little-endian f32 bytes followed by its label
//! and instance bytes (labels alone in prediction files, depth alone in frame files). It is
//! computed from the values, not the stored chunks, so it does not depend on the compression.

use xxhash_rust::xxh3::Xxh3;

/// The digest of one sample's images: `depth` (if the kind has it), then each byte image.
pub fn digest(depth: Option<&[f32]>, images: &[&[u8]]) -> u64 {
    let mut h = Xxh3::new();
    if let Some(depth) = depth {
        // Little-endian bytes, in blocks, without one big copy.
        let mut buf = [0u8; 4096];
        for block in depth.chunks(1024) {
            for (b, d) in buf.chunks_exact_mut(4).zip(block) {
                b.copy_from_slice(&d.to_le_bytes());
            }
            h.update(&buf[..block.len() * 4]);
        }
    }
    for im in images {
        h.update(im);
    }
    h.digest()
}

/// The digest of a generated sample (depth, label, instance).
pub fn sample_digest(s: &crate::Sample) -> u64 {
    digest(Some(&s.depth), &[&s.label, &s.instance])
}
