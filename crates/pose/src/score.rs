//! Scores skeletons against the per-sample ground truth: centre error (mm), axis angle (degrees,
//! up to sign), and the share of parts within 10 cm; per part and over all parts.
//!
//! Parts the estimate could not fit are counted as missing and left out of every mean and
//! median, so no NaN ever reaches a report.

use std::fmt;
use std::path::Path;

use dataset::{Intrinsics, PersonTruth, CLASSES, NUM_PARTS};
use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::cloud::project;
use crate::error::Result;
use crate::estimate::{for_each_frame, Options};
use crate::fit::{Method, Skeleton};
use crate::joints::{JointDef, JOINTS};
use crate::source::{shown, Source};

/// Centre errors up to this count as "within 10 cm".
pub const WITHIN_MM: f64 = 100.0;

/// Angle between two axes in degrees, ignoring sign (0..=90); `None` if either is ~zero.
pub fn axis_angle_deg(a: DVec3, b: DVec3) -> Option<f64> {
    let (la, lb) = (a.length(), b.length());
    if !(la > 1e-12 && lb > 1e-12) {
        return None;
    }
    Some((a.dot(b).abs() / (la * lb)).min(1.0).acos().to_degrees())
}

/// Error of one part of one sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PartError {
    pub class: u8,
    pub missing: bool,
    /// |estimate - truth|, millimetres.
    pub centre_mm: Option<f64>,
    /// Component of (truth - estimate) along the camera ray to the truth, mm: positive when the
    /// estimate sits nearer the camera (the visible-surface bias).
    pub toward_camera_mm: Option<f64>,
    pub axis_deg: Option<f64>,
}

/// Compares a skeleton with the ground truth of its person.
pub fn score_skeleton(skel: &Skeleton, truth: &PersonTruth) -> Vec<PartError> {
    (0..NUM_PARTS)
        .map(|k| {
            let p = &skel.parts[k];
            let tc = DVec3::from_array(truth.part_centre[k].map(f64::from));
            let ta = DVec3::from_array(truth.part_axis[k].map(f64::from));
            let centre = p.centre();
            PartError {
                class: k as u8 + 1,
                missing: p.missing,
                centre_mm: centre.map(|c| c.distance(tc) * 1e3),
                toward_camera_mm: centre
                    .and_then(|c| (tc.length() > 1e-9).then(|| (tc - c).dot(tc.normalize()) * 1e3)),
                axis_deg: p.axis().and_then(|a| axis_angle_deg(a, ta)),
            }
        })
        .collect()
}

/// Statistics over a set of part errors.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Summary {
    /// Parts with an estimate.
    pub scored: usize,
    /// Parts without one (too few points); excluded from the statistics below.
    pub missing: usize,
    pub centre_mean_mm: Option<f64>,
    pub centre_median_mm: Option<f64>,
    pub toward_camera_mean_mm: Option<f64>,
    pub axis_mean_deg: Option<f64>,
    pub axis_median_deg: Option<f64>,
    /// Share of scored parts with centre error ≤ 10 cm.
    pub within_10cm: Option<f64>,
    /// The same share over scored + missing parts (a missing part is not within 10 cm).
    pub within_10cm_of_all: Option<f64>,
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn median(v: &[f64]) -> Option<f64> {
    dataset::stats::median(&mut v.to_vec())
}

impl Summary {
    pub fn of<'a>(errors: impl IntoIterator<Item = &'a PartError>) -> Self {
        let (mut c, mut t, mut a, mut missing) = (Vec::new(), Vec::new(), Vec::new(), 0);
        for e in errors {
            if e.missing {
                missing += 1;
                continue;
            }
            c.extend(e.centre_mm);
            t.extend(e.toward_camera_mm);
            a.extend(e.axis_deg);
        }
        let within = c.iter().filter(|&&x| x <= WITHIN_MM).count() as f64;
        let all = c.len() + missing;
        Summary {
            scored: c.len(),
            missing,
            centre_mean_mm: mean(&c),
            centre_median_mm: median(&c),
            toward_camera_mean_mm: mean(&t),
            axis_mean_deg: mean(&a),
            axis_median_deg: median(&a),
            within_10cm: (!c.is_empty()).then(|| within / c.len() as f64),
            within_10cm_of_all: (all > 0).then(|| within / all as f64),
        }
    }
}

/// Summary of one part over the set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartSummary {
    pub class: u8,
    pub name: String,
    #[serde(flatten)]
    pub summary: Summary,
}

