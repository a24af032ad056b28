//! Body joints from a person's labelled cloud: the fourteen joints a Kinect-style tracker
//! reports (head, neck, shoulders, elbows, wrists, hips, knees, ankles).
//!
//! A joint between two parts (neck, shoulder, elbow, hip, knee) lies where their clouds meet:
//! the mean of the points of each part within [`CONTACT`] of the other. A joint at the free end
//! of a part (wrist, ankle) lies along the part's axis from the joint at its other end, a
//! measured share of the way to the part's far end (the hand and the foot carry the labels of
//! the lower arm and leg). Both are moved from the visible surface into the body like the
//! surface fit's centres. The head is the head halves' centre.
//!
//! On predicted masks the boundary between two limb parts is ragged (labels mix over a band),
//! so the contact alone strays there: the elbow also uses the forearm's end along its fitted
//! axis, and the knee is the thigh's end (measured on held-out predicted masks, README
//! "Joints"). Every joint carries a confidence: how well the contact and the two parts' axis
//! ends agree, which ranks joints for average precision far better than their point counts.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::cloud::PartClouds;
use crate::fit::{
    self, fit_points, part_offset, Depth, FitParams, Skeleton, PART_DEPTH, TORSO_HALF_OUT,
};
use people::grid::Near;

/// Points of two parts closer than this (metres) are where the parts meet.
pub const CONTACT: f64 = 0.04;

/// How a joint is found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rule {
    /// The centre of the head halves (classes 1 and 2).
    HeadCentre,
    /// Where the parts of the first list meet those of the second, placed as `at` says.
    Between(&'static [u8], &'static [u8], Place),
    /// On the axis of `part`, from joint `from` (an index into [`JOINTS`]) a share of the way to
    /// the part's far end, pulled toward the part's far end (see [`Distal`]). Where `from` was
    /// only guessed (no contact), `past` metres back from the far end instead.
    Beyond {
        part: u8,
        from: usize,
        share: f64,
        distal: Distal,
        past: f64,
    },
}

/// A wrist's or ankle's pull toward its limb's far end: the centroid of the part's points
/// beyond `from` of its reach along the axis takes `weight` of the joint. The axis alone errs
/// across the limb wherever it is tilted (a hand or foot bent off the forearm or shin, a
/// shin's near half fitted askew): on the `room` calibration seed's ground-truth masks the
/// ankles that missed by more than 0.1 m lay a median 132 mm off the axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Distal {
    pub from: f64,
    pub weight: f64,
}

/// Where a joint between two parts is placed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Place {
    /// The contact of the two clouds.
    Contact,
    /// Halfway between the contact and the second part's end toward the first (its axis end
    /// at half its length from its centre), then [`FIRST_END_SHARE`] of the way to the first
    /// part's end toward the second: the elbow.
    ContactAndSecondEnd,
    /// The first part's end toward the second: the knee (the thigh is long, straight and
    /// well labelled; the knee's contact band is not).
    FirstEnd,
}

/// The elbow's share of the upper arm's end ([`Place::ContactAndSecondEnd`]): where the
/// network mixes the two arm parts' labels over the elbow, their contact and the forearm's
/// end wander with the mix, the upper arm's end (fitted from the whole part) less. The best of
/// 0.1–0.4 over the five calibration rows (README "Joints"): mean AP 86.14 → 86.29 %
/// (Kinect's scoring), every row up.
pub const FIRST_END_SHARE: f64 = 0.2;

/// One joint: its name, the generator's bone whose head is its ground truth (the head joint's
/// truth is the centre of the head halves), and how it is found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointDef {
    pub name: &'static str,
    pub bone: &'static str,
    pub rule: Rule,
}

const fn j(name: &'static str, bone: &'static str, rule: Rule) -> JointDef {
    JointDef { name, bone, rule }
}

/// The wrist's share of the way from elbow to fingertips, and the ankle's from knee to the
/// far end of the foot, measured on generated people (README "Pose"): 0.62 and 0.82 then.
/// Since the limb's own points place them (`within_limb`, the floor cleared), the true joint
/// of the estimates within 0.1 m lay a median 0.96–0.98 (wrists) and 1.05–1.06 (ankles) of
/// the way to the estimate on every calibration row, ground truth and predicted; the shares
/// were scaled by that (calibration mean AP 78.96 → 79.08 %, README "Joints").
pub const WRIST_SHARE: f64 = 0.60;
pub const ANKLE_SHARE: f64 = 0.86;

/// The pulls toward the far ends: the best of a grid (from 0.4–0.8, weight 0–1) over the five
/// calibration rows (README "Joints"), mean AP 79.04 → 80.24 %.
pub const WRIST_DISTAL: Distal = Distal {
    from: 0.5,
    weight: 0.5,
};
pub const ANKLE_DISTAL: Distal = Distal {
    from: 0.65,
    weight: 0.7,
};

/// How far a forearm's and a lower leg's points reach past the wrist and ankle along the
/// limb's axis (the hand; the heel and sole below the ankle), metres. A wrist or ankle whose
/// elbow or knee was only guessed (hidden, so its guess sits at the near end of what is seen)
/// is placed this far back from the far reach: a share of the way from the guess fell short.
/// On the `room-people` calibration seed's ground-truth masks (seed 88000) the ankles that
/// missed by more than 0.1 m lay a median 58 mm short along the shin, and 36 % of them had a
/// hidden knee (5 % of those found). The best of 0.15–0.21 m and 0.05–0.11 m over the five
/// calibration rows (README "Joints"): mean AP 85.73 → 85.88 % (Kinect's scoring).
pub const HAND_PAST_WRIST: f64 = 0.17;
pub const SOLE_PAST_ANKLE: f64 = 0.09;

/// The joints, in output order. Left is the person's left (odd classes).
pub const JOINTS: [JointDef; 14] = [
    j("head", "", Rule::HeadCentre),
    j(
        "neck",
        "neck_01",
        Rule::Between(&[1, 2], &[3, 4], Place::Contact),
    ),
    j(
        "shoulder_left",
        "upperarm_l",
        Rule::Between(&[3], &[5], Place::Contact),
    ),
    j(
        "shoulder_right",
        "upperarm_r",
        Rule::Between(&[4], &[6], Place::Contact),
    ),
    j(
        "elbow_left",
        "lowerarm_l",
        Rule::Between(&[5], &[7], Place::ContactAndSecondEnd),
    ),
    j(
        "elbow_right",
        "lowerarm_r",
        Rule::Between(&[6], &[8], Place::ContactAndSecondEnd),
    ),
    j(
        "wrist_left",
        "hand_l",
        Rule::Beyond {
            part: 7,
            from: 4,
            share: WRIST_SHARE,
            distal: WRIST_DISTAL,
            past: HAND_PAST_WRIST,
        },
    ),
    j(
        "wrist_right",
        "hand_r",
        Rule::Beyond {
            part: 8,
            from: 5,
            share: WRIST_SHARE,
            distal: WRIST_DISTAL,
            past: HAND_PAST_WRIST,
        },
    ),
    j(
        "hip_left",
        "thigh_l",
        Rule::Between(&[3], &[9], Place::Contact),
    ),
    j(
        "hip_right",
        "thigh_r",
        Rule::Between(&[4], &[10], Place::Contact),
    ),
    j(
        "knee_left",
        "calf_l",
        Rule::Between(&[9], &[11], Place::FirstEnd),
    ),
    j(
        "knee_right",
        "calf_r",
        Rule::Between(&[10], &[12], Place::FirstEnd),
    ),
    j(
        "ankle_left",
        "foot_l",
        Rule::Beyond {
            part: 11,
            from: 10,
            share: ANKLE_SHARE,
            distal: ANKLE_DISTAL,
            past: SOLE_PAST_ANKLE,
        },
    ),
    j(
        "ankle_right",
        "foot_r",
        Rule::Beyond {
            part: 12,
            from: 11,
            share: ANKLE_SHARE,
            distal: ANKLE_DISTAL,
            past: SOLE_PAST_ANKLE,
        },
    ),
];

