//! A frame's way into the network and back, the same in training and at inference.
//!
//! In: optional downscaling by an integer factor `k` ([`Prep`]: block-min for depth, i.e. the
//! nearest surface of each k×k block, and the label of that same pixel, so depth and label stay
//! consistent), then [`Normalisation`]. Both are stored in the checkpoint's config, so inference
//! prepares images exactly as training did. (Frames of other cameras are first put on the
//! network's grid by [`crate::resample`].)
//!
//! Back: each frame pixel takes the label of a network cell, its own or, where its reading lies
//! far from what its cell saw, the neighbour nearest its depth ([`guided_cells`],
//! [`depth_guided_sources`]); then a pixel without a reading loses its label ([`clear_holes`]).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// How far (metres) a pixel's reading may lie from its cell's nearest surface and still take
/// that cell's label when labels are mapped back by depth ([`guided_cells`]).
pub const GUIDE_DEPTH_M: f32 = 0.1;

/// Affine depth normalisation `x = (clamp(d, 0, max_depth) - offset) / divisor`.
///
/// The default ([`Normalisation::from_max_depth`]) maps the background (`max_depth`, 10 m) to 0
/// and nearer surfaces to positive values (2 m -> 1.6), so the zero padding of every convolution
/// and of size rounding looks exactly like "nothing there".
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Normalisation {
    pub max_depth: f32,
    pub offset: f32,
    pub divisor: f32,
}

impl Normalisation {
    /// Background 0, camera plane 2: `x = (max_depth - d) / (max_depth / 2)`.
    pub fn from_max_depth(max_depth: f32) -> Self {
        Self {
            max_depth,
            offset: max_depth,
            divisor: -max_depth / 2.0,
        }
    }

    /// The network input of a pixel without a reading (depth 0): a value no depth maps to
    /// (depths give [0, 2]), the same for generated and real frames.
    pub const NO_READING: f32 = -1.0;

    #[inline]
    pub fn apply(&self, d: f32) -> f32 {
        if d == 0.0 {
            return Self::NO_READING;
        }
        let d = if d.is_finite() {
            d.clamp(0.0, self.max_depth)
        } else {
            self.max_depth
        };
        (d - self.offset) / self.divisor
    }
}

/// Integer downscaling factor of a `--scale` value (0.25 -> 4). Only 1/k scales are allowed.
pub fn scale_factor(scale: f32) -> Result<usize> {
    if !(scale > 0.0 && scale <= 1.0) {
        return Err(Error::Invalid(format!(
            "input scale {scale}: must be in (0, 1]"
        )));
    }
    let k = (1.0 / scale).round();
    if ((1.0 / scale) - k).abs() > 1e-3 {
        return Err(Error::Invalid(format!(
            "input scale {scale}: must be 1/k for an integer k (1, 0.5, 0.25, ...)"
        )));
    }
    Ok(k as usize)
}

/// Image preparation shared by training, evaluation and inference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prep {
    /// Downscaling factor (1 = full resolution).
    pub factor: usize,
    pub norm: Normalisation,
}

impl Prep {
    /// Network input size for a file of `width`×`height`.
    pub fn size(&self, width: usize, height: usize) -> (usize, usize) {
        (width / self.factor, height / self.factor)
    }

    /// Per `k×k` block (row-major, `w/k × h/k`), the index in `depth` of its nearest reading:
    /// the pixel the network sees for the block, and whose label it learns. A hole (0) never
    /// wins over a reading; a block with none gives its first pixel.
    pub fn nearest_in_blocks(&self, depth: &[f32], width: usize, height: usize) -> Vec<usize> {
        let k = self.factor;
        let (w, h) = self.size(width, height);
        let mut out = Vec::with_capacity(w * h);
        for r in 0..h {
            for c in 0..w {
                let mut best = (f32::INFINITY, (r * k) * width + c * k);
                for dy in 0..k {
                    let row = (r * k + dy) * width + c * k;
                    for dx in 0..k {
                        let d = depth[row + dx];
                        if d > 0.0 && d < best.0 {
                            best = (d, row + dx);
                        }
                    }
                }
                out.push(best.1);
            }
        }
        out
    }

