//! Segmentation metrics from a confusion matrix, and the per-class table of thesis Tables
//! 6.1–6.4. Shared by training (validation) and evaluation.

use std::fmt::Write as _;
use std::path::Path;

use dataset::{classes::display_name, NUM_CLASSES};
use serde::Serialize;

use crate::error::{Error, Result};

/// `counts[t][p]`: pixels of true class `t` predicted as `p`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ConfusionMatrix {
    pub counts: [[u64; NUM_CLASSES]; NUM_CLASSES],
    /// Pixels without a sensor reading, left out of `counts` (see [`Self::add_readings`]).
    pub no_reading: u64,
}

impl Default for ConfusionMatrix {
    fn default() -> Self {
        Self {
            counts: [[0; NUM_CLASSES]; NUM_CLASSES],
            no_reading: 0,
        }
    }
}

/// Summary metrics; classes absent from the ground truth have `None` accuracy and are left out
/// of the means (IoU likewise for classes neither present nor predicted).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    pub pixel_accuracy: f64,
    pub class_accuracy: Vec<Option<f64>>,
    pub mean_class_accuracy: f64,
    pub iou: Vec<Option<f64>>,
    pub mean_iou: f64,
    /// Person against background: every part counts as "person" (the real-frame measure).
    pub person_iou: f64,
    /// Of the pixels called person, the share that are (person precision).
    pub person_precision: f64,
    /// Of the person pixels, the share called person (person recall).
    pub person_recall: f64,
    /// Pixels counted.
    pub pixels: u64,
    /// Pixels without a sensor reading, not counted (0 for ideal frames).
    pub no_reading_pixels: u64,
}

impl ConfusionMatrix {
    /// Adds one image (or batch) of labels; ids ≥ 13 count as the last class.
    pub fn add(&mut self, truth: &[u8], pred: &[u8]) {
        assert_eq!(truth.len(), pred.len());
        for (&t, &p) in truth.iter().zip(pred) {
            self.counts[(t as usize).min(NUM_CLASSES - 1)][(p as usize).min(NUM_CLASSES - 1)] += 1;
        }
    }

    /// As [`Self::add`], counting only the pixels where `reading` holds. A pixel without a
    /// sensor reading is no point of any person: predictions label it background by design,
    /// and it weighs nothing in training (README, "no reading"). Its true label, the class of
    /// what the ray hit, is no test of the network, so it is counted apart (`no_reading`).
    /// Ideal frames have a reading everywhere and count alike either way.
    pub fn add_readings(
        &mut self,
        truth: &[u8],
        pred: &[u8],
        reading: impl IntoIterator<Item = bool>,
    ) {
        assert_eq!(truth.len(), pred.len());
        let mut n = 0;
        for ((&t, &p), r) in truth.iter().zip(pred).zip(reading) {
            n += 1;
            if r {
                self.counts[(t as usize).min(NUM_CLASSES - 1)]
                    [(p as usize).min(NUM_CLASSES - 1)] += 1;
            } else {
                self.no_reading += 1;
            }
        }
        assert_eq!(n, truth.len(), "one reading flag per pixel");
    }

    pub fn merge(&mut self, other: &ConfusionMatrix) {
        for t in 0..NUM_CLASSES {
            for p in 0..NUM_CLASSES {
                self.counts[t][p] += other.counts[t][p];
            }
        }
        self.no_reading += other.no_reading;
    }