/// Where the truth of a joint between parts lies from its estimate, in the person's body frame
/// (metres: up the torso, out to the joint's own side, and forward out of the chest): the
/// median over 400 one-person `room` samples (`raycast-gen --set room --seed 78000 --n 400`,
/// no validation seed), ground-truth masks, averaged over both sides. The contact of a thigh
/// with the torso lies low on the groin and the side of the hip, and the contact of an upper
/// arm with the torso low under the shoulder, so both joints sit higher and further in than
/// their contacts (README "Joints"). Elbows, knees and the neck moved by less than their
/// scatter there, or differently on set 1, and are left as they are.
const BODY_OFFSET: [(&str, [f64; 3]); 4] = [
    ("shoulder_left", [0.022, 0.005, 0.002]),
    ("shoulder_right", [0.022, 0.005, 0.002]),
    ("hip_left", [0.0285, 0.005, -0.0175]),
    ("hip_right", [0.0285, 0.005, -0.0175]),
];

/// A torso half with less than this share of the other's points shows the person side-on:
/// the best of 0–0.5 over the five calibration rows (README "Joints"), though 0.1–0.4 all
/// came within 0.1 point of it.
pub const LOPSIDED: f64 = 0.15;

/// The left and right torso halves' points (0 for a half not fitted).
fn torso_points(skel: &Skeleton) -> (f64, f64) {
    let n = |c: u8| {
        let p = skel.part(c);
        if p.centre.is_some() {
            p.points as f64
        } else {
            0.0
        }
    };
    (n(3), n(4))
}

/// Whether torso halves of `nl` and `nr` points show a person side-on (see [`LOPSIDED`]).
fn lopsided(nl: f64, nr: f64) -> bool {
    nl.min(nr) < LOPSIDED * nl.max(nr)
}

/// A person's body frame from the fitted torso halves: up the torso (toward the head where one
/// was fitted, else toward the camera's up, −y), out to the person's left, and forward
/// (left × up). Left is the left half's centre from the right's; but where one half has under
/// [`LOPSIDED`] of the other's points, or was not fitted, the person is seen side-on and the
/// fuller half faces the camera: left is then toward the camera (or away, for a right half),
/// square to up. A sliver's centre at the silhouette's edge says little: on the `room`
/// calibration seed's masks (seed 78000), for such people the halves' left was a median 35°
/// (ground truth) and 37° (predicted) off the true left, the view's 10° and 16°. `None`
/// without a fitted torso half.
pub fn body_frame(skel: &Skeleton) -> Option<[DVec3; 3]> {
    let (l, r) = (skel.part(3), skel.part(4));
    let halves: Vec<(DVec3, DVec3)> = [l, r]
        .iter()
        .filter_map(|p| Some((p.centre()?, p.axis()?)))
        .collect();
    let mid = halves.iter().map(|h| h.0).sum::<DVec3>() / halves.len().max(1) as f64;
    let up = halves
        .iter()
        .map(|h| fit::toward_head(skel, mid, h.1))
        .sum::<DVec3>()
        .try_normalize()?;
    let (nl, nr) = torso_points(skel);
    let left = match halves[..] {
        [(cl, _), (cr, _)] if !lopsided(nl, nr) => {
            (cl - cr).reject_from_normalized(up).try_normalize()?
        }
        _ => {
            // The fuller half's centre, and its side: +1 for the left.
            let (c, side) = if nl >= nr {
                (l.centre()?, 1.0)
            } else {
                (r.centre()?, -1.0)
            };
            fit::side_on_left(c, side, up)?
        }
    };
    Some([up, left, left.cross(up)])
}

/// Joint `name`'s entry of `table` as a displacement in `frame` (up, out to the joint's own
/// side, forward); `None` without a frame or an entry.
fn in_body_frame(
    table: &[(&str, [f64; 3])],
    name: &str,
    frame: Option<[DVec3; 3]>,
) -> Option<DVec3> {
    let [up, left, fwd] = frame?;
    let (_, o) = table.iter().find(|(n, _)| *n == name)?;
    let out = if name.ends_with("_right") {
        -left
    } else {
        left
    };
    Some(up * o[0] + out * o[1] + fwd * o[2])
}

/// `at` moved by joint `name`'s [`BODY_OFFSET`] in `frame` (unchanged for other joints).
fn body_offset(name: &str, at: DVec3, frame: Option<[DVec3; 3]>) -> DVec3 {
    at + in_body_frame(&BODY_OFFSET, name, frame).unwrap_or(DVec3::ZERO)
}

/// Where the torso's joints lie in the body frame from the middle of the two torso halves'
/// fitted centres (metres: up, out to the joint's side, forward): medians over the same 400
/// `room` samples as [`BODY_OFFSET`], both sides averaged. Where an arm or thigh was not seen,
/// its shoulder or hip is guessed there.
const TORSO_TEMPLATE: [(&str, [f64; 3]); 5] = [
    ("neck", [0.290, 0.0, 0.002]),
    ("shoulder_left", [0.201, 0.159, 0.002]),
    ("shoulder_right", [0.201, 0.159, 0.002]),
    ("hip_left", [-0.241, 0.100, -0.015]),
    ("hip_right", [-0.241, 0.100, -0.015]),
];

/// How far a hip lies below its contact for a thigh bent forward: `HIP_FLEXION_DROP ·
/// max(0, 1 − cos θ − HIP_FLEXION_FREE)` metres down the body, θ the angle between the thigh's
/// fitted axis and the torso's down. The thigh's contact with the torso climbs up the groin as
/// the hip bends: after [`BODY_OFFSET`] the hip's error up the body was about 0 for thighs
/// within 20° of the torso's down, +15 mm at 40–60°, +22–32 mm at 60–90° and +50 mm beyond,
/// on ground-truth and (more so) predicted masks of the calibration seeds (set 2 seed 5000,
/// `room` seed 78000). The two constants gave the best mean AP over the five calibration rows
/// (README "Joints").
pub const HIP_FLEXION_DROP: f64 = 0.06;
pub const HIP_FLEXION_FREE: f64 = 0.3;

/// The drop of [`HIP_FLEXION_DROP`] for joint `name` (zero but for hips, and without a body
/// frame or a fitted thigh), from the hip's contact `at` and its thigh's class.
fn flexion_drop(
    name: &str,
    skel: &Skeleton,
    thigh: u8,
    at: DVec3,
    frame: Option<[DVec3; 3]>,
) -> DVec3 {
    let part = skel.part(thigh);
    let (true, Some([up, _, _]), Some(c), Some(x)) =
        (name.starts_with("hip"), frame, part.centre(), part.axis())
    else {
        return DVec3::ZERO;
    };
    // The thigh's axis pointing away from the hip; 1 − cos θ = 1 + x·up.
    let x = if (c - at).dot(x) < 0.0 { -x } else { x };
    up * HIP_FLEXION_DROP * (1.0 + x.dot(up) - HIP_FLEXION_FREE).max(0.0)
}

/// The middle of the torso: the torso halves' centres' midpoint, or where one half was not
/// fitted or is a sliver (see [`LOPSIDED`]), the fuller half's centre moved [`TORSO_HALF_OUT`]
/// in along the frame's left.
fn torso_middle(skel: &Skeleton, frame: Option<[DVec3; 3]>) -> Option<DVec3> {
    let (l, r) = (skel.part(3), skel.part(4));
    let (nl, nr) = torso_points(skel);
    if let (Some(cl), Some(cr)) = (l.centre(), r.centre()) {
        if !lopsided(nl, nr) {
            return Some((cl + cr) / 2.0);
        }
    }
    let [_, left, _] = frame?;
    if nl >= nr {
        Some(l.centre()? - left * TORSO_HALF_OUT)
    } else {
        Some(r.centre()? + left * TORSO_HALF_OUT)
    }
}

/// Joint `name` from [`TORSO_TEMPLATE`], where it has one and the torso was fitted.
fn from_torso(name: &str, skel: &Skeleton, frame: Option<[DVec3; 3]>) -> Option<DVec3> {
    Some(torso_middle(skel, frame)? + in_body_frame(&TORSO_TEMPLATE, name, frame)?)
}

/// The share of a hip found from its contact that goes to the hip of [`TORSO_TEMPLATE`]: the
/// boundary between torso and thigh runs across the pelvis at any height on the thigh's front
/// (and clothes blur it), where the torso's middle, fitted from the whole torso, does not
/// wander. The best of 0.1–0.4 over the five calibration rows (README "Joints"): mean AP
/// 85.88 → 86.14 % (Kinect's scoring); a share for the shoulders lowered it at 0.2.
pub const HIP_TEMPLATE_SHARE: f64 = 0.3;

/// A hip's position `at` moved [`HIP_TEMPLATE_SHARE`] of the way to the template's hip where
/// the torso was fitted (other joints unchanged).
fn hip_toward_template(name: &str, at: DVec3, skel: &Skeleton, frame: Option<[DVec3; 3]>) -> DVec3 {
    if !name.starts_with("hip") {
        return at;
    }
    from_torso(name, skel, frame).map_or(at, |t| at.lerp(t, HIP_TEMPLATE_SHARE))
}