/// Result of scoring a file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScoreReport {
    pub data: String,
    pub pred: Option<String>,
    /// "ground truth" (the stage's own error) or "predicted" (the whole system's).
    pub masks: String,
    pub method: Method,
    pub samples: usize,
    /// Ground-truth people scored (every visible one of every sample).
    #[serde(default)]
    pub people: usize,
    pub parts: Vec<PartSummary>,
    pub overall: Summary,
    /// Per joint of [`JOINTS`]; empty where the file's ground truth has none of their bones.
    #[serde(default)]
    pub joints: Vec<JointSummary>,
    /// Mean of the joints' average precisions (visible joints, Kinect's scoring).
    #[serde(default)]
    pub joint_map: Option<f64>,
    /// The same counting hidden joints in view as truths too.
    #[serde(default)]
    pub joint_map_in_view: Option<f64>,
}

impl ScoreReport {
    /// Builds the report from per-person errors (each `NUM_PARTS` long), one person per sample
    /// unless the caller says otherwise.
    pub fn from_errors(
        data: String,
        pred: Option<String>,
        masks: String,
        method: Method,
        errors: &[Vec<PartError>],
    ) -> Self {
        let parts = (0..NUM_PARTS)
            .map(|k| PartSummary {
                class: k as u8 + 1,
                name: CLASSES[k + 1].name.into(),
                summary: Summary::of(errors.iter().map(|e| &e[k])),
            })
            .collect();
        let overall = Summary::of(errors.iter().flatten());
        ScoreReport {
            data,
            pred,
            masks,
            method,
            samples: errors.len(),
            people: errors.len(),
            parts,
            overall,
            joints: Vec::new(),
            joint_map: None,
            joint_map_in_view: None,
        }
    }
}

/// Joints within this distance of the truth count as found (Shotton et al. 2011).
pub const JOINT_HIT_M: f64 = 0.1;

/// Shotton et al. do not count "joints invisible in the image" as false negatives. A
/// ground-truth joint is visible here when the camera reads some of its own person's surface
/// in the square of ±`VISIBLE_RADIUS_M` around the joint's line of sight, at most
/// `VISIBLE_DEPTH_M` in front of it: not behind furniture, another person or the person's own
/// body. The depth bound is twice the body's own cover over its deepest joints: on sets 1 and
/// 2 (no clothes) 95 % of hips have their person's surface within 11 cm in front; loose
/// clothing adds to that (README "Hidden joints").
pub const VISIBLE_RADIUS_M: f64 = 0.05;
pub const VISIBLE_DEPTH_M: f64 = 0.2;

/// Whether `joint` (camera frame) of ground-truth person `person` (0-based, the instance map's
/// `person + 1`) is visible in a frame of `width` columns (above). `depth` 0 is no reading.
pub fn joint_visible(
    k: &Intrinsics,
    depth: &[f32],
    instance: &[u8],
    width: usize,
    person: usize,
    joint: DVec3,
) -> bool {
    // A frame without an instance map shows no one.
    let Some((u, v)) = project(k, joint).filter(|_| instance.len() == depth.len()) else {
        return false;
    };
    let height = depth.len() / width.max(1);
    let r = (k.fx * VISIBLE_RADIUS_M / joint.z).ceil() as i64;
    let (u0, v0) = (u.round() as i64, v.round() as i64);
    let (x0, x1) = ((u0 - r).max(0), (u0 + r).min(width as i64 - 1));
    let (y0, y1) = ((v0 - r).max(0), (v0 + r).min(height as i64 - 1));
    let nearest = (joint.z - VISIBLE_DEPTH_M) as f32;
    (y0..=y1).any(|y| {
        (x0..=x1).any(|x| {
            let i = y as usize * width + x as usize;
            instance[i] as usize == person + 1 && depth[i] > 0.0 && depth[i] >= nearest
        })
    })
}

/// One joint over a file: Kinect-style detection scores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointSummary {
    pub name: String,
    /// Ground-truth joints of scored people that the image shows ([`joint_visible`]).
    pub truths: usize,
    /// Ground-truth joints in the image but hidden, left out of every figure below but the
    /// `_in_view` ones.
    #[serde(default)]
    pub hidden: usize,
    /// Estimates made for them.
    pub estimates: usize,
    /// Estimates within 0.1 m.
    pub found: usize,
    pub precision: Option<f64>,
    pub recall: Option<f64>,
    /// Average precision, estimates ranked by their confidence.
    pub average_precision: Option<f64>,
    pub error_mean_mm: Option<f64>,
    pub error_median_mm: Option<f64>,
    /// Average precision counting the hidden joints too (each a false negative unless an
    /// estimate lands within 0.1 m of it): stricter than Kinect's scoring.
    #[serde(default)]
    pub average_precision_in_view: Option<f64>,
}