    /// Downscales one image (the nearest reading of each block and the label of that pixel; a
    /// block with no reading at all stays 0, "no reading") and normalises the depth.
    /// Returns the normalised input and the labels, both `w/k × h/k`.
    pub fn image(
        &self,
        depth: &[f32],
        label: Option<&[u8]>,
        width: usize,
        height: usize,
    ) -> (Vec<f32>, Vec<u8>) {
        let nearest = self.nearest_in_blocks(depth, width, height);
        let x = nearest.iter().map(|&i| self.norm.apply(depth[i])).collect();
        let y = label.map_or_else(Vec::new, |l| nearest.iter().map(|&i| l[i]).collect());
        (x, y)
    }
}

/// Nearest-neighbour upsampling of a `w×h` map (with `planes` planes) by `k` to `width×height`.
pub fn upsample_nearest<T: Copy>(
    v: &[T],
    planes: usize,
    w: usize,
    h: usize,
    k: usize,
    width: usize,
    height: usize,
) -> Vec<T> {
    if k == 1 && w == width && h == height {
        return v.to_vec();
    }
    let mut out = Vec::with_capacity(planes * width * height);
    for p in 0..planes {
        let plane = &v[p * w * h..(p + 1) * w * h];
        for r in 0..height {
            let sr = (r / k).min(h - 1);
            for c in 0..width {
                out.push(plane[sr * w + (c / k).min(w - 1)]);
            }
        }
    }
    out
}

/// For every pixel of a `width×height` depth image, the index of the `w×h` network cell whose
/// label and scores it takes when a prediction made on `k×k` blocks (the network's `labels`,
/// one per cell; `nearest`, each block's pixel from [`Prep::nearest_in_blocks`]) is brought
/// back to full size ([`guided_cells`]: its own block, unless the labels around differ and its
/// reading lies more than [`GUIDE_DEPTH_M`] from that block's
/// nearest surface).
#[allow(clippy::too_many_arguments)]
pub fn depth_guided_sources(
    depth: &[f32],
    nearest: &[usize],
    labels: &[u8],
    w: usize,
    h: usize,
    k: usize,
    width: usize,
    height: usize,
) -> Vec<u32> {
    let cells = |n: usize, m: usize| -> Vec<usize> { (0..n).map(|u| (u / k).min(m - 1)).collect() };
    let (cx, cy) = (cells(width, w), cells(height, h));
    // Each block's nearest reading (0: none).
    let near: Vec<f32> = nearest
        .iter()
        .map(|&i| if depth[i] > 0.0 { depth[i] } else { 0.0 })
        .collect();
    guided_cells(depth, &cx, &cy, &near, labels, w)
}

/// `planes` planes of a `cells`-cell map gathered at `sources` (one cell index per output
/// pixel, from [`depth_guided_sources`]).
pub fn gather_cells<T: Copy>(v: &[T], planes: usize, cells: usize, sources: &[u32]) -> Vec<T> {
    let mut out = Vec::with_capacity(planes * sources.len());
    for p in 0..planes {
        let plane = &v[p * cells..(p + 1) * cells];
        out.extend(sources.iter().map(|&s| plane[s as usize]));
    }
    out
}

/// For every frame pixel (row-major, `cell_x.len()` wide), the index of the network cell
/// whose label and scores it takes: its own cell (`cell_y[v]·net_width + cell_x[u]`), unless
/// the cells around it carry other `labels` (the network's, one per cell) and its reading
/// lies more than [`GUIDE_DEPTH_M`] from its own cell's depth `near` (the nearest
/// surface in it, which is what the network labelled); then the cell among its own and the 8
/// around it whose depth lies closest to the reading (its own on a tie, then one beside it
/// before one across a corner). At a person's outline the wall or floor pixels of a cell
/// behind the person would otherwise all take the person's label. Pixels without a reading,
/// and cells without one, keep their own.
pub fn guided_cells(
    depth: &[f32],
    cell_x: &[usize],
    cell_y: &[usize],
    near: &[f32],
    labels: &[u8],
    net_width: usize,
) -> Vec<u32> {
    let (width, nw, nh) = (cell_x.len(), net_width, near.len() / net_width.max(1));
    let around = |r: usize, c: usize| {
        let (rows, cols) = (
            r.saturating_sub(1)..(r + 2).min(nh),
            c.saturating_sub(1)..(c + 2).min(nw),
        );
        rows.flat_map(move |nr| cols.clone().map(move |nc| (nr, nc)))
    };
    // First every pixel's own cell, as nearest upsampling has it.
    let mut out = Vec::with_capacity(depth.len());
    for &br in cell_y {
        out.extend(cell_x.iter().map(|&bc| (br * nw + bc) as u32));
    }
    // Each cell's frame pixels (the axes' cells only grow with the pixel index).
    let spans = |cells: &[usize], m: usize| {
        let mut s = vec![(usize::MAX, 0usize); m];
        for (u, &c) in cells.iter().enumerate() {
            s[c] = (s[c].0.min(u), u + 1);
        }
        s
    };
    let (sx, sy) = (spans(cell_x, nw), spans(cell_y, nh));
    let tau = GUIDE_DEPTH_M;
    // Only cells with another label around them can hand a pixel a different one (a far
    // floor's cells, which span more depth than the guide, keep theirs).
    for b in 0..nw * nh {
        let (br, bc) = (b / nw, b % nw);
        if near[b] == 0.0 || around(br, bc).all(|(r, c)| labels[r * nw + c] == labels[b]) {
            continue;
        }
        for v in sy[br].0..sy[br].1 {
            for u in sx[bc].0..sx[bc].1 {
                let d = depth[v * width + u];
                let gap = (near[b] - d).abs();
                if d <= 0.0 || gap <= tau {
                    continue;
                }
                let mut best = (gap, 0);
                for (nr, nc) in around(br, bc) {
                    let c = nr * nw + nc;
                    let key = ((near[c] - d).abs(), nr.abs_diff(br) + nc.abs_diff(bc));
                    if near[c] > 0.0 && key < best {
                        (best, out[v * width + u]) = (key, c as u32);
                    }
                }
            }
        }
    }
    out
}