/// Confidence of a joint guessed from one part's axis end where the two parts' clouds do not
/// meet (a forearm or shin hidden, or a gap in the labels): below every joint found from a
/// contact, so that such guesses only ever add to average precision at the end of the ranking.
const GUESS_CONFIDENCE: f64 = 0.02;

/// A joint between limb parts `a` (upper) and `b` (lower) whose clouds do not meet: the
/// facing ends' midpoint where both were fitted, else the fitted part's end on the joint's
/// side: the upper part's end away from `base` (the joint at its other end, a shoulder or a
/// hip, or the torso half's centre), the lower part's end toward it. `None` where none can be
/// placed.
fn guessed_between(skel: &Skeleton, a: u8, b: u8, base: Option<DVec3>) -> Option<DVec3> {
    if let Some((ea, eb)) = facing_ends(skel, a, b) {
        return Some((ea + eb) / 2.0);
    }
    let base = base?;
    let end = |class: u8, away: bool| {
        let p = skel.part(class);
        let (c, x, h) = (p.centre()?, p.axis()?, p.half_length?);
        let x = if ((c - base).dot(x) < 0.0) == away {
            -x
        } else {
            x
        };
        Some(c + x * h)
    };
    end(a, true).or_else(|| end(b, false))
}

/// The class of a joint rule's part list with the most points (the first on a tie).
fn fullest(classes: &[u8], clouds: &PartClouds) -> u8 {
    classes
        .iter()
        .copied()
        .rev()
        .max_by_key(|&c| clouds.part(c).len())
        .expect("a joint's part list is not empty")
}

/// The index in [`JOINTS`] of the joint between the torso and limb part `class`.
fn joint_above(class: u8) -> Option<usize> {
    JOINTS
        .iter()
        .position(|d| matches!(d.rule, Rule::Between(_, b, _) if b == [class]))
}

/// The index in [`JOINTS`] of the joint named `name`.
fn joint_index(name: &str) -> Option<usize> {
    JOINTS.iter().position(|d| d.name == name)
}

/// An estimated joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    pub name: String,
    /// Camera frame, metres; `None` where the parts it needs were not seen.
    pub position: Option<[f64; 3]>,
    /// How many points support it (contact points, or the part's points).
    pub support: usize,
    /// 0..1; ranks joints for average precision. Between two parts: 1 / (1 + d / 0.1 m), d
    /// the disagreement of the contact with the parts' axis ends (see [`agreement`]), times
    /// the two parts' fit confidences and n / (n + 100) of the smaller part's n points; at a
    /// free end: that of the joint it is measured from times its part's fit's and n / (n +
    /// 300) of its n points; the head: n / (n + 100) of its n points.
    #[serde(default)]
    pub confidence: f64,
}

impl Joint {
    pub fn position(&self) -> Option<DVec3> {
        self.position.map(DVec3::from_array)
    }
}

/// Most points of a part the contact search looks at: an even subsample of larger parts (the
/// contact's mean hardly moves, and a torso at 1 m has 30,000 points).
const CONTACT_SAMPLE: usize = 600;

/// The ends of parts `a` and `b` that face each other: each fitted centre moved half the
/// part's length along its axis toward the other's centre. `None` unless both were fitted.
fn facing_ends(skel: &Skeleton, a: u8, b: u8) -> Option<(DVec3, DVec3)> {
    let (pa, pb) = (skel.part(a), skel.part(b));
    let (ca, xa, ha) = (pa.centre()?, pa.axis()?, pa.half_length?);
    let (cb, xb, hb) = (pb.centre()?, pb.axis()?, pb.half_length?);
    let toward = |x: DVec3, from: DVec3, to: DVec3| if (to - from).dot(x) < 0.0 { -x } else { x };
    Some((ca + toward(xa, ca, cb) * ha, cb + toward(xb, cb, ca) * hb))
}

/// Disagreement (metres) of three estimates of one joint that fail in different ways: the
/// contact of the clouds against the midpoint of the facing axis ends, plus the gap between
/// those ends, as a confidence 1 / (1 + d / 0.1 m). Without both fits, d counts as 0.2 m.
/// On predicted masks of held-out files this ranked elbows and knees for average precision
/// 0.1–0.2 better than the contact's point count, and torso joints about as well.
fn agreement(contact: DVec3, ends: Option<(DVec3, DVec3)>) -> f64 {
    let d = ends.map_or(0.2, |(ea, eb)| {
        contact.distance((ea + eb) / 2.0) + ea.distance(eb)
    });
    1.0 / (1.0 + d / 0.1)
}

/// Every `k`-th point, so that at most [`CONTACT_SAMPLE`] remain.
fn thinned(p: &[DVec3]) -> impl Iterator<Item = &DVec3> {
    p.iter().step_by(p.len().div_ceil(CONTACT_SAMPLE).max(1))
}

/// Points of `a` within [`CONTACT`] of some point of `b` (a hash grid of `b`'s points).
fn touching(a: &[DVec3], b: &[DVec3]) -> Vec<DVec3> {
    let near = Near::new(thinned(b).copied(), CONTACT);
    thinned(a)
        .filter(|p| near.any_within(**p))
        .copied()
        .collect()
}

/// How far to move a point of part `class`'s visible surface into the part, along its view
/// ray (the surface fit's offset for that part; zero where the part was not fitted).
fn inward(skel: &Skeleton, class: u8, at: DVec3) -> DVec3 {
    let p = skel.part(class);
    let (Some(axis), Some(ev)) = (p.axis(), p.eigenvalues) else {
        return DVec3::ZERO;
    };
    let k = class as usize - 1;
    if let Depth::Metres(_) = PART_DEPTH[k] {
        return part_offset(k, at, 0.0);
    }
    let across = axis.cross(at.normalize_or_zero());
    if across.length() < 0.3 {
        return DVec3::ZERO;
    }
    // The spread across the image is the middle eigenvalue for a limb seen side-on.
    part_offset(k, at, ev[1])
}

/// A lower leg's points within this share of its reach from the knee show the shin's own
/// direction: the foot at its far end bends the whole part's axis.
const SHIN_SHARE: f64 = 0.6;

/// The direction of a lower leg's near half alone (its points from 5 % to [`SHIN_SHARE`] of
/// the part's reach along `axis` from the knee `base`), where that fit is a shin's: `None` for
/// a forearm, and where the near half reaches less than 70 % as far as the whole part (the fit
/// strayed across the limb). Forearms keep the whole part's axis: where the labels of the two arm parts
/// mix over the elbow, the near half's fit strayed across the arm, and a hand bends the axis
/// less than a foot. Measured on calibration seeds (set 1 seed 4000, set 2 seed 5000, `room`
/// seed 78000; README "Joints"): wrist AP on the `room` file's ground-truth masks 44 → 66–71 %,
/// on set 2's predicted masks 43–44 → 57–59 %; set 1's ground truth lost 0–2 points.
fn shin_axis(pts: &[DVec3], base: DVec3, axis: DVec3, part: u8) -> Option<DVec3> {
    // Classes 11 and 12 are the lower legs; 7 and 8 the forearms.
    if !matches!(part, 11 | 12) {
        return None;
    }
    let reach = far_reach(pts, base, axis);
    let near: Vec<DVec3> = pts
        .iter()
        .filter(|p| (0.05 * reach..SHIN_SHARE * reach).contains(&(**p - base).dot(axis)))
        .copied()
        .collect();
    let a = fit_points(&near, &FitParams::plain())?.axis();
    let a = if a.dot(axis) < 0.0 { -a } else { a };
    (far_reach(pts, base, a) >= 0.7 * reach).then_some(a)
}

/// How far the part's points reach from `base` along `axis`: the 98th percentile, robust to a
/// few stray points.
fn far_reach(pts: &[DVec3], base: DVec3, axis: DVec3) -> f64 {
    let mut t: Vec<f64> = pts.iter().map(|p| (*p - base).dot(axis)).collect();
    let at = (t.len() - 1) * 98 / 100;
    *t.select_nth_unstable_by(at, f64::total_cmp).1
}

/// Farthest a lower leg's points (shin and foot) may lie from the knee, metres, for the ankle.
pub const SHIN_REACH: f64 = 0.55;

/// Farthest a forearm's points may lie from its fitted axis, metres, for the wrist.
pub const FOREARM_RADIUS: f64 = 0.12;