    pub fn metrics(&self) -> Metrics {
        let total: u64 = self.counts.iter().flatten().sum();
        let diag: u64 = (0..NUM_CLASSES).map(|c| self.counts[c][c]).sum();
        let row = |c: usize| self.counts[c].iter().sum::<u64>();
        let col = |c: usize| (0..NUM_CLASSES).map(|t| self.counts[t][c]).sum::<u64>();
        let class_accuracy: Vec<Option<f64>> = (0..NUM_CLASSES)
            .map(|c| (row(c) > 0).then(|| self.counts[c][c] as f64 / row(c) as f64))
            .collect();
        let iou: Vec<Option<f64>> = (0..NUM_CLASSES)
            .map(|c| {
                let union = row(c) + col(c) - self.counts[c][c];
                (union > 0).then(|| self.counts[c][c] as f64 / union as f64)
            })
            .collect();
        let mean = |v: &[Option<f64>]| {
            let xs: Vec<f64> = v.iter().flatten().copied().collect();
            if xs.is_empty() {
                0.0
            } else {
                xs.iter().sum::<f64>() / xs.len() as f64
            }
        };
        let person = |t: usize, p: usize| (t > 0, p > 0);
        let (mut tp, mut fp, mut fn_) = (0u64, 0u64, 0u64);
        for t in 0..NUM_CLASSES {
            for p in 0..NUM_CLASSES {
                match person(t, p) {
                    (true, true) => tp += self.counts[t][p],
                    (false, true) => fp += self.counts[t][p],
                    (true, false) => fn_ += self.counts[t][p],
                    _ => {}
                }
            }
        }
        let share = |num: u64, den: u64| {
            if den > 0 {
                num as f64 / den as f64
            } else {
                0.0
            }
        };
        Metrics {
            person_iou: share(tp, tp + fp + fn_),
            person_precision: share(tp, tp + fp),
            person_recall: share(tp, tp + fn_),
            pixel_accuracy: if total > 0 {
                diag as f64 / total as f64
            } else {
                0.0
            },
            mean_class_accuracy: mean(&class_accuracy),
            mean_iou: mean(&iou),
            class_accuracy,
            iou,
            pixels: total,
            no_reading_pixels: self.no_reading,
        }
    }

    /// CSV: header `truth\predicted,<class names>`, one row per true class.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("truth\\predicted");
        for c in dataset::CLASSES.iter() {
            write!(s, ",{}", c.name).unwrap();
        }
        s.push('\n');
        for (t, c) in dataset::CLASSES.iter().enumerate() {
            s.push_str(c.name);
            for p in 0..NUM_CLASSES {
                write!(s, ",{}", self.counts[t][p]).unwrap();
            }
            s.push('\n');
        }
        s
    }
}

/// The thesis tables' class order: non-person, the left parts, then the right parts.
pub const TABLE_ORDER: [u8; NUM_CLASSES] = [0, 1, 3, 5, 7, 9, 11, 2, 4, 6, 8, 10, 12];

/// The per-class table in the layout of Tables 6.1–6.4 (class name, accuracy %), plus summary lines.
pub fn table(m: &Metrics) -> String {
    let mut s = String::new();
    writeln!(s, "{:<18} {:>10} {:>8}", "Class", "Accuracy %", "IoU %").unwrap();
    for &c in &TABLE_ORDER {
        let f = |v: Option<f64>| {
            v.map(|x| format!("{:.2}", 100.0 * x))
                .unwrap_or_else(|| "-".into())
        };
        writeln!(
            s,
            "{:<18} {:>10} {:>8}",
            display_name(c),
            f(m.class_accuracy[c as usize]),
            f(m.iou[c as usize])
        )
        .unwrap();
    }
    writeln!(
        s,
        "overall pixel accuracy  {:.2} %",
        100.0 * m.pixel_accuracy
    )
    .unwrap();
    writeln!(
        s,
        "mean class accuracy     {:.2} %",
        100.0 * m.mean_class_accuracy
    )
    .unwrap();
    writeln!(s, "mean IoU                {:.2} %", 100.0 * m.mean_iou).unwrap();
    writeln!(
        s,
        "person IoU              {:.2} % (precision {:.2} %, recall {:.2} %)",
        100.0 * m.person_iou,
        100.0 * m.person_precision,
        100.0 * m.person_recall
    )
    .unwrap();
    if m.no_reading_pixels > 0 {
        let all = m.pixels + m.no_reading_pixels;
        writeln!(
            s,
            "counted: the {} pixels with a reading; {} without one ({:.1} %) are left out",
            m.pixels,
            m.no_reading_pixels,
            100.0 * m.no_reading_pixels as f64 / all as f64
        )
        .unwrap();
    }
    s
}

