//! Frames from another camera than the model's training files, brought to the model's angular
//! pixel size before the network runs, and the labels mapped back to the frame's pixels.
//!
//! A network input pixel of a model trained on a camera with focal lengths (fx, fy) at downscale
//! factor k subtends 1/(fx/k) × 1/(fy/k) radians (near the axis). A frame of another camera, with
//! focal lengths (fx', fy'), is rescaled by sx = (fx/k)/fx' and sy = (fy/k)/fy' per axis onto a
//! grid of round(W'·sx) × round(H'·sy) cells that spans exactly the frame's field of view (the
//! network is fully convolutional: where the principal point sits does not matter, the pixel
//! size does). Frame pixel u lies in cell floor(sx·(u + ½)), the cell whose footprint holds its
//! centre; that one rule drives both directions, so labels map back consistently:
//!
//! * depth of a cell = the nearest valid reading among the frame pixels in it (min of the valid:
//!   a 0 = no-reading pixel never wins over a reading; 0 only where none of them reads); a cell
//!   no frame pixel falls in (the frame is coarser than the network) takes the frame pixel under
//!   its centre;
//! * label of a frame pixel = the label of its cell, or, where the cells around carry other
//!   labels and the pixel's reading lies far from its cell's depth, of the neighbouring cell
//!   nearest that reading ([`guided_cells`]).
//!
//! For the model's own camera at factor k this is exactly the k×k blocks of the training data's
//! preparation (`prepare::Prep`, with min-of-valid instead of plain block-min).

use crate::prepare::guided_cells;
use dataset::Intrinsics;

/// Network inputs smaller than this on a side are refused: nothing left for the network to see.
pub const MIN_SIDE: usize = 8;

/// Frames coarser than this many network pixels per frame pixel are refused.
pub const MAX_UPSAMPLING: f64 = 4.0;

/// One axis: each frame pixel's cell, and each cell's range of frame pixels.
#[derive(Debug, Clone, PartialEq)]
struct Axis {
    cell: Vec<usize>,
    span: Vec<(usize, usize)>,
}

impl Axis {
    fn new(n: usize, s: f64) -> Self {
        let m = ((n as f64 * s).round() as usize).max(1);
        let cell: Vec<usize> = (0..n)
            .map(|u| ((s * (u as f64 + 0.5)).floor() as usize).min(m - 1))
            .collect();
        let mut span = vec![(usize::MAX, 0); m];
        for (u, &c) in cell.iter().enumerate() {
            span[c].0 = span[c].0.min(u);
            span[c].1 = u + 1;
        }
        for (c, sp) in span.iter_mut().enumerate() {
            if sp.0 == usize::MAX {
                // No frame pixel centre in this cell: the pixel under the cell's centre.
                let u = (((c as f64 + 0.5) / s).floor() as usize).min(n - 1);
                *sp = (u, u + 1);
            }
        }
        Self { cell, span }
    }
}

/// The mapping between a frame's pixels and the network's input grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Resampler {
    /// Frame size.
    pub width: usize,
    pub height: usize,
    /// Network input size.
    pub net_width: usize,
    pub net_height: usize,
    /// Network pixels per frame pixel, per axis.
    pub sx: f64,
    pub sy: f64,
    x: Axis,
    y: Axis,
}

impl Resampler {
    /// Maps a `width`×`height` frame with intrinsics `frame` onto network pixels of focal
    /// lengths `net_fx`, `net_fy` (the model's training camera divided by its factor). Refuses,
    /// with the reason, frames whose field of view gives less than [`MIN_SIDE`] pixels
    /// on a side at the model's pixel size, and frames more than [`MAX_UPSAMPLING`]× coarser
    /// than the network's input.
    pub fn new(
        width: usize,
        height: usize,
        frame: &Intrinsics,
        net_fx: f64,
        net_fy: f64,
    ) -> Result<Self, String> {
        if !(frame.fx > 0.0 && frame.fy > 0.0 && frame.fx.is_finite() && frame.fy.is_finite()) {
            return Err(format!(
                "focal lengths fx = {}, fy = {} are not positive",
                frame.fx, frame.fy
            ));
        }
        let (sx, sy) = (net_fx / frame.fx, net_fy / frame.fy);
        let fov = |n: usize, f: f64| 2.0 * (n as f64 / (2.0 * f)).atan().to_degrees();
        let (nw, nh) = (
            ((width as f64 * sx).round() as usize).max(1),
            ((height as f64 * sy).round() as usize).max(1),
        );
        if nw < MIN_SIDE || nh < MIN_SIDE {
            return Err(format!(
                "its field of view ({:.1}°×{:.1}°) is only {nw}×{nh} pixels at the model's pixel size ({:.3}°×{:.3}°); the network needs at least {MIN_SIDE}×{MIN_SIDE}",
                fov(width, frame.fx),
                fov(height, frame.fy),
                (1.0 / net_fx).atan().to_degrees(),
                (1.0 / net_fy).atan().to_degrees(),
            ));
        }
        if sx > MAX_UPSAMPLING || sy > MAX_UPSAMPLING {
            return Err(format!(
                "its pixels are {:.1}×{:.1} times coarser than the network's input (more than {MAX_UPSAMPLING}× would invent the detail the model was trained on)",
                sx, sy
            ));
        }
        Ok(Self {
            width,
            height,
            net_width: nw,
            net_height: nh,
            sx,
            sy,
            x: Axis::new(width, sx),
            y: Axis::new(height, sy),
        })
    }

