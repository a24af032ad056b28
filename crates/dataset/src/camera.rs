//! The one camera type of every stage: pinhole intrinsics, image size and the depth cap.

use serde::{Deserialize, Serialize};

/// Pinhole intrinsics in pixels (OpenCV convention, pixel centres at integer coordinates).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// Kinect-like intrinsics (fx = fy = 525 at 640×480), scaled to `width`×`height`.
    pub fn kinect(width: usize, height: usize) -> Self {
        let s = width as f64 / 640.0;
        let t = height as f64 / 480.0;
        Self {
            fx: 525.0 * s,
            fy: 525.0 * t,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
        }
    }

    /// The same camera at another resolution (pixel centres stay consistent).
    pub fn scaled(&self, from: (usize, usize), to: (usize, usize)) -> Self {
        let sx = to.0 as f64 / from.0 as f64;
        let sy = to.1 as f64 / from.1 as f64;
        Self {
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: (self.cx + 0.5) * sx - 0.5,
            cy: (self.cy + 0.5) * sy - 0.5,
        }
    }

    pub fn as_array(&self) -> [f64; 4] {
        [self.fx, self.fy, self.cx, self.cy]
    }

    /// Direction of the ray through pixel (`u` = column, `v` = row), scaled to z = 1.
    #[inline]
    pub fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        [(u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0]
    }

    /// The camera-frame point pixel (u, v) sees at depth `z` (metres).
    #[inline]
    pub fn back_project(&self, u: f64, v: f64, z: f64) -> [f64; 3] {
        let [x, y, _] = self.ray(u, v);
        [x * z, y * z, z]
    }

    /// Pixel (u, v) of a camera-frame point; `None` at or behind the camera plane.
    #[inline]
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        (p[2] > 1e-9).then(|| {
            [
                self.fx * p[0] / p[2] + self.cx,
                self.fy * p[1] / p[2] + self.cy,
            ]
        })
    }
}

/// A floor plane in the camera frame, `a x + b y + c z + d = 0` (PCL's convention: the
/// normal points up, i.e. against the camera's y).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundPlane(pub [f64; 4]);

impl GroundPlane {
    /// Height of a camera-frame point above the plane, metres.
    pub fn height(&self, p: [f64; 3]) -> f64 {
        let [a, b, c, d] = self.0;
        -(a * p[0] + b * p[1] + c * p[2] + d) / (a * a + b * b + c * c).sqrt()
    }

    /// Pixels of a depth image (0 = no reading) whose points stand `heights` (metres, lo..hi)
    /// above the plane and nearer than `max_depth`: a person mask for frames without labels,
    /// where nothing but people stands in that band. Also returns every pixel's height (NaN
    /// where there is no reading).
    pub fn standing_mask(
        &self,
        depth: &[f32],
        width: usize,
        k: &Intrinsics,
        heights: (f64, f64),
        max_depth: f64,
    ) -> (Vec<bool>, Vec<f64>) {
        let mut mask = vec![false; depth.len()];
        let mut h = vec![f64::NAN; depth.len()];
        for (i, &z) in depth.iter().enumerate() {
            if z > 0.0 {
                h[i] =
                    self.height(k.back_project((i % width) as f64, (i / width) as f64, z as f64));
                mask[i] = h[i] > heights.0 && h[i] < heights.1 && (z as f64) < max_depth;
            }
        }
        (mask, h)
    }
}

/// The one camera type of every stage: image size, pinhole intrinsics and the depth cap.
/// Serialised flat (`width`, `height`, `fx`, `fy`, `cx`, `cy`, `max_depth`), as set files
/// write it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    pub width: usize,
    pub height: usize,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Ideal depth where nothing is hit, and the cap for anything farther (thesis §3.2).
    pub max_depth: f32,
}

impl Default for Camera {
    /// Kinect v1: 640×480, fx = fy = 525, principal point at the image centre, 10 m cap.
    fn default() -> Self {
        Self::new(640, 480, Intrinsics::kinect(640, 480), 10.0)
    }
}

impl Camera {
    pub fn new(width: usize, height: usize, k: Intrinsics, max_depth: f32) -> Self {
        Self {
            width,
            height,
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            max_depth,
        }
    }

    pub fn intrinsics(&self) -> Intrinsics {
        Intrinsics {
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
        }
    }

