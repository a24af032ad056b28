//! Organised PCD point clouds (PCL / Open3D) as depth frames: the header, the three `DATA`
//! layouts, the sensor's VIEWPOINT, and the intrinsics the points imply.
//!
//! Ours rather than `pcd-rs`'s reader: that one requires a VERSION line, skips header lines it
//! does not know, refuses `binary_compressed` outside version 0.7 and names neither the file
//! nor the field at fault; this reader's acceptance and messages are part of the tools'
//! contract with their users.

use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use super::lzf::{lzf_compress, lzf_decompress};
use super::{err, io_err};
use crate::{Error, Intrinsics, Result};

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
pub(super) struct PcdHeader {
    fields: Vec<PcdField>,
    pub width: usize,
    pub height: usize,
    points: usize,
    /// tx ty tz qw qx qy qz: the sensor's pose in the cloud's frame.
    viewpoint: [f64; 7],
    data: PcdData,
    /// Byte offset of the data after the `DATA` line.
    offset: usize,
}

fn bad(path: &Path, why: impl std::fmt::Display) -> Error {
    err(path, format!("not a PCD file: {why}"))
}

/// The header's lines as given, before they are checked against each other.
struct Entries {
    names: Option<Vec<String>>,
    sizes: Option<Vec<usize>>,
    types: Option<Vec<u8>>,
    counts: Option<Vec<usize>>,
    width: Option<usize>,
    height: Option<usize>,
    points: Option<usize>,
    viewpoint: [f64; 7],
}

