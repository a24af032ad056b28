//! Scores skeletons against the per-sample ground truth: centre error (mm), axis angle (degrees,
//! up to sign), and the share of parts within 10 cm; per part and over all parts.
//!
//! Parts the estimate could not fit are counted as missing and left out of every mean and
//! median, so no NaN ever reaches a report.

use std::fmt;
use std::path::Path;

use dataset::{PersonTruth, CLASSES, NUM_PARTS};
use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::estimate::{for_each_frame, Options};
use crate::fit::{Method, Skeleton};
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
        }
    }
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
    let mut errors = Vec::new();
    let mut frames = 0;
    for_each_frame(&src, opts, |fr, found| {
        frames += 1;
        let instance = fr.instance.as_deref().unwrap_or(&[]);
        for k in visible_people(
            instance,
            fr.truth.people.len(),
            opts.split.min_pixels(instance.len()),
        ) {
            let skel = found
                .iter()
                .filter(|f| f.person.truth == Some(k))
                .max_by_key(|f| f.person.pixels.len())
                .map(|f| f.skeleton.clone())
                .unwrap_or_else(Skeleton::none_found);
            errors.push(score_skeleton(&skel, &fr.truth.people[k]));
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
    fn summaries_skip_and_count_missing_parts() {
        let mut truth = PersonTruth::default();
        truth.part_centre = [[0.0, 0.0, 2.0]; NUM_PARTS];
        truth.part_axis = [[0.0, 1.0, 0.0]; NUM_PARTS];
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