    /// The same camera at another resolution (field of view kept).
    pub fn resized(&self, width: usize, height: usize) -> Self {
        let k = self
            .intrinsics()
            .scaled((self.width, self.height), (width, height));
        Self::new(width, height, k, self.max_depth)
    }

    pub fn pixels(&self) -> usize {
        self.width * self.height
    }

    /// The intrinsics in single precision, for the generator's per-pixel loops.
    pub fn pinhole32(&self) -> Pinhole32 {
        Pinhole32 {
            fx: self.fx as f32,
            fy: self.fy as f32,
            cx: self.cx as f32,
            cy: self.cy as f32,
        }
    }

    /// A depth camera's nominal factory camera by name (see [`Camera::PRESETS`]). Nominal: each
    /// unit differs by a few pixels; users with a calibrated camera pass its own intrinsics.
    pub fn preset(name: &str) -> crate::Result<Self> {
        let k = |fx, fy, cx, cy| Intrinsics { fx, fy, cx, cy };
        let (w, h, i) = match name {
            // The OpenNI / ROS default for the Kinect v1 depth camera; the thesis' camera.
            "kinect-v1" => (640, 480, k(525.0, 525.0, 319.5, 239.5)),
            // Kinect v2 (Kinect for Windows / Xbox One) depth: factory intrinsics read by
            // libfreenect2 from one device (OpenKinect/libfreenect2 issue #41: fx = fy = 365.40,
            // cx = 260.93, cy = 205.59; a second unit read 368.10 / 261.70 / 202.52).
            "kinect-v2" => (512, 424, k(365.4, 365.4, 260.9, 205.6)),
            // Azure Kinect DK, NFOV unbinned depth (640×576): fx ≈ fy ≈ 504 is the value device
            // calibrations commonly report; not checked against a device here. The SDK's 75°×65°
            // field of view is the hexagonal mask's extent, not a pinhole box. Principal point at
            // the nominal centre.
            "azure-kinect" => (640, 576, k(504.0, 504.0, 320.0, 288.0)),
            // Intel RealSense D435 depth at 640×480 (the 640×480 Z16 mode; its 848×480 mode
            // sees the full 87° but is not chosen here): one unit's `rs-enumerate-devices -c`
            // listing (realsenseai/realsense-ros issue #2788: fx = fy = 384.21, ppx = 319.48,
            // ppy = 236.35).
            "realsense-d435" => (640, 480, k(384.2, 384.2, 319.5, 236.4)),
            _ => {
                return Err(crate::Error::Unknown(format!(
                    "unknown camera preset '{name}' (known: {})",
                    Self::PRESETS.join(", ")
                )))
            }
        };
        Ok(Self::new(w, h, i, Self::default().max_depth))
    }

    /// Names [`Camera::preset`] knows.
    pub const PRESETS: [&'static str; 4] =
        ["kinect-v1", "kinect-v2", "azure-kinect", "realsense-d435"];
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_known_by_name_and_unknown_ones_list_the_known() {
        assert_eq!(Camera::preset("kinect-v1").unwrap(), Camera::default());
        for name in Camera::PRESETS {
            let c = Camera::preset(name).unwrap();
            // Principal point within a few pixels of the image centre, square pixels.
            assert!((c.cx - c.width as f64 / 2.0).abs() < 8.0, "{name}: {c:?}");
            assert!((c.cy - c.height as f64 / 2.0).abs() < 8.0, "{name}: {c:?}");
            assert_eq!(c.fx, c.fy, "{name}");
        }
        let e = Camera::preset("kinect-v3").unwrap_err().to_string();
        assert!(
            e.contains("kinect-v3") && e.contains("azure-kinect, realsense-d435"),
            "{e}"
        );
    }
}

/// [`Intrinsics`]' ray and projection in f32: the same formulas, for hot loops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole32 {
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
}

impl Pinhole32 {
    /// Direction of the ray through pixel (u, v), scaled to z = 1.
    #[inline]
    pub fn ray(&self, u: f32, v: f32) -> [f32; 3] {
        [(u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0]
    }

    /// Pixel (u, v) of a camera-frame point in front of the camera.
    #[inline]
    pub fn project(&self, p: [f32; 3]) -> [f32; 2] {
        [
            self.fx * p[0] / p[2] + self.cx,
            self.fy * p[1] / p[2] + self.cy,
        ]
    }
}
