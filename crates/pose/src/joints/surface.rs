//! A surface fit's last steps, once the joints are placed: the shoulders move toward their
//! upper arms' tops, part centres lean on their joints, and every centre moves by the error
//! left on the calibration rows.

use glam::DVec3;

use super::body_frame::body_frame;
use super::constants::*;
use super::{joint_index, Joint};
use crate::fit::{self, Skeleton};

/// Each shoulder moved [`SHOULDER_ARM_TOP_SHARE`] of the way to its upper arm's top end (the
/// fitted centre half the part's length along its axis, toward the neck), where the arm and
/// the neck were placed. Where the network mixes torso and upper-arm labels down the side of
/// the body (arms hanging at the sides), the contact runs down the arm and its mean lies low
/// and in toward the midline, while the arm's fitted axis still ends near the shoulder.
pub(crate) fn shoulders_toward_arm_tops(out: &mut [Joint], skel: &Skeleton) {
    let Some(neck) = joint_index("neck").and_then(|n| out[n].position()) else {
        return;
    };
    for (name, class) in [("shoulder_left", 5u8), ("shoulder_right", 6)] {
        let Some(j) = joint_index(name) else {
            continue;
        };
        let p = skel.part(class);
        let (Some(at), Some(c), Some(axis), Some(h)) =
            (out[j].position(), p.centre(), p.axis(), p.half_length)
        else {
            continue;
        };
        let top = c + fit::facing(axis, neck - c) * h;
        out[j].position = Some(at.lerp(top, SHOULDER_ARM_TOP_SHARE).to_array());
    }
}

/// Each limb part's centre blended with the place its two joints imply:
/// [`LIMB_CENTRE_SHARES`] of the way from the joint above to the joint below (where the
/// generator's part centroid lies between its bones' heads), taking [`LIMB_CENTRE_WEIGHTS`] of
/// it. A limb's visible points miss what furniture, the image's edge or the body itself hides,
/// and a lower leg's take in the foot, while its joints come from contacts, axis ends and far
/// reaches.
pub const LIMB_CENTRES: [LimbCentre; 4] = [
    limb([5, 6], ["shoulder", "elbow"], 0),
    limb([7, 8], ["elbow", "wrist"], 1),
    limb([9, 10], ["hip", "knee"], 2),
    limb([11, 12], ["knee", "ankle"], 3),
];