impl Entries {
    /// Reads the header up to its `DATA` line: the entries, the layout and the data's offset.
    fn read(path: &Path) -> Result<(Self, PcdData, usize)> {
        let f = std::fs::File::open(path).map_err(io_err(path))?;
        let mut r = BufReader::new(f);
        let mut entries = Self {
            names: None,
            sizes: None,
            types: None,
            counts: None,
            width: None,
            height: None,
            points: None,
            viewpoint: [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        };
        let mut offset = 0usize;
        let mut line = Vec::new();
        loop {
            line.clear();
            let n = r.read_until(b'\n', &mut line).map_err(io_err(path))?;
            if n == 0 {
                return Err(bad(path, "the header ends without a DATA line"));
            }
            offset += n;
            // A binary file without a header would otherwise be read to its end.
            if offset > 1 << 20 {
                return Err(bad(path, "no DATA line in the first MiB"));
            }
            let text = String::from_utf8_lossy(&line);
            if let Some(data) = entries.take(path, text.trim())? {
                return Ok((entries, data, offset));
            }
        }
    }

    /// Takes one header line (trimmed); the layout at the `DATA` line, which ends the header.
    fn take(&mut self, path: &Path, text: &str) -> Result<Option<PcdData>> {
        if text.is_empty() || text.starts_with('#') {
            return Ok(None);
        }
        let mut words = text.split_whitespace();
        let key = words.next().unwrap_or_default().to_ascii_uppercase();
        let rest: Vec<&str> = words.collect();
        let num = |w: &str| {
            w.parse::<usize>()
                .map_err(|_| bad(path, format!("{key}: '{w}' is not a count")))
        };
        let nums = |rest: &[&str]| rest.iter().map(|w| num(w)).collect::<Result<Vec<_>>>();
        let one = |rest: &[&str]| match rest {
            [w] => num(w),
            _ => Err(bad(
                path,
                format!("{key} takes one number, got '{}'", rest.join(" ")),
            )),
        };
        match key.as_str() {
            "VERSION" => {}
            "FIELDS" | "COLUMNS" => self.names = Some(rest.iter().map(|s| s.to_string()).collect()),
            "SIZE" => self.sizes = Some(nums(&rest)?),
            "TYPE" => {
                self.types = Some(
                    rest.iter()
                        .map(|w| w.as_bytes()[0].to_ascii_uppercase())
                        .collect(),
                )
            }
            "COUNT" => self.counts = Some(nums(&rest)?),
            "WIDTH" => self.width = Some(one(&rest)?),
            "HEIGHT" => self.height = Some(one(&rest)?),
            "POINTS" => self.points = Some(one(&rest)?),
            "VIEWPOINT" => self.viewpoint = viewpoint(path, &rest)?,
            "DATA" => return layout(path, rest.first().copied()).map(Some),
            _ => return Err(bad(path, format!("unknown header line '{text}'"))),
        }
        Ok(None)
    }

    /// The fields, each of a PCD number type, with as many sizes, types and counts as names
    /// (COUNT defaults to 1 each).
    fn fields(&mut self, path: &Path) -> Result<Vec<PcdField>> {
        let names = self
            .names
            .take()
            .ok_or_else(|| bad(path, "no FIELDS line"))?;
        let sizes = self.sizes.take().ok_or_else(|| bad(path, "no SIZE line"))?;
        let types = self.types.take().ok_or_else(|| bad(path, "no TYPE line"))?;
        let counts = self.counts.take().unwrap_or_else(|| vec![1; names.len()]);
        if sizes.len() != names.len() || types.len() != names.len() || counts.len() != names.len() {
            return Err(bad(
                path,
                format!(
                    "{} FIELDS but {} SIZE, {} TYPE and {} COUNT entries",
                    names.len(),
                    sizes.len(),
                    types.len(),
                    counts.len()
                ),
            ));
        }
        let mut fields = Vec::new();
        for (((name, size), kind), count) in names.into_iter().zip(sizes).zip(types).zip(counts) {
            let ok = match kind {
                b'F' => size == 4 || size == 8,
                b'U' | b'I' => [1, 2, 4, 8].contains(&size),
                _ => false,
            };
            if !ok {
                return Err(bad(
                    path,
                    format!(
                        "field '{name}': TYPE {} SIZE {size} is not a PCD number type",
                        kind as char
                    ),
                ));
            }
            fields.push(PcdField {
                name,
                size,
                kind,
                count,
            });
        }
        Ok(fields)
    }

    /// WIDTH, HEIGHT and POINTS of an organised cloud: one point per pixel of its grid.
    fn grid(&self, path: &Path) -> Result<(usize, usize, usize)> {
        let width = self.width.ok_or_else(|| bad(path, "no WIDTH line"))?;
        let height = self.height.ok_or_else(|| bad(path, "no HEIGHT line"))?;
        if height <= 1 {
            return Err(err(
                path,
                format!(
                    "not an organised point cloud (WIDTH {width}, HEIGHT {height}): an unorganised cloud has no pixel grid to label; save the organised cloud the camera gave (HEIGHT = image rows)"
                ),
            ));
        }
        let pixels = super::checked_size(path, width, height)?;
        let points = self.points.unwrap_or(pixels);
        if points != pixels {
            return Err(bad(
                path,
                format!("POINTS {points} ≠ WIDTH {width} × HEIGHT {height}"),
            ));
        }
        Ok((width, height, points))
    }
}

/// The seven numbers of a VIEWPOINT line.
fn viewpoint(path: &Path, rest: &[&str]) -> Result<[f64; 7]> {
    if rest.len() != 7 {
        return Err(bad(
            path,
            format!("VIEWPOINT takes 7 numbers, got {}", rest.len()),
        ));
    }
    let mut v = [0.0; 7];
    for (v, w) in v.iter_mut().zip(rest) {
        *v = w
            .parse()
            .map_err(|_| bad(path, format!("VIEWPOINT: '{w}' is not a number")))?;
    }
    Ok(v)
}

/// The layout a DATA line names.
fn layout(path: &Path, word: Option<&str>) -> Result<PcdData> {
    match word.map(|s| s.to_ascii_lowercase()).as_deref() {
        Some("ascii") => Ok(PcdData::Ascii),
        Some("binary") => Ok(PcdData::Binary),
        Some("binary_compressed") => Ok(PcdData::BinaryCompressed),
        other => Err(bad(
            path,
            format!(
                "DATA '{}': expected ascii, binary or binary_compressed",
                other.unwrap_or("")
            ),
        )),
    }
}

/// Depth needs x, y and z, one number each.
fn check_xyz(path: &Path, fields: &[PcdField]) -> Result<()> {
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
                return Err(bad(
                    path,
                    format!("field '{axis}' has COUNT {}, expected 1", f.count),
                ))
            }
            Some(_) => {}
        }
    }
    Ok(())
}

impl PcdHeader {
    /// Reads and checks the header of `path`: an organised cloud with x, y and z.
    pub fn read(path: &Path) -> Result<Self> {
        let (mut entries, data, offset) = Entries::read(path)?;
        let fields = entries.fields(path)?;
        let (width, height, points) = entries.grid(path)?;
        check_xyz(path, &fields)?;
        // Every size derived from the header (a point's bytes and numbers, the data's bytes)
        // must be addressable: a COUNT of 2^62 would wrap them around.
        let row = fields
            .iter()
            .try_fold(0usize, |a, f| f.size.checked_mul(f.count)?.checked_add(a));
        let per = fields
            .iter()
            .try_fold(0usize, |a, f| a.checked_add(f.count));
        let bytes = row.and_then(|r| points.checked_mul(r));
        let numbers = per.and_then(|n| points.checked_mul(n)?.checked_mul(2));
        if bytes.is_none() || numbers.is_none() {
            return Err(bad(
                path,
                "the fields' SIZE × COUNT for every point is more than this machine can address",
            ));
        }
        Ok(Self {
            fields,
            width,
            height,
            points,
            viewpoint: entries.viewpoint,
            data,
            offset,
        })
    }

