//! Real depth frames as users' cameras give them, read into one type, [`DepthFrame`]:
//!
//! * 16-bit single-channel PNG in millimetres (the OpenNI / ROS `16UC1` convention; 0 = no
//!   reading). Other units per metre can be given ([`FrameFile::open_with`]): the TUM RGB-D
//!   benchmark's PNGs hold 5000 per metre.
//! * Organised PCD (PCL / Open3D), `DATA ascii`, `binary` or `binary_compressed` (PCL's layout:
//!   compressed size u32, uncompressed size u32, then an LZF stream of the fields stored one
//!   after another, field-major). Depth is the camera-frame z; NaN, inf and z ≤ 0 read 0. The
//!   intrinsics are recovered from the points (least squares of u = fx·x/z + cx, v = fy·y/z + cy).
//! * The depth of HDF5 files of the contract (through [`Reader`]), with the file's intrinsics.
//!
//! Every failure is an [`Error::Frame`] naming the file and saying what is wrong with it.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use crate::{Error, Intrinsics, Reader, Result};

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
            let mut found = Vec::new();
            for entry in std::fs::read_dir(input).map_err(io_err(input))? {
                let p = entry.map_err(io_err(input))?.path();
                if p.is_file() && FrameFormat::of(&p).is_some() {
                    found.push(p);
                }
            }
            found.sort();
            if found.is_empty() {
                return Err(err(
                    input,
                    format!("a folder without depth frames ({KINDS})"),
                ));
            }
            out.extend(found);
        } else if input.exists() {
            if FrameFormat::of(input).is_none() {
                return Err(err(input, format!("not a depth frame; expected {KINDS}")));
            }
            out.push(input.clone());
        } else if let Some(pattern) = input.to_str().filter(|s| s.contains(['*', '?', '['])) {
            let paths = glob::glob(pattern).map_err(|e| err(input, format!("bad pattern: {e}")))?;
            let mut found = Vec::new();
            for p in paths {
                let p = p.map_err(|e| err(e.path(), e.error().to_string()))?;
                if p.is_file() && FrameFormat::of(&p).is_some() {
                    found.push(p);
                }
            }
            found.sort();
            if found.is_empty() {
                return Err(err(
                    input,
                    format!("no depth frame ({KINDS}) matches this pattern"),
                ));
            }
            out.extend(found);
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

enum Source {
    Png { metres_per_unit: f32 },
    Pcd(PcdHeader),
    Hdf5 { reader: Reader, indices: Vec<u64> },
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
        let (width, height, len, source) = match format {
            FrameFormat::Png16 => {
                let (w, h) = png_header(path)?;
                let metres_per_unit = 1.0 / png_units_per_metre;
                (w, h, 1, Source::Png { metres_per_unit })
            }
            FrameFormat::Pcd => {
                let hd = PcdHeader::read(path)?;
                (hd.width, hd.height, 1, Source::Pcd(hd))
            }
            FrameFormat::Hdf5 => {
                let reader = Reader::open(path)?;
                if !reader.has_depth() {
                    return Err(err(
                        path,
                        "a predictions file holds no depth; give the samples file it was predicted from",
                    ));
                }
                let m = reader.meta();
                let (w, h, n) = (m.width, m.height, m.len);
                let indices = reader.indices()?;
                (w, h, n, Source::Hdf5 { reader, indices })
            }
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
            Source::Png { metres_per_unit } => (read_png16(p, *metres_per_unit)?, None, None),
            Source::Pcd(hd) => {
                let (depth, k) = hd.read_depth(p)?;
                (depth, k, None)
            }
            Source::Hdf5 { reader, indices } => (
                reader.depth(i)?,
                Some(reader.meta().intrinsics),
                Some(indices[i]),
            ),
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

// ---------------------------------------------------------------------------------------------
// PNG

const PNG_RULE: &str = "depth PNGs are 16-bit single-channel millimetres (OpenNI / ROS 16UC1)";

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

/// Writes 16-bit grey values as a PNG (class ids, or depth in millimetres).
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
    img.save(path).map_err(|e| err(path, e.to_string()))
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

// ---------------------------------------------------------------------------------------------
// PCD

/// How a PCD file stores its points (`DATA`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PcdData {
    Ascii,
    Binary,
    BinaryCompressed,
}

#[derive(Debug, Clone)]
struct PcdField {
    name: String,
    size: usize,
    kind: u8,
    count: usize,
}

#[derive(Debug, Clone)]
struct PcdHeader {
    fields: Vec<PcdField>,
    width: usize,
    height: usize,
    points: usize,
    /// tx ty tz qw qx qy qz: the sensor's pose in the cloud's frame.
    viewpoint: [f64; 7],
    data: PcdData,
    /// Byte offset of the data after the `DATA` line.
    offset: usize,
}

impl PcdHeader {
    fn read(path: &Path) -> Result<Self> {
        let f = std::fs::File::open(path).map_err(io_err(path))?;
        let mut r = BufReader::new(f);
        let mut offset = 0usize;
        let mut line = Vec::new();
        let (mut names, mut sizes, mut types, mut counts) = (None, None, None, None);
        let (mut width, mut height, mut points) = (None, None, None);
        let mut viewpoint = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
        let bad = |why: String| err(path, format!("not a PCD file: {why}"));
        let data = loop {
            line.clear();
            let n = r.read_until(b'\n', &mut line).map_err(io_err(path))?;
            if n == 0 {
                return Err(bad("the header ends without a DATA line".into()));
            }
            offset += n;
            if offset > 1 << 20 {
                return Err(bad("no DATA line in the first MiB".into()));
            }
            let text = String::from_utf8_lossy(&line);
            let text = text.trim();
            if text.is_empty() || text.starts_with('#') {
                continue;
            }
            let mut words = text.split_whitespace();
            let key = words.next().unwrap_or_default().to_ascii_uppercase();
            let rest: Vec<&str> = words.collect();
            let num = |w: &str| {
                w.parse::<usize>()
                    .map_err(|_| bad(format!("{key}: '{w}' is not a count")))
            };
            let one = |rest: &[&str]| match rest {
                [w] => num(w),
                _ => Err(bad(format!(
                    "{key} takes one number, got '{}'",
                    rest.join(" ")
                ))),
            };
            match key.as_str() {
                "VERSION" => {}
                "FIELDS" | "COLUMNS" => {
                    names = Some(rest.iter().map(|s| s.to_string()).collect::<Vec<_>>())
                }
                "SIZE" => sizes = Some(rest.iter().map(|w| num(w)).collect::<Result<Vec<_>>>()?),
                "TYPE" => {
                    types = Some(
                        rest.iter()
                            .map(|w| w.as_bytes()[0].to_ascii_uppercase())
                            .collect::<Vec<_>>(),
                    )
                }
                "COUNT" => counts = Some(rest.iter().map(|w| num(w)).collect::<Result<Vec<_>>>()?),
                "WIDTH" => width = Some(one(&rest)?),
                "HEIGHT" => height = Some(one(&rest)?),
                "POINTS" => points = Some(one(&rest)?),
                "VIEWPOINT" => {
                    if rest.len() != 7 {
                        return Err(bad(format!(
                            "VIEWPOINT takes 7 numbers, got {}",
                            rest.len()
                        )));
                    }
                    for (v, w) in viewpoint.iter_mut().zip(&rest) {
                        *v = w
                            .parse()
                            .map_err(|_| bad(format!("VIEWPOINT: '{w}' is not a number")))?;
                    }
                }
                "DATA" => {
                    break match rest.first().map(|s| s.to_ascii_lowercase()).as_deref() {
                        Some("ascii") => PcdData::Ascii,
                        Some("binary") => PcdData::Binary,
                        Some("binary_compressed") => PcdData::BinaryCompressed,
                        other => {
                            return Err(bad(format!(
                                "DATA '{}': expected ascii, binary or binary_compressed",
                                other.unwrap_or("")
                            )))
                        }
                    }
                }
                _ => return Err(bad(format!("unknown header line '{text}'"))),
            }
        };
        let names = names.ok_or_else(|| bad("no FIELDS line".into()))?;
        let sizes = sizes.ok_or_else(|| bad("no SIZE line".into()))?;
        let types = types.ok_or_else(|| bad("no TYPE line".into()))?;
        let counts = counts.unwrap_or_else(|| vec![1; names.len()]);
        if sizes.len() != names.len() || types.len() != names.len() || counts.len() != names.len() {
            return Err(bad(format!(
                "{} FIELDS but {} SIZE, {} TYPE and {} COUNT entries",
                names.len(),
                sizes.len(),
                types.len(),
                counts.len()
            )));
        }
        let mut fields = Vec::new();
        for (((name, size), kind), count) in names.into_iter().zip(sizes).zip(types).zip(counts) {
            let ok = match kind {
                b'F' => size == 4 || size == 8,
                b'U' | b'I' => [1, 2, 4, 8].contains(&size),
                _ => false,
            };
            if !ok {
                return Err(bad(format!(
                    "field '{name}': TYPE {} SIZE {size} is not a PCD number type",
                    kind as char
                )));
            }
            fields.push(PcdField {
                name,
                size,
                kind,
                count,
            });
        }
        let width = width.ok_or_else(|| bad("no WIDTH line".into()))?;
        let height = height.ok_or_else(|| bad("no HEIGHT line".into()))?;
        if height <= 1 {
            return Err(err(
                path,
                format!(
                    "not an organised point cloud (WIDTH {width}, HEIGHT {height}): an unorganised cloud has no pixel grid to label; save the organised cloud the camera gave (HEIGHT = image rows)"
                ),
            ));
        }
        let points = points.unwrap_or(width * height);
        if points != width * height {
            return Err(bad(format!(
                "POINTS {points} ≠ WIDTH {width} × HEIGHT {height}"
            )));
        }
        for axis in ["x", "y", "z"] {
            match fields.iter().find(|f| f.name == axis) {
                None => {
                    return Err(err(
                        path,
                        format!(
                            "the cloud has no '{axis}' field (FIELDS {}): depth needs x, y and z",
                            fields
                                .iter()
                                .map(|f| f.name.as_str())
                                .collect::<Vec<_>>()
                                .join(" ")
                        ),
                    ))
                }
                Some(f) if f.count != 1 => {
                    return Err(bad(format!(
                        "field '{axis}' has COUNT {}, expected 1",
                        f.count
                    )))
                }
                Some(_) => {}
            }
        }
        Ok(Self {
            fields,
            width,
            height,
            points,
            viewpoint,
            data,
            offset,
        })
    }

    fn field(&self, name: &str) -> usize {
        self.fields
            .iter()
            .position(|f| f.name == name)
            .expect("checked in read")
    }

    /// Depth (camera-frame z, 0 = no reading) and the intrinsics the points imply.
    fn read_depth(&self, path: &Path) -> Result<(Vec<f32>, Option<Intrinsics>)> {
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .and_then(|mut f| f.read_to_end(&mut bytes))
            .map_err(io_err(path))?;
        let data = bytes
            .get(self.offset..)
            .ok_or_else(|| err(path, "truncated: the file ends inside its header"))?;
        let n = self.points;
        let (ix, iy, iz) = (self.field("x"), self.field("y"), self.field("z"));
        let mut xyz = vec![[f64::NAN; 3]; n];
        let row: usize = self.fields.iter().map(|f| f.size * f.count).sum();
        let truncated = |have: usize, need: usize, what: &str| {
            err(
                path,
                format!(
                    "truncated: {have} bytes of {what} where {n} points of {row} bytes need {need}"
                ),
            )
        };
        match self.data {
            PcdData::Ascii => {
                let text = String::from_utf8_lossy(data);
                let per: usize = self.fields.iter().map(|f| f.count).sum();
                // Token index of each field's first element within a point.
                let mut at = Vec::new();
                let mut t = 0;
                for f in &self.fields {
                    at.push(t);
                    t += f.count;
                }
                let mut tokens = text.split_ascii_whitespace();
                let mut point = Vec::with_capacity(per);
                for (p, slot) in xyz.iter_mut().enumerate() {
                    point.clear();
                    point.extend(tokens.by_ref().take(per));
                    if point.len() < per {
                        return Err(err(
                            path,
                            format!("truncated: the data ends at point {p} of {n}"),
                        ));
                    }
                    for (k, &fi) in [ix, iy, iz].iter().enumerate() {
                        let w = point[at[fi]];
                        slot[k] = w
                            .parse()
                            .map_err(|_| err(path, format!("point {p}: '{w}' is not a number")))?;
                    }
                }
            }
            PcdData::Binary => {
                if data.len() < n * row {
                    return Err(truncated(data.len(), n * row, "binary data"));
                }
                let mut off = Vec::new();
                let mut o = 0;
                for f in &self.fields {
                    off.push(o);
                    o += f.size * f.count;
                }
                for (p, slot) in xyz.iter_mut().enumerate() {
                    for (k, &fi) in [ix, iy, iz].iter().enumerate() {
                        let f = &self.fields[fi];
                        slot[k] = number(&data[p * row + off[fi]..], f.kind, f.size);
                    }
                }
            }
            PcdData::BinaryCompressed => {
                if data.len() < 8 {
                    return Err(truncated(data.len(), 8, "binary_compressed sizes"));
                }
                let csize = u32::from_le_bytes(data[0..4].try_into().unwrap()) as usize;
                let usize_ = u32::from_le_bytes(data[4..8].try_into().unwrap()) as usize;
                if usize_ != n * row {
                    return Err(err(
                        path,
                        format!("binary_compressed: {usize_} uncompressed bytes, but {n} points of {row} bytes are {}", n * row),
                    ));
                }
                let stream = &data[8..];
                if stream.len() < csize {
                    return Err(truncated(stream.len(), csize, "compressed data"));
                }
                let raw = lzf_decompress(&stream[..csize], usize_).ok_or_else(|| {
                    err(
                        path,
                        "binary_compressed: the LZF stream is corrupt or truncated",
                    )
                })?;
                // Field-major: every point's value of field 0, then of field 1, ...
                let mut start = Vec::new();
                let mut o = 0;
                for f in &self.fields {
                    start.push(o);
                    o += n * f.size * f.count;
                }
                for (p, slot) in xyz.iter_mut().enumerate() {
                    for (k, &fi) in [ix, iy, iz].iter().enumerate() {
                        let f = &self.fields[fi];
                        slot[k] = number(&raw[start[fi] + p * f.size * f.count..], f.kind, f.size);
                    }
                }
            }
        }
        self.to_camera(&mut xyz);
        let depth = xyz
            .iter()
            .map(|p| {
                if p[2].is_finite() && p[2] > 0.0 {
                    p[2] as f32
                } else {
                    0.0
                }
            })
            .collect();
        Ok((depth, fit_intrinsics(&xyz, self.width, self.height)))
    }

    /// Points into the sensor's frame (PCL: the VIEWPOINT is the sensor's pose in the cloud).
    fn to_camera(&self, xyz: &mut [[f64; 3]]) {
        let [tx, ty, tz, qw, qx, qy, qz] = self.viewpoint;
        if [tx, ty, tz, qx, qy, qz] == [0.0; 6] {
            return;
        }
        let s = (qw * qw + qx * qx + qy * qy + qz * qz).sqrt();
        let (w, x, y, z) = (qw / s, qx / s, qy / s, qz / s);
        // Rotation matrix of the unit quaternion; camera = Rᵀ (p − t).
        let r = [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ];
        for p in xyz {
            let d = [p[0] - tx, p[1] - ty, p[2] - tz];
            *p = [0, 1, 2].map(|j| r[0][j] * d[0] + r[1][j] * d[1] + r[2][j] * d[2]);
        }
    }
}

/// One little-endian number of PCD type `kind` (F, U, I) and `size` bytes, as f64.
fn number(b: &[u8], kind: u8, size: usize) -> f64 {
    let a = |n: usize| -> [u8; 8] {
        let mut v = [0u8; 8];
        v[..n].copy_from_slice(&b[..n]);
        v
    };
    match (kind, size) {
        (b'F', 4) => f32::from_le_bytes(b[..4].try_into().unwrap()) as f64,
        (b'F', _) => f64::from_le_bytes(b[..8].try_into().unwrap()),
        (b'U', n) => u64::from_le_bytes(a(n)) as f64,
        (_, 1) => b[0] as i8 as f64,
        (_, 2) => i16::from_le_bytes(b[..2].try_into().unwrap()) as f64,
        (_, 4) => i32::from_le_bytes(b[..4].try_into().unwrap()) as f64,
        _ => i64::from_le_bytes(a(8)) as f64,
    }
}

/// The pinhole intrinsics an organised cloud's points imply: least squares of
/// u = fx·x/z + cx over the valid points (and v = fy·y/z + cy). `None` when fewer than 10
/// points are valid, they span one column or row, or the fit misses by more than 1 px RMS
/// (a cloud that is not a pinhole camera's projection, e.g. transformed points).
pub fn fit_intrinsics(xyz: &[[f64; 3]], width: usize, height: usize) -> Option<Intrinsics> {
    let valid = |p: &[f64; 3]| p.iter().all(|v| v.is_finite()) && p[2] > 0.0;
    let fit = |axis: usize, coord: &dyn Fn(usize) -> f64| -> Option<(f64, f64)> {
        let (mut n, mut sa, mut su) = (0f64, 0f64, 0f64);
        for (i, p) in xyz.iter().enumerate() {
            if valid(p) {
                n += 1.0;
                sa += p[axis] / p[2];
                su += coord(i);
            }
        }
        if n < 10.0 {
            return None;
        }
        let (ma, mu) = (sa / n, su / n);
        let (mut saa, mut sau) = (0f64, 0f64);
        for (i, p) in xyz.iter().enumerate() {
            if valid(p) {
                let a = p[axis] / p[2] - ma;
                saa += a * a;
                sau += a * (coord(i) - mu);
            }
        }
        if saa <= 1e-12 {
            return None;
        }
        let f = sau / saa;
        let c = mu - f * ma;
        let mut sse = 0f64;
        for (i, p) in xyz.iter().enumerate() {
            if valid(p) {
                let r = f * p[axis] / p[2] + c - coord(i);
                sse += r * r;
            }
        }
        ((sse / n).sqrt() <= 1.0 && f > 0.0).then_some((f, c))
    };
    let _ = height;
    let (fx, cx) = fit(0, &|i| (i % width) as f64)?;
    let (fy, cy) = fit(1, &|i| (i / width) as f64)?;
    Some(Intrinsics { fx, fy, cx, cy })
}

/// Writes an organised cloud with fields x y z (f32) in any of the three layouts. `xyz` is
/// row-major, `width`×`height`; NaN marks no reading.
pub fn write_pcd(
    path: &Path,
    xyz: &[[f32; 3]],
    width: usize,
    height: usize,
    data: PcdData,
) -> Result<()> {
    if xyz.len() != width * height {
        return Err(err(
            path,
            format!("{} points for a {width}×{height} cloud", xyz.len()),
        ));
    }
    let name = match data {
        PcdData::Ascii => "ascii",
        PcdData::Binary => "binary",
        PcdData::BinaryCompressed => "binary_compressed",
    };
    let mut out = format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {width}\nHEIGHT {height}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {}\nDATA {name}\n",
        xyz.len()
    )
    .into_bytes();
    match data {
        PcdData::Ascii => {
            for p in xyz {
                let w = |v: f32| {
                    if v.is_nan() {
                        "nan".to_string()
                    } else {
                        v.to_string()
                    }
                };
                out.extend(format!("{} {} {}\n", w(p[0]), w(p[1]), w(p[2])).bytes());
            }
        }
        PcdData::Binary => {
            for p in xyz {
                for v in p {
                    out.extend(v.to_le_bytes());
                }
            }
        }
        PcdData::BinaryCompressed => {
            let mut raw = Vec::with_capacity(12 * xyz.len());
            for k in 0..3 {
                for p in xyz {
                    raw.extend(p[k].to_le_bytes());
                }
            }
            let c = lzf_compress(&raw);
            out.extend((c.len() as u32).to_le_bytes());
            out.extend((raw.len() as u32).to_le_bytes());
            out.extend(c);
        }
    }
    std::fs::write(path, out).map_err(io_err(path))
}

// ---------------------------------------------------------------------------------------------
// LZF (Marc Lehmann's liblzf format, as PCL's binary_compressed uses it)

/// Decompresses an LZF stream that must give exactly `out_len` bytes; `None` if it is corrupt,
/// truncated or of another length.
pub fn lzf_decompress(input: &[u8], out_len: usize) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(out_len);
    let mut i = 0;
    while i < input.len() {
        let ctrl = input[i] as usize;
        i += 1;
        if ctrl < 32 {
            // A literal run of ctrl + 1 bytes.
            let n = ctrl + 1;
            if i + n > input.len() || out.len() + n > out_len {
                return None;
            }
            out.extend_from_slice(&input[i..i + n]);
            i += n;
        } else {
            // A back reference: length (ctrl >> 5) + 2, extended by one byte when 7 + 2.
            let mut n = ctrl >> 5;
            if n == 7 {
                n += *input.get(i)? as usize;
                i += 1;
            }
            n += 2;
            let back = ((ctrl & 0x1f) << 8) + *input.get(i)? as usize + 1;
            i += 1;
            if back > out.len() || out.len() + n > out_len {
                return None;
            }
            let start = out.len() - back;
            // Byte by byte: a reference may overlap the bytes it produces.
            for k in 0..n {
                let b = out[start + k];
                out.push(b);
            }
        }
    }
    (out.len() == out_len).then_some(out)
}

