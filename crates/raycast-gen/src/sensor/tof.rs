//! Time-of-flight depth (Kinect v2 / Azure Kinect style, amplitude-modulated continuous wave):
//! the camera and its illuminator sit together, so there is no projector shadow; instead,
//! pixels that see two surfaces at once along a depth edge average them ("flying pixels"),
//! readings vanish at grazing incidence (little light returns) and beyond the range.
//!
//! Sources of the defaults:
//! - Range 0.5–4.5 m: Kinect for Windows v2 specification (Microsoft, 2014: "depth range 0.5 to
//!   4.5 m"); Azure Kinect's NFOV unbinned mode covers 0.5–3.86 m (Azure Kinect DK hardware
//!   specification, <https://learn.microsoft.com/en-us/azure/kinect-dk/hardware-specification>).
//! - Noise: Azure Kinect DK depth camera page
//!   (<https://learn.microsoft.com/en-us/azure/kinect-dk/depth-camera>) gives random error
//!   σ ≤ 17 mm and systematic error < 11 mm + 0.1 % of distance. We use
//!   σ(z) = 1.5 mm + 2.5 mm/m · z (4 mm at 1 m, 11.5 mm at 4 m), millimetre-scale and growing
//!   with distance within that bound; the exact slope is our choice, not a measured value.
//!   Depth maps are delivered in whole millimetres (same page), so readings are rounded to 1 mm.
//! - Flying pixels and their invalidation at edges: the same page ("Invalidation ... mixed
//!   pixels" along object boundaries). Share (60 % of edge pixels become a mix, one whose other
//!   surface is out of range or nothing loses its reading) and the edge threshold (a jump of 3 %
//!   of the depth) are our choices.
//! - Grazing incidence: weak returns are invalidated (same page, "low signal"); the ramp
//!   75°→88° is our choice.
//! - Multipath interference is not modelled.

use glam::Vec3;
use rand::Rng;

use super::{cos_incidence, grazing_loss, noise_words, normal, unit16, SensorParams};
use crate::render::Frame;
use dataset::Camera;

pub fn defaults() -> SensorParams {
    SensorParams {
        min_range_m: Some(0.5),
        max_range_m: Some(4.5),
        noise_scale: Some(1.0),
        lateral_jitter_px: None,
        baseline_m: None,
        disparity_step_px: None,
        native_width: None,
        shadows: None,
        grazing_start_deg: Some(75.0),
        grazing_end_deg: Some(88.0),
        edge_jump: Some(0.03),
        edge_dropout: None,
        flying_pixel_share: Some(0.6),
        border_share: None,
        border_max_px: None,
    }
}

/// Axial σ in metres at depth z.
pub fn axial_sigma(z: f32) -> f32 {
    0.0015 + 0.0025 * z
}

pub fn apply(f: &mut Frame, normals: &[Vec3], cam: &Camera, p: &SensorParams, rng: &mut impl Rng) {
    let (w, h) = (f.width, f.height);
    let words = noise_words(rng, w * h);
    let max = cam.max_depth;
    let (near, far) = (p.min_range_m.unwrap(), p.max_range_m.unwrap());
    let in_range = |z: f32| z < max && z >= near && z <= far;
    let (cos_start, start, end) = (
        p.grazing_start_deg.unwrap().to_radians().cos(),
        p.grazing_start_deg.unwrap(),
        p.grazing_end_deg.unwrap(),
    );
    let (jump, fly, scale) = (
        p.edge_jump.unwrap(),
        p.flying_pixel_share.unwrap(),
        p.noise_scale.unwrap(),
    );
    let z0 = &f.depth;
    let mut out = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let mut z = z0[i];
            if !in_range(z) {
                continue;
            }
            let r = words[2 * i + 1];
            let c = cos_incidence(cam, x, y, normals[i]);
            if c < cos_start && unit16(r) < grazing_loss(c, start, end) {
                continue;
            }
            // The neighbour across the largest depth jump, if it is an edge.
            let mut other = None;
            let mut biggest = jump * z;
            for (ok, k) in [
                (x > 0, i.wrapping_sub(1)),
                (x + 1 < w, i + 1),
                (y > 0, i.wrapping_sub(w)),
                (y + 1 < h, i + w),
            ] {
                if ok && (z0[k] - z).abs() > biggest {
                    biggest = (z0[k] - z).abs();
                    other = Some(z0[k]);
                }
            }
            if let Some(zo) = other {
                if unit16(r >> 16) < fly {
                    if !in_range(zo) {
                        continue;
                    }
                    let a = unit16(r >> 32);
                    z = a * z + (1.0 - a) * zo;
                }
            }
            let zn = z + scale * axial_sigma(z) * normal(words[2 * i]);
            // Whole millimetres (truncating z + 0.5 mm: f32::round is a libm call).
            out[i] = ((zn * 1000.0 + 0.5) as i64).max(1) as f32 / 1000.0;
        }
    }
    f.depth = out;
}
