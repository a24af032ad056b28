//! The floor people stand on, found in the frame itself, so that the network's labels on it
//! can be dropped: on raw frames and the `room` presets the network labels floor pixels around
//! the feet as lower legs, and those pixels touch the feet in 3D, so no split parts them from
//! the person. They spread a shin's cloud a metre along the floor and pull the ankle there.
//!
//! The floor is the best-supported plane through the pixels the network left unlabelled
//! (RANSAC, seeded), tilted at most [`FloorParams::max_tilt_deg`] from the camera's up, that
//! spans a room's floor and has the labelled points above it. Frames without one (the thesis'
//! sets float people in front of clutter) keep every label.

use dataset::stats::SplitMix64;
use dataset::{GroundPlane, Intrinsics};
use glam::DVec3;
use rayon::prelude::*;

/// How the floor is found and which labelled points count as on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorParams {
    /// A point lies on the plane within `tolerance_m + tolerance_per_m2 · z²` metres (`z` its
    /// depth): structured-light depth noise grows with the square of the depth (about 2 cm at
    /// 4 m for a Kinect v1).
    pub tolerance_m: f64,
    pub tolerance_per_m2: f64,
    /// Largest angle (degrees) between the plane's normal and the camera's up (−y): cameras
    /// pitched down by up to 35°, and no wall facing the camera.
    pub max_tilt_deg: f64,
    /// Fewest points on the plane, as a share of the pixels with a reading.
    pub min_share: f64,
    /// Smallest spread (metres, 10th to 90th percentile) of the plane's points along both
    /// directions in the plane: a floor, not a box's lid.
    pub min_extent_m: f64,
    /// Largest share of the labelled points that may lie below the plane: the floor is under
    /// the people, while a plane through a table or a box cuts them.
    pub max_below_share: f64,
    /// Pixels sampled (every n-th of the frame; those with a reading and no label are the
    /// candidates), and planes tried.
    pub samples: usize,
    pub tries: usize,
}

impl Default for FloorParams {
    /// Measured on the shipped model's predictions of the held-out files (README "The
    /// floor"): person IoU `room` 90.2 → 93.1 %, `room-people` 90.8 → 93.3 %, `room-tof`
    /// 86.8 → 89.8 %, sets 1, 2 and 4 unchanged.
    fn default() -> Self {
        Self {
            tolerance_m: 0.01,
            tolerance_per_m2: 0.001,
            max_tilt_deg: 45.0,
            min_share: 0.05,
            min_extent_m: 1.0,
            max_below_share: 0.02,
            samples: 3000,
            tries: 100,
        }
    }
}

impl FloorParams {
    fn tolerance(&self, z: f64) -> f64 {
        self.tolerance_m + self.tolerance_per_m2 * z * z
    }
}