/// A wrist's or ankle's confidence is scaled by n / (n + this) of the n limb points it was
/// placed from: the best of 30–5,000 (and ln(1 + n)) over the five calibration rows (README
/// "Joints"), 78.50 → 78.78 % mean AP there.
pub const FREE_END_POINTS: f64 = 300.0;

/// A joint between two parts has its confidence scaled by n / (n + this), n the smaller part's
/// points: the best of 30–1,000 over the five calibration rows, 78.78 → 78.96 % mean AP.
pub const CONTACT_PART_POINTS: f64 = 100.0;

/// Fewer points than this beyond [`Distal::from`]: no pull toward the far end.
const MIN_FAR_POINTS: usize = 5;

/// Fewer points than this within reach: the ankle or wrist uses all of the part's points.
const MIN_LIMB_POINTS: usize = 10;

/// The points of free-end part `part` (a forearm or a lower leg) that can belong to it, for
/// its wrist or ankle: a lower leg's within [`SHIN_REACH`] of the knee `base`, a forearm's
/// within [`FOREARM_RADIUS`] of its fitted axis (through `centre` along `axis`). Labels the
/// network spilled onto the floor and the sensor's stray points at a limb's edge stretch the
/// part's reach far beyond the limb. Chosen on calibration seeds (set 1 seed 4000, set 2 seed
/// 5000, `room` seed 78000; README "Joints"), with the floor cleared: the `room` file's joint
/// AP rose 75.4 → 77.5 % on ground-truth masks and 48.2 → 48.4 % on predicted ones, sets 1
/// and 2 unchanged. A radius around the shin's axis would also cut the foot, which set 1's
/// ankles need.
fn within_limb(
    pts: &[DVec3],
    base: DVec3,
    axis: DVec3,
    centre: Option<DVec3>,
    part: u8,
) -> Vec<DVec3> {
    let centre = centre.unwrap_or(base);
    // Classes 11 and 12 are the lower legs; 7 and 8 the forearms.
    let keep = |p: &DVec3| match part {
        11 | 12 => p.distance(base) <= SHIN_REACH,
        _ => (*p - centre).reject_from_normalized(axis).length() <= FOREARM_RADIUS,
    };
    pts.iter().copied().filter(keep).collect()
}

/// The joints of one person from their part clouds and fitted skeleton, in [`JOINTS`] order.
pub fn estimate_joints(clouds: &PartClouds, skel: &Skeleton) -> Vec<Joint> {
    let mut out: Vec<Joint> = Vec::with_capacity(JOINTS.len());
    let frame = body_frame(skel);
    for def in &JOINTS {
        let (position, support, confidence) = match def.rule {
            Rule::HeadCentre => {
                let c: Vec<DVec3> = [1u8, 2]
                    .iter()
                    .filter_map(|&c| skel.part(c).centre())
                    .collect();
                let n = clouds.part(1).len() + clouds.part(2).len();
                // By its points, which ranked heads better than their fits' confidence.
                let conf = n as f64 / (n as f64 + 100.0);
                match c.len() {
                    0 => (None, 0, 0.0),
                    k => (Some(c.iter().sum::<DVec3>() / k as f64), n, conf),
                }
            }
            Rule::Between(a, b, place) => {
                let pa: Vec<DVec3> = a.iter().flat_map(|&c| clouds.part(c)).copied().collect();
                let pb: Vec<DVec3> = b.iter().flat_map(|&c| clouds.part(c)).copied().collect();
                let mut contact = touching(&pa, &pb);
                contact.extend(touching(&pb, &pa));
                let limb = matches!(place, Place::ContactAndSecondEnd | Place::FirstEnd);
                if contact.is_empty() {
                    // Elbows and knees from a limb part's end, the torso's joints from the torso.
                    // From the shoulder or hip, else from the torso half's centre.
                    let torso = if a[0] % 2 == 1 { 3 } else { 4 };
                    let base = joint_above(a[0])
                        .and_then(|j| out.get(j)?.position())
                        .or_else(|| skel.part(torso).centre());
                    let guess = if limb {
                        guessed_between(skel, a[0], b[0], base)
                    } else {
                        from_torso(def.name, skel, frame)
                    };
                    match guess {
                        Some(at) => (Some(at), 0, GUESS_CONFIDENCE),
                        None => (None, 0, 0.0),
                    }
                } else {
                    let m = contact.iter().sum::<DVec3>() / contact.len() as f64;
                    // Into the thinner of the two parts (the joint sits inside both). Of the
                    // neck's head and torso halves, the fuller of each pair: the far half of a
                    // person seen side-on is a sliver, often not fitted at all, and the left
                    // halves' missing fits had left the neck unmoved (22 mm nearer the camera
                    // than with the right side far, README "Joints").
                    let (ca, cb) = (fullest(a, clouds), fullest(b, clouds));
                    let (da, db) = (inward(skel, ca, m), inward(skel, cb, m));
                    let d = if da.length() < db.length() { da } else { db };
                    let contact_at = m + d;
                    let ends = facing_ends(skel, ca, cb);
                    let at = match (place, ends) {
                        (Place::ContactAndSecondEnd, Some((ea, eb))) => {
                            ((contact_at + eb) / 2.0).lerp(ea, FIRST_END_SHARE)
                        }
                        (Place::FirstEnd, Some((ea, _))) => ea,
                        _ => contact_at,
                    };
                    let at = body_offset(def.name, at, frame);
                    let at = at - flexion_drop(def.name, skel, b[0], contact_at, frame);
                    let at = hip_toward_template(def.name, at, skel, frame);
                    let sure = |cs: &[u8]| {
                        cs.iter()
                            .map(|&c| skel.part(c).confidence)
                            .fold(0.0, f64::max)
                    };
                    // Times both parts' fit confidences (the surest of a list): a contact of
                    // well-fitted parts is surer. On predicted masks of the calibration rows
                    // this ranked shoulders 6–9 points of AP better (README "Joints").
                    // And by the smaller part's points, as the free ends below.
                    let n = pa.len().min(pb.len()) as f64;
                    let conf = agreement(contact_at, ends)
                        * sure(a)
                        * sure(b)
                        * (n / (n + CONTACT_PART_POINTS));
                    (Some(at), contact.len(), conf)
                }
            }
            Rule::Beyond {
                part,
                from,
                share,
                distal,
                past,
            } => {
                let pts = clouds.part(part);
                match (out[from].position(), skel.part(part).axis(), pts.is_empty()) {
                    (Some(base), Some(axis), false) => {
                        let kept = within_limb(pts, base, axis, skel.part(part).centre(), part);
                        let pts: &[DVec3] = if kept.len() >= MIN_LIMB_POINTS {
                            &kept
                        } else {
                            pts
                        };
                        let centre = pts.iter().sum::<DVec3>() / pts.len() as f64;
                        let axis = fit::facing(axis, centre - base);
                        let axis = shin_axis(pts, base, axis, part).unwrap_or(axis);
                        // As sure as the joint it starts from and the part's axis, and surer
                        // the more of the limb was seen.
                        let n = pts.len() as f64;
                        let conf = out[from].confidence
                            * skel.part(part).confidence
                            * (n / (n + FREE_END_POINTS));
                        // A guessed elbow or knee has no contact behind it.
                        let from_far = (out[from].support == 0).then_some(past);
                        let at = free_end(pts, base, axis, share, from_far, distal);
                        (Some(at), pts.len(), conf)
                    }
                    _ => (None, 0, 0.0),
                }
            }
        };
        out.push(Joint {
            name: def.name.into(),
            position: position.map(|p: DVec3| p.to_array()),
            support,
            confidence,
        });
    }
    mirror_far_side(&mut out, clouds, frame);
    neck_toward_head(&mut out, frame);
    out
}

/// How far a shoulder of a surface fit moves, after every other rule, toward its upper arm's top end (the
/// fitted centre half the part's length along its axis, toward the neck; seventeenth
/// session). Where the network mixes torso and upper-arm labels down the side of the body
/// (arms hanging at the sides), the contact runs down the arm and its mean lies low and in
/// toward the midline (on the calibration rows' predicted masks, shoulders on the side facing
/// the camera of people seen side-on lay a median 38–46 mm low and 61–78 mm in), while the
/// arm's fitted axis still ends near the shoulder. The best of 0–0.4 over the seven
/// calibration rows of [`HEAD_DEPTH_BY_SHARE`]: mean AP 83.13 → 83.41 % (`room` predicted
/// 64.32 → 65.12 %, `room-people` predicted 55.85 → 56.50, set 2 predicted 81.36 → 81.76;
/// `room` ground truth 93.76 → 93.64).
pub const SHOULDER_ARM_TOP_SHARE: f64 = 0.3;

