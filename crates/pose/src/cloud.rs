//! Back-projection of a labelled depth image into one point cloud per body part (thesis §5.1,
//! eqs 5.1–5.2), with the §5.1 trim of points at or near the depth threshold.
//!
//! The thesis writes eqs 5.1–5.2 with (h, w) = (row, column) and swaps the roles of x and y;
//! this crate follows the data contract's OpenCV frame instead: x right, y down, z forward,
//! pixel (u, v) = (column, row), pixel centres at integer coordinates.

use dataset::{Intrinsics, NUM_CLASSES, NUM_PARTS};
use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Camera-frame point (metres) seen by pixel (`u` = column, `v` = row) at depth `z` (metres).
///
/// ```
/// let k = dataset::Intrinsics { fx: 500.0, fy: 500.0, cx: 320.0, cy: 240.0 };
/// let p = pose::cloud::back_project(&k, 420.0, 240.0, 2.0);
/// assert_eq!(p, glam::DVec3::new(0.4, 0.0, 2.0));
/// ```
pub fn back_project(k: &Intrinsics, u: f64, v: f64, z: f64) -> DVec3 {
    DVec3::from(k.back_project(u, v, z))
}

/// Pixel (u, v) of a camera-frame point; `None` at or behind the camera plane.
pub fn project(k: &Intrinsics, p: DVec3) -> Option<(f64, f64)> {
    k.project(p.to_array()).map(|[u, v]| (u, v))
}

/// Which depths count as a surface.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CloudParams {
    /// Points with depth ≥ `max_depth - trim_margin` are dropped (§5.1: mask pixels that spill
    /// past the person onto the background read the threshold depth).
    pub trim_margin: f32,
    /// Points closer than this are dropped (no sensor sees them; guards against zeros).
    pub min_depth: f32,
}

impl Default for CloudParams {
    fn default() -> Self {
        Self {
            trim_margin: 0.25,
            min_depth: 0.05,
        }
    }
}

/// One depth image and its mask, row-major, `width × height` each.
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a> {
    pub width: usize,
    pub height: usize,
    /// Metres; `max_depth` where nothing was hit.
    pub depth: &'a [f32],
    /// Class id 0..=12 per pixel (ground truth or predicted).
    pub label: &'a [u8],
}

/// The labelled cloud of one frame, split by part: `parts[k - 1]` holds class k's points.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PartClouds {
    pub parts: Vec<Vec<DVec3>>,
    /// Per part, labelled pixels dropped by the depth trim.
    pub trimmed: [usize; NUM_PARTS],
}

impl PartClouds {
    /// Points of class `class` (1..=12).
    pub fn part(&self, class: u8) -> &[DVec3] {
        &self.parts[class as usize - 1]
    }