/// The frame's floor, if it shows one: `label` 0 marks the pixels the network left unlabelled,
/// depths of 0, NaN or `max_depth` and beyond have no reading.
pub fn find_floor(
    label: &[u8],
    depth: &[f32],
    width: usize,
    k: &Intrinsics,
    max_depth: f32,
    params: &FloorParams,
) -> Option<GroundPlane> {
    let read = |z: f32| z > 0.0 && z < max_depth;
    let point = |i: usize| {
        DVec3::from(k.back_project((i % width) as f64, (i / width) as f64, depth[i] as f64))
    };
    // An even sample of the pixels with a reading, so that the search costs the same at any
    // size (a full pass over a 640×480 frame's points cost the split 7 ms).
    let step = (label.len() / params.samples.max(1)).max(1);
    let readings: Vec<usize> = (0..label.len())
        .step_by(step)
        .filter(|&i| read(depth[i]))
        .collect();
    let free: Vec<usize> = readings
        .iter()
        .copied()
        .filter(|&i| label[i] == 0)
        .collect();
    if free.len() < 3 {
        return None;
    }
    let pts: Vec<DVec3> = free.iter().map(|&i| point(i)).collect();
    let tol: Vec<f64> = pts.iter().map(|p| params.tolerance(p.z)).collect();
    let min_up = params.max_tilt_deg.to_radians().cos();
    let on_plane = |n: DVec3, a: DVec3| {
        pts.iter()
            .zip(&tol)
            .filter(move |(p, t)| n.dot(**p - a).abs() < **t)
            .map(|(p, _)| *p)
    };
    // Triples from one neighbourhood of the image (an eighth of its width across) lie on one
    // surface far more often than triples from the whole frame, where a floor that fills a
    // tenth of it would take thousands of tries; the best plane is then refitted to its points.
    let height = label.len() / width;
    let reach = (width / 8).max(2) as i64;
    let mut rng = SplitMix64::new(0x000F_100E);
    // Candidate planes (up normal, a point) drawn in order, then scored on every core.
    let mut candidates: Vec<(DVec3, DVec3)> = Vec::with_capacity(params.tries);
    for _ in 0..params.tries {
        let i = free[(rng.next_u64() % free.len() as u64) as usize];
        let (u, v) = ((i % width) as i64, (i / width) as i64);
        let mut near = || {
            (0..4).find_map(|_| {
                let mut off = || (rng.next_u64() % (2 * reach as u64 + 1)) as i64 - reach;
                let (du, dv) = (off(), off());
                let (x, y) = (u + du, v + dv);
                let j = (y * width as i64 + x) as usize;
                (x >= 0 && y >= 0 && (x as usize) < width && (y as usize) < height)
                    .then_some(j)
                    .filter(|&j| label[j] == 0 && read(depth[j]))
            })
        };
        let (Some(j), Some(l)) = (near(), near()) else {
            continue;
        };
        let (a, b, c) = (point(i), point(j), point(l));
        let Some(n) = (b - a).cross(c - a).try_normalize() else {
            continue;
        };
        let n = if n.y > 0.0 { -n } else { n };
        if -n.y >= min_up {
            candidates.push((n, a));
        }
    }
    let support: Vec<usize> = candidates
        .par_iter()
        .map(|&(n, a)| on_plane(n, a).count())
        .collect();
    // The best-supported, the first drawn among equals: the same plane whatever the threads.
    let best = (0..candidates.len()).max_by_key(|&c| (support[c], std::cmp::Reverse(c)))?;
    let (mut n, mut a) = candidates[best];
    for _ in 0..2 {
        (n, a) = refit(&on_plane(n, a).collect::<Vec<_>>()).unwrap_or((n, a));
    }
    let on: Vec<DVec3> = on_plane(n, a).collect();
    if -n.y < min_up || (on.len() as f64) < params.min_share * readings.len() as f64 {
        return None;
    }
    let across = n.cross(DVec3::Z).try_normalize()?;
    let along = n.cross(across);
    if spread(&on, across).min(spread(&on, along)) < params.min_extent_m {
        return None;
    }
    let plane = GroundPlane([-n.x, -n.y, -n.z, n.dot(a)]);
    let (mut labelled, mut below) = (0usize, 0usize);
    for &i in readings.iter().filter(|&&i| label[i] > 0) {
        let p = point(i);
        labelled += 1;
        below += (plane.height(p.to_array()) < -params.tolerance(p.z)) as usize;
    }
    (below as f64 <= params.max_below_share * labelled as f64).then_some(plane)
}

/// A copy of `label` with the labels on its floor cleared, where [`find_floor`] (with the
/// default parameters) finds one; `None` where it does not.
pub fn without_floor(
    label: &[u8],
    depth: &[f32],
    width: usize,
    k: &Intrinsics,
    max_depth: f32,
) -> Option<Vec<u8>> {
    let floor = find_floor(label, depth, width, k, max_depth, &FloorParams::default())?;
    Some(cleared(label, depth, width, k, &floor))
}

/// A copy of `label` with its labels on `floor` cleared (the default tolerance).
pub fn cleared(
    label: &[u8],
    depth: &[f32],
    width: usize,
    k: &Intrinsics,
    floor: &GroundPlane,
) -> Vec<u8> {
    let mut out = label.to_vec();
    clear_floor(&mut out, depth, width, k, floor, &FloorParams::default());
    out
}

