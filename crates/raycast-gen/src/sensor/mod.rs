//! Sensor models: what a depth camera delivers for the ideal frame the ray caster saw.
//!
//! `ideal` is the ray caster's exact z-depth (`max_depth` where nothing is hit). Every other
//! sensor writes 0 where the device gives no reading (out of range, shadowed, grazing, torn
//! edges). Labels always stay the true class of what the pixel's ray hit, so a net can be
//! trained to label pixels whose input reads 0.
//!
//! Sensor noise is drawn from the sample's own RNG after everything else the sample draws, and
//! a fixed number of words per pixel, so samples stay independent of threads, shards and resume.

pub mod kinect;
pub mod tof;

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::render::{render, render_normals, Frame, Scene};
use dataset::Camera;

/// Which device a set is seen through.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensorKind {
    /// The ray caster's exact z-depth, as sets 1–4 have always had.
    #[default]
    Ideal,
    /// Structured light with a projector 7.5 cm beside the camera (Kinect v1, PrimeSense).
    KinectV1,
    /// Amplitude-modulated time of flight (Kinect v2, Azure Kinect).
    Tof,
}

impl std::str::FromStr for SensorKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "ideal" => Ok(SensorKind::Ideal),
            "kinect-v1" => Ok(SensorKind::KinectV1),
            "tof" => Ok(SensorKind::Tof),
            _ => Err(Error::Invalid(format!(
                "unknown sensor '{s}': the sensors are ideal, kinect-v1 and tof"
            ))),
        }
    }
}

/// Overrides of a sensor model's defaults; every field is optional and each model documents
/// (and cites) its own defaults. Fields a model does not use are ignored.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorParams {
    /// Nearest depth with a reading, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_range_m: Option<f32>,
    /// Farthest depth with a reading, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_range_m: Option<f32>,
    /// Multiplies the model's axial noise σ (0: no noise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_scale: Option<f32>,
    /// σ of the lateral jitter, pixels (0: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lateral_jitter_px: Option<f32>,
    /// Projector–camera baseline along +x, metres (structured light).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub baseline_m: Option<f32>,
    /// Disparity quantisation step in native pixels (structured light; 0: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disparity_step_px: Option<f32>,
    /// Image width the device measures disparity at (its native pixels).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub native_width: Option<f32>,
    /// Whether the projector's shadow removes readings (structured light).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shadows: Option<bool>,
    /// Incidence angle where readings start to drop out, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grazing_start_deg: Option<f32>,
    /// Incidence angle beyond which there is never a reading, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grazing_end_deg: Option<f32>,
    /// Depth jump to a neighbour that makes a pixel an edge pixel, as a fraction of its depth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edge_jump: Option<f32>,
    /// Chance that an edge pixel loses its reading (structured light).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edge_dropout: Option<f32>,
    /// Chance that an edge pixel becomes a flying pixel (time of flight).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flying_pixel_share: Option<f32>,
    /// Share of frames with a no-reading band along the image edges (depth registered to the
    /// colour camera leaves one, as OpenNI's registered frames have).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub border_share: Option<f32>,
    /// Widest such band on each side (drawn per side in 0..max), native pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub border_max_px: Option<f32>,
}

impl SensorParams {
    /// Checks the overrides are finite and within their ranges.
    pub fn validate(&self) -> Result<()> {
        self.check().map_err(Error::Invalid)
    }

    /// [`SensorParams::validate`]'s findings, as a line a set's check can quote.
    pub(crate) fn check(&self) -> std::result::Result<(), String> {
        let non_neg = [
            ("min_range_m", self.min_range_m),
            ("max_range_m", self.max_range_m),
            ("noise_scale", self.noise_scale),
            ("lateral_jitter_px", self.lateral_jitter_px),
            ("disparity_step_px", self.disparity_step_px),
            ("grazing_start_deg", self.grazing_start_deg),
            ("grazing_end_deg", self.grazing_end_deg),
            ("edge_jump", self.edge_jump),
            ("border_max_px", self.border_max_px),
        ];
        for (name, v) in non_neg {
            if let Some(v) = v {
                if !v.is_finite() || v < 0.0 {
                    return Err(format!(
                        "sensor_params.{name} must be finite and not negative, got {v}"
                    ));
                }
            }
        }
        for (name, v) in [
            ("baseline_m", self.baseline_m),
            ("native_width", self.native_width),
        ] {
            if let Some(v) = v {
                if !v.is_finite() || v <= 0.0 {
                    return Err(format!("sensor_params.{name} must be positive, got {v}"));
                }
            }
        }
        for (name, v) in [
            ("edge_dropout", self.edge_dropout),
            ("flying_pixel_share", self.flying_pixel_share),
            ("border_share", self.border_share),
        ] {
            if let Some(v) = v {
                if !(0.0..=1.0).contains(&v) {
                    return Err(format!("sensor_params.{name} must lie in [0, 1], got {v}"));
                }
            }
        }
        if let (Some(a), Some(b)) = (self.min_range_m, self.max_range_m) {
            if a >= b {
                return Err(format!(
                    "sensor_params: min_range_m {a} is not below max_range_m {b}"
                ));
            }
        }
        if let (Some(a), Some(b)) = (self.grazing_start_deg, self.grazing_end_deg) {
            if a > b || b > 90.0 {
                return Err(format!(
                    "sensor_params: grazing angles [{a}, {b}] must be ordered within 90°"
                ));
            }
        }
        Ok(())
    }
}

