//! Real depth frames as users' cameras give them, read into one type, [`DepthFrame`]:
//!
//! * 16-bit single-channel PNG in millimetres (the OpenNI / ROS `16UC1` convention; 0 = no
//!   reading). Other units per metre can be given ([`FrameFile::open_with`]): the TUM RGB-D
//!   benchmark's PNGs hold 5000 per metre.
//! * Organised PCD (PCL / Open3D), `DATA ascii`, `binary` or `binary_compressed` (PCL's layout:
//!   compressed size u32, uncompressed size u32, then an LZF stream of the fields stored one
//!   after another, field-major). Depth is the camera-frame z; NaN, inf and z ≤ 0 read 0. The
//!   intrinsics are recovered from the points (least squares of u = fx·x/z + cx, v = fy·y/z + cy).
//! * The depth of HDF5 files of the contract (through [`Reader`](crate::Reader)), with the
//!   file's intrinsics.
//!
//! One file a format (`png`, `pcd` with its `lzf` codec, `hdf5`); this module finds
//! the files, opens each by its extension and hands reads to its format. Every failure is an
//! [`Error::Frame`] naming the file and saying what is wrong with it.

mod hdf5;
mod inputs;
mod lzf;
mod pcd;
mod png;

use std::path::{Path, PathBuf};

use crate::{Error, Intrinsics, Result};

pub use inputs::{FrameFailure, InputFrames};
pub use lzf::{lzf_compress, lzf_decompress};
pub use pcd::{fit_intrinsics, write_pcd, PcdData};
pub use png::{write_grey16, write_png16};

/// One depth image, as read from a user's file.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthFrame {
    pub path: PathBuf,
    /// The sample's index for frames of an HDF5 file; `None` for single-frame files.
    pub index: Option<u64>,
    pub width: usize,
    pub height: usize,
    /// z in metres, camera frame, row-major; 0 = no reading.
    pub depth: Vec<f32>,
    /// Where the file says or implies them (PCD points, HDF5 attributes); PNGs carry none.
    pub intrinsics: Option<Intrinsics>,
}

/// The file kinds [`open_frames`] picks up, by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameFormat {
    Png16,
    Pcd,
    Hdf5,
}

impl FrameFormat {
    pub fn of(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "png" => Some(Self::Png16),
            "pcd" => Some(Self::Pcd),
            "h5" | "hdf5" => Some(Self::Hdf5),
            _ => None,
        }
    }
}

const KINDS: &str = "*.png (16-bit millimetres), *.pcd, *.h5";

/// The widest and tallest frame a reader takes, in pixels, unless `DEPTHSEG_MAX_FRAME_SIDE`
/// says otherwise. A file's header can claim any size; the buffers are sized from it only once
/// it is within this and the file holds the bytes such a frame needs.
pub const MAX_FRAME_SIDE: usize = 16384;

/// [`MAX_FRAME_SIDE`], or `DEPTHSEG_MAX_FRAME_SIDE` where it is set to a number.
pub fn max_frame_side() -> usize {
    std::env::var("DEPTHSEG_MAX_FRAME_SIDE")
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(MAX_FRAME_SIDE)
}

/// Refuses a claimed `width`×`height` beyond [`max_frame_side`] before anything is allocated
/// for it; returns the pixel count.
pub(crate) fn checked_size(path: &Path, width: usize, height: usize) -> Result<usize> {
    frame_claim(width, height).map_err(|why| err(path, why))
}

/// The pixel count of a claimed `width`×`height` frame, or why it is refused: a side beyond
/// [`max_frame_side`], or (with the limit raised) a frame whose largest per-frame buffer,
/// `NUM_CLASSES` planes of f32, has more bytes than this machine can address. Every reader of
/// frame sizes (PCD and PNG headers, HDF5 attributes) asks this before sizing a buffer.
pub(crate) fn frame_claim(width: usize, height: usize) -> std::result::Result<usize, String> {
    let side = max_frame_side();
    if width > side || height > side {
        return Err(format!(
            "the file claims a {width}×{height} frame, beyond the largest this reader takes ({side}×{side}; DEPTHSEG_MAX_FRAME_SIDE raises it)"
        ));
    }
    let pixels = width.checked_mul(height);
    let bytes = pixels.and_then(|p| p.checked_mul(crate::NUM_CLASSES * size_of::<f32>()));
    match (pixels, bytes) {
        (Some(p), Some(_)) => Ok(p),
        _ => Err(format!(
            "the file claims a {width}×{height} frame, more than this machine can address"
        )),
    }
}