/// Each shoulder moved [`SHOULDER_ARM_TOP_SHARE`] of the way to its upper arm's top end,
/// where the arm and the neck were placed.
fn shoulders_toward_arm_tops(out: &mut [Joint], skel: &Skeleton) {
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

/// Each limb part's centre blended with the place its two joints imply: `share` of the way
/// from the joint above to the joint below (where the generator's part centroid lies between
/// its bones' heads, a median over the four calibration files' ground truth), taking `weight`
/// of it. A limb's visible points miss what furniture, the image's edge or the body itself
/// hides, and a lower leg's take in the foot, while its joints come from contacts, axis ends
/// and far reaches. The weights are the best of 0–1 (steps of 0.125–0.25) for the median
/// centre error over the calibration rows, ground-truth and predicted masks (README "Part
/// centres"): lower legs 52.3 → 37.3 mm (ground truth) and 71.7 → 58.2 mm (predicted).
pub const LIMB_CENTRES: [LimbCentre; 4] = [
    limb([5, 6], ["shoulder", "elbow"], 0.42, 0.25),
    limb([7, 8], ["elbow", "wrist"], 0.865, 0.5),
    limb([9, 10], ["hip", "knee"], 0.515, 0.25),
    limb([11, 12], ["knee", "ankle"], 0.695, 0.75),
];

const fn limb(classes: [u8; 2], joints: [&'static str; 2], share: f64, weight: f64) -> LimbCentre {
    LimbCentre {
        classes,
        joints,
        share,
        weight,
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

/// Where a torso half's centroid lies as a weighted mean of the shoulders and hips: its own
/// side's shoulder and hip, then the other side's (least squares on the ground-truth joints of
/// the four calibration files, 2,250 halves; median residual 15.5 mm). A torso half takes
/// [`TORSO_CENTRE_WEIGHT`] of that place: the torso's boundaries with arms, thighs and the
/// other half run anywhere clothes and the view put them, and one seen side-on is a sliver.
pub const TORSO_HALF_FROM_JOINTS: [f64; 4] = [0.43, 0.40, 0.10, 0.07];

/// The best of 0–1 (steps of 0.125–0.25) over the calibration rows (README "Part centres"):
/// torso halves on the `room` seed's ground-truth masks 49.7 → 36.4 mm median, predicted
/// 70.8 → 54.0 mm.
pub const TORSO_CENTRE_WEIGHT: f64 = 0.75;

/// [`residual_offsets`]' tables by share (at 0.05, 0.15, …, 0.95 of the pair's points; see
/// [`read_bins`]), metres. Head halves along the view ray, in place of the surface fit's fixed
/// [`fit::HEAD_DEPTH`]: seen side-on, the near half shows its whole side, whose centroid lies
/// little in front of the half's, and the far half a sliver at the silhouette's edge, far in
/// front of its own; a head seen from the front splits evenly. (Joints are placed with the
/// fixed depth: the head joint is the halves' mean, and where the far half is a sliver or
/// missing the head's centre lies behind the near half's.) Head halves out to their side: a
/// far half's sliver lay 21–25 mm too far out, a near half showing most of the head 8–12 mm
/// too far in. Torso halves along the view ray (a half showing a third of the torso lay 16–20
/// mm too near, one showing nearly all of it 13–24 mm too far) and out to their side (halves
/// showing over half of the torso 12–18 mm too far in).
pub const HEAD_DEPTH_BY_SHARE: [f64; 10] = [
    0.076, 0.079, 0.075, 0.072, 0.066, 0.056, 0.050, 0.043, 0.036, 0.026,
];
/// See [`HEAD_DEPTH_BY_SHARE`].
pub const HEAD_OUT_BY_SHARE: [f64; 10] = [
    -0.025, -0.021, -0.012, -0.004, 0.003, 0.008, 0.011, 0.012, 0.012, 0.007,
];
/// See [`HEAD_DEPTH_BY_SHARE`].
pub const TORSO_DEPTH_BY_SHARE: [f64; 10] = [
    -0.012, -0.007, 0.018, 0.025, 0.017, 0.013, 0.011, 0.004, -0.001, -0.018,
];
/// See [`HEAD_DEPTH_BY_SHARE`]: upper arms along the view ray, after [`UPPER_ARM_BACK`] (an arm
/// showing nearly all of the two arms' points, the other hidden behind the body, lay 5–32 mm
/// too far on every row; a far arm's sliver 8–88 mm too near).
pub const UPPER_ARM_DEPTH_BY_SHARE: [f64; 10] = [
    0.038, 0.015, 0.003, 0.0, -0.002, -0.005, -0.005, -0.008, -0.011, -0.016,
];
/// See [`HEAD_DEPTH_BY_SHARE`].
pub const TORSO_OUT_BY_SHARE: [f64; 10] = [
    0.012, 0.015, -0.004, -0.011, -0.001, 0.012, 0.018, 0.018, 0.013, 0.006,
];

/// [`residual_offsets`]' tables by slant (|cos| of the fitted axis and the view ray, at 0.0625,
/// 0.1875, …, 0.9375), metres along the view ray. A limb pointing at the camera shows its near
/// end most, and its points' spread across the image no longer gives its radius: forearms lay
/// 11–19 mm too near from a slant of 0.6 up, thighs 12–25 mm; thighs seen side-on 4–14 mm too
/// far.
pub const FOREARM_DEPTH_BY_SLANT: [f64; 8] =
    [0.001, 0.002, 0.003, 0.004, 0.007, 0.011, 0.016, 0.019];
/// See [`FOREARM_DEPTH_BY_SLANT`].
pub const THIGH_DEPTH_BY_SLANT: [f64; 8] =
    [-0.010, -0.010, -0.006, -0.004, -0.003, 0.002, 0.012, 0.025];

/// [`residual_offsets`]' fixed moves, metres: upper arms and lower legs back, square to their
/// axis (pooled medians 10.6–11.0 and 12.7–13.0 mm too near; 7–15 mm on each row), head halves
/// down the body (the camera does not see under the chin and jaw: 7.3–8.6 mm too high, 5–14
/// on each row).
pub const UPPER_ARM_BACK: f64 = 0.011;
/// See [`UPPER_ARM_BACK`].
pub const LOWER_LEG_BACK: f64 = 0.013;
/// See [`UPPER_ARM_BACK`].
pub const HEAD_DOWN: f64 = 0.008;

/// Moves every fitted limb centre of `skel` toward the place its joints imply, as
/// [`LIMB_CENTRES`] says, and each torso half's as [`TORSO_HALF_FROM_JOINTS`] says (parts
/// without all their joints stay).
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
fn read_bins(table: &[f64], x: f64) -> f64 {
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
/// there the shoulders' move cost the plain joints 3.6–3.8 points of mean AP on the room files'
/// ground-truth masks.
pub fn finish_surface_fit(skel: &mut Skeleton, joints: &mut [Joint]) {
    shoulders_toward_arm_tops(joints, skel);
    centres_from_joints(skel, joints);
    residual_offsets(skel);
}

/// The surface fit's last step: each part's centre moves by the median error that remained
/// for centres like it on the seven calibration rows (ground-truth masks of set 1 seed 4000,
/// set 2 seed 5000, `room` seed 78000 and `room-people` seed 88000, and the shipped model's
/// masks of the last three; seventeenth session), where every row agreed on its sign: by the
/// share of its pair's points for head and torso halves, by its axis' slant to the view ray for
/// forearms and thighs, by a fixed distance for upper arms and lower legs. Directions: the view
/// ray, the person's `out` to the part's side and down the body (the body frame, where one was
/// found), and the view ray's part square to the fitted axis, where a limb's unseen far side
/// lies.
pub fn residual_offsets(skel: &mut Skeleton) {
    let frame = body_frame(skel);
    let (left, down) = frame.map_or((DVec3::ZERO, DVec3::Y), |[up, left, _]| (left, -up));
    // Each part's share of its pair's points (heads, torso halves, upper arms).
    let shares: [f64; 6] = std::array::from_fn(|k| {
        let pair = k & !1;
        let n = (skel.parts[pair].points + skel.parts[pair + 1].points).max(1);
        skel.parts[k].points as f64 / n as f64
    });
    for (k, part) in skel.parts.iter_mut().enumerate() {
        let (Some(c), Some(axis)) = (part.centre(), part.axis()) else {
            continue;
        };
        let ray = c.normalize_or_zero();
        // Even indices (odd classes) are the person's left parts.
        let out = if k % 2 == 0 { left } else { -left };
        let back = ray
            .reject_from_normalized(axis)
            .try_normalize()
            .unwrap_or(DVec3::ZERO);
        let slant = axis.dot(ray).abs();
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

/// A wrist or ankle on the limb's points `pts`, from `base` (the elbow or knee) along `axis`
/// (pointing down the limb): `share` of the way to the points' far reach, or `from_far` metres
/// back from it where the base was only guessed; then pulled toward the far end's centroid
/// as `distal` says.
fn free_end(
    pts: &[DVec3],
    base: DVec3,
    axis: DVec3,
    share: f64,
    from_far: Option<f64>,
    distal: Distal,
) -> DVec3 {
    let reach = far_reach(pts, base, axis);
    let at = match from_far {
        Some(past) => base + axis * (reach - past).max(0.0),
        None => base + axis * reach * share,
    };
    let (sum, n) = pts
        .iter()
        .filter(|p| (**p - base).dot(axis) >= distal.from * reach)
        .fold((DVec3::ZERO, 0usize), |(s, n), p| (s + *p, n + 1));
    match n {
        0..MIN_FAR_POINTS => at,
        n => at * (1.0 - distal.weight) + (sum / n as f64) * distal.weight,
    }
}

/// The neck takes [`NECK_HEAD_WEIGHT`] of a point [`NECK_BELOW_HEAD`] metres below the head's
/// centre along the body's up: where the labels of head and torso mix over the neck (predicted
/// masks), their contact strays while the head's centre, fitted from the whole head, does not.
/// The best of a grid (0.04–0.25 m, weight 0–0.7) over the five calibration rows (README
/// "Joints"), mean AP 80.24 → 80.54 %, most of it on predicted masks.
pub const NECK_BELOW_HEAD: f64 = 0.07;
pub const NECK_HEAD_WEIGHT: f64 = 0.5;

/// The neck moved toward the head as [`NECK_HEAD_WEIGHT`] says, where both and a body frame
/// were found.
fn neck_toward_head(out: &mut [Joint], frame: Option<[DVec3; 3]>) {
    let (Some(h), Some(n), Some([up, _, _])) = (joint_index("head"), joint_index("neck"), frame)
    else {
        return;
    };
    if let (Some(head), Some(neck)) = (out[h].position(), out[n].position()) {
        let below = head - up * NECK_BELOW_HEAD;
        out[n].position =
            Some((neck * (1.0 - NECK_HEAD_WEIGHT) + below * NECK_HEAD_WEIGHT).to_array());
    }
}

/// A torso half with at most `FAR_SIDE_RATIO.0` of the other half's points takes its full
/// [`FAR_SIDE_PULL`] toward the mirrored near side; one with `FAR_SIDE_RATIO.1` or more takes
/// none, linearly between.
pub const FAR_SIDE_RATIO: (f64, f64) = (0.2, 0.6);

/// Share of a far-side shoulder and hip taken from the near side's mirrored twin, at most.
pub const FAR_SIDE_PULL: [(&str, f64); 2] = [("shoulder", 0.7), ("hip", 0.5)];

/// The shoulder and hip on the far side of a person seen from the side, pulled toward their
/// near-side twins mirrored across the body's midplane (through the neck, along the body's up,
/// square to the near shoulder's offset from the neck). Seen from the side, the far torso half
/// and limbs show only slivers at the silhouette's edge, and their contact lands anywhere
/// along the body's depth: on the `room` calibration seed's ground-truth masks (seed 78000),
/// far shoulders and hips of people turned more than about 40° missed by 0.1 m five times as
/// often as near ones (53–60 % against 5–9 %), mostly forward or back. The far side is the
/// torso half with fewer points. The constants were chosen over the five calibration rows
/// (README "Joints"): they lost at most 0.1 point of mean AP on any row.
fn mirror_far_side(out: &mut [Joint], clouds: &PartClouds, frame: Option<[DVec3; 3]>) {
    let at = |out: &[Joint], n: &str| {
        let i = joint_index(n)?;
        Some((i, out[i].position()?))
    };
    let Some(([up, _, _], (_, neck))) = frame.zip(at(out, "neck")) else {
        return;
    };
    // Classes 3 and 4 are the torso's left and right halves.
    let (nl, nr) = (clouds.part(3).len() as f64, clouds.part(4).len() as f64);
    let (far, near, ratio) = if nl < nr {
        ("left", "right", nl / nr)
    } else {
        ("right", "left", nr / nl.max(1.0))
    };
    let (lo, hi) = FAR_SIDE_RATIO;
    let share = ((hi - ratio) / (hi - lo)).clamp(0.0, 1.0);
    let Some((_, shoulder)) = at(out, &format!("shoulder_{near}")) else {
        return;
    };
    let Some(side) = (shoulder - neck).reject_from_normalized(up).try_normalize() else {
        return;
    };
    for (joint, pull) in FAR_SIDE_PULL {
        let w = pull * share;
        let Some((_, twin)) = at(out, &format!("{joint}_{near}")) else {
            continue;
        };
        let mirrored = twin - side * (2.0 * (twin - neck).dot(side));
        let i = joint_index(&format!("{joint}_{far}")).expect("every mirrored joint has a twin");
        match out[i].position() {
            Some(p) if w > 0.0 => out[i].position = Some((p * (1.0 - w) + mirrored * w).to_array()),
            Some(_) => {}
            // Not seen at all: the twin's mirror image, as a guess.
            None if share > 0.0 => {
                out[i].position = Some(mirrored.to_array());
                out[i].confidence = GUESS_CONFIDENCE;
            }
            None => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A found joint at `at` (support 10, confidence 0.5).
    fn joint_at(name: &str, at: DVec3) -> Joint {
        Joint {
            name: name.into(),
            position: Some(at.to_array()),
            support: 10,
            confidence: 0.5,
        }
    }

    /// A skeleton with the given parts fitted: (class, centre, axis, half length).
    fn skeleton(parts: &[(u8, DVec3, DVec3, f64)]) -> Skeleton {
        let mut s = Skeleton::none_found();
        for &(c, centre, axis, h) in parts {
            let p = &mut s.parts[c as usize - 1];
            (p.missing, p.confidence) = (false, 0.9);
            p.centre = Some(centre.to_array());
            p.axis = Some(axis.to_array());
            p.half_length = Some(h);
        }
        s
    }

    /// The torso's middle 2 m in front of the camera, the torso halves' centres 8 cm to either
    /// side (the left at +x) and a head half 0.45 m above: a person facing the camera, upright.
    fn facing_torso() -> (DVec3, DVec3, DVec3, (u8, DVec3, DVec3, f64)) {
        let at = DVec3::new(0.0, 0.0, 2.0);
        let (l, r) = (at + DVec3::X * 0.08, at - DVec3::X * 0.08);
        (at, l, r, (1, at - DVec3::Y * 0.45, DVec3::Y, 0.1))
    }

    /// A person facing the camera 2 m away, upright (camera y points down): up is −y whatever
    /// the axes' signs, their left is the camera's +x (where the left half's centre lies), and
    /// forward points back at the camera.
    #[test]
    fn body_frame_follows_the_torso_halves_and_the_head() {
        let (at, l, r, head) = facing_torso();
        let s = skeleton(&[(3, l, DVec3::Y, 0.25), (4, r, DVec3::NEG_Y, 0.25), head]);
        let [up, left, fwd] = body_frame(&s).unwrap();
        assert!(up.distance(DVec3::NEG_Y) < 1e-12, "{up}");
        assert!(left.distance(DVec3::X) < 1e-12, "{left}");
        assert!(fwd.distance(DVec3::NEG_Z) < 1e-12, "{fwd}");
        // The hip moves up and out to its own side; a joint without an offset stays.
        let hip = body_offset("hip_right", at, Some([up, left, fwd]));
        assert!(hip.y < at.y && hip.x < at.x, "{hip}");
        assert_eq!(body_offset("knee_right", at, Some([up, left, fwd])), at);
        // Without a head, "up" is the camera's up.
        assert!(body_frame(&skeleton(&[(3, l, DVec3::Y, 0.25), (4, r, DVec3::Y, 0.25)])).is_some());
        assert!(body_frame(&skeleton(&[head])).is_none());
        // One half alone, or beside a sliver of the other, shows the person side-on: their left
        // faces the camera when it is the left half, and the torso's middle lies in from it.
        let alone = skeleton(&[(3, l, DVec3::Y, 0.25), head]);
        let [_, left, _] = body_frame(&alone).unwrap();
        assert!(left.distance(-l.normalize()) < 1e-12, "{left}");
        let mid = torso_middle(&alone, body_frame(&alone)).unwrap();
        assert!(
            mid.distance(l + l.normalize() * TORSO_HALF_OUT) < 1e-12,
            "{mid}"
        );
        let mut sliver = skeleton(&[(3, l, DVec3::Y, 0.25), (4, r, DVec3::Y, 0.25), head]);
        (sliver.parts[2].points, sliver.parts[3].points) = (20, 1000);
        let [_, left, _] = body_frame(&sliver).unwrap();
        assert!(left.distance(r.normalize()) < 1e-12, "{left}");
        sliver.parts[2].points = 900;
        assert!(
            torso_middle(&sliver, body_frame(&sliver))
                .unwrap()
                .distance(at)
                < 1e-12
        );
    }

    /// Seen from the side (the left torso half with a tenth of the right's points), the far
    /// left shoulder and hip move their [`FAR_SIDE_PULL`] of the way to the right ones mirrored
    /// across the body's midplane; seen from the front (equal halves), nothing moves.
    #[test]
    fn the_far_side_of_a_side_view_leans_on_its_mirrored_twins() {
        let joint = joint_at;
        // Upright (up is −y), seen from the person's right: their left is the camera's +z.
        let neck = DVec3::new(0.0, -0.5, 3.0);
        let mut out: Vec<Joint> = JOINTS
            .iter()
            .map(|d| joint(d.name, DVec3::new(0.0, 0.0, 3.0)))
            .collect();
        let set = |out: &mut Vec<Joint>, name: &str, at: DVec3| {
            let i = JOINTS.iter().position(|d| d.name == name).unwrap();
            out[i] = joint(name, at);
            i
        };
        set(&mut out, "neck", neck);
        let sl = set(
            &mut out,
            "shoulder_left",
            neck + DVec3::new(0.2, 0.05, 0.16),
        );
        let sr = set(
            &mut out,
            "shoulder_right",
            neck + DVec3::new(0.0, 0.05, -0.16),
        );
        let hl = set(&mut out, "hip_left", neck + DVec3::new(-0.1, 0.5, 0.2));
        let hr = set(&mut out, "hip_right", neck + DVec3::new(0.03, 0.5, -0.1));
        let clouds = |left: usize, right: usize| {
            let mut c = PartClouds {
                parts: vec![vec![]; dataset::NUM_PARTS],
                ..Default::default()
            };
            (c.parts[2], c.parts[3]) = (vec![neck; left], vec![neck; right]);
            c
        };
        let frame = Some([DVec3::NEG_Y, DVec3::Z, DVec3::X]);
        let mut side = out.clone();
        mirror_far_side(&mut side, &clouds(100, 1000), frame);
        let pull = |j: &str| FAR_SIDE_PULL.iter().find(|(n, _)| *n == j).unwrap().1;
        for (far, twin, j) in [
            (sl, neck + DVec3::new(0.0, 0.05, 0.16), "shoulder"),
            (hl, neck + DVec3::new(0.03, 0.5, 0.1), "hip"),
        ] {
            let p = out[far].position().unwrap();
            let want = p + (twin - p) * pull(j);
            let got = side[far].position().unwrap();
            assert!(got.distance(want) < 1e-12, "{j}: {got} against {want}");
        }
        assert_eq!((&side[sr], &side[hr]), (&out[sr], &out[hr]));
        let mut front = out.clone();
        mirror_far_side(&mut front, &clouds(900, 1000), frame);
        assert_eq!(front, out);
        // A far hip not seen at all is guessed at its twin's mirror image.
        let mut unseen = out.clone();
        unseen[hl].position = None;
        mirror_far_side(&mut unseen, &clouds(0, 1000), frame);
        let guess = unseen[hl].position().unwrap();
        assert!(
            guess.distance(neck + DVec3::new(0.03, 0.5, 0.1)) < 1e-12,
            "{guess}"
        );
        assert_eq!(unseen[hl].confidence, GUESS_CONFIDENCE);
    }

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
        let (near, far) = (moved(1, hl), moved(2, hr));
        assert!(near.z < -0.02 && far.z > 0.02, "{near} {far}");
        assert!(
            far.x > 0.02 && near.x > 0.0 && near.x < 0.01,
            "{near} {far}"
        );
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

    /// A person seen with only their left head and torso halves, and the same scene mirrored
    /// left to right with only the right halves: the necks are mirror images. Until the
    /// fifteenth session the neck's move into the body looked at the left halves' fits alone,
    /// so the right-only neck stayed on the visible surface.
    #[test]
    fn a_neck_seen_from_either_side_is_placed_alike() {
        // Head half above the torso half, 2 m away, left of the image's middle; each a
        // vertical strip of points, touching at y = -0.3.
        let strip = |x: f64, y0: f64, y1: f64| -> Vec<DVec3> {
            (0..=40)
                .flat_map(|i| {
                    let y = y0 + (y1 - y0) * i as f64 / 40.0;
                    (0..5).map(move |k| DVec3::new(x + 0.01 * k as f64, y, 2.0))
                })
                .collect()
        };
        let neck_of = |mirror: bool| {
            let m = |p: DVec3| {
                if mirror {
                    p * DVec3::new(-1.0, 1.0, 1.0)
                } else {
                    p
                }
            };
            let (head, torso) = if mirror { (2u8, 4u8) } else { (1, 3) };
            let mut c = PartClouds {
                parts: vec![vec![]; dataset::NUM_PARTS],
                ..Default::default()
            };
            c.parts[head as usize - 1] = strip(0.1, -0.5, -0.3).into_iter().map(m).collect();
            c.parts[torso as usize - 1] = strip(0.1, -0.29, 0.2).into_iter().map(m).collect();
            let mut s = skeleton(&[
                (head, m(DVec3::new(0.12, -0.4, 2.0)), DVec3::Y, 0.1),
                (torso, m(DVec3::new(0.12, -0.05, 2.0)), DVec3::Y, 0.25),
            ]);
            for (class, n) in [(head, 205), (torso, 205)] {
                let p = &mut s.parts[class as usize - 1];
                (p.points, p.eigenvalues) = (n, Some([0.01, 0.0004, 0.0001]));
            }
            let out = estimate_joints(&c, &s);
            out[joint_index("neck").unwrap()].position().unwrap()
        };
        let (left, right) = (neck_of(false), neck_of(true));
        let mirrored = right * DVec3::new(-1.0, 1.0, 1.0);
        assert!(left.distance(mirrored) < 1e-9, "{left} against {mirrored}");
        // Moved off the visible surface (z = 2) into the body.
        assert!(left.z > 2.02, "{left}");
    }

    /// The neck moves halfway to a point NECK_BELOW_HEAD under the head's centre, along up;
    /// without a body frame it stays.
    #[test]
    fn the_neck_leans_toward_the_head() {
        let joint = joint_at;
        let head = DVec3::new(0.0, -0.8, 3.0);
        let neck = DVec3::new(0.05, -0.5, 3.0);
        let mut out: Vec<Joint> = JOINTS.iter().map(|d| joint(d.name, DVec3::Z)).collect();
        (out[0], out[1]) = (joint("head", head), joint("neck", neck));
        let kept = out.clone();
        neck_toward_head(&mut out, None);
        assert_eq!(out, kept);
        neck_toward_head(&mut out, Some([DVec3::NEG_Y, DVec3::X, DVec3::NEG_Z]));
        let below = head + DVec3::Y * NECK_BELOW_HEAD;
        let want = neck + (below - neck) * NECK_HEAD_WEIGHT;
        assert!(out[1].position().unwrap().distance(want) < 1e-12);
        assert_eq!(out[0], kept[0]);
    }

    /// A hip moves HIP_TEMPLATE_SHARE of the way to the template's hip; a knee, or a hip
    /// without a torso, stays.
    #[test]
    fn a_hip_leans_toward_the_torso_template() {
        let (at, l, r, head) = facing_torso();
        let s = skeleton(&[(3, l, DVec3::Y, 0.25), (4, r, DVec3::Y, 0.25), head]);
        let frame = body_frame(&s);
        let hip = at + DVec3::new(0.1, 0.3, -0.05);
        let template = from_torso("hip_left", &s, frame).unwrap();
        let moved = hip_toward_template("hip_left", hip, &s, frame);
        let want = hip + (template - hip) * HIP_TEMPLATE_SHARE;
        assert!(moved.distance(want) < 1e-12, "{moved}");
        assert!(moved.distance(hip) > 0.01);
        assert_eq!(hip_toward_template("knee_left", hip, &s, frame), hip);
        let headless = skeleton(&[head]);
        assert_eq!(hip_toward_template("hip_left", hip, &headless, None), hip);
    }

    /// An elbow whose forearm was not seen is guessed at the upper arm's end away from the
    /// shoulder, and one whose upper arm was not seen at the forearm's end toward it.
    #[test]
    fn an_unseen_limb_part_leaves_a_guess_at_the_other_parts_end() {
        let shoulder = DVec3::new(0.2, -0.2, 2.0);
        let upper = (5, shoulder + DVec3::Y * 0.14, DVec3::NEG_Y, 0.14);
        let g = guessed_between(&skeleton(&[upper]), 5, 7, Some(shoulder)).unwrap();
        assert!(g.distance(shoulder + DVec3::Y * 0.28) < 1e-12, "{g}");
        let lower = (7, shoulder + DVec3::Y * 0.4, DVec3::Y, 0.12);
        let g = guessed_between(&skeleton(&[lower]), 5, 7, Some(shoulder)).unwrap();
        assert!(g.distance(shoulder + DVec3::Y * 0.28) < 1e-12, "{g}");
        assert!(guessed_between(&skeleton(&[upper]), 5, 7, None).is_none());
        assert_eq!(joint_above(5), Some(2));
        assert_eq!(joint_above(10), Some(9));
    }

    /// A shin keeps its own direction when a foot bends the whole lower leg's axis, and falls
    /// back to the whole axis where its near half's fit runs across the leg; a forearm always
    /// keeps the whole axis.
    #[test]
    fn the_shin_axis_ignores_the_foot_and_a_stray_near_half() {
        let knee = DVec3::new(0.0, 0.0, 2.0);
        let jitter = |i: usize| {
            DVec3::new(
                ((i * 7) % 5) as f64 * 0.004,
                0.0,
                ((i * 3) % 4) as f64 * 0.004,
            )
        };
        let shin: Vec<DVec3> = (0..200)
            .map(|i| knee + DVec3::Y * (i as f64 * 0.002) + jitter(i))
            .collect();
        let foot: Vec<DVec3> = (0..80)
            .map(|i| knee + DVec3::new(0.0, 0.4, -(i as f64) * 0.002) + jitter(i))
            .collect();
        let leg: Vec<DVec3> = shin.iter().chain(&foot).copied().collect();
        let whole = fit_points(&leg, &FitParams::plain()).unwrap().axis();
        let whole = if whole.y < 0.0 { -whole } else { whole };
        let a = shin_axis(&leg, knee, whole, 11).unwrap();
        assert!(
            a.dot(DVec3::Y) > whole.dot(DVec3::Y) && a.dot(DVec3::Y) > 0.995,
            "{a} {whole}"
        );
        assert_eq!(shin_axis(&leg, knee, whole, 7), None);
        // Labels spilled across the leg near the knee: a wide band the near half's fit follows.
        let band = (0..400).map(|i| knee + DVec3::new(i as f64 * 0.0005 - 0.1, 0.1, 0.0));
        let spilled: Vec<DVec3> = shin.iter().step_by(4).copied().chain(band).collect();
        assert_eq!(shin_axis(&spilled, knee, DVec3::Y, 11), None);
        assert!((far_reach(&shin, knee, DVec3::Y) - 0.39).abs() < 0.01);
    }

    /// A forearm seen only from 0.15 m past its elbow: from a guessed elbow at the seen part's
    /// near end a share of the way falls short of the wrist, the hand's length back from the
    /// far reach does not.
    #[test]
    fn a_wrist_past_a_guessed_elbow_is_placed_back_from_the_hands_end() {
        let elbow = DVec3::new(0.2, 0.0, 2.0);
        // The wrist 0.25 m down the forearm, the fingertips 0.18 m past it.
        let wrist = elbow + DVec3::Y * 0.25;
        let seen: Vec<DVec3> = (0..=56)
            .map(|i| elbow + DVec3::Y * (0.15 + i as f64 * 0.005))
            .collect();
        let guess = elbow + DVec3::Y * 0.15;
        let none = Distal {
            from: 1.0,
            weight: 0.0,
        };
        let shared = free_end(&seen, guess, DVec3::Y, WRIST_SHARE, None, none);
        let back = free_end(
            &seen,
            guess,
            DVec3::Y,
            WRIST_SHARE,
            Some(HAND_PAST_WRIST),
            none,
        );
        assert!(shared.distance(wrist) > 0.05, "{shared}");
        assert!(back.distance(wrist) < 0.02, "{back}");
        // The same from the true elbow, by the share.
        let from_elbow = free_end(&seen, elbow, DVec3::Y, WRIST_SHARE, None, none);
        assert!(from_elbow.distance(wrist) < 0.02, "{from_elbow}");
    }

    /// A wrist or ankle counts only the points that can be the limb's: floor labels a metre
    /// beyond the knee and stray points beside the forearm are left out, the foot is kept.
    #[test]
    fn only_the_limbs_own_points_place_its_free_end() {
        let knee = DVec3::new(0.0, 0.0, 2.0);
        let shin = (0..40).map(|i| knee + DVec3::Y * (i as f64 * 0.01));
        let foot = (0..10).map(|i| knee + DVec3::new(0.0, 0.4, -(i as f64) * 0.015));
        let floor = (0..30).map(|i| knee + DVec3::new(0.0, 0.42, 0.6 + i as f64 * 0.02));
        let leg: Vec<DVec3> = shin.chain(foot).chain(floor).collect();
        let kept = within_limb(&leg, knee, DVec3::Y, Some(knee + DVec3::Y * 0.2), 11);
        assert_eq!(kept.len(), 50, "shin and foot only");
        assert!(kept.iter().all(|p| p.distance(knee) <= SHIN_REACH));
        let elbow = knee;
        let forearm = (0..40).map(|i| elbow + DVec3::X * (i as f64 * 0.006));
        let stray = (0..5).map(|i| elbow + DVec3::new(0.1, 0.0, 0.3 + i as f64 * 0.05));
        let arm: Vec<DVec3> = forearm.chain(stray).collect();
        let centre = Some(elbow + DVec3::X * 0.12);
        assert_eq!(within_limb(&arm, elbow, DVec3::X, centre, 7).len(), 40);
    }

    /// A hip moves down the body only for a thigh bent well forward: none straight down, 0.7
    /// of the full drop at 90°.
    #[test]
    fn a_bent_thigh_lowers_its_hip() {
        let at = DVec3::new(0.1, 0.0, 2.0);
        let up = DVec3::NEG_Y;
        let frame = Some([up, DVec3::X, DVec3::NEG_Z]);
        let straight = skeleton(&[(9, at + DVec3::Y * 0.2, DVec3::NEG_Y, 0.2)]);
        assert_eq!(
            flexion_drop("hip_left", &straight, 9, at, frame),
            DVec3::ZERO
        );
        let bent = skeleton(&[(9, at + DVec3::NEG_Z * 0.2, DVec3::Z, 0.2)]);
        let d = flexion_drop("hip_left", &bent, 9, at, frame);
        let want = up * HIP_FLEXION_DROP * (1.0 - HIP_FLEXION_FREE);
        assert!(d.distance(want) < 1e-12, "{d} {want}");
        assert_eq!(flexion_drop("knee_left", &bent, 9, at, frame), DVec3::ZERO);
        assert_eq!(flexion_drop("hip_left", &bent, 9, at, None), DVec3::ZERO);
    }

    /// Estimates that agree rank first: a joint whose contact sits where both axis ends meet
    /// outranks one whose ends gap apart or whose contact strays, and one without fits ranks
    /// below both.
    #[test]
    fn agreement_ranks_consistent_joints_first() {
        let at = DVec3::new(0.1, 0.2, 2.0);
        let exact = agreement(at, Some((at, at)));
        let gap = agreement(at, Some((at - DVec3::X * 0.03, at + DVec3::X * 0.03)));
        let stray = agreement(at + DVec3::Y * 0.08, Some((at, at)));
        let unfitted = agreement(at, None);
        assert_eq!(exact, 1.0);
        assert!(
            exact > gap && gap > stray && stray > unfitted,
            "{exact} {gap} {stray} {unfitted}"
        );
        assert!((stray - 1.0 / 1.8).abs() < 1e-12);
    }
}