/// Compresses into the LZF format (a greedy, hash-of-three matcher; liblzf decodes it).
pub fn lzf_compress(input: &[u8]) -> Vec<u8> {
    const MAX_OFF: usize = 1 << 13;
    const MAX_REF: usize = (1 << 8) + (1 << 3);
    fn literals(out: &mut Vec<u8>, lits: &[u8]) {
        for chunk in lits.chunks(32) {
            out.push((chunk.len() - 1) as u8);
            out.extend_from_slice(chunk);
        }
    }
    let mut out = Vec::with_capacity(input.len() / 2 + 16);
    let mut table = vec![usize::MAX; 1 << 14];
    let (mut i, mut lit) = (0, 0);
    while i + 2 < input.len() {
        let h = ((input[i] as usize) << 16 | (input[i + 1] as usize) << 8 | input[i + 2] as usize)
            .wrapping_mul(2654435761)
            >> 10
            & ((1 << 14) - 1);
        let cand = table[h];
        table[h] = i;
        if cand != usize::MAX && i - cand <= MAX_OFF && input[cand..cand + 3] == input[i..i + 3] {
            let max = (input.len() - i).min(MAX_REF);
            let mut len = 3;
            while len < max && input[cand + len] == input[i + len] {
                len += 1;
            }
            literals(&mut out, &input[lit..i]);
            let (off, l) = (i - cand - 1, len - 2);
            if l < 7 {
                out.push((l << 5 | off >> 8) as u8);
            } else {
                out.push((7 << 5 | off >> 8) as u8);
                out.push((l - 7) as u8);
            }
            out.push((off & 0xff) as u8);
            i += len;
            lit = i;
        } else {
            i += 1;
        }
    }
    literals(&mut out, &input[lit..]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 16×12 test scene: a slanted plane at 2–3 m with a no-reading hole, seen by a pinhole
    /// camera fx = 20, fy = 21, cx = 7.5, cy = 5.5.
    fn scene() -> (Vec<f32>, Vec<[f32; 3]>, Intrinsics) {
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

    #[test]
    fn pcd_round_trips_in_all_three_layouts_and_gives_back_the_intrinsics() {
        let dir = tempfile::tempdir().unwrap();
        let (depth, xyz, k) = scene();
        for data in [PcdData::Ascii, PcdData::Binary, PcdData::BinaryCompressed] {
            let p = dir.path().join(format!("{data:?}.pcd"));
            write_pcd(&p, &xyz, 16, 12, data).unwrap();
            let f = read_frame(&p).unwrap();
            assert_eq!((f.width, f.height), (16, 12), "{data:?}");
            for (a, b) in f.depth.iter().zip(&depth) {
                assert!((a - b).abs() < 1e-6, "{data:?}: {a} vs {b}");
            }
            let got = f.intrinsics.expect("intrinsics");
            for (a, b) in got.as_array().iter().zip(k.as_array()) {
                assert!((a - b).abs() < 1e-3, "{data:?}: {got:?} vs {k:?}");
            }
        }
    }

    #[test]
    fn pcd_viewpoint_moves_points_into_the_sensor_frame() {
        let dir = tempfile::tempdir().unwrap();
        let (depth, xyz, _) = scene();
        // The same points, shifted by t = (0, 0, 1): the sensor sits at z = 1 in the cloud.
        let moved: Vec<[f32; 3]> = xyz.iter().map(|p| [p[0], p[1], p[2] + 1.0]).collect();
        let p = dir.path().join("vp.pcd");
        write_pcd(&p, &moved, 16, 12, PcdData::Ascii).unwrap();
        let text = std::fs::read_to_string(&p)
            .unwrap()
            .replace("VIEWPOINT 0 0 0 1 0 0 0", "VIEWPOINT 0 0 1 1 0 0 0");
        std::fs::write(&p, text).unwrap();
        let f = read_frame(&p).unwrap();
        for (a, b) in f.depth.iter().zip(&depth) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
    }

    #[test]
    fn lzf_round_trips_and_refuses_corrupt_streams() {
        let mut data = Vec::new();
        for i in 0..20_000u32 {
            data.extend(((i / 7) as f32).to_le_bytes());
        }
        data.extend(b"aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa");
        let c = lzf_compress(&data);
        assert!(c.len() < data.len() / 2, "{} of {}", c.len(), data.len());
        assert_eq!(lzf_decompress(&c, data.len()).unwrap(), data);
        // Hand-made: literal "ab", then a back reference of 5 at distance 2 ("ababa").
        assert_eq!(
            lzf_decompress(&[1, b'a', b'b', 3 << 5, 1], 7).unwrap(),
            b"abababa"
        );
        assert!(lzf_decompress(&c[..c.len() - 3], data.len()).is_none());
        assert!(
            lzf_decompress(&[0x20, 9], 3).is_none(),
            "reference before the start"
        );
        assert!(lzf_decompress(&c, data.len() + 1).is_none());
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

    #[test]
    fn the_real_kinect_frame_reads_with_its_intrinsics() {
        let p = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../../shared/real/five_people.pcd"
        ));
        if !p.exists() {
            eprintln!(
                "note: {} is absent; the real-frame test is skipped",
                p.display()
            );
            return;
        }
        let f = read_frame(p).unwrap();
        assert_eq!((f.width, f.height), (640, 480));
        let none = f.depth.iter().filter(|&&d| d == 0.0).count() as f64 / f.depth.len() as f64;
        assert!((0.20..0.24).contains(&none), "no-reading fraction {none}");
        let k = f.intrinsics.expect("intrinsics from the points");
        eprintln!("five_people.pcd: {k:?}, {:.1} % no reading", 100.0 * none);
        for (a, b) in k.as_array().iter().zip([525.0, 525.0, 319.5, 239.5]) {
            assert!((a - b).abs() < 0.5, "{k:?}");
        }
        let max = f.depth.iter().copied().fold(0.0f32, f32::max);
        assert!((9.0..10.5).contains(&max), "farthest reading {max}");
    }
}
