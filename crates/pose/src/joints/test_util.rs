//! Helpers shared by the joint stage's unit tests.

use glam::DVec3;

use super::Joint;
use crate::fit::Skeleton;

/// A found joint at `at` (support 10, confidence 0.5).
pub(crate) fn joint_at(name: &str, at: DVec3) -> Joint {
    Joint {
        name: name.into(),
        position: Some(at.to_array()),
        support: 10,
        confidence: 0.5,
    }
}

/// A skeleton with the given parts fitted: (class, centre, axis, half length).
pub(crate) fn skeleton(parts: &[(u8, DVec3, DVec3, f64)]) -> Skeleton {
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
pub(crate) fn facing_torso() -> (DVec3, DVec3, DVec3, (u8, DVec3, DVec3, f64)) {
    let at = DVec3::new(0.0, 0.0, 2.0);
    let (l, r) = (at + DVec3::X * 0.08, at - DVec3::X * 0.08);
    (at, l, r, (1, at - DVec3::Y * 0.45, DVec3::Y, 0.1))
}