/// Limb `k` of [`LIMB_CENTRE_SHARES`] and [`LIMB_CENTRE_WEIGHTS`].
const fn limb(classes: [u8; 2], joints: [&'static str; 2], k: usize) -> LimbCentre {
    LimbCentre {
        classes,
        joints,
        share: LIMB_CENTRE_SHARES[k],
        weight: LIMB_CENTRE_WEIGHTS[k],
    }
}

/// A limb's left and right classes, the joints above and below it, and how its centre leans
/// on them (see [`LIMB_CENTRES`]).
#[derive(Debug, Clone, Copy)]
pub struct LimbCentre {
    pub classes: [u8; 2],
    pub joints: [&'static str; 2],
    pub share: f64,
    pub weight: f64,
}

/// Moves every fitted limb centre of `skel` toward the place its joints imply, as
/// [`LIMB_CENTRES`] says, and each torso half's toward [`TORSO_HALF_FROM_JOINTS`]' weighted
/// mean of the shoulders and hips, taking [`TORSO_CENTRE_WEIGHT`] of it: the torso's
/// boundaries with arms, thighs and the other half run anywhere clothes and the view put them,
/// and one seen side-on is a sliver (parts without all their joints stay).
pub fn centres_from_joints(skel: &mut Skeleton, joints: &[Joint]) {
    let at = |name: String| joints.iter().find(|j| j.name == name)?.position();
    let mut lean = |class: u8, to: DVec3, weight: f64| {
        let part = &mut skel.parts[class as usize - 1];
        if let Some(c) = part.centre() {
            part.centre = Some(c.lerp(to, weight).to_array());
        }
    };
    for limb in &LIMB_CENTRES {
        for (class, side) in limb.classes.into_iter().zip(["left", "right"]) {
            if let [Some(a), Some(b)] = limb.joints.map(|j| at(format!("{j}_{side}"))) {
                lean(class, a.lerp(b, limb.share), limb.weight);
            }
        }
    }
    // Classes 3 and 4 are the torso's left and right halves.
    for (class, [side, other]) in [(3, ["left", "right"]), (4, ["right", "left"])] {
        let named = [
            ("shoulder", side),
            ("hip", side),
            ("shoulder", other),
            ("hip", other),
        ];
        let found: Option<Vec<DVec3>> = named.iter().map(|(j, s)| at(format!("{j}_{s}"))).collect();
        if let Some(found) = found {
            let to = found
                .iter()
                .zip(TORSO_HALF_FROM_JOINTS)
                .map(|(p, w)| *p * w)
                .sum();
            lean(class, to, TORSO_CENTRE_WEIGHT);
        }
    }
}

/// A table of n values at the middles of n even bins of 0–1 (for ten, 0.05, 0.15, …, 0.95),
/// read at `x`: linear between, level beyond.
pub(crate) fn read_bins(table: &[f64], x: f64) -> f64 {
    let n = table.len();
    let t = (x * n as f64 - 0.5).clamp(0.0, (n - 1) as f64);
    let i = (t.floor() as usize).min(n - 2);
    let f = t - i as f64;
    table[i] * (1.0 - f) + table[i + 1] * f
}

/// The surface fit's last steps, once the joints are placed: the shoulders move toward the
/// upper arms' top ends ([`SHOULDER_ARM_TOP_SHARE`]), the centres lean on the joints
/// ([`centres_from_joints`]) and then move by what was left ([`residual_offsets`]). Only the
/// surface fit's upper arms lie on their axis; a plain fit's lie on the visible surface, and
/// there the shoulders' move does not help.
pub fn finish_surface_fit(skel: &mut Skeleton, joints: &mut [Joint]) {
    shoulders_toward_arm_tops(joints, skel);
    centres_from_joints(skel, joints);
    residual_offsets(skel);
}

/// The person's left and down (the body frame's; the camera's down where none was found) and
/// each part's share of its pair's points (heads, torso halves, upper arms): what
/// [`residual_offsets`] moves by, and what `calibrate` measures along.
pub(crate) fn offset_frame(skel: &Skeleton) -> (DVec3, DVec3, [f64; 6]) {
    let frame = body_frame(skel);
    let (left, down) = frame.map_or((DVec3::ZERO, DVec3::Y), |[up, left, _]| (left, -up));
    let shares = std::array::from_fn(|k| {
        let pair = k & !1;
        let n = (skel.parts[pair].points + skel.parts[pair + 1].points).max(1);
        skel.parts[k].points as f64 / n as f64
    });
    (left, down, shares)
}

/// The directions a part's centre moves along in [`residual_offsets`].
pub(crate) struct OffsetDirections {
    /// The view ray through the centre.
    pub ray: DVec3,
    /// Out to the part's own side.
    pub out: DVec3,
    /// The view ray's part square to the fitted axis: where a limb's unseen far side lies.
    pub back: DVec3,
    /// |cos| of the axis and the view ray.
    pub slant: f64,
}

impl OffsetDirections {
    /// Of part index `k` (class − 1) centred at `c` with axis `axis`, `left` the person's.
    pub fn of(k: usize, c: DVec3, axis: DVec3, left: DVec3) -> Self {
        let ray = c.normalize_or_zero();
        // Even indices (odd classes) are the person's left parts.
        let out = if k % 2 == 0 { left } else { -left };
        let back = ray
            .reject_from_normalized(axis)
            .try_normalize()
            .unwrap_or(DVec3::ZERO);
        Self {
            ray,
            out,
            back,
            slant: axis.dot(ray).abs(),
        }
    }
}

/// The surface fit's last step: each part's centre moves by the median error that remained
/// for centres like it on the seven calibration rows (see [`constants`](super::constants)),
/// where every row agreed on its sign: by the share of its pair's points for head, torso
/// halves and upper arms ([`HEAD_DEPTH_BY_SHARE`] and the tables beside it), by its axis'
/// slant to the view ray for forearms and thighs, by a fixed distance for upper arms, lower
/// legs and heads. Directions: the view ray, the person's `out` to the part's side and down
/// the body (the body frame, where one was found), and the view ray's part square to the
/// fitted axis, where a limb's unseen far side lies. Head halves' depth by share replaces the
/// surface fit's fixed [`fit::HEAD_DEPTH`]: seen side-on, the near half shows its whole side,
/// whose centroid lies little in front of the half's, and the far half a sliver at the
/// silhouette's edge, far in front of its own. (Joints are placed with the fixed depth.)
pub fn residual_offsets(skel: &mut Skeleton) {
    let (left, down, shares) = offset_frame(skel);
    for (k, part) in skel.parts.iter_mut().enumerate() {
        let (Some(c), Some(axis)) = (part.centre(), part.axis()) else {
            continue;
        };
        let OffsetDirections {
            ray,
            out,
            back,
            slant,
        } = OffsetDirections::of(k, c, axis, left);
        let by = read_bins;
        let delta = match k {
            0 | 1 => {
                ray * (by(&HEAD_DEPTH_BY_SHARE, shares[k]) - fit::HEAD_DEPTH)
                    + down * HEAD_DOWN
                    + out * by(&HEAD_OUT_BY_SHARE, shares[k])
            }
            2 | 3 => {
                ray * by(&TORSO_DEPTH_BY_SHARE, shares[k])
                    + out * by(&TORSO_OUT_BY_SHARE, shares[k])
            }
            4 | 5 => back * UPPER_ARM_BACK + ray * by(&UPPER_ARM_DEPTH_BY_SHARE, shares[k]),
            6 | 7 => ray * by(&FOREARM_DEPTH_BY_SLANT, slant),
            8 | 9 => ray * by(&THIGH_DEPTH_BY_SLANT, slant),
            _ => back * LOWER_LEG_BACK,
        };
        part.centre = Some((c + delta).to_array());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::joints::test_util::*;
    use crate::joints::JOINTS;

    /// A lower leg's centre leans on its knee and ankle, a torso half's on the shoulders and
    /// hips; a forearm without its wrist stays where its fit put it.
    #[test]
    fn part_centres_lean_on_their_joints() {
        let fitted = DVec3::new(0.3, 0.4, 3.0);
        let mut s = skeleton(&[
            (11, fitted, DVec3::Y, 0.2),
            (7, fitted, DVec3::Y, 0.12),
            (3, fitted, DVec3::Y, 0.25),
        ]);
        let (knee, ankle) = (DVec3::new(0.2, 0.3, 3.1), DVec3::new(0.2, 0.7, 3.1));
        let sl = DVec3::new(0.1, -0.4, 3.0);
        let (hl, sr, hr) = (
            sl + DVec3::Y * 0.5,
            sl - DVec3::X * 0.3,
            sl + DVec3::new(-0.2, 0.5, 0.0),
        );
        let joints: Vec<Joint> = [
            ("knee_left", knee),
            ("ankle_left", ankle),
            ("elbow_left", knee),
            ("shoulder_left", sl),
            ("hip_left", hl),
            ("shoulder_right", sr),
            ("hip_right", hr),
        ]
        .iter()
        .map(|&(n, at)| joint_at(n, at))
        .collect();
        centres_from_joints(&mut s, &joints);
        let shin = LIMB_CENTRES[3];
        let want = fitted.lerp(knee.lerp(ankle, shin.share), shin.weight);
        assert!(s.part(11).centre().unwrap().distance(want) < 1e-12);
        assert_eq!(s.part(7).centre(), Some(fitted));
        let [a, b, c, d] = TORSO_HALF_FROM_JOINTS;
        let to = sl * a + hl * b + sr * c + hr * d;
        let want = fitted.lerp(to, TORSO_CENTRE_WEIGHT);
        assert!(s.part(3).centre().unwrap().distance(want) < 1e-12);
    }

    /// A person facing the camera whose head shows its left half nearly whole and its right
    /// as a sliver: the near half moves toward the camera and out, the sliver away from it
    /// and in toward the head's middle, both down the body; an upper arm seen side-on moves
    /// away from the camera.
    #[test]
    fn residual_offsets_move_slivers_in_and_unseen_sides_back() {
        let (_, l, r, _) = facing_torso();
        let (hl, hr) = (DVec3::new(0.08, -0.45, 2.0), DVec3::new(-0.08, -0.45, 2.0));
        let arm = DVec3::new(0.2, -0.2, 2.0);
        let mut s = skeleton(&[
            (3, l, DVec3::Y, 0.25),
            (4, r, DVec3::Y, 0.25),
            (1, hl, DVec3::Y, 0.1),
            (2, hr, DVec3::Y, 0.1),
            (5, arm, DVec3::Y, 0.15),
        ]);
        for (class, n) in [(1, 950), (2, 50), (3, 500), (4, 500), (5, 300), (6, 300)] {
            s.parts[class - 1].points = n;
        }
        residual_offsets(&mut s);
        let moved = |class: u8, from: DVec3| s.part(class).centre().unwrap() - from;
        // The person's left is the camera's +x, down is +y. The near half moves toward the
        // camera, the sliver away, and across the view ray both move down.
        // The sizes are the table's (recomputed by `pose calibrate`); the directions are the
        // design's.
        let (near, far) = (moved(1, hl), moved(2, hr));
        assert!(near.z < -0.005 && far.z > 0.005, "{near} {far}");
        assert!(far.x > 0.005 && near.x > 0.0, "{near} {far}");
        for (d, at) in [(near, hl), (far, hr)] {
            let ray = at.normalize();
            assert!((d - ray * d.dot(ray)).y > 0.005, "{d}");
        }
        assert!(moved(5, arm).z > 0.005, "{}", moved(5, arm));
    }

    /// A shoulder placed low on the side of the body moves up toward its upper arm's top end,
    /// whichever way the arm's axis points; without a fitted arm it stays.
    #[test]
    fn shoulders_move_toward_their_upper_arms_top() {
        let neck = DVec3::new(0.0, -0.5, 2.0);
        let low = DVec3::new(0.2, -0.3, 2.0);
        let top = DVec3::new(0.2, -0.4, 2.0);
        for axis in [DVec3::Y, DVec3::NEG_Y] {
            let s = skeleton(&[(5, top + DVec3::Y * 0.15, axis, 0.15)]);
            let mut out: Vec<Joint> = JOINTS
                .iter()
                .map(|d| joint_at(d.name, DVec3::ZERO))
                .collect();
            let [n, l, r] =
                ["neck", "shoulder_left", "shoulder_right"].map(|n| joint_index(n).unwrap());
            out[n] = joint_at("neck", neck);
            out[l] = joint_at("shoulder_left", low);
            out[r] = joint_at("shoulder_right", low);
            shoulders_toward_arm_tops(&mut out, &s);
            let want = low.lerp(top, SHOULDER_ARM_TOP_SHARE);
            assert!(out[l].position().unwrap().distance(want) < 1e-12, "{axis}");
            assert_eq!(out[r].position(), Some(low));
        }
    }
}
