//! A limb's free end (wrist, ankle): the limb's own points, the shin's direction, the far reach
//! along the axis and the joint placed a share of the way there.

use glam::DVec3;

use super::constants::*;
use super::Distal;
use crate::fit::{fit_points, FitParams};

/// The direction of a lower leg's near half alone (its points from 5 % to [`SHIN_SHARE`] of
/// the part's reach along `axis` from the knee `base`), where that fit is a shin's: `None` for
/// a forearm, and where the near half reaches less than 70 % as far as the whole part (the fit
/// strayed across the limb). Forearms keep the whole part's axis: where the labels of the two
/// arm parts mix over the elbow, the near half's fit strays across the arm, and a hand bends
/// the axis less than a foot.
pub(crate) fn shin_axis(pts: &[DVec3], base: DVec3, axis: DVec3, part: u8) -> Option<DVec3> {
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
pub(crate) fn far_reach(pts: &[DVec3], base: DVec3, axis: DVec3) -> f64 {
    let mut t: Vec<f64> = pts.iter().map(|p| (*p - base).dot(axis)).collect();
    let at = (t.len() - 1) * 98 / 100;
    *t.select_nth_unstable_by(at, f64::total_cmp).1
}

/// The points of free-end part `part` (a forearm or a lower leg) that can belong to it, for
/// its wrist or ankle: a lower leg's within [`SHIN_REACH`] of the knee `base`, a forearm's
/// within [`FOREARM_RADIUS`] of its fitted axis (through `centre` along `axis`). Labels the
/// network spilled onto the floor and the sensor's stray points at a limb's edge stretch the
/// part's reach far beyond the limb. A radius around the shin's axis would also cut the foot,
/// which the ankle needs.
pub(crate) fn within_limb(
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

/// A wrist or ankle on the limb's points `pts`, from `base` (the elbow or knee) along `axis`
/// (pointing down the limb): `share` of the way to the points' far reach, or `from_far` metres
/// back from it where the base was only guessed; then pulled toward the far end's centroid
/// as `distal` says.
pub(crate) fn free_end(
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