/// Per joint: (confidence, error in metres) of every estimate, and the truths count.
#[derive(Debug, Clone, Default)]
struct JointTally {
    hits: Vec<(f64, f64)>,
    truths: usize,
}

impl JointTally {
    fn add(&mut self, hit: Option<(f64, f64)>) {
        self.truths += 1;
        self.hits.extend(hit);
    }

    /// Average precision, estimates ranked by their confidence.
    fn average_precision(&self) -> Option<f64> {
        let mut ranked = self.hits.clone();
        ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
        let (mut tp, mut ap) = (0usize, 0.0);
        for (i, h) in ranked.iter().enumerate() {
            if h.1 <= JOINT_HIT_M {
                tp += 1;
                ap += tp as f64 / (i + 1) as f64;
            }
        }
        (self.truths > 0).then(|| ap / self.truths as f64)
    }

    /// The summary of the visible joints (`self`), given every joint in view.
    fn summary(&self, in_view: &JointTally, name: &str) -> JointSummary {
        let found = self.hits.iter().filter(|h| h.1 <= JOINT_HIT_M).count();
        let mm: Vec<f64> = self.hits.iter().map(|h| h.1 * 1e3).collect();
        JointSummary {
            name: name.into(),
            truths: self.truths,
            hidden: in_view.truths - self.truths,
            estimates: self.hits.len(),
            found,
            precision: (!self.hits.is_empty()).then(|| found as f64 / self.hits.len() as f64),
            recall: (self.truths > 0).then(|| found as f64 / self.truths as f64),
            average_precision: self.average_precision(),
            error_mean_mm: mean(&mm),
            error_median_mm: median(&mm),
            average_precision_in_view: in_view.average_precision(),
        }
    }
}

/// The ground-truth position of joint `def` of `truth`: its bone's head, or for the head the
/// centre of the head halves; `None` where the file has no such bone.
pub fn true_joint(def: &JointDef, truth: &PersonTruth, joint_names: &[String]) -> Option<DVec3> {
    if def.bone.is_empty() {
        let c = |k: usize| DVec3::from_array(truth.part_centre[k].map(f64::from));
        return Some((c(0) + c(1)) / 2.0);
    }
    let i = joint_names.iter().position(|n| n == def.bone)?;
    truth
        .joints
        .get(i)
        .map(|p| DVec3::from_array(p.map(f64::from)))
}

/// The ground-truth people of a frame worth scoring: those with at least `min_pixels` pixels
/// in its instance map (people out of view or hidden behind others are not).
pub fn visible_people(instance: &[u8], people: usize, min_pixels: usize) -> Vec<usize> {
    let mut count = vec![0usize; people];
    for &id in instance {
        if let Some(c) = (id as usize).checked_sub(1).and_then(|k| count.get_mut(k)) {
            *c += 1;
        }
    }
    (0..people)
        .filter(|&k| count[k] >= min_pixels.max(1))
        .collect()
}

/// Estimates and scores every sample of `data` (with `pred`'s masks when given): every
/// visible ground-truth person against the person found for them (all parts missing where
/// none was).
pub fn score_file(data: &Path, pred: Option<&Path>, opts: &Options) -> Result<ScoreReport> {
    let src = Source::open(data, pred)?;
    let meta = src.meta().clone();
    let mut errors = Vec::new();
    // Per joint: the visible truths (Kinect's scoring) and every truth in view.
    let mut tallies = vec![[JointTally::default(), JointTally::default()]; JOINTS.len()];
    let mut frames = 0;
    for_each_frame(&src, opts, |fr, found| {
        frames += 1;
        let instance = fr.instance.as_deref().unwrap_or(&[]);
        let min = opts.split.min_pixels(instance.len());
        for k in visible_people(instance, fr.truth.people.len(), min) {
            let mine = found
                .iter()
                .filter(|f| f.person.truth == Some(k))
                .max_by_key(|f| f.person.pixels.len());
            let truth = &fr.truth.people[k];
            let skel = mine
                .map(|f| f.skeleton.clone())
                .unwrap_or_else(Skeleton::none_found);
            errors.push(score_skeleton(&skel, truth));
            for (j, def) in JOINTS.iter().enumerate() {
                let Some(t) = true_joint(def, truth, &meta.joint_names) else {
                    continue;
                };
                let in_view = project(&meta.intrinsics, t).is_some_and(|(u, v)| {
                    (0.0..meta.width as f64).contains(&u) && (0.0..meta.height as f64).contains(&v)
                });
                if !in_view {
                    continue;
                }
                let hit = mine.and_then(|f| {
                    let e = f.joints[j].position()?;
                    Some((f.joints[j].confidence, e.distance(t)))
                });
                let [visible, all] = &mut tallies[j];
                all.add(hit);
                if joint_visible(&meta.intrinsics, &fr.depth, instance, meta.width, k, t) {
                    visible.add(hit);
                }
            }
        }
        Ok(())
    })?;
    let mut report = ScoreReport::from_errors(
        shown(data),
        pred.map(shown),
        src.masks().into(),
        opts.fit.method,
        &errors,
    );
    report.samples = frames;
    report.joints = JOINTS
        .iter()
        .zip(&tallies)
        .map(|(d, [visible, all])| visible.summary(all, d.name))
        .collect();
    let map = |ap: fn(&JointSummary) -> Option<f64>| {
        mean(&report.joints.iter().filter_map(ap).collect::<Vec<_>>())
    };
    report.joint_map = map(|j| j.average_precision);
    report.joint_map_in_view = map(|j| j.average_precision_in_view);
    Ok(report)
}

