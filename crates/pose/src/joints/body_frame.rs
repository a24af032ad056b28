//! The person's body frame (up, left, forward) from the fitted torso halves, and the joint
//! moves made in it: the shoulders' and hips' offsets from their contacts, the torso template
//! that guesses unseen torso joints, a bent thigh's hip drop and the hips' lean on the template.

use glam::DVec3;

use super::constants::*;
use crate::fit::{self, Skeleton, TORSO_HALF_OUT};

/// Where the truth of a shoulder or hip lies from its estimate, in the person's body frame
/// (up, out to the joint's own side, forward): the contact of a thigh with the torso lies low
/// on the groin and the side of the hip, and the contact of an upper arm with the torso low
/// under the shoulder. Elbows, knees and the neck have none.
const BODY_OFFSET: [(&str, [f64; 3]); 4] = [
    ("shoulder_left", SHOULDER_BODY_OFFSET),
    ("shoulder_right", SHOULDER_BODY_OFFSET),
    ("hip_left", HIP_BODY_OFFSET),
    ("hip_right", HIP_BODY_OFFSET),
];

/// Where the torso's joints lie in the body frame from the middle of the two torso halves'
/// fitted centres (up, out to the joint's side, forward). Where an arm or thigh was not seen,
/// its shoulder or hip is guessed there; a hip found from its contact leans toward it.
const TORSO_TEMPLATE: [(&str, [f64; 3]); 5] = [
    ("neck", NECK_FROM_TORSO),
    ("shoulder_left", SHOULDER_FROM_TORSO),
    ("shoulder_right", SHOULDER_FROM_TORSO),
    ("hip_left", HIP_FROM_TORSO),
    ("hip_right", HIP_FROM_TORSO),
];

/// The left and right torso halves' points (0 for a half not fitted).
pub(crate) fn torso_points(skel: &Skeleton) -> (f64, f64) {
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
pub(crate) fn lopsided(nl: f64, nr: f64) -> bool {
    nl.min(nr) < LOPSIDED * nl.max(nr)
}

/// A person's body frame from the fitted torso halves: up the torso (toward the head where one
/// was fitted, else toward the camera's up, −y), out to the person's left, and forward
/// (left × up). Left is the left half's centre from the right's; but where one half has under
/// [`LOPSIDED`] of the other's points, or was not fitted, the person is seen side-on and the
/// fuller half faces the camera: left is then toward the camera (or away, for a right half),
/// square to up. A sliver's centre at the silhouette's edge says little about the person's
/// left, the view's direction more. `None` without a fitted torso half.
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
pub(crate) fn in_body_frame(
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
pub(crate) fn body_offset(name: &str, at: DVec3, frame: Option<[DVec3; 3]>) -> DVec3 {
    at + in_body_frame(&BODY_OFFSET, name, frame).unwrap_or(DVec3::ZERO)
}

/// How far a hip lies below its contact for a thigh bent forward: `HIP_FLEXION_DROP ·
/// max(0, 1 − cos θ − HIP_FLEXION_FREE)` metres down the body, θ the angle between the thigh's
/// fitted axis and the torso's down. The thigh's contact with the torso climbs up the groin as
/// the hip bends, so after [`BODY_OFFSET`] the hip's error up the body grows with the bend.
/// Zero but for hips, and without a body frame or a fitted thigh; `at` is the hip's contact
/// and `thigh` its thigh's class.
pub(crate) fn flexion_drop(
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
pub(crate) fn torso_middle(skel: &Skeleton, frame: Option<[DVec3; 3]>) -> Option<DVec3> {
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
pub(crate) fn from_torso(name: &str, skel: &Skeleton, frame: Option<[DVec3; 3]>) -> Option<DVec3> {
    Some(torso_middle(skel, frame)? + in_body_frame(&TORSO_TEMPLATE, name, frame)?)
}

/// A hip's position `at` moved [`HIP_TEMPLATE_SHARE`] of the way to the template's hip where
/// the torso was fitted (other joints unchanged): the boundary between torso and thigh runs
/// across the pelvis at any height on the thigh's front (and clothes blur it), where the
/// torso's middle, fitted from the whole torso, does not wander.
pub(crate) fn hip_toward_template(
    name: &str,
    at: DVec3,
    skel: &Skeleton,
    frame: Option<[DVec3; 3]>,
) -> DVec3 {
    if !name.starts_with("hip") {
        return at;
    }
    from_torso(name, skel, frame).map_or(at, |t| at.lerp(t, HIP_TEMPLATE_SHARE))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::joints::test_util::*;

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
}
