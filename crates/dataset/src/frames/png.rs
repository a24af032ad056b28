//! 16-bit single-channel PNG depth frames (OpenNI / ROS `16UC1`: millimetres by default, 0 =
//! no reading), and the 16-bit PNGs the stages write (depth, class ids).

use std::io::BufReader;
use std::path::Path;

use super::{err, io_err};
use crate::Result;

const PNG_RULE: &str = "depth PNGs are 16-bit single-channel millimetres (OpenNI / ROS 16UC1)";

/// An opened 16-bit PNG: its size from the header, its units from the caller.
pub(super) struct Png16 {
    pub width: usize,
    pub height: usize,
    metres_per_unit: f32,
}

impl Png16 {
    /// Checks the header of `path`: 16-bit grey, else an error saying what the file holds.
    pub fn open(path: &Path, units_per_metre: f32) -> Result<Self> {
        let (width, height) = png_header(path)?;
        Ok(Self {
            width,
            height,
            metres_per_unit: 1.0 / units_per_metre,
        })
    }

    /// The depth in metres, row-major; 0 stays 0 (no reading).
    pub fn read(&self, path: &Path) -> Result<Vec<f32>> {
        read_png16(path, self.metres_per_unit)
    }
}

/// A reader of `path` that refuses, from the IHDR chunk and before any buffer is sized by it,
/// an image beyond the frame readers' side limit ([`super::max_frame_side`]), and lets the
/// decoder allocate no more than one 16-bit frame of that limit and its row buffers.
fn png_decoder(path: &Path) -> Result<image::ImageReader<BufReader<std::fs::File>>> {
    let mut r = image::ImageReader::open(path).map_err(io_err(path))?;
    let side = super::max_frame_side();
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(u32::try_from(side).unwrap_or(u32::MAX));
    limits.max_image_height = limits.max_image_width;
    // The decoded 16-bit frame, plus room for the decoder's rows and ancillary chunks.
    let frame = (side as u64).saturating_mul(side as u64).saturating_mul(2);
    limits.max_alloc = Some(frame.saturating_add(ROW_ROOM));
    r.limits(limits);
    Ok(r)
}

/// What the PNG decoder may allocate beside the frame: its rows, text chunks and the like.
const ROW_ROOM: u64 = 64 << 20;

/// The message of a decoder error on `path`. A size the limits refuse is named as the IHDR
/// claims it (the decoder's own error says only that a limit was hit), in the words the other
/// frame readers use.
fn decode_err(path: &Path, e: image::ImageError) -> crate::Error {
    if let image::ImageError::Limits(l) = &e {
        if let Some((w, h)) = ihdr_size(path) {
            if let Err(why) = super::frame_claim(w, h) {
                return err(path, why);
            }
        }
        return err(path, format!("refused by the PNG decoder's limits: {l}"));
    }
    err(path, format!("not a readable PNG: {e}"))
}

/// Width and height as the IHDR chunk gives them: it is the first chunk, right after the
/// 8-byte signature, its length and its name (the decoder has just read it).
fn ihdr_size(path: &Path) -> Option<(usize, usize)> {
    use std::io::Read;
    let mut head = [0u8; 24];
    std::fs::File::open(path).ok()?.read_exact(&mut head).ok()?;
    (&head[12..16] == b"IHDR").then(|| {
        let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]) as usize;
        (be(&head[16..20]), be(&head[20..24]))
    })
}

fn png_header(path: &Path) -> Result<(usize, usize)> {
    use image::ImageDecoder;
    let d = png_decoder(path)?
        .into_decoder()
        .map_err(|e| decode_err(path, e))?;
    let ct = d.color_type();
    if ct != image::ColorType::L16 {
        return Err(err(
            path,
            format!("{PNG_RULE}; this one is {}", describe(ct)),
        ));
    }
    let (w, h) = d.dimensions();
    Ok((w as usize, h as usize))
}

fn describe(ct: image::ColorType) -> String {
    use image::ColorType::*;
    let (bits, what) = match ct {
        L8 => (8, "grey"),
        La8 => (8, "grey + alpha"),
        Rgb8 => (8, "RGB"),
        Rgba8 => (8, "RGBA"),
        L16 => (16, "grey"),
        La16 => (16, "grey + alpha"),
        Rgb16 => (16, "RGB"),
        Rgba16 => (16, "RGBA"),
        other => return format!("{other:?}"),
    };
    format!("{bits}-bit {what}")
}

fn read_png16(path: &Path, metres_per_unit: f32) -> Result<Vec<f32>> {
    let img = png_decoder(path)?
        .decode()
        .map_err(|e| decode_err(path, e))?;
    let ct = img.color();
    match img {
        image::DynamicImage::ImageLuma16(g) => Ok(g
            .into_raw()
            .into_iter()
            .map(|v| v as f32 * metres_per_unit)
            .collect()),
        _ => Err(err(
            path,
            format!("{PNG_RULE}; this one is {}", describe(ct)),
        )),
    }
}