/// No reading, no label: a pixel without depth is no point of any person.
pub fn clear_holes(labels: &mut [u8], depth: &[f32]) {
    for (l, &d) in labels.iter_mut().zip(depth) {
        if d == 0.0 {
            *l = 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_guided_upsampling_keeps_the_wall_behind_an_outline_off_the_person() {
        // 12×8 pixels, 3×2 cells: the person (2 m) fills columns 0–5, the wall (5 m) the rest.
        let (width, height, k) = (12, 8, 4);
        let mut depth: Vec<f32> = (0..width * height)
            .map(|i| if i % width < 6 { 2.0 } else { 5.0 })
            .collect();
        depth[6] = 0.0;
        // Labels (person 3, wall 0) of the 3×2 cells.
        let cells = [3u8, 3, 0, 3, 3, 0];
        let prep = Prep {
            factor: k,
            norm: Normalisation::from_max_depth(10.0),
        };
        let nearest = prep.nearest_in_blocks(&depth, width, height);
        let src = depth_guided_sources(&depth, &nearest, &cells, 3, 2, k, width, height);
        let nearest = |i: usize| ((i / width) / k) * 3 + (i % width) / k;
        for (i, &s) in src.iter().enumerate() {
            let want = if i % width >= 6 && depth[i] > 0.0 {
                // Columns 6 and 7 lie in the person's cell; the wall's is the next one over.
                ((i / width) / k) * 3 + 2
            } else {
                nearest(i)
            };
            assert_eq!(s as usize, want, "pixel {i}");
        }
        let labels = gather_cells(&cells, 1, 6, &src);
        assert_eq!(&labels[..width], &[3, 3, 3, 3, 3, 3, 3, 0, 0, 0, 0, 0]);
    }

    #[test]
    fn downscale_keeps_the_nearest_surface_and_its_label() {
        let prep = Prep {
            factor: 2,
            norm: Normalisation::from_max_depth(10.0),
        };
        // 4×2 image: two 2×2 blocks.
        let depth = [10.0, 3.0, 10.0, 10.0, 2.0, 10.0, 10.0, 10.0];
        let label = [0, 5, 0, 0, 7, 0, 0, 0];
        let (x, y) = prep.image(&depth, Some(&label), 4, 2);
        assert_eq!(y, vec![7, 0]);
        assert!((x[0] - 1.6).abs() < 1e-6 && x[1] == 0.0, "{x:?}");
        assert_eq!(
            upsample_nearest(&y, 1, 2, 1, 2, 4, 2),
            vec![7, 7, 0, 0, 7, 7, 0, 0]
        );
    }

    #[test]
    fn scales_must_be_reciprocal_integers() {
        assert_eq!(scale_factor(0.25).unwrap(), 4);
        assert_eq!(scale_factor(1.0).unwrap(), 1);
        assert!(scale_factor(0.3).is_err());
        assert!(scale_factor(0.0).is_err());
    }
}
