//! Body joints from a person's labelled cloud: the fourteen joints a Kinect-style tracker
//! reports (head, neck, shoulders, elbows, wrists, hips, knees, ankles).
//!
//! A joint between two parts (neck, shoulder, elbow, hip, knee) lies where their clouds meet
//! ([`contact`]): the mean of the points of each part within [`CONTACT`] of the other, moved
//! from the visible surface into the body, then placed in the person's body frame
//! ([`body_frame()`]). A joint at the free end of a part (wrist, ankle) lies along the part's
//! axis from the joint at its other end ([`limbs`]; the hand and the foot carry the labels of
//! the lower arm and leg). The head is the head halves' centre. Once every joint is placed,
//! the far side of a person seen side-on leans on the near side and the neck on the head
//! ([`refine`]); a surface fit then moves its shoulders and part centres ([`surface`]).
//!
//! On predicted masks the boundary between two limb parts is ragged (labels mix over a band),
//! so the contact alone strays there: the elbow also uses the forearm's end along its fitted
//! axis, and the knee is the thigh's end (docs/results.md, "Joints"). Every joint carries a
//! confidence: how well the contact and the two parts' axis ends agree
//! ([`contact::agreement`]), which ranks joints for average precision.
//!
//! The tuned constants are in one table, [`constants`], which [`calibrate`] writes.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::cloud::PartClouds;
use crate::fit::{self, Skeleton};

pub mod body_frame;
pub mod calibrate;
#[rustfmt::skip]
pub mod constants;
pub mod contact;
pub mod convention;
pub mod limbs;
pub mod refine;
pub mod surface;

pub use body_frame::body_frame;
pub use constants::*;
pub use convention::Convention;
pub use surface::{
    centres_from_joints, finish_surface_fit, residual_offsets, LimbCentre, LIMB_CENTRES,
};

use body_frame::{body_offset, flexion_drop, from_torso, hip_toward_template};
use contact::{agreement, facing_ends, fullest, guessed_between, inward, touching};
use limbs::{free_end, shin_axis, within_limb};
use refine::{mirror_far_side, neck_toward_head};

#[cfg(test)]
mod test_util;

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
/// shin's near half fitted askew).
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
    /// part's end toward the second: the elbow. Where the network mixes the two arm parts'
    /// labels over the elbow, their contact and the forearm's end wander with the mix, the
    /// upper arm's end (fitted from the whole part) less.
    ContactAndSecondEnd,
    /// The first part's end toward the second: the knee (the thigh is long, straight and
    /// well labelled; the knee's contact band is not).
    FirstEnd,
}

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

/// Drops the joints that no point supports (placed from a template or a neighbour's guess)
/// and that project outside the `width`×`height` image seen with `k`, or behind the camera: a
/// person cut by the image's edge keeps what the camera saw, with no body made up beyond the
/// edge. Joints outside the image are not in view, so they are neither hits nor misses when
/// scored: on the furnished held-out files the joints' mean AP moved by at most 0.03 points.
pub fn drop_unseen_guesses(
    joints: &mut [Joint],
    k: &dataset::Intrinsics,
    width: usize,
    height: usize,
) {
    for j in joints.iter_mut().filter(|j| j.support == 0) {
        let seen = j.position.and_then(|p| k.project(p)).is_some_and(|[u, v]| {
            (0.0..width as f64).contains(&u) && (0.0..height as f64).contains(&v)
        });
        if !seen {
            j.position = None;
        }
    }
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
                    // person seen side-on is a sliver, often not fitted at all.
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
                    // well-fitted parts is surer. And by the smaller part's points, as the free
                    // ends below.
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

#[cfg(test)]
mod tests {
    use super::*;
    use test_util::*;

    /// Of a person cut by the image's bottom edge, a guessed hip below the edge goes; a
    /// guessed joint in the image, and a supported one beyond the edge, stay.
    #[test]
    fn guessed_joints_beyond_the_image_are_dropped() {
        let k = dataset::Intrinsics {
            fx: 100.0,
            fy: 100.0,
            cx: 50.0,
            cy: 50.0,
        };
        // 2 m away: y = 1 m is the bottom edge (row 100 of 100).
        let mut joints = vec![
            joint_at("hip_left", DVec3::new(0.0, 1.2, 2.0)),
            joint_at("neck", DVec3::new(0.0, 0.2, 2.0)),
            joint_at("knee_left", DVec3::new(0.0, 1.4, 2.0)),
            joint_at("head", DVec3::new(0.0, 0.0, -1.0)),
        ];
        for j in [0, 1, 3] {
            joints[j].support = 0;
        }
        drop_unseen_guesses(&mut joints, &k, 100, 100);
        let kept: Vec<bool> = joints.iter().map(|j| j.position.is_some()).collect();
        assert_eq!(kept, [false, true, true, false]);
    }

    /// A person seen with only their left head and torso halves, and the same scene mirrored
    /// left to right with only the right halves: the necks are mirror images, both moved off
    /// the visible surface into the body.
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
}