/// The least-squares plane `y = αx + βz + γ` through nearly level points: its up normal and
/// a point on it.
fn refit(pts: &[DVec3]) -> Option<(DVec3, DVec3)> {
    if pts.len() < 3 {
        return None;
    }
    let c = pts.iter().sum::<DVec3>() / pts.len() as f64;
    // Normal equations of the centred problem: [Σxx Σxz; Σxz Σzz] (α, β) = (Σxy, Σzy).
    let (mut xx, mut xz, mut zz, mut xy, mut zy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for p in pts {
        let d = *p - c;
        (xx, xz, zz) = (xx + d.x * d.x, xz + d.x * d.z, zz + d.z * d.z);
        (xy, zy) = (xy + d.x * d.y, zy + d.z * d.y);
    }
    let det = xx * zz - xz * xz;
    if det.abs() < 1e-12 {
        return None;
    }
    let (alpha, beta) = ((xy * zz - zy * xz) / det, (zy * xx - xy * xz) / det);
    Some((DVec3::new(alpha, -1.0, beta).normalize(), c))
}

/// 10th to 90th percentile of the points' positions along `dir`.
fn spread(pts: &[DVec3], dir: DVec3) -> f64 {
    if pts.is_empty() {
        return 0.0;
    }
    let mut t: Vec<f64> = pts.iter().map(|p| p.dot(dir)).collect();
    t.sort_unstable_by(f64::total_cmp);
    let q = |s: usize| t[(t.len() - 1) * s / 100];
    q(90) - q(10)
}

/// `label` with its labelled pixels on `floor` (within the tolerance) made background; returns
/// how many were.
pub fn clear_floor(
    label: &mut [u8],
    depth: &[f32],
    width: usize,
    k: &Intrinsics,
    floor: &GroundPlane,
    params: &FloorParams,
) -> usize {
    label
        .par_chunks_mut(width)
        .zip(depth.par_chunks(width))
        .enumerate()
        .map(|(v, (row, zs))| {
            let mut cleared = 0;
            for (u, (l, &z)) in row.iter_mut().zip(zs).enumerate() {
                let z = z as f64;
                // NaN (no reading) fails this too.
                if *l == 0 || z.is_nan() || z <= 0.0 {
                    continue;
                }
                let p = k.back_project(u as f64, v as f64, z);
                if floor.height(p).abs() < params.tolerance(z) {
                    *l = 0;
                    cleared += 1;
                }
            }
            cleared
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Kinect's field of view at 160×120.
    fn camera() -> Intrinsics {
        Intrinsics {
            fx: 131.25,
            fy: 131.25,
            cx: 79.5,
            cy: 59.5,
        }
    }

    /// A 160×120 frame: a wall 7 m away; a level unlabelled surface `surface` metres below the
    /// camera where given, from `from` metres away out to the wall; and a "person", a labelled
    /// box 0.4 m wide and 3.2 m away, from 0.5 m above the camera down to `bottom` below it.
    /// Where the person stands on the surface, the network spilled labels onto it around the
    /// feet (class 11).
    fn scene(surface: Option<f64>, from: f64, bottom: f64) -> (Vec<u8>, Vec<f32>) {
        let (w, h, k) = (160usize, 120usize, camera());
        let (mut label, mut depth) = (vec![0u8; w * h], vec![0f32; w * h]);
        for i in 0..w * h {
            let [rx, ry, _] = k.ray((i % w) as f64, (i / w) as f64);
            let mut z = match surface {
                Some(y) if ry > 1e-9 && y / ry >= from => (y / ry).min(7.0),
                _ => 7.0,
            };
            let (x, y) = (rx * 3.2, ry * 3.2);
            if x.abs() < 0.2 && y > -0.5 && y < bottom && z > 3.2 {
                z = 3.2;
                label[i] = 3;
            } else if surface == Some(bottom) && (z - 3.2).abs() < 0.3 && (rx * z).abs() < 0.35 {
                label[i] = 11;
            }
            depth[i] = z as f32;
        }
        (label, depth)
    }

    fn floor_of(label: &[u8], depth: &[f32]) -> Option<GroundPlane> {
        find_floor(label, depth, 160, &camera(), 10.0, &FloorParams::default())
    }

    #[test]
    fn the_floor_is_found_and_its_labels_cleared() {
        let (mut label, depth) = scene(Some(1.2), 0.0, 1.2);
        let floor = floor_of(&label, &depth).unwrap();
        // 1.2 m below the camera, level.
        assert!(
            (floor.height([0.0, 0.0, 3.0]) - 1.2).abs() < 0.02,
            "{floor:?}"
        );
        assert!(
            (floor.height([1.0, 0.0, 6.0]) - 1.2).abs() < 0.02,
            "{floor:?}"
        );
        let count = |label: &[u8], c: u8| label.iter().filter(|&&l| l == c).count();
        let (spilled, person) = (count(&label, 11), count(&label, 3));
        assert!(spilled > 50, "{spilled}");
        let cleared = clear_floor(
            &mut label,
            &depth,
            160,
            &camera(),
            &floor,
            &FloorParams::default(),
        );
        assert_eq!(count(&label, 11), 0);
        // The box keeps all but its two lowest rows of pixels (16 wide), where it meets the floor.
        let kept = count(&label, 3);
        assert!(
            kept + 34 >= person && cleared >= spilled,
            "{kept} {person} {cleared}"
        );
    }

    #[test]
    fn without_a_floor_in_view_every_label_stays() {
        let (label, depth) = scene(None, 0.0, 1.2);
        assert_eq!(floor_of(&label, &depth), None);
    }

    #[test]
    fn a_surface_with_the_person_below_it_is_no_floor() {
        // A wide stage 1 m below the camera, from 3.4 m away on, behind the person: it is
        // taken for the floor where the person stands on its level, and not where the person
        // reaches 0.4 m down past it.
        let (label, depth) = scene(Some(1.0), 3.4, 1.0);
        let top = floor_of(&label, &depth).unwrap();
        assert!((top.height([0.0, 0.0, 4.0]) - 1.0).abs() < 0.02, "{top:?}");
        let (label, depth) = scene(Some(1.0), 3.4, 1.4);
        assert_eq!(floor_of(&label, &depth), None);
    }
}
