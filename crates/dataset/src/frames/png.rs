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

fn png_decoder(path: &Path) -> Result<image::ImageReader<BufReader<std::fs::File>>> {
    let r = image::ImageReader::open(path).map_err(io_err(path))?;
    Ok(r)
}

fn png_header(path: &Path) -> Result<(usize, usize)> {
    use image::ImageDecoder;
    let d = png_decoder(path)?
        .into_decoder()
        .map_err(|e| err(path, format!("not a readable PNG: {e}")))?;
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
        .map_err(|e| err(path, format!("not a readable PNG: {e}")))?;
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
