//! Whether a predicted person is a plausible body in 3D: tall enough and not too tall, not
//! wider than arms spread, a head (unless the image cuts it off) above the torso, and, where
//! the frame shows its floor, standing on it or sitting near it rather than floating at shelf
//! height. A network that takes a chair, a shelf's objects or a door frame for a person gives
//! blobs that fail one of these: too short (a chair back near the camera), headless (a chair's
//! legs), or off the floor (objects on a shelf). Optional ([`SplitParams::body_check`]).
//!
//! "Up" is the floor's normal where [`find_floor`] finds one, else the camera's up (−y).
//! Lengths are taken between the 2nd and 98th percentiles of the person's points, so that a
//! few stray pixels do not make a blob tall or wide.
//!
//! [`SplitParams::body_check`]: crate::SplitParams::body_check

use dataset::{GroundPlane, Intrinsics};
use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::back_project;

/// The bounds a person must meet.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BodyCheck {
    /// Shortest extent along up (metres): a seated child's head and torso are 0.6 m; a chair
    /// back or a bag is less.
    pub min_height: f64,
    /// Tallest extent along up: 2.1 m people with an arm raised reach 2.6 m.
    pub max_height: f64,
    /// Widest extent across up: arms spread are about one body height.
    pub max_width: f64,
    /// Fewest head pixels (classes 1 and 2), as a share of the person's, unless the person
    /// reaches the image's top row (head out of view) or arms are at the person's top (raised
    /// over the head, hiding it: [`BodyCheck::crown`]).
    pub min_head_share: f64,
    /// How deep (metres) the person's top is, in which raised arms stand in for a head.
    pub crown: f64,
    /// Highest the person's lowest point may stand above a floor the frame shows (metres): a
    /// person sitting behind a desk shows their chest from 0.8–1.0 m; a shelf's objects start
    /// higher. Persons reaching the image's bottom row are not held to it (their lower body is
    /// out of view).
    pub max_lowest_above_floor: f64,
}

impl Default for BodyCheck {
    fn default() -> Self {
        Self {
            min_height: 0.45,
            max_height: 2.6,
            max_width: 2.2,
            min_head_share: 0.01,
            crown: 0.25,
            max_lowest_above_floor: 1.2,
        }
    }
}

/// Why a blob is no person.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Implausible {
    /// Shorter than [`BodyCheck::min_height`] (metres).
    Short(f64),
    /// Taller than [`BodyCheck::max_height`].
    Tall(f64),
    /// Wider than [`BodyCheck::max_width`].
    Wide(f64),
    /// Fewer head pixels than [`BodyCheck::min_head_share`] (share).
    Headless(f64),
    /// The head's points lie below the torso's (metres along up, head minus torso).
    HeadBelowTorso(f64),
    /// The lowest point stands this high above the floor.
    Floating(f64),
}

impl std::fmt::Display for Implausible {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Implausible::Short(h) => write!(f, "{h:.2} m tall: too short for a person"),
            Implausible::Tall(h) => write!(f, "{h:.2} m tall: too tall for a person"),
            Implausible::Wide(w) => write!(f, "{w:.2} m wide: too wide for a person"),
            Implausible::Headless(s) => write!(f, "{:.1} % head pixels: no head", 100.0 * s),
            Implausible::HeadBelowTorso(d) => {
                write!(f, "head {:.2} m below the torso", -d)
            }
            Implausible::Floating(h) => {
                write!(f, "lowest point {h:.2} m above the floor")
            }
        }
    }
}

/// The value at `q` % of sorted `v`.
fn pct(v: &[f64], q: usize) -> f64 {
    v[(v.len() - 1) * q / 100]
}

/// 2nd to 98th percentile of `v` (sorted in place).
fn extent(v: &mut [f64]) -> f64 {
    v.sort_unstable_by(f64::total_cmp);
    pct(v, 98) - pct(v, 2)
}