    /// Every kept point with its class, for export.
    pub fn labelled(&self) -> impl Iterator<Item = (u8, DVec3)> + '_ {
        self.parts
            .iter()
            .enumerate()
            .flat_map(|(k, ps)| ps.iter().map(move |&p| (k as u8 + 1, p)))
    }

    pub fn len(&self) -> usize {
        self.parts.iter().map(Vec::len).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Back-projects every pixel labelled 1..=12 whose depth passes the trim.
///
/// `context` names the frame in errors (e.g. "pred.h5 sample 3"). Fails when depth or mask do
/// not hold `width × height` values or a label is not a class id.
pub fn part_clouds(
    frame: &Frame,
    k: &Intrinsics,
    max_depth: f32,
    params: &CloudParams,
    context: &str,
) -> Result<PartClouds> {
    part_clouds_of(frame, k, max_depth, params, context, 0..frame.label.len())
}

/// [`part_clouds`] of the pixels `pixels` alone (one person of a frame), in their order.
pub fn part_clouds_of(
    frame: &Frame,
    k: &Intrinsics,
    max_depth: f32,
    params: &CloudParams,
    context: &str,
    pixels: impl IntoIterator<Item = usize>,
) -> Result<PartClouds> {
    let n = frame.width * frame.height;
    if frame.depth.len() != n || frame.label.len() != n {
        return Err(Error::input(
            context,
            format!(
                "depth has {} values and the mask {}, but the image is {}×{} ({n} pixels)",
                frame.depth.len(),
                frame.label.len(),
                frame.width,
                frame.height
            ),
        ));
    }
    let far = max_depth - params.trim_margin;
    let mut out = PartClouds {
        parts: vec![Vec::new(); NUM_PARTS],
        trimmed: [0; NUM_PARTS],
    };
    for i in pixels {
        let (z, c) = (frame.depth[i], frame.label[i]);
        if c == 0 {
            continue;
        }
        if c as usize >= NUM_CLASSES {
            let (u, v) = (i % frame.width, i / frame.width);
            return Err(Error::input(
                context,
                format!("label {c} at pixel (u={u}, v={v}) is not a class id (0..=12)"),
            ));
        }
        let slot = c as usize - 1;
        // NaN fails both comparisons and is trimmed too.
        if !(z < far && z > params.min_depth) {
            out.trimmed[slot] += 1;
            continue;
        }
        let (u, v) = ((i % frame.width) as f64, (i / frame.width) as f64);
        out.parts[slot].push(back_project(k, u, v, z as f64));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_at_known_depth_back_projects_to_that_plane() {
        let (w, h) = (64, 48);
        let k = Intrinsics::kinect(w, h);
        // A fronto-parallel plane at 2.5 m over the whole image, labelled torso_left.
        let depth = vec![2.5f32; w * h];
        let label = vec![3u8; w * h];
        let c = part_clouds(
            &Frame {
                width: w,
                height: h,
                depth: &depth,
                label: &label,
            },
            &k,
            10.0,
            &CloudParams::default(),
            "t",
        )
        .unwrap();
        let ps = c.part(3);
        assert_eq!(ps.len(), w * h);
        assert!(ps.iter().all(|p| (p.z - 2.5).abs() < 1e-9));
        // Its extent is the frustum's at 2.5 m: x from -cx·z/fx to (w-1-cx)·z/fx.
        let xmax = ps.iter().map(|p| p.x).fold(f64::MIN, f64::max);
        assert!((xmax - (w as f64 - 1.0 - k.cx) * 2.5 / k.fx).abs() < 1e-9);
        // Every point re-projects onto its pixel.
        for (i, p) in ps.iter().enumerate() {
            let (u, v) = project(&k, *p).unwrap();
            assert!((u - (i % w) as f64).abs() < 1e-9 && (v - (i / w) as f64).abs() < 1e-9);
        }
    }

    #[test]
    fn tilted_plane_stays_a_plane() {
        // Plane n·X = d seen by the camera: the ray through (u, v) meets it at z = d / (n·ray).
        let (w, h) = (40, 30);
        let k = Intrinsics::kinect(w, h);
        let (n, d) = (DVec3::new(0.3, -0.2, 1.0).normalize(), 2.5);
        let depth: Vec<f32> = (0..w * h)
            .map(|i| {
                let ray = DVec3::new(
                    ((i % w) as f64 - k.cx) / k.fx,
                    ((i / w) as f64 - k.cy) / k.fy,
                    1.0,
                );
                (d / n.dot(ray)) as f32
            })
            .collect();
        let label = vec![9u8; w * h];
        let c = part_clouds(
            &Frame {
                width: w,
                height: h,
                depth: &depth,
                label: &label,
            },
            &k,
            10.0,
            &CloudParams::default(),
            "t",
        )
        .unwrap();
        // f32 depth limits agreement to ~0.2 µm at 2.5 m.
        let off = c
            .part(9)
            .iter()
            .map(|p| (p.dot(n) - d).abs())
            .fold(0.0, f64::max);
        assert!(off < 1e-5, "max off-plane distance {off} m");
        // PCA finds the plane: its least-variance direction is the normal.
        let fit = crate::fit::fit_points(c.part(9), &crate::fit::FitParams::plain()).unwrap();
        assert!(crate::score::axis_angle_deg(fit.eigenvectors[2], n).unwrap() < 0.01);
    }

    #[test]
    fn threshold_depth_background_and_bad_labels() {
        let (w, h) = (4, 2);
        let k = Intrinsics::kinect(w, h);
        let depth = [2.0, 10.0, 9.9, f32::NAN, 2.0, 2.0, 0.0, 3.0];
        let label = [5u8, 5, 5, 5, 0, 6, 6, 6];
        let c = part_clouds(
            &Frame {
                width: w,
                height: h,
                depth: &depth,
                label: &label,
            },
            &k,
            10.0,
            &CloudParams::default(),
            "t",
        )
        .unwrap();
        assert_eq!((c.part(5).len(), c.trimmed[4]), (1, 3));
        assert_eq!((c.part(6).len(), c.trimmed[5]), (2, 1));
        let bad = [5u8, 13, 0, 0, 0, 0, 0, 0];
        let e = part_clouds(
            &Frame {
                width: w,
                height: h,
                depth: &depth,
                label: &bad,
            },
            &k,
            10.0,
            &CloudParams::default(),
            "x.h5 sample 0",
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("x.h5 sample 0") && e.to_string().contains("label 13"),
            "{e}"
        );
    }

    #[test]
    fn mask_and_depth_of_different_sizes_are_refused() {
        let k = Intrinsics::kinect(4, 4);
        let e = part_clouds(
            &Frame {
                width: 4,
                height: 4,
                depth: &[2.0; 16],
                label: &[1; 12],
            },
            &k,
            10.0,
            &CloudParams::default(),
            "pred.h5 sample 2",
        )
        .unwrap_err();
        let s = e.to_string();
        assert!(
            s.contains("pred.h5 sample 2") && s.contains("16") && s.contains("12"),
            "{s}"
        );
    }
}