    /// Depth (camera-frame z, 0 = no reading) and the intrinsics the points imply.
    pub fn read_depth(&self, path: &Path) -> Result<(Vec<f32>, Option<Intrinsics>)> {
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .and_then(|mut f| f.read_to_end(&mut bytes))
            .map_err(io_err(path))?;
        let data = bytes
            .get(self.offset..)
            .ok_or_else(|| err(path, "truncated: the file ends inside its header"))?;
        let mut xyz = match self.data {
            PcdData::Ascii => self.xyz_ascii(path, data)?,
            PcdData::Binary => self.xyz_binary(path, data)?,
            PcdData::BinaryCompressed => self.xyz_compressed(path, data)?,
        };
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

    /// The indices of the x, y and z fields.
    fn xyz_fields(&self) -> [usize; 3] {
        ["x", "y", "z"].map(|name| {
            self.fields
                .iter()
                .position(|f| f.name == name)
                .expect("checked in read")
        })
    }

    /// Bytes of one point in the point-major layouts.
    fn row_bytes(&self) -> usize {
        self.fields.iter().map(|f| f.size * f.count).sum()
    }

    /// Where each field starts, when field `f` takes `len(f)` (a running sum).
    fn starts(&self, len: impl Fn(&PcdField) -> usize) -> Vec<usize> {
        let mut at = 0;
        self.fields
            .iter()
            .map(|f| {
                let start = at;
                at += len(f);
                start
            })
            .collect()
    }

    fn truncated(&self, path: &Path, have: usize, need: usize, what: &str) -> Error {
        let (n, row) = (self.points, self.row_bytes());
        err(
            path,
            format!(
                "truncated: {have} bytes of {what} where {n} points of {row} bytes need {need}"
            ),
        )
    }

    /// x, y and z of every point, field `fi` of point `p` the number at `bytes[at(p, fi)..]`.
    fn gather(&self, bytes: &[u8], at: impl Fn(usize, usize) -> usize) -> Vec<[f64; 3]> {
        let xyz = self.xyz_fields();
        (0..self.points)
            .map(|p| {
                xyz.map(|fi| {
                    let f = &self.fields[fi];
                    number(&bytes[at(p, fi)..], f.kind, f.size)
                })
            })
            .collect()
    }

    /// `DATA ascii`: a point's numbers one after another, fields in order.
    fn xyz_ascii(&self, path: &Path, data: &[u8]) -> Result<Vec<[f64; 3]>> {
        let n = self.points;
        let text = String::from_utf8_lossy(data);
        let per: usize = self.fields.iter().map(|f| f.count).sum();
        // Token index of each field's first element within a point.
        let at = self.starts(|f| f.count);
        let xyz_fields = self.xyz_fields();
        // Every number takes at least a character and a separator: a claim the data cannot
        // back is refused before the points are allocated.
        if data.len() + 1 < 2 * n * per {
            return Err(err(
                path,
                format!(
                    "truncated: {} bytes of ascii data cannot hold the {n} points of {per} numbers the header claims",
                    data.len()
                ),
            ));
        }
        let mut tokens = text.split_ascii_whitespace();
        let mut point = Vec::with_capacity(per);
        let mut xyz = Vec::with_capacity(n);
        for p in 0..n {
            point.clear();
            point.extend(tokens.by_ref().take(per));
            if point.len() < per {
                return Err(err(
                    path,
                    format!("truncated: the data ends at point {p} of {n}"),
                ));
            }
            let mut slot = [0.0; 3];
            for (v, &fi) in slot.iter_mut().zip(&xyz_fields) {
                let w = point[at[fi]];
                *v = w
                    .parse::<f64>()
                    .map_err(|_| err(path, format!("point {p}: '{w}' is not a number")))?;
            }
            xyz.push(slot);
        }
        Ok(xyz)
    }

    /// `DATA binary`: point after point, each its fields in order.
    fn xyz_binary(&self, path: &Path, data: &[u8]) -> Result<Vec<[f64; 3]>> {
        let (n, row) = (self.points, self.row_bytes());
        if data.len() < n * row {
            return Err(self.truncated(path, data.len(), n * row, "binary data"));
        }
        let off = self.starts(|f| f.size * f.count);
        Ok(self.gather(data, |p, fi| p * row + off[fi]))
    }

    /// `DATA binary_compressed`: the two sizes, then an LZF stream of the fields stored
    /// field-major (every point's value of field 0, then of field 1, ...).
    fn xyz_compressed(&self, path: &Path, data: &[u8]) -> Result<Vec<[f64; 3]>> {
        let (n, row) = (self.points, self.row_bytes());
        if data.len() < 8 {
            return Err(self.truncated(path, data.len(), 8, "binary_compressed sizes"));
        }
        let csize = u32::from_le_bytes(data[0..4].try_into().unwrap()) as usize;
        let raw_len = u32::from_le_bytes(data[4..8].try_into().unwrap()) as usize;
        if raw_len != n * row {
            return Err(err(
                path,
                format!("binary_compressed: {raw_len} uncompressed bytes, but {n} points of {row} bytes are {}", n * row),
            ));
        }
        let stream = &data[8..];
        if stream.len() < csize {
            return Err(self.truncated(path, stream.len(), csize, "compressed data"));
        }
        // LZF turns at most 3 bytes into 264 (its longest back-reference): a stream that claims
        // more is refused before its output is allocated.
        if raw_len > csize.saturating_mul(88).saturating_add(32) {
            return Err(err(
                path,
                format!(
                    "binary_compressed: {csize} LZF bytes cannot hold the {raw_len} bytes claimed"
                ),
            ));
        }
        let raw = lzf_decompress(&stream[..csize], raw_len).ok_or_else(|| {
            err(
                path,
                "binary_compressed: the LZF stream is corrupt or truncated",
            )
        })?;
        let start = self.starts(|f| n * f.size * f.count);
        let fields = &self.fields;
        Ok(self.gather(&raw, |p, fi| {
            start[fi] + p * fields[fi].size * fields[fi].count
        }))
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

#[cfg(test)]
mod tests {
    use super::super::read_frame;
    use super::super::tests::scene;
    use super::*;

    /// A COUNT whose bytes overflow `usize` (2^62 fields of 4 bytes): `row_bytes` multiplied
    /// past the end (a panic with overflow checks, wrapped-around offsets without). Found by a
    /// hand-made case while writing the fuzz targets: 10^6 runs of each PCD target did not
    /// reach it (docs/fuzzing.md).
    #[test]
    fn a_count_beyond_addressable_bytes_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        for (fields, counts) in [
            ("x y z rgb", "1 1 1 4611686018427387905"),
            ("rgb x y z", "4611686018427387904 1 1 1"),
        ] {
            for data in ["binary", "ascii", "binary_compressed"] {
                let p = dir.path().join("huge.pcd");
                let mut b = format!(
                    "FIELDS {fields}\nSIZE 4 4 4 4\nTYPE U F F F\nCOUNT {counts}\nWIDTH 2\nHEIGHT 2\nDATA {data}\n"
                )
                .into_bytes();
                b.extend([0u8; 64]);
                std::fs::write(&p, b).unwrap();
                let e = std::panic::catch_unwind(|| read_frame(&p))
                    .expect("no panic")
                    .expect_err("refused");
                assert!(
                    e.to_string().contains("more than this machine can address"),
                    "{e}"
                );
            }
        }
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
    fn the_real_kinect_frame_reads_with_its_intrinsics() {
        let p = &crate::test_util::shared_real("five_people.pcd");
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

    #[test]
    fn a_header_claiming_more_than_the_file_holds_is_refused_before_allocating() {
        let dir = tempfile::tempdir().unwrap();
        let head = |w: usize, h: usize, data: &str| {
            format!("VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {w}\nHEIGHT {h}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {}\nDATA {data}\n", w * h)
        };
        let cases = [
            (head(4_000_000, 480, "binary"), "claims a 4000000×480 frame"),
            (head(16_000, 16_000, "ascii") + "0 0 1\n", "cannot hold"),
            (head(4_000, 480, "binary"), "truncated"),
        ];
        for (k, (text, needle)) in cases.iter().enumerate() {
            let p = dir.path().join(format!("f{k}.pcd"));
            std::fs::write(&p, text).unwrap();
            let t = std::time::Instant::now();
            let e = read_frame(&p).unwrap_err().to_string();
            assert!(
                e.contains(needle) && e.contains(&format!("f{k}.pcd")),
                "{e}"
            );
            assert!(t.elapsed().as_secs_f64() < 1.0);
        }
        // binary_compressed: sizes that no LZF stream of that length can back.
        let mut b = head(640, 480, "binary_compressed").into_bytes();
        b.extend(10u32.to_le_bytes());
        b.extend((640u32 * 480 * 12).to_le_bytes());
        b.extend([0u8; 10]);
        let p = dir.path().join("lzf.pcd");
        std::fs::write(&p, b).unwrap();
        let e = read_frame(&p).unwrap_err().to_string();
        assert!(e.contains("cannot hold"), "{e}");
    }
}