impl BodyCheck {
    /// Checks the person made of `pixels` (row-major indices) of a `width`×`height` frame with
    /// labels `label` and depths `depth` (metres), seen with intrinsics `k`; `floor` where the
    /// frame shows one.
    #[allow(clippy::too_many_arguments)]
    pub fn check(
        &self,
        pixels: &[usize],
        label: &[u8],
        depth: &[f32],
        width: usize,
        height: usize,
        k: &Intrinsics,
        floor: Option<&GroundPlane>,
    ) -> Result<(), Implausible> {
        if pixels.is_empty() {
            return Err(Implausible::Short(0.0));
        }
        let up = floor
            .and_then(|f| {
                let [a, b, c, _] = f.0;
                // The plane's normal, turned to the side its heights count as up.
                let n = DVec3::new(a, b, c).try_normalize()?;
                Some(if f.height((-n).to_array()) > f.height(n.to_array()) {
                    -n
                } else {
                    n
                })
            })
            .unwrap_or(DVec3::NEG_Y);
        let across = up.any_orthonormal_vector();
        let points: Vec<DVec3> = pixels
            .iter()
            .map(|&i| back_project(k, i, width, depth[i]))
            .collect();
        let mut along: Vec<f64> = points.iter().map(|p| p.dot(up)).collect();
        let tall = extent(&mut along);
        let top = pct(&along, 98);
        if tall < self.min_height {
            return Err(Implausible::Short(tall));
        }
        if tall > self.max_height {
            return Err(Implausible::Tall(tall));
        }
        // Widest of two directions across up.
        let wide = [across, up.cross(across)]
            .map(|d| extent(&mut points.iter().map(|p| p.dot(d)).collect::<Vec<_>>()))
            .into_iter()
            .fold(0.0, f64::max);
        if wide > self.max_width {
            return Err(Implausible::Wide(wide));
        }
        let (at_top, at_bottom) = (
            pixels.iter().any(|&i| i < width),
            pixels.iter().any(|&i| i / width + 1 >= height),
        );
        let mean_up = |classes: &[u8]| {
            let v: Vec<f64> = pixels
                .iter()
                .zip(&points)
                .filter(|(&i, _)| classes.contains(&label[i]))
                .map(|(_, p)| p.dot(up))
                .collect();
            (!v.is_empty()).then(|| (v.iter().sum::<f64>() / v.len() as f64, v.len()))
        };
        let head = mean_up(&[1, 2]);
        let share = head.map_or(0, |h| h.1) as f64 / pixels.len() as f64;
        let raised_arms = pixels
            .iter()
            .zip(&points)
            .filter(|(&i, p)| (5..=8).contains(&label[i]) && p.dot(up) >= top - self.crown)
            .count() as f64
            / pixels.len() as f64;
        if share < self.min_head_share && raised_arms < self.min_head_share && !at_top {
            return Err(Implausible::Headless(share));
        }
        if let (Some((h, _)), Some((t, _))) = (head, mean_up(&[3, 4])) {
            if h < t {
                return Err(Implausible::HeadBelowTorso(h - t));
            }
        }
        if let (Some(f), false) = (floor, at_bottom) {
            let lowest = pixels
                .iter()
                .zip(&points)
                .map(|(_, p)| f.height(p.to_array()))
                .fold(f64::INFINITY, f64::min);
            if lowest > self.max_lowest_above_floor {
                return Err(Implausible::Floating(lowest));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: usize = 64;
    const H: usize = 96;

    /// A camera 1 m above a level floor (the floor at y = +1 in the camera frame), and a
    /// frame with a flat figure 2 m away: rows `top..bottom` (of 96; 1 px ≈ 2.5 cm at f = 80)
    /// labelled head for the first `head_rows`, torso below.
    fn figure(top: usize, bottom: usize, head_rows: usize) -> (Vec<usize>, Vec<u8>, Vec<f32>) {
        let (mut px, mut label, depth) = (Vec::new(), vec![0u8; W * H], vec![2.0f32; W * H]);
        for v in top..bottom {
            for u in 28..36 {
                let i = v * W + u;
                px.push(i);
                label[i] = if v < top + head_rows { 1 } else { 3 };
            }
        }
        (px, label, depth)
    }

    fn k() -> Intrinsics {
        Intrinsics {
            fx: 80.0,
            fy: 80.0,
            cx: 32.0,
            cy: 48.0,
        }
    }

    /// y = 1 m below the camera: a·x + b·y + c·z + d = 0 with (0, 1, 0, −1).
    const FLOOR: GroundPlane = GroundPlane([0.0, 1.0, 0.0, -1.0]);

    #[test]
    fn a_standing_figure_passes_and_short_headless_or_floating_blobs_fail() {
        let c = BodyCheck::default();
        // 1.5 m tall (60 rows at 2.5 cm), its feet at the bottom row, a head on top.
        let (px, label, depth) = figure(36, 96, 10);
        assert_eq!(
            c.check(&px, &label, &depth, W, H, &k(), Some(&FLOOR)),
            Ok(())
        );
        // 0.3 m: a chair back.
        let (px, label, depth) = figure(40, 52, 3);
        assert!(matches!(
            c.check(&px, &label, &depth, W, H, &k(), None),
            Err(Implausible::Short(_))
        ));
        // No head, not cut by the image's top.
        let (px, label, depth) = figure(36, 96, 0);
        assert!(matches!(
            c.check(&px, &label, &depth, W, H, &k(), None),
            Err(Implausible::Headless(_))
        ));
        // ... but cut by the top row, the head is out of view and it passes.
        let (px, label, depth) = figure(0, 40, 0);
        assert_eq!(c.check(&px, &label, &depth, W, H, &k(), None), Ok(()));
        // Arms raised over the head hide it: forearms at the top stand in for it; lower down
        // they do not.
        let (px, mut label, depth) = figure(30, 96, 0);
        let arms = |label: &mut [u8], rows: std::ops::Range<usize>| {
            for v in rows {
                for u in 28..36 {
                    label[v * W + u] = 7;
                }
            }
        };
        arms(&mut label, 30..34);
        assert_eq!(c.check(&px, &label, &depth, W, H, &k(), None), Ok(()));
        let (px, mut label, depth) = figure(30, 96, 0);
        arms(&mut label, 60..64);
        assert!(matches!(
            c.check(&px, &label, &depth, W, H, &k(), None),
            Err(Implausible::Headless(_))
        ));
        // 0.6 m of "person" from 1.5 m above the floor: objects on a shelf. Without a floor
        // in the frame nothing says so.
        let (px, label, depth) = figure(1, 25, 5);
        let got = c.check(&px, &label, &depth, W, H, &k(), Some(&FLOOR));
        assert!(
            matches!(got, Err(Implausible::Floating(h)) if h > 1.2),
            "{got:?}"
        );
        assert_eq!(c.check(&px, &label, &depth, W, H, &k(), None), Ok(()));
    }

    #[test]
    fn a_head_below_its_torso_fails() {
        let (px, mut label, depth) = figure(36, 96, 10);
        for &i in &px {
            label[i] = if i / W >= 86 { 2 } else { 3 };
        }
        let got = BodyCheck::default().check(&px, &label, &depth, W, H, &k(), None);
        assert!(
            matches!(got, Err(Implausible::HeadBelowTorso(_))),
            "{got:?}"
        );
    }
}