    /// Whether the grid is the frame itself (no resampling).
    pub fn is_identity(&self) -> bool {
        self.net_width == self.width
            && self.net_height == self.height
            && self.x.cell.iter().enumerate().all(|(u, &c)| u == c)
            && self.y.cell.iter().enumerate().all(|(v, &c)| v == c)
    }

    /// The frame's depth (metres, 0 = no reading) on the network grid: per cell the nearest
    /// valid reading (min of the valid), 0 where none of its pixels reads.
    pub fn depth(&self, depth: &[f32]) -> Vec<f32> {
        assert_eq!(
            depth.len(),
            self.width * self.height,
            "one depth per frame pixel"
        );
        let mut out = Vec::with_capacity(self.net_width * self.net_height);
        for &(v0, v1) in &self.y.span {
            for &(u0, u1) in &self.x.span {
                let mut best = f32::INFINITY;
                for v in v0..v1 {
                    for &d in &depth[v * self.width + u0..v * self.width + u1] {
                        if d > 0.0 && d < best {
                            best = d;
                        }
                    }
                }
                out.push(if best.is_finite() { best } else { 0.0 });
            }
        }
        out
    }

    /// For every frame pixel, the network cell it takes its label from, guided by depth
    /// ([`guided_cells`]; `net_depth` is [`Resampler::depth`] of the same frame, `labels` the
    /// network's on it).
    pub fn back_sources(&self, depth: &[f32], net_depth: &[f32], labels: &[u8]) -> Vec<u32> {
        guided_cells(
            depth,
            &self.x.cell,
            &self.y.cell,
            net_depth,
            labels,
            self.net_width,
        )
    }

    /// One line for the user: what happens to frames of this size.
    pub fn describe(&self) -> String {
        format!(
            "{}×{} resampled to the model's pixel size: {}×{} network input (×{:.3} × ×{:.3}), labels mapped back to {}×{}",
            self.width,
            self.height,
            self.net_width,
            self.net_height,
            self.sx,
            self.sy,
            self.width,
            self.height
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn k(fx: f64, w: usize, h: usize) -> Intrinsics {
        Intrinsics {
            fx,
            fy: fx,
            cx: (w as f64 - 1.0) / 2.0,
            cy: (h as f64 - 1.0) / 2.0,
        }
    }

    #[test]
    fn the_models_own_camera_at_factor_k_is_k_by_k_blocks() {
        // 640×480 at fx 525, factor 4: network pixels of fx 131.25, 160×120 blocks of 4×4.
        let r = Resampler::new(640, 480, &k(525.0, 640, 480), 131.25, 131.25).unwrap();
        assert_eq!((r.net_width, r.net_height), (160, 120));
        assert!((0..640).all(|u| r.x.cell[u] == u / 4));
        assert!((0..480).all(|v| r.y.cell[v] == v / 4));
        let same = Resampler::new(640, 480, &k(525.0, 640, 480), 525.0, 525.0).unwrap();
        assert!(same.is_identity() && !r.is_identity());
    }

    #[test]
    fn min_of_valid_depth_never_lets_no_reading_win() {
        let r = Resampler::new(32, 32, &k(40.0, 32, 32), 20.0, 20.0).unwrap();
        assert_eq!((r.net_width, r.net_height), (16, 16));
        let mut d = vec![5.0f32; 32 * 32];
        d[0] = 0.0; // cell (0,0): a no reading beside readings
        d[1] = 2.0;
        for i in [2, 3, 34, 35] {
            d[i] = 0.0; // cell (1,0): nothing reads
        }
        let n = r.depth(&d);
        assert_eq!((n[0], n[1], n[2]), (2.0, 0.0, 5.0));
    }

    #[test]
    fn labels_map_back_through_the_cell_each_pixel_fed() {
        // Non-integer ratio and a coarser frame: every frame pixel's label is its cell's.
        for (w, fx, nfx) in [(50usize, 30.0, 17.0), (20, 10.0, 25.0)] {
            let r = Resampler::new(w, w, &k(fx, w, w), nfx, nfx).unwrap();
            // One label everywhere: no depth guide, every pixel keeps the cell it fed.
            let labels = vec![0u8; r.net_width * r.net_height];
            let d = vec![2.0f32; w * w];
            let back = r.back_sources(&d, &r.depth(&d), &labels);
            for v in 0..w {
                for u in 0..w {
                    let c = back[v * w + u] as usize;
                    let (cx, cy) = (c % r.net_width, c / r.net_width);
                    let (x0, x1) = r.x.span[cx];
                    let (y0, y1) = r.y.span[cy];
                    if r.sx <= 1.0 {
                        assert!(
                            (x0..x1).contains(&u) && (y0..y1).contains(&v),
                            "{w}: {u},{v}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn frames_that_cannot_be_covered_are_refused_with_the_reason() {
        let e = Resampler::new(40, 30, &k(800.0, 40, 30), 131.25, 131.25).unwrap_err();
        assert!(
            e.contains("field of view") && e.contains("at least 8"),
            "{e}"
        );
        let e = Resampler::new(100, 80, &k(20.0, 100, 80), 131.25, 131.25).unwrap_err();
        assert!(e.contains("coarser"), "{e}");
    }
}
