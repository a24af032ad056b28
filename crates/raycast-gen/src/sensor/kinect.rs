//! Kinect v1 (PrimeSense structured light): an IR projector beside the IR camera casts a dot
//! pattern; depth comes from the disparity of the pattern between projector and camera.
//!
//! Sources of the defaults:
//! - Baseline 7.5 cm, disparity stored with 1/8-pixel resolution (an 11-bit integer), focal
//!   length about 580 px at 640×480: K. Khoshelham, S. O. Elberink, "Accuracy and Resolution
//!   of Kinect Depth Data for Indoor Mapping Applications", Sensors 12(2), 2012 (§2–3). We use
//!   the camera's own fx (525 px, the usual OpenNI default, which the real frame in
//!   /work/shared/real also implies) for the disparity, measured in native 640-wide pixels.
//!   Depth z = b·f/d, so one 1/8-pixel step is Δz ≈ z²/(8·b·f): with b·f = 0.075·525 =
//!   39.4 m·px that is 1.27 cm at 2 m and 2.86 cm at 3 m (7.9 cm at 5 m; Khoshelham & Elberink
//!   report about 7 cm at 5 m with their f ≈ 580).
//! - Axial noise σ_z(z) = 0.0012 + 0.0019 (z − 0.4)² m for incidence below ~60°: C. V. Nguyen,
//!   S. Izadi, D. Lovell, "Modeling Kinect Sensor Noise for Improved 3D Reconstruction and
//!   Tracking", 3DIMPVT 2012, eq. 5. Their σ was measured on the device's (quantised) output, so
//!   we add σ_pre² = σ_z² − Δz²/12 before quantising and the output σ matches the model.
//! - Lateral noise about 0.5 px: the same paper (σ_L ≈ 0.8 px of edge position at 640×480;
//!   the brief asks for about half a pixel, which we use; a pixel reads its neighbour's depth
//!   with the chance that a N(0, 0.5²) offset rounds to ±1).
//! - Range 0.8–4.0 m: Microsoft's Kinect for Windows v1 "default range" (the near mode starts
//!   at 0.4 m). OpenNI drivers pass readings out to ~10 m (the real frame reaches 9.8 m); raise
//!   `max_range_m` for those.
//! - Shadows, grazing-angle and edge dropout are the device's visible failure modes (Khoshelham
//!   & Elberink §2 on the shadow band; Nguyen et al. Fig. 7 on σ rising steeply past 60–70°).
//!   The grazing ramp 78°→88° and the edge dropout (50 % of pixels beside a depth jump of 4 %
//!   of their depth, where the correlation window straddles two surfaces) are our choices,
//!   not measured values; the ramp was moved out from 70°→85° because the real frame in
//!   ../shared/real reads its floor out to ~9 m, i.e. at 82° incidence from 1.27 m up.
//! - A no-reading band along the edges in half the frames, up to 32 px a side: registered
//!   OpenNI frames have one (the real frame: about 25 px at the top and right, 8 px left).

use glam::Vec3;
use rand::Rng;

use super::{cos_incidence, grazing_loss, noise_words, normal, unit16, SensorParams};
use crate::render::{occluded_towards, Frame, Scene};
use dataset::Camera;

pub fn defaults() -> SensorParams {
    SensorParams {
        min_range_m: Some(0.8),
        max_range_m: Some(4.0),
        noise_scale: Some(1.0),
        lateral_jitter_px: Some(0.5),
        baseline_m: Some(0.075),
        disparity_step_px: Some(0.125),
        native_width: Some(640.0),
        shadows: Some(true),
        grazing_start_deg: Some(78.0),
        grazing_end_deg: Some(88.0),
        edge_jump: Some(0.04),
        edge_dropout: Some(0.5),
        flying_pixel_share: None,
        border_share: Some(0.5),
        border_max_px: Some(32.0),
    }
}

/// Nguyen, Izadi & Lovell 2012, eq. 5: axial σ in metres at depth z (metres).
pub fn axial_sigma(z: f32) -> f32 {
    0.0012 + 0.0019 * (z - 0.4) * (z - 0.4)
}

