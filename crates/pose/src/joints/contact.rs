//! Where two parts meet: the contact of their clouds, moved from the visible surface into the
//! body, the parts' facing axis ends, how well the two agree (a joint's confidence), and the
//! guess where the clouds do not meet.

use glam::DVec3;

use super::constants::*;
use crate::cloud::PartClouds;
use crate::fit::{part_offset, Depth, Skeleton, PART_DEPTH};
use people::grid::Near;

/// A joint between limb parts `a` (upper) and `b` (lower) whose clouds do not meet: the
/// facing ends' midpoint where both were fitted, else the fitted part's end on the joint's
/// side: the upper part's end away from `base` (the joint at its other end, a shoulder or a
/// hip, or the torso half's centre), the lower part's end toward it. `None` where none can be
/// placed.
pub(crate) fn guessed_between(skel: &Skeleton, a: u8, b: u8, base: Option<DVec3>) -> Option<DVec3> {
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
pub(crate) fn fullest(classes: &[u8], clouds: &PartClouds) -> u8 {
    classes
        .iter()
        .copied()
        .rev()
        .max_by_key(|&c| clouds.part(c).len())
        .expect("a joint's part list is not empty")
}

/// The ends of parts `a` and `b` that face each other: each fitted centre moved half the
/// part's length along its axis toward the other's centre. `None` unless both were fitted.
pub(crate) fn facing_ends(skel: &Skeleton, a: u8, b: u8) -> Option<(DVec3, DVec3)> {
    let (pa, pb) = (skel.part(a), skel.part(b));
    let (ca, xa, ha) = (pa.centre()?, pa.axis()?, pa.half_length?);
    let (cb, xb, hb) = (pb.centre()?, pb.axis()?, pb.half_length?);
    let toward = |x: DVec3, from: DVec3, to: DVec3| if (to - from).dot(x) < 0.0 { -x } else { x };
    Some((ca + toward(xa, ca, cb) * ha, cb + toward(xb, cb, ca) * hb))
}

/// Disagreement (metres) of three estimates of one joint that fail in different ways: the
/// contact of the clouds against the midpoint of the facing axis ends, plus the gap between
/// those ends, as a confidence 1 / (1 + d / 0.1 m). Without both fits, d counts as 0.2 m.
pub(crate) fn agreement(contact: DVec3, ends: Option<(DVec3, DVec3)>) -> f64 {
    let d = ends.map_or(0.2, |(ea, eb)| {
        contact.distance((ea + eb) / 2.0) + ea.distance(eb)
    });
    1.0 / (1.0 + d / 0.1)
}

/// Every `k`-th point, so that at most [`CONTACT_SAMPLE`] remain.
pub(crate) fn thinned(p: &[DVec3]) -> impl Iterator<Item = &DVec3> {
    p.iter().step_by(p.len().div_ceil(CONTACT_SAMPLE).max(1))
}

/// Points of `a` within [`CONTACT`] of some point of `b` (a hash grid of `b`'s points).
pub(crate) fn touching(a: &[DVec3], b: &[DVec3]) -> Vec<DVec3> {
    let near = Near::new(thinned(b).copied(), CONTACT);
    thinned(a)
        .filter(|p| near.any_within(**p))
        .copied()
        .collect()
}

/// How far to move a point of part `class`'s visible surface into the part, along its view
/// ray (the surface fit's offset for that part; zero where the part was not fitted).
pub(crate) fn inward(skel: &Skeleton, class: u8, at: DVec3) -> DVec3 {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::joints::joint_above;
    use crate::joints::test_util::*;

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