/// Writes 16-bit grey values as a PNG (class ids, or depth in millimetres), whole: under a
/// temporary name, renamed to `path` once written ([`crate::atomic`]).
pub fn write_grey16(path: &Path, values: &[u16], width: usize, height: usize) -> Result<()> {
    let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(
        width as u32,
        height as u32,
        values.to_vec(),
    )
    .ok_or_else(|| {
        err(
            path,
            format!("{} values for a {width}×{height} image", values.len()),
        )
    })?;
    let staged = crate::atomic::Staged::new(path);
    img.save_with_format(staged.path(), image::ImageFormat::Png)
        .map_err(|e| err(path, e.to_string()))?;
    staged
        .commit_unsynced()
        .map_err(|e| err(path, e.to_string()))
}

/// Writes depth (metres; 0, NaN, inf = no reading) as a 16-bit millimetre PNG. Depths beyond
/// 65.535 m are written as 65535.
pub fn write_png16(path: &Path, depth: &[f32], width: usize, height: usize) -> Result<()> {
    let mm: Vec<u16> = depth
        .iter()
        .map(|&d| {
            if d.is_finite() && d > 0.0 {
                (d * 1000.0).round().min(65535.0) as u16
            } else {
                0
            }
        })
        .collect();
    write_grey16(path, &mm, width, height)
}

#[cfg(test)]
mod tests {
    use super::super::tests::scene;
    use super::super::{read_frame, FrameFile};
    use super::*;

    /// A 16-bit grey PNG written by hand: signature, an IHDR claiming `width`×`height`, one
    /// IDAT of `raw` (filtered rows) deflated, IEND; each chunk with its CRC.
    fn hand_png(width: u32, height: u32, raw: &[u8]) -> Vec<u8> {
        use std::io::Write;
        fn chunk(out: &mut Vec<u8>, name: &[u8; 4], data: &[u8]) {
            out.extend((data.len() as u32).to_be_bytes());
            out.extend(name);
            out.extend(data);
            let mut crc = flate2::Crc::new();
            crc.update(name);
            crc.update(data);
            out.extend(crc.sum().to_be_bytes());
        }
        let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
        let mut ihdr = Vec::new();
        ihdr.extend(width.to_be_bytes());
        ihdr.extend(height.to_be_bytes());
        ihdr.extend([16, 0, 0, 0, 0]); // 16-bit, grey, deflate, adaptive filters, no interlace
        chunk(&mut out, b"IHDR", &ihdr);
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
        z.write_all(raw).unwrap();
        chunk(&mut out, b"IDAT", &z.finish().unwrap());
        chunk(&mut out, b"IEND", &[]);
        out
    }

    #[test]
    fn a_png_claiming_a_frame_beyond_the_limit_is_refused_at_its_header() {
        let dir = tempfile::tempdir().unwrap();
        // The hand-made PNG is a valid one: 2×1 of 1000 and 2500 mm.
        let ok = dir.path().join("ok.png");
        std::fs::write(&ok, hand_png(2, 1, &[0, 0x03, 0xe8, 0x09, 0xc4])).unwrap();
        assert_eq!(read_frame(&ok).unwrap().depth, [1.0, 2.5]);
        // Its IHDR claims 100000×100000 (20 GB of 16-bit pixels) over a 100-byte file.
        let big = dir.path().join("big.png");
        std::fs::write(&big, hand_png(100_000, 100_000, &[0; 64])).unwrap();
        for e in [
            FrameFile::open(&big).err().expect("refused").to_string(),
            read_frame(&big).unwrap_err().to_string(),
        ] {
            assert!(
                e.contains("big.png")
                    && e.contains("claims a 100000×100000 frame")
                    && e.contains("DEPTHSEG_MAX_FRAME_SIDE"),
                "{e}"
            );
        }
        // One side alone beyond it is refused the same way.
        let tall = dir.path().join("tall.png");
        std::fs::write(&tall, hand_png(4, 20_000, &[0; 64])).unwrap();
        let e = FrameFile::open(&tall).err().unwrap().to_string();
        assert!(e.contains("tall.png") && e.contains("4×20000"), "{e}");
    }

    #[test]
    fn png16_round_trips_millimetres_and_keeps_no_reading() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.png");
        let (depth, _, _) = scene();
        write_png16(&p, &depth, 16, 12).unwrap();
        let f = read_frame(&p).unwrap();
        assert_eq!(
            (f.width, f.height, f.intrinsics, f.index),
            (16, 12, None, None)
        );
        for (a, b) in f.depth.iter().zip(&depth) {
            assert!((a - b).abs() <= 0.0005 + 1e-6, "{a} vs {b}");
        }
        assert_eq!(f.depth.iter().filter(|&&d| d == 0.0).count(), 6);
        // Other units: TUM's 5000 per metre.
        let t = FrameFile::open_with(&p, 5000.0).unwrap().read(0).unwrap();
        assert!((t.depth[0] - depth[0] / 5.0).abs() < 1e-4);
    }
}