struct Cell(Option<f64>, usize);

impl fmt::Display for Cell {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(x) => write!(f, "{:>w$.1}", x, w = self.1),
            None => write!(f, "{:>w$}", "-", w = self.1),
        }
    }
}

impl fmt::Display for ScoreReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} masks of {}{}, method {}, {} samples, {} people",
            self.masks,
            self.data,
            self.pred
                .as_deref()
                .map(|p| format!(" (labels from {p})"))
                .unwrap_or_default(),
            self.method,
            self.samples,
            self.people
        )?;
        writeln!(
            f,
            "{:<16} {:>6} {:>7} {:>10} {:>10} {:>9} {:>9} {:>9} {:>8}",
            "part",
            "scored",
            "missing",
            "centre mm",
            "median mm",
            "nearer mm",
            "axis deg",
            "median °",
            "≤10 cm"
        )?;
        let row = |f: &mut fmt::Formatter<'_>, name: &str, s: &Summary| {
            writeln!(
                f,
                "{:<16} {:>6} {:>7} {} {} {} {} {} {}",
                name,
                s.scored,
                s.missing,
                Cell(s.centre_mean_mm, 10),
                Cell(s.centre_median_mm, 10),
                Cell(s.toward_camera_mean_mm, 9),
                Cell(s.axis_mean_deg, 9),
                Cell(s.axis_median_deg, 9),
                Cell(s.within_10cm.map(|x| x * 100.0), 7).to_string() + "%"
            )
        };
        for p in &self.parts {
            row(f, &p.name, &p.summary)?;
        }
        row(f, "all parts", &self.overall)?;
        if let Some(x) = self.overall.within_10cm_of_all {
            writeln!(
                f,
                "within 10 cm counting missing parts as failures: {:.1}%",
                x * 100.0
            )?;
        }
        let pct = |x: Option<f64>| Cell(x.map(|v| v * 100.0), 8);
        if self.joints.iter().any(|j| j.truths > 0) {
            writeln!(
                f,
                "{:<16} {:>6} {:>6} {:>9} {:>8} {:>8} {:>8} {:>10} {:>10} {:>10}",
                "joint",
                "truths",
                "hidden",
                "estimates",
                "prec. %",
                "recall %",
                "AP %",
                "error mm",
                "median mm",
                "AP+hid. %"
            )?;
            for j in &self.joints {
                writeln!(
                    f,
                    "{:<16} {:>6} {:>6} {:>9} {} {} {} {} {} {}",
                    j.name,
                    j.truths,
                    j.hidden,
                    j.estimates,
                    pct(j.precision),
                    pct(j.recall),
                    pct(j.average_precision),
                    Cell(j.error_mean_mm, 10),
                    Cell(j.error_median_mm, 10),
                    Cell(j.average_precision_in_view.map(|v| v * 100.0), 10)
                )?;
            }
            if let Some(m) = self.joint_map {
                writeln!(
                    f,
                    "mean average precision (visible joint within 0.1 m): {:.1}%",
                    m * 100.0
                )?;
            }
            if let Some(m) = self.joint_map_in_view {
                writeln!(
                    f,
                    "the same counting hidden joints as misses: {:.1}%",
                    m * 100.0
                )?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::PartPose;

    #[test]
    fn axis_angle_ignores_sign() {
        let a = DVec3::new(0.0, 1.0, 0.0);
        assert!(axis_angle_deg(a, -a).unwrap() < 1e-6);
        assert!((axis_angle_deg(a, DVec3::new(1.0, 1.0, 0.0)).unwrap() - 45.0).abs() < 1e-9);
        assert!((axis_angle_deg(a, DVec3::new(1.0, -1.0, 0.0)).unwrap() - 45.0).abs() < 1e-9);
        assert_eq!(axis_angle_deg(a, DVec3::ZERO), None);
    }

    #[test]
    fn a_joint_is_visible_only_through_its_own_persons_near_surface() {
        let k = Intrinsics::kinect(64, 48);
        let (w, h) = (64, 48);
        let joint = DVec3::new(0.0, 0.0, 2.0);
        let (u, v) = project(&k, joint).unwrap();
        let at = |x: usize, y: usize| y * w + x;
        let centre = at(u.round() as usize, v.round() as usize);
        // Person 1's surface 5 cm in front of the joint, all over the frame.
        let (mut depth, mut instance) = (vec![1.95f32; w * h], vec![2u8; w * h]);
        assert!(joint_visible(&k, &depth, &instance, w, 1, joint));
        // Not person 0's joint; and not through a hole in the readings.
        assert!(!joint_visible(&k, &depth, &instance, w, 0, joint));
        let holes = vec![0.0f32; w * h];
        assert!(!joint_visible(&k, &holes, &instance, w, 1, joint));
        // The person's own arm 30 cm in front covers it: hidden.
        depth.fill(1.7);
        assert!(!joint_visible(&k, &depth, &instance, w, 1, joint));
        // One pixel of the near surface beside the line of sight is enough.
        depth[centre + 1] = 1.95;
        assert!(joint_visible(&k, &depth, &instance, w, 1, joint));
        // Furniture (no person) in front of all of it: hidden.
        instance.fill(0);
        depth.fill(1.95);
        assert!(!joint_visible(&k, &depth, &instance, w, 1, joint));
        // Out of the frame or behind the camera: hidden.
        instance.fill(2);
        assert!(!joint_visible(
            &k,
            &depth,
            &instance,
            w,
            1,
            DVec3::new(5.0, 0.0, 2.0)
        ));
        assert!(!joint_visible(&k, &depth, &instance, w, 1, -joint));
    }

    #[test]
    fn summaries_skip_and_count_missing_parts() {
        let truth = PersonTruth {
            part_centre: [[0.0, 0.0, 2.0]; NUM_PARTS],
            part_axis: [[0.0, 1.0, 0.0]; NUM_PARTS],
            ..Default::default()
        };
        let mut parts: Vec<PartPose> = (1..=12).map(|c| PartPose::new(c, 0, None)).collect();
        // Part 1: 5 cm nearer the camera, axis flipped. Part 2: 20 cm off, 90° off.
        parts[0].missing = false;
        parts[0].centre = Some([0.0, 0.0, 1.95]);
        parts[0].axis = Some([0.0, -1.0, 0.0]);
        parts[1].missing = false;
        parts[1].centre = Some([0.2, 0.0, 2.0]);
        parts[1].axis = Some([1.0, 0.0, 0.0]);
        let errs = score_skeleton(&Skeleton { parts }, &truth);
        assert!(
            (errs[0].centre_mm.unwrap() - 50.0).abs() < 1e-6
                && (errs[0].toward_camera_mm.unwrap() - 50.0).abs() < 1e-6
        );
        let r = ScoreReport::from_errors(
            "d.h5".into(),
            None,
            "ground truth".into(),
            Method::Robust,
            &[errs],
        );
        let o = &r.overall;
        assert_eq!((o.scored, o.missing), (2, 10));
        assert!((o.centre_mean_mm.unwrap() - 125.0).abs() < 1e-6);
        assert!((o.axis_median_deg.unwrap() - 45.0).abs() < 1e-6);
        assert_eq!(o.within_10cm, Some(0.5));
        assert_eq!(o.within_10cm_of_all, Some(1.0 / 12.0));
        assert_eq!(r.parts[5].summary.centre_mean_mm, None);
        let j = serde_json::to_string(&r).unwrap();
        assert!(
            !j.contains("NaN") && j.contains("\"centre_mean_mm\":null"),
            "{j}"
        );
        let table = r.to_string();
        assert!(
            table.contains("upper_arm_left") && table.contains("all parts"),
            "{table}"
        );
    }
}