/// Renders `scene` as `kind` delivers it. `ideal` is exactly `render`.
pub fn capture(
    scene: &Scene,
    cam: &Camera,
    kind: SensorKind,
    params: &SensorParams,
    rng: &mut impl Rng,
) -> Result<Frame> {
    let merged = |defaults: SensorParams| -> Result<SensorParams> {
        let p = defaults.overridden_by(params);
        p.validate()?;
        Ok(p)
    };
    Ok(match kind {
        SensorKind::Ideal => render(scene, cam),
        SensorKind::KinectV1 => {
            let p = merged(kinect::defaults())?;
            let (mut f, normals) = render_normals(scene, cam);
            kinect::apply(&mut f, &normals, scene, cam, &p, rng);
            no_reading_border(&mut f, &p, rng);
            f
        }
        SensorKind::Tof => {
            let p = merged(tof::defaults())?;
            let (mut f, normals) = render_normals(scene, cam);
            tof::apply(&mut f, &normals, cam, &p, rng);
            no_reading_border(&mut f, &p, rng);
            f
        }
    })
}

impl SensorParams {
    /// These parameters with every field `o` sets replaced.
    pub fn overridden_by(&self, o: &SensorParams) -> SensorParams {
        SensorParams {
            min_range_m: o.min_range_m.or(self.min_range_m),
            max_range_m: o.max_range_m.or(self.max_range_m),
            noise_scale: o.noise_scale.or(self.noise_scale),
            lateral_jitter_px: o.lateral_jitter_px.or(self.lateral_jitter_px),
            baseline_m: o.baseline_m.or(self.baseline_m),
            disparity_step_px: o.disparity_step_px.or(self.disparity_step_px),
            native_width: o.native_width.or(self.native_width),
            shadows: o.shadows.or(self.shadows),
            grazing_start_deg: o.grazing_start_deg.or(self.grazing_start_deg),
            grazing_end_deg: o.grazing_end_deg.or(self.grazing_end_deg),
            edge_jump: o.edge_jump.or(self.edge_jump),
            edge_dropout: o.edge_dropout.or(self.edge_dropout),
            flying_pixel_share: o.flying_pixel_share.or(self.flying_pixel_share),
            border_share: o.border_share.or(self.border_share),
            border_max_px: o.border_max_px.or(self.border_max_px),
        }
    }
}

/// Blanks a band along each image edge in a `border_share` of frames, each side's width drawn
/// in 0..`border_max_px` native pixels (drawn after the sensor's own words).
fn no_reading_border(f: &mut Frame, p: &SensorParams, rng: &mut impl Rng) {
    let (Some(share), Some(max)) = (p.border_share, p.border_max_px) else {
        return;
    };
    if share <= 0.0 || rng.random::<f32>() >= share {
        return;
    }
    let (w, h) = (f.width, f.height);
    let px = max * w as f32 / p.native_width.unwrap_or(w as f32);
    let mut side = |n: usize| ((rng.random::<f32>() * px) as usize).min(n / 4);
    let (left, right, top, bottom) = (side(w), side(w), side(h), side(h));
    for (y, row) in f.depth.chunks_exact_mut(w).enumerate() {
        if y < top || y >= h - bottom {
            row.fill(0.0);
        } else {
            row[..left].fill(0.0);
            row[w - right..].fill(0.0);
        }
    }
}

/// Random words for a frame: two u64 per pixel, from a stream seeded by the sample's.
pub(crate) fn noise_words(rng: &mut impl Rng, pixels: usize) -> Vec<u64> {
    // One draw from the sample's stream seeds a SplitMix64 for the frame: sensor noise needs
    // no cryptographic stream, and ChaCha8 for 600k words was 3 % of a room sample.
    let mut s = dataset::stats::SplitMix64::new(rng.random());
    (0..2 * pixels).map(|_| s.next_u64()).collect()
}

/// A uniform in [0, 1) from 16 bits.
#[inline]
pub(crate) fn unit16(bits: u64) -> f32 {
    (bits & 0xFFFF) as f32 * (1.0 / 65536.0)
}

/// A standard normal deviate from one u64: the sum of four 16-bit uniforms (Irwin–Hall, n = 4),
/// centred and scaled to unit variance. Its variance is exact and its tails stop at ±3.46 σ,
/// which is enough for sensor noise and several times cheaper than Box–Muller per pixel.
#[inline]
pub(crate) fn normal(bits: u64) -> f32 {
    let s = unit16(bits) + unit16(bits >> 16) + unit16(bits >> 32) + unit16(bits >> 48);
    // Four U(0,1) have mean 2 and variance 1/3; the 16-bit grid shifts the mean by 2^-17·4.
    (s - (2.0 - 4.0 / 131072.0)) * 3f32.sqrt()
}

/// Chance of losing a reading at incidence angle `angle_deg`: 0 up to `start`, rising linearly
/// to 1 at `end`.
#[inline]
pub(crate) fn grazing_loss(cos_incidence: f32, start_deg: f32, end_deg: f32) -> f32 {
    let a = cos_incidence.clamp(0.0, 1.0).acos().to_degrees();
    if a <= start_deg {
        0.0
    } else if a >= end_deg {
        1.0
    } else {
        (a - start_deg) / (end_deg - start_deg).max(1e-6)
    }
}

/// Cosine of the angle between the pixel's viewing ray and the surface normal.
#[inline]
pub(crate) fn cos_incidence(cam: &Camera, x: usize, y: usize, n: glam::Vec3) -> f32 {
    let d = glam::Vec3::new(
        (x as f32 - cam.cx as f32) / cam.fx as f32,
        (y as f32 - cam.cy as f32) / cam.fy as f32,
        1.0,
    );
    (n.dot(d)).abs() / d.length()
}
