//! Pictures a person looks at: labels in Table 3.1's colours beside colour-mapped depth, and PLY
//! meshes coloured by part.

use std::io::Write;
use std::path::{Path, PathBuf};

use glam::Vec3;
use image::{Rgb, RgbImage};

use crate::error::{Error, Result};
use dataset::classes::colour;

/// Labels as an RGB image in Table 3.1's colours.
pub fn label_image(label: &[u8], width: usize, height: usize) -> RgbImage {
    RgbImage::from_fn(width as u32, height as u32, |x, y| {
        Rgb(colour(label[y as usize * width + x as usize]))
    })
}

/// Colour of pixels where the sensor gave no reading (depth 0): a flat grey no ramp colour uses.
pub const NO_READING: [u8; 3] = [128, 128, 128];

/// Depth as an RGB image: near warm, far cool (a turbo-like ramp over the scene's own range),
/// background (>= max_depth) black, no reading (depth 0, non-ideal sensors) grey.
pub fn depth_image(depth: &[f32], width: usize, height: usize, max_depth: f32) -> RgbImage {
    let hits = depth.iter().copied().filter(|&d| d > 0.0 && d < max_depth);
    let (lo, hi) = hits.fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), d| {
        (l.min(d), h.max(d))
    });
    let span = (hi - lo).max(1e-3);
    RgbImage::from_fn(width as u32, height as u32, |x, y| {
        let d = depth[y as usize * width + x as usize];
        if d >= max_depth {
            return Rgb([0, 0, 0]);
        }
        if d <= 0.0 {
            return Rgb(NO_READING);
        }
        let t = 1.0 - ((d - lo) / span).clamp(0.0, 1.0);
        Rgb(ramp(t))
    })
}

/// A blue -> cyan -> green -> yellow -> red ramp, t in [0, 1].
fn ramp(t: f32) -> [u8; 3] {
    let stops = [
        [48.0, 18.0, 59.0],
        [40.0, 150.0, 230.0],
        [60.0, 220.0, 120.0],
        [240.0, 210.0, 40.0],
        [200.0, 30.0, 20.0],
    ];
    let s = t * (stops.len() - 1) as f32;
    let i = (s.floor() as usize).min(stops.len() - 2);
    let f = s - i as f32;
    std::array::from_fn(|c| (stops[i][c] * (1.0 - f) + stops[i + 1][c] * f) as u8)
}

/// Two images side by side with a 4-pixel white gutter.
pub fn side_by_side(a: &RgbImage, b: &RgbImage) -> RgbImage {
    let gap = 4;
    let mut out = RgbImage::from_pixel(
        a.width() + gap + b.width(),
        a.height().max(b.height()),
        Rgb([255, 255, 255]),
    );
    image::imageops::replace(&mut out, a, 0, 0);
    image::imageops::replace(&mut out, b, (a.width() + gap) as i64, 0);
    out
}

pub fn save(img: &RgbImage, path: &Path) -> Result<()> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|source| Error::Io {
            path: d.into(),
            source,
        })?;
    }
    img.save(path).map_err(|e| Error::Io {
        path: path.into(),
        source: std::io::Error::other(e),
    })
}

/// Writes `sample_NNNNNN.png` (labels | depth) for samples `range` of an HDF5 file.
pub fn preview_file(
    data: &Path,
    range: std::ops::Range<usize>,
    out: &Path,
) -> Result<Vec<PathBuf>> {
    let r = dataset::Reader::open_samples(data)?;
    let m = r.meta().clone();
    if range.start >= r.len() {
        return Err(Error::Invalid(format!(
            "{}: index {} out of range (file holds {})",
            data.display(),
            range.start,
            r.len()
        )));
    }
    let mut written = Vec::new();
    for i in range.start..range.end.min(r.len()) {
        let depth = r.depth(i)?;
        let label = r.label(i)?;
        let img = side_by_side(
            &label_image(&label, m.width, m.height),
            &depth_image(&depth, m.width, m.height, m.max_depth),
        );
        let p = out.join(format!("sample_{i:06}.png"));
        save(&img, &p)?;
        written.push(p);
    }
    Ok(written)
}

/// ASCII PLY of a mesh with per-vertex part colours (opens in MeshLab, Blender, Open3D).
pub fn write_ply(
    path: &Path,
    vertices: &[Vec3],
    triangles: &[[u32; 3]],
    vertex_part: &[u8],
) -> Result<()> {
    let io = |source| Error::Io {
        path: path.into(),
        source,
    };
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
    let mut s = format!(
        "ply\nformat ascii 1.0\ncomment raycast-gen posed body, colours = Table 3.1 parts\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        vertices.len(),
        triangles.len()
    );
    for (v, &p) in vertices.iter().zip(vertex_part) {
        let c = colour(p);
        s.push_str(&format!(
            "{} {} {} {} {} {}\n",
            v.x, v.y, v.z, c[0], c[1], c[2]
        ));
    }
    for t in triangles {
        s.push_str(&format!("3 {} {} {}\n", t[0], t[1], t[2]));
    }
    f.write_all(s.as_bytes()).map_err(io)?;
    f.flush().map_err(io)
}
