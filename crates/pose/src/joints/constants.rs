//! The joint stage's tuned constants, one a line: what each measures and how it was chosen.
//! Written by `calibrate::render`; `calibrate::measure` recomputes the statistics of seeded
//! data among them. Calibration rows: ground-truth masks of set 1 seed 4000, set 2 seed 5000,
//! `room` seed 78000 and `room-people` seed 88000, and the shipped model's masks of the last
//! three (seven rows; "five rows" leaves out `room-people`). A grid's score is the rows' mean
//! joint AP.

use super::Distal;

/// Metres between points of two parts that count as their contact: fixed by hand, not tuned.
pub const CONTACT: f64 = 0.04;
/// Most points of a part the contact search looks at (an even subsample): fixed by hand for speed; the contact's mean hardly moves.
pub const CONTACT_SAMPLE: usize = 600;
/// Share of the way from the elbow's contact-and-forearm-end point to the upper arm's end: best of 0.1–0.4 on the five rows.
pub const FIRST_END_SHARE: f64 = 0.2;
/// Wrist's share of the forearm's reach from the elbow: the share measured on generated people, scaled by the median truth/estimate ratio of hits on every row.
pub const WRIST_SHARE: f64 = 0.6;
/// Ankle's share of the lower leg's reach from the knee: measured like [`WRIST_SHARE`].
pub const ANKLE_SHARE: f64 = 0.86;
/// Wrist's pull to the centroid of forearm points beyond `from` of the reach, taking `weight`: best of a grid (from 0.4–0.8, weight 0–1) on the five rows.
pub const WRIST_DISTAL: Distal = Distal { from: 0.5, weight: 0.5 };
/// Ankle's pull toward the lower leg's far end, as [`WRIST_DISTAL`]: best of the same grid.
pub const ANKLE_DISTAL: Distal = Distal { from: 0.65, weight: 0.7 };
/// Metres from a forearm's far reach back to a wrist whose elbow was guessed (the hand's length): best of 0.15–0.21 on the five rows.
pub const HAND_PAST_WRIST: f64 = 0.17;
/// Metres from a lower leg's far reach back to an ankle whose knee was guessed (heel and sole): best of 0.05–0.11 on the five rows.
pub const SOLE_PAST_ANKLE: f64 = 0.09;
/// A shoulder's truth from its contact in the body frame (up, out, forward; metres): median error on 400 `room` samples of seed 78000, ground truth, both sides averaged.
pub const SHOULDER_BODY_OFFSET: [f64; 3] = [0.022, 0.005, 0.002];
/// A hip's truth from its contact in the body frame (up, out, forward; metres): measured like [`SHOULDER_BODY_OFFSET`].
pub const HIP_BODY_OFFSET: [f64; 3] = [0.0285, 0.005, -0.0175];
/// A torso half under this share of the other's points shows the person side-on: best of 0–0.5 on the five rows (0.1–0.4 within 0.1 point).
pub const LOPSIDED: f64 = 0.15;
/// The neck from the torso halves' middle in the body frame (up, out, forward; metres): median over the 400 samples of [`SHOULDER_BODY_OFFSET`].
pub const NECK_FROM_TORSO: [f64; 3] = [0.29, 0.0, 0.002];
/// A shoulder from the torso halves' middle in the body frame: median over the same samples, both sides averaged.
pub const SHOULDER_FROM_TORSO: [f64; 3] = [0.201, 0.159, 0.002];
/// A hip from the torso halves' middle in the body frame: median over the same samples, both sides averaged.
pub const HIP_FROM_TORSO: [f64; 3] = [-0.241, 0.1, -0.015];
/// Metres a hip drops per unit of (1 − cos θ − [`HIP_FLEXION_FREE`]), θ the thigh's bend from the torso's down: best of 0.03–0.08 on the five rows.
pub const HIP_FLEXION_DROP: f64 = 0.06;
/// The part of 1 − cos θ a thigh bends before its hip drops: best of 0–0.4 on the five rows, jointly with [`HIP_FLEXION_DROP`].
pub const HIP_FLEXION_FREE: f64 = 0.3;
/// Share of the way a hip from its contact moves to the torso template's hip: best of 0.1–0.4 on the five rows.
pub const HIP_TEMPLATE_SHARE: f64 = 0.3;
/// Confidence of a joint guessed without a contact: fixed below every found joint's, so a guess only adds to AP at the ranking's end.
pub const GUESS_CONFIDENCE: f64 = 0.02;
/// Share of a lower leg's reach from the knee that shows the shin's own direction (the foot lies beyond): fixed by hand; the rule was checked on the calibration seeds' wrist AP.
pub const SHIN_SHARE: f64 = 0.6;
/// Farthest a lower leg's points may lie from the knee for the ankle, metres: chosen on the calibration seeds' joint AP, floor cleared.
pub const SHIN_REACH: f64 = 0.55;
/// Farthest a forearm's points may lie from its fitted axis for the wrist, metres: chosen with [`SHIN_REACH`].
pub const FOREARM_RADIUS: f64 = 0.12;
/// A wrist's or ankle's confidence takes n / (n + this) of its n limb points: best of 30–5,000 (and ln(1 + n)) on the five rows.
pub const FREE_END_POINTS: f64 = 300.0;
/// A contact's confidence takes n / (n + this) of the smaller part's n points: best of 30–1,000 on the five rows.
pub const CONTACT_PART_POINTS: f64 = 100.0;
/// Fewest points beyond [`Distal::from`] for a pull toward the far end: fixed by hand.
pub const MIN_FAR_POINTS: usize = 5;
/// Fewest points within the limb for a wrist or ankle to use them rather than the whole part: fixed by hand.
pub const MIN_LIMB_POINTS: usize = 10;
/// Metres below the head's centre along the body's up of the point the neck leans toward: best of 0.04–0.25 on the five rows.
pub const NECK_BELOW_HEAD: f64 = 0.07;
/// Share of the neck taken from that point: best of 0–0.7 on the five rows, jointly with [`NECK_BELOW_HEAD`].
pub const NECK_HEAD_WEIGHT: f64 = 0.5;
/// Torso-half point ratios (far / near) at and above which the far side takes its full and no pull: best of 0.1–0.3 and 0.4–0.8 on the five rows.
pub const FAR_SIDE_RATIO: (f64, f64) = (0.2, 0.6);
/// Most share of a far-side shoulder and hip taken from the near twin mirrored: best of 0.3–0.7 on the five rows.
pub const FAR_SIDE_PULL: [(&str, f64); 2] = [("shoulder", 0.7), ("hip", 0.5)];
/// Share of the way a surface fit's shoulder moves to its upper arm's top end: best of 0–0.4 on the seven rows.
pub const SHOULDER_ARM_TOP_SHARE: f64 = 0.3;
/// Where the generator's part centroid lies from the upper joint to the lower (upper arm, forearm, thigh, lower leg): median over the four files' ground truth (`calibrate::limb_centre_shares`).
pub const LIMB_CENTRE_SHARES: [f64; 4] = [0.42, 0.815, 0.515, 0.685];
/// Share of a limb centre taken from that place (upper arm, forearm, thigh, lower leg): best of 0–1 (steps 0.125–0.25) for the seven rows' median centre error.
pub const LIMB_CENTRE_WEIGHTS: [f64; 4] = [0.25, 0.5, 0.25, 0.75];
/// A torso half's centroid as weights of its own shoulder and hip, then the other side's: least squares on the four files' ground-truth joints.
pub const TORSO_HALF_FROM_JOINTS: [f64; 4] = [0.43, 0.4, 0.1, 0.07];
/// Share of a torso half's centre taken from that place: best of 0–1 (steps 0.125–0.25) for the seven rows' median centre error.
pub const TORSO_CENTRE_WEIGHT: f64 = 0.75;
/// Head half's depth behind its surface by its share of the head's points (bins at 0.05…0.95), metres: fixed depth plus the median error along the view ray on the seven rows, pooled per bin (`calibrate::residuals`).
pub const HEAD_DEPTH_BY_SHARE: [f64; 10] = [0.063, 0.071, 0.073, 0.071, 0.065, 0.053, 0.046, 0.038, 0.031, 0.021];
/// Head half's move out to its side by share, metres: median error along the body frame's out on the seven rows, pooled per bin.
pub const HEAD_OUT_BY_SHARE: [f64; 10] = [-0.026, -0.02, -0.011, -0.004, 0.002, 0.005, 0.009, 0.013, 0.016, 0.024];
/// Torso half's move along the view ray by share, metres: median error on the seven rows, pooled per bin.
pub const TORSO_DEPTH_BY_SHARE: [f64; 10] = [0.004, 0.001, 0.019, 0.017, 0.013, 0.009, 0.004, 0.0, -0.011, -0.019];
/// Upper arm's move along the view ray by share, after [`UPPER_ARM_BACK`], metres: median error on the seven rows, pooled per bin.
pub const UPPER_ARM_DEPTH_BY_SHARE: [f64; 10] = [0.028, 0.007, 0.004, -0.002, -0.003, -0.005, -0.006, -0.007, -0.007, -0.013];
/// Torso half's move out to its side by share, metres: median error on the seven rows, pooled per bin.
pub const TORSO_OUT_BY_SHARE: [f64; 10] = [0.002, 0.006, 0.0, -0.004, 0.001, 0.01, 0.014, 0.017, 0.018, 0.02];
/// Forearm's move along the view ray by slant (|cos| of axis and ray, bins at 0.0625…0.9375), metres: median error on the seven rows, pooled per bin.
pub const FOREARM_DEPTH_BY_SLANT: [f64; 8] = [0.0, 0.0, 0.0, 0.002, 0.004, 0.006, 0.012, 0.014];
/// Thigh's move along the view ray by slant, metres: median error on the seven rows, pooled per bin.
pub const THIGH_DEPTH_BY_SLANT: [f64; 8] = [-0.011, -0.01, -0.009, -0.006, -0.003, 0.003, 0.013, 0.035];
/// Upper arm's move back, square to its axis, metres: pooled median error on the seven rows (every row the same sign).
pub const UPPER_ARM_BACK: f64 = 0.01;
/// Lower leg's move back, square to its axis, metres: pooled median error on the seven rows (every row the same sign).
pub const LOWER_LEG_BACK: f64 = 0.011;
/// Head half's move down the body, metres: pooled median error on the seven rows (every row the same sign).
pub const HEAD_DOWN: f64 = 0.007;