fn err(path: &Path, why: impl Into<String>) -> Error {
    Error::Frame {
        path: path.to_path_buf(),
        why: why.into(),
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |e| match e.kind() {
        std::io::ErrorKind::NotFound => Error::Missing { path: path.into() },
        _ => err(path, e.to_string()),
    }
}

/// Expands `inputs` into the frame files they name: files as given, folders to their `*.png`,
/// `*.pcd` and `*.h5` files (sorted), glob patterns (`frames/*.png`) to their matches (sorted).
pub fn open_frames(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let entries = std::fs::read_dir(input).map_err(io_err(input))?;
            let paths = entries.map(|e| e.map(|e| e.path()).map_err(io_err(input)));
            out.extend(frames_among(paths, || {
                err(input, format!("a folder without depth frames ({KINDS})"))
            })?);
        } else if input.exists() {
            if FrameFormat::of(input).is_none() {
                return Err(err(input, format!("not a depth frame; expected {KINDS}")));
            }
            out.push(input.clone());
        } else if let Some(pattern) = input.to_str().filter(|s| s.contains(['*', '?', '['])) {
            let paths = glob::glob(pattern).map_err(|e| err(input, format!("bad pattern: {e}")))?;
            let paths = paths.map(|p| p.map_err(|e| err(e.path(), e.error().to_string())));
            out.extend(frames_among(paths, || {
                err(
                    input,
                    format!("no depth frame ({KINDS}) matches this pattern"),
                )
            })?);
        } else {
            return Err(Error::Missing {
                path: input.clone(),
            });
        }
    }
    if out.is_empty() {
        return Err(Error::Unknown("no input frames given".into()));
    }
    Ok(out)
}

/// The depth-frame files among `paths` (a folder's entries, a pattern's matches), sorted;
/// `none()` where there are none.
fn frames_among(
    paths: impl Iterator<Item = Result<PathBuf>>,
    none: impl FnOnce() -> Error,
) -> Result<Vec<PathBuf>> {
    let mut found = Vec::new();
    for p in paths {
        let p = p?;
        if p.is_file() && FrameFormat::of(&p).is_some() {
            found.push(p);
        }
    }
    found.sort();
    if found.is_empty() {
        return Err(none());
    }
    Ok(found)
}

/// Reads the one frame of a PNG or PCD file (the first sample of an HDF5 file).
pub fn read_frame(path: &Path) -> Result<DepthFrame> {
    FrameFile::open(path)?.read(0)
}

/// An opened frame file: its size and frame count are known (headers only), frames read on
/// demand.
pub struct FrameFile {
    path: PathBuf,
    width: usize,
    height: usize,
    len: usize,
    source: Source,
}

/// What each format keeps from opening a file to read its frames. A folder of frames keeps
/// one per file until the run ends: the PCD header and the open HDF5 reader are boxed, so that
/// a PNG's (the common case, 24 bytes) does not take their size.
enum Source {
    Png(png::Png16),
    Pcd(Box<pcd::PcdHeader>),
    Hdf5(Box<hdf5::Hdf5Frames>),
}

/// How a frame file of HDF5 is checked before this process opens it: libhdf5 1.10 segfaults
/// or loops forever on some damaged files (docs/fuzzing.md), which no Rust code can catch, so
/// an application that must outlive any input opens them in a child process first
/// ([`set_hdf5_probe`]). `Err` says why the file is refused.
pub type Hdf5Probe = fn(&Path) -> std::result::Result<(), String>;

static HDF5_PROBE: std::sync::OnceLock<Hdf5Probe> = std::sync::OnceLock::new();