/// Writes `confusion.csv` and `confusion.json` (matrix and metrics) into `dir`, each whole
/// (under a temporary name, renamed into place: [`dataset::atomic`]).
pub fn write_confusion(dir: &Path, cm: &ConfusionMatrix) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(Error::io(dir))?;
    let csv = dir.join("confusion.csv");
    dataset::atomic::write(&csv, cm.to_csv().as_bytes()).map_err(Error::io(&csv))?;
    let json = dir.join("confusion.json");
    let names: Vec<&str> = dataset::CLASSES.iter().map(|c| c.name).collect();
    let v = serde_json::json!({ "classes": names, "counts": cm.counts, "metrics": cm.metrics() });
    let text = serde_json::to_string_pretty(&v).expect("a JSON value serialises");
    dataset::atomic::write(&json, text.as_bytes()).map_err(Error::io(&json))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// No-reading pixels are counted apart, and ideal frames count as with `add`.
    #[test]
    fn pixels_without_a_reading_are_left_out_and_counted_apart() {
        let (truth, pred) = ([0, 3, 3, 5], [0, 3, 0, 0]);
        let mut cm = ConfusionMatrix::default();
        cm.add_readings(&truth, &pred, [true, true, false, true]);
        assert_eq!(cm.no_reading, 1);
        assert_eq!(cm.counts[3][0], 0, "the hole on class 3 is not a miss");
        assert_eq!(cm.counts[3][3], 1);
        assert_eq!(cm.counts[5][0], 1);
        let m = cm.metrics();
        assert_eq!((m.pixels, m.no_reading_pixels), (3, 1));
        assert_eq!(m.class_accuracy[3], Some(1.0));
        let mut all = ConfusionMatrix::default();
        all.add_readings(&truth, &pred, [true; 4]);
        let mut plain = ConfusionMatrix::default();
        plain.add(&truth, &pred);
        assert_eq!(all, plain);
        assert!(table(&m).contains("without one"));
    }

    #[test]
    fn metrics_match_a_hand_computed_matrix() {
        // truth: 0 0 0 0 1 1 2 2 ; pred: 0 0 0 1 1 0 2 2
        let mut cm = ConfusionMatrix::default();
        cm.add(&[0, 0, 0, 0, 1, 1, 2, 2], &[0, 0, 0, 1, 1, 0, 2, 2]);
        assert_eq!(cm.counts[0][0], 3);
        assert_eq!(cm.counts[0][1], 1);
        assert_eq!(cm.counts[1][0], 1);
        let m = cm.metrics();
        assert_eq!(m.pixels, 8);
        assert!((m.pixel_accuracy - 6.0 / 8.0).abs() < 1e-12);
        // Per class: 3/4, 1/2, 2/2; classes 3..12 absent.
        assert_eq!(m.class_accuracy[0], Some(0.75));
        assert_eq!(m.class_accuracy[1], Some(0.5));
        assert_eq!(m.class_accuracy[2], Some(1.0));
        assert_eq!(m.class_accuracy[3], None);
        assert!((m.mean_class_accuracy - 2.25 / 3.0).abs() < 1e-12);
        // IoU: 0: 3/(4+4-3)=0.6, 1: 1/(2+2-1)=1/3, 2: 1.
        assert!((m.iou[0].unwrap() - 0.6).abs() < 1e-12);
        assert!((m.iou[1].unwrap() - 1.0 / 3.0).abs() < 1e-12);
        assert!((m.mean_iou - (0.6 + 1.0 / 3.0 + 1.0) / 3.0).abs() < 1e-12);
        // Person vs background: TP 3 (1→1, 2→2, 2→2), FP 1 (0→1), FN 1 (1→0).
        assert!((m.person_iou - 3.0 / 5.0).abs() < 1e-12);
        let csv = cm.to_csv();
        assert!(csv.starts_with("truth\\predicted,non_person,head_left"));
        assert!(csv.lines().nth(1).unwrap().starts_with("non_person,3,1,0"));
    }

    #[test]
    fn a_class_only_predicted_counts_in_iou_but_not_accuracy() {
        let mut cm = ConfusionMatrix::default();
        cm.add(&[0, 0], &[0, 5]);
        let m = cm.metrics();
        assert_eq!(m.class_accuracy[5], None);
        assert_eq!(m.iou[5], Some(0.0));
        assert!((m.mean_class_accuracy - 0.5).abs() < 1e-12);
        assert!((m.mean_iou - 0.25).abs() < 1e-12);
        let t = table(&m);
        assert!(t.lines().nth(1).unwrap().starts_with("Non Person"));
        assert!(t.lines().nth(2).unwrap().starts_with("Head Left"));
        assert!(t.lines().nth(8).unwrap().starts_with("Head Right"));
    }
}