/// Depth z quantised to whole steps of `step` px of disparity at focal length `f` (native
/// pixels) and baseline `b`.
pub fn quantise(z: f32, b: f32, f: f32, step: f32) -> f32 {
    Quantiser::new(b, f, step, 0.0).apply(z)
}

/// [`quantise`] for one frame: the depth of each disparity step up to `near`'s is tabled, so
/// a pixel costs one division instead of three.
pub struct Quantiser {
    steps_m: f32,
    bf: f32,
    step: f32,
    depth_at: Vec<f32>,
}

impl Quantiser {
    pub fn new(b: f32, f: f32, step: f32, near: f32) -> Self {
        let bf = b * f;
        let steps_m = if step > 0.0 { bf / step } else { 0.0 };
        let n = if near > 0.0 && step > 0.0 {
            (steps_m / near) as usize + 64
        } else {
            0
        };
        let depth_at = (0..n).map(|k| bf / (k.max(1) as f32 * step)).collect();
        Self {
            steps_m,
            bf,
            step,
            depth_at,
        }
    }

    #[inline]
    pub fn apply(&self, z: f32) -> f32 {
        if self.step <= 0.0 {
            return z;
        }
        // Round half up by truncation (the value is positive): f32::round is a libm call here.
        let k = ((self.steps_m / z + 0.5) as usize).max(1);
        match self.depth_at.get(k) {
            Some(&d) => d,
            None => self.bf / (k as f32 * self.step),
        }
    }
}

/// Chance that a N(0, σ²) offset rounds to +1 (equally to −1): the tail beyond half a pixel.
fn jitter_chance(sigma: f32) -> f32 {
    if sigma <= 0.0 {
        return 0.0;
    }
    // Φ(-0.5/σ) by the Abramowitz–Stegun 7.1.26 erfc approximation (error < 1.5e-7).
    let x = 0.5 / sigma / std::f32::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let poly = t
        * (0.254_829_6
            + t * (-0.284_496_7 + t * (1.421_413_7 + t * (-1.453_152 + t * 1.061_405_4))));
    0.5 * poly * (-x * x).exp()
}