/// Makes every [`FrameFile::open_with`] of an HDF5 file call `probe` first, for the rest of
/// the process (the first call wins). A library has no child process to spawn; the binaries
/// set one (`depthseg::cli::hdf5_probe`).
pub fn set_hdf5_probe(probe: Hdf5Probe) {
    let _ = HDF5_PROBE.set(probe);
}

impl FrameFile {
    /// Opens `path` (PNGs in millimetres), checking its header.
    pub fn open(path: &Path) -> Result<Self> {
        Self::open_with(path, 1000.0)
    }

    /// Opens `path`; 16-bit PNGs hold `png_units_per_metre` (1000: millimetres; TUM: 5000).
    pub fn open_with(path: &Path, png_units_per_metre: f32) -> Result<Self> {
        if !path.exists() {
            return Err(Error::Missing { path: path.into() });
        }
        let format = FrameFormat::of(path)
            .ok_or_else(|| err(path, format!("not a depth frame; expected {KINDS}")))?;
        let source = match format {
            FrameFormat::Png16 => Source::Png(png::Png16::open(path, png_units_per_metre)?),
            FrameFormat::Pcd => Source::Pcd(Box::new(pcd::PcdHeader::read(path)?)),
            FrameFormat::Hdf5 => {
                if let Some(probe) = HDF5_PROBE.get() {
                    probe(path).map_err(|why| err(path, why))?;
                }
                Source::Hdf5(Box::new(hdf5::Hdf5Frames::open(path)?))
            }
        };
        let (width, height, len) = match &source {
            Source::Png(png) => (png.width, png.height, 1),
            Source::Pcd(hd) => (hd.width, hd.height, 1),
            Source::Hdf5(h) => h.size(),
        };
        Ok(Self {
            path: path.into(),
            width,
            height,
            len,
            source,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }
    /// Frames in the file (1 for PNG and PCD).
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Reads frame `i` (0 for PNG and PCD).
    pub fn read(&self, i: usize) -> Result<DepthFrame> {
        if i >= self.len {
            return Err(Error::OutOfRange {
                path: self.path.clone(),
                index: i,
                len: self.len,
            });
        }
        let p = &self.path;
        let (depth, intrinsics, index) = match &self.source {
            Source::Png(png) => (png.read(p)?, None, None),
            Source::Pcd(hd) => {
                let (depth, k) = hd.read_depth(p)?;
                (depth, k, None)
            }
            Source::Hdf5(h) => {
                let (depth, k, index) = h.read(i)?;
                (depth, Some(k), Some(index))
            }
        };
        Ok(DepthFrame {
            path: p.clone(),
            index,
            width: self.width,
            height: self.height,
            depth,
            intrinsics,
        })
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// A 16×12 test scene: a slanted plane at 2–3 m with a no-reading hole, seen by a pinhole
    /// camera fx = 20, fy = 21, cx = 7.5, cy = 5.5.
    pub(super) fn scene() -> (Vec<f32>, Vec<[f32; 3]>, Intrinsics) {
        let k = Intrinsics {
            fx: 20.0,
            fy: 21.0,
            cx: 7.5,
            cy: 5.5,
        };
        let (w, h) = (16, 12);
        let mut depth = Vec::new();
        let mut xyz = Vec::new();
        for v in 0..h {
            for u in 0..w {
                let hole = (3..6).contains(&u) && (2..4).contains(&v);
                let z = if hole {
                    0.0
                } else {
                    2.0 + 0.05 * u as f32 + 0.01 * v as f32
                };
                depth.push(z);
                if hole {
                    xyz.push([f32::NAN; 3]);
                } else {
                    let p = k.back_project(u as f64, v as f64, z as f64);
                    xyz.push([p[0] as f32, p[1] as f32, p[2] as f32]);
                }
            }
        }
        (depth, xyz, k)
    }

    fn msg(r: Result<DepthFrame>) -> String {
        r.unwrap_err().to_string()
    }

    #[test]
    fn bad_frames_get_errors_that_name_the_file_and_say_why() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        // 8-bit grey and RGB PNGs.
        let g8 = d.join("grey8.png");
        image::GrayImage::new(4, 3).save(&g8).unwrap();
        let e = msg(read_frame(&g8));
        assert!(
            e.contains("grey8.png")
                && e.contains("16-bit single-channel millimetres")
                && e.contains("8-bit grey"),
            "{e}"
        );
        let rgb = d.join("rgb.png");
        image::RgbImage::new(4, 3).save(&rgb).unwrap();
        let e = msg(read_frame(&rgb));
        assert!(e.contains("rgb.png") && e.contains("8-bit RGB"), "{e}");
        let junk = d.join("junk.png");
        std::fs::write(&junk, b"not a png").unwrap();
        assert!(msg(read_frame(&junk)).contains("junk.png"));
        // An unorganised PCD.
        let (_, xyz, _) = scene();
        let flat = d.join("flat.pcd");
        write_pcd(&flat, &xyz, 16 * 12, 1, PcdData::Ascii).unwrap();
        let e = msg(read_frame(&flat));
        assert!(
            e.contains("flat.pcd")
                && e.contains("not an organised point cloud")
                && e.contains("HEIGHT 1"),
            "{e}"
        );
        // A PCD without z.
        let noz = d.join("noz.pcd");
        std::fs::write(&noz, "VERSION 0.7\nFIELDS x y intensity\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 2\nPOINTS 4\nDATA ascii\n1 2 3\n1 2 3\n1 2 3\n1 2 3\n").unwrap();
        let e = msg(read_frame(&noz));
        assert!(e.contains("noz.pcd") && e.contains("no 'z' field"), "{e}");
        // Truncated data in each layout.
        for data in [PcdData::Ascii, PcdData::Binary, PcdData::BinaryCompressed] {
            let p = d.join(format!("cut-{data:?}.pcd"));
            write_pcd(&p, &xyz, 16, 12, data).unwrap();
            let bytes = std::fs::read(&p).unwrap();
            std::fs::write(&p, &bytes[..bytes.len() - 40]).unwrap();
            let e = msg(read_frame(&p));
            assert!(
                e.contains(&format!("cut-{data:?}.pcd"))
                    && (e.contains("truncated") || e.contains("corrupt")),
                "{data:?}: {e}"
            );
        }
        // Not a frame, missing, empty folder, glob without matches.
        let txt = d.join("notes.txt");
        std::fs::write(&txt, "x").unwrap();
        let e = open_frames(&[txt]).unwrap_err().to_string();
        assert!(
            e.contains("notes.txt") && e.contains("not a depth frame"),
            "{e}"
        );
        let e = open_frames(&[d.join("nope.png")]).unwrap_err().to_string();
        assert!(e.contains("nope.png") && e.contains("no such file"), "{e}");
        let empty = d.join("empty");
        std::fs::create_dir(&empty).unwrap();
        let e = open_frames(&[empty]).unwrap_err().to_string();
        assert!(
            e.contains("empty") && e.contains("without depth frames"),
            "{e}"
        );
        let e = open_frames(&[d.join("*.pcdx")]).unwrap_err().to_string();
        assert!(e.contains("matches"), "{e}");
    }

    #[test]
    fn folders_and_globs_expand_sorted_to_frame_files() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let (depth, _, _) = scene();
        for name in ["b.png", "a.png", "c.PNG"] {
            write_png16(&d.join(name), &depth, 16, 12).unwrap();
        }
        std::fs::write(d.join("readme.txt"), "x").unwrap();
        let names = |v: Vec<PathBuf>| -> Vec<String> {
            v.iter()
                .map(|p| p.file_name().unwrap().to_str().unwrap().to_string())
                .collect()
        };
        assert_eq!(
            names(open_frames(&[d.to_path_buf()]).unwrap()),
            ["a.png", "b.png", "c.PNG"]
        );
        let pattern = d.join("[ab].png");
        assert_eq!(
            names(open_frames(&[pattern, d.join("c.PNG")]).unwrap()),
            ["a.png", "b.png", "c.PNG"]
        );
    }
}
