//! Moves made once every joint is placed: the far side of a person seen side-on leans on the
//! near side mirrored, and the neck on the head.

use glam::DVec3;

use super::constants::*;
use super::{joint_index, Joint};
use crate::cloud::PartClouds;

/// The neck moved [`NECK_HEAD_WEIGHT`] of the way to a point [`NECK_BELOW_HEAD`] below the
/// head's centre along the body's up, where both and a body frame were found: where the labels
/// of head and torso mix over the neck (predicted masks), their contact strays while the
/// head's centre, fitted from the whole head, does not.
pub(crate) fn neck_toward_head(out: &mut [Joint], frame: Option<[DVec3; 3]>) {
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

/// The shoulder and hip on the far side of a person seen from the side, pulled toward their
/// near-side twins mirrored across the body's midplane (through the neck, along the body's up,
/// square to the near shoulder's offset from the neck). Seen from the side, the far torso half
/// and limbs show only slivers at the silhouette's edge, and their contact lands anywhere
/// along the body's depth, mostly forward or back of the truth. The far side is the torso half
/// with fewer points: one with at most `FAR_SIDE_RATIO.0` of the other half's points takes its
/// full [`FAR_SIDE_PULL`] toward the mirrored near side, one with `FAR_SIDE_RATIO.1` or more
/// none, linearly between.
pub(crate) fn mirror_far_side(out: &mut [Joint], clouds: &PartClouds, frame: Option<[DVec3; 3]>) {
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
    use crate::joints::test_util::*;
    use crate::joints::JOINTS;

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
}