/// Turns the ideal frame into what a Kinect v1 delivers (0 = no reading). `normals` are the
/// ideal frame's unit hit normals.
pub fn apply(
    f: &mut Frame,
    normals: &[Vec3],
    scene: &Scene,
    cam: &Camera,
    p: &SensorParams,
    rng: &mut impl Rng,
) {
    let (w, h) = (f.width, f.height);
    let words = noise_words(rng, w * h);
    let max = cam.max_depth;
    let (near, far) = (p.min_range_m.unwrap(), p.max_range_m.unwrap());
    let b = p.baseline_m.unwrap();
    let (fx, cx, fy, cy) = (cam.fx as f32, cam.cx as f32, cam.fy as f32, cam.cy as f32);
    let ideal = std::mem::take(&mut f.depth);
    let hit = |i: usize| ideal[i] < max;

    // Which surface points the projector lights. The shadow ray from a point seen at pixel
    // (u, v) toward the projector at (b, 0, 0) projects onto the same row v, running to the
    // right, and passes pixel u' at depth 1 / (1/z + (u' − u)/(f b)). So a point is shadowed
    // iff some pixel u' > u in its row shows a surface nearer than that, i.e. iff
    // max over u' > u of (D(u') − u') exceeds D(u) − u, with D = f b / z the disparity in
    // pixels. A right-to-left scan finds the candidates; each is confirmed by a real shadow
    // ray (`render::occluded_towards`, all of them at once), which is what decides. Pixel sampling can misplace an occluder's
    // left edge by up to a pixel, so keys from pixels just right of a depth step (their left
    // neighbour much farther or empty) get a pixel of slack. Along one plane D is affine in u,
    // so a plane facing the projector never becomes a candidate, and a floor costs no rays.
    // Occluders thinner than a pixel or outside the image are missed by the scan.
    let mut lit = vec![true; w * h];
    if p.shadows.unwrap() {
        let fb = fx * b;
        let proj = Vec3::new(b, 0.0, 0.0);
        let disp = |i: usize| if hit(i) { fb / ideal[i] } else { 0.0 };
        let (mut candidates, mut starts) = (Vec::new(), Vec::new());
        for y in 0..h {
            let (mut best, mut best_edge) = (f32::NEG_INFINITY, f32::NEG_INFINITY);
            for x in (0..w).rev() {
                let i = y * w + x;
                if !hit(i) {
                    continue;
                }
                let di = disp(i);
                let key = di - x as f32;
                if best > key - 0.05 || best_edge > key - 1.0 {
                    let z = ideal[i];
                    let pt = Vec3::new((x as f32 - cx) / fx * z, (y as f32 - cy) / fy * z, z);
                    // Off the surface by a millimetre per metre so the ray cannot hit its start.
                    let from = pt + normals[i] * (1e-3 * z);
                    candidates.push(i as u32);
                    starts.push(from);
                }
                best = best.max(key);
                if x > 0 && di - disp(i - 1) > 0.5 {
                    best_edge = best_edge.max(key);
                }
            }
        }
        for (&i, blocked) in candidates
            .iter()
            .zip(occluded_towards(scene, &starts, proj))
        {
            lit[i as usize] = !blocked;
        }
    }

    // Lateral jitter: a pixel reads the depth (and validity) of a neighbour.
    let pj = jitter_chance(p.lateral_jitter_px.unwrap());
    let (cos_start, start, end) = (
        p.grazing_start_deg.unwrap().to_radians().cos(),
        p.grazing_start_deg.unwrap(),
        p.grazing_end_deg.unwrap(),
    );
    // Integer thresholds on 16-bit words: below `lo16` steps −1, at or above `hi16` steps +1.
    let lo16 = (pj * 65536.0) as u64;
    let hi16 = 65536 - lo16;
    let jitter = |bits: u64, at: usize, n: usize| -> usize {
        let b = bits & 0xFFFF;
        if b < lo16 && at > 0 {
            at - 1
        } else if b >= hi16 && at + 1 < n {
            at + 1
        } else {
            at
        }
    };
    let mut src = vec![0u32; w * h];
    let mut jz = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let r = words[2 * i + 1];
            let j = if lo16 == 0 {
                i
            } else {
                jitter(r >> 16, y, h) * w + jitter(r, x, w)
            };
            src[i] = j as u32;
            jz[i] = ideal[j];
        }
    }
    let cos2_start = cos_start * cos_start;

    let fnative = fx * p.native_width.unwrap() / w as f32;
    let step = p.disparity_step_px.unwrap();
    let scale = p.noise_scale.unwrap();
    let (jump, drop) = (p.edge_jump.unwrap(), p.edge_dropout.unwrap());
    let q = Quantiser::new(b, fnative, step, near);
    let mut out = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let j = src[i] as usize;
            let z = jz[i];
            if !hit(j) || !lit[j] || z < near || z > far {
                continue;
            }
            let r = words[2 * i + 1];
            // Incidence: squared cosine against the ramp's start first (no sqrt or acos on
            // the common path).
            let (jx, jy) = (j % w, j / w);
            let d = Vec3::new((jx as f32 - cx) / fx, (jy as f32 - cy) / fy, 1.0);
            let nd = normals[j].dot(d);
            if nd * nd < cos2_start * d.length_squared() {
                let c = cos_incidence(cam, jx, jy, normals[j]);
                if unit16(r >> 32) < grazing_loss(c, start, end) {
                    continue;
                }
            }
            // Depth edges: the correlation window straddles two surfaces.
            let edge = [
                (x > 0, i.wrapping_sub(1)),
                (x + 1 < w, i + 1),
                (y > 0, i.wrapping_sub(w)),
                (y + 1 < h, i + w),
            ]
            .iter()
            .any(|&(ok, k)| ok && (jz[k] - z).abs() > jump * z);
            if edge && unit16(r >> 48) < drop {
                continue;
            }
            // One disparity step at depth z is Δz ≈ z² step / (b f).
            let dz = z * z * step / (b * fnative);
            let s = scale * axial_sigma(z);
            let pre = (s * s - dz * dz / 12.0).max(0.0).sqrt();
            let zn = z + pre * normal(words[2 * i]);
            out[i] = q.apply(zn.max(1e-3));
        }
    }
    f.depth = out;
}
