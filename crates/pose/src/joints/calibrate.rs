//! The joint stage's constants table ([`constants`](super::constants)): the statistics of
//! seeded data that it holds, recomputed from the calibration rows, and the table's text.
//!
//! Recomputed here ([`measure`]):
//! - the residual offsets ([`Residuals`]): per part, the median error of the surface fit's
//!   centres once they lean on their joints, pooled over the calibration rows (samples files
//!   and, for the predicted rows, the shipped model's predictions files of them), binned by
//!   what is seen, rounded to millimetres (which parts move in which directions at all is the
//!   design of [`residual_offsets`](super::residual_offsets): where every row's error had
//!   one sign);
//! - the limb centres' shares ([`limb_centre_shares`]): where the generator's part centroid
//!   lies between its two bones' heads, the median over the samples files' ground truth,
//!   rounded to 0.005.
//!
//! The other constants were chosen by a grid of whole-pipeline runs scored by joint AP, fixed
//! by hand, or measured at an earlier state of the pipeline and the generator (the body
//! offsets, the torso template, the wrist and ankle shares, the torso halves' weights); their
//! values are carried into the text as they stand, with how they were chosen.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use dataset::{Reader, NUM_PARTS};
use glam::DVec3;

use super::constants::*;
use super::surface::{offset_frame, shoulders_toward_arm_tops, OffsetDirections};
use super::{centres_from_joints, estimate_joints, Distal, JOINTS};
use crate::error::Result;
use crate::estimate::Options;
use crate::fit::{self, fit_parts, Skeleton};
use crate::score::{true_joint, visible_people};
use crate::source::Source;

/// One calibration row: a samples file and, for a predicted row, the predictions file whose
/// masks replace its ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub data: PathBuf,
    pub pred: Option<PathBuf>,
}

/// The residual offsets of [`residual_offsets`](super::residual_offsets), metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Residuals {
    pub head_depth_by_share: [f64; 10],
    pub head_out_by_share: [f64; 10],
    pub torso_depth_by_share: [f64; 10],
    pub upper_arm_depth_by_share: [f64; 10],
    pub torso_out_by_share: [f64; 10],
    pub forearm_depth_by_slant: [f64; 8],
    pub thigh_depth_by_slant: [f64; 8],
    pub upper_arm_back: f64,
    pub lower_leg_back: f64,
    pub head_down: f64,
}

impl Residuals {
    /// The table's values as they stand.
    pub fn current() -> Self {
        Residuals {
            head_depth_by_share: HEAD_DEPTH_BY_SHARE,
            head_out_by_share: HEAD_OUT_BY_SHARE,
            torso_depth_by_share: TORSO_DEPTH_BY_SHARE,
            upper_arm_depth_by_share: UPPER_ARM_DEPTH_BY_SHARE,
            torso_out_by_share: TORSO_OUT_BY_SHARE,
            forearm_depth_by_slant: FOREARM_DEPTH_BY_SLANT,
            thigh_depth_by_slant: THIGH_DEPTH_BY_SLANT,
            upper_arm_back: UPPER_ARM_BACK,
            lower_leg_back: LOWER_LEG_BACK,
            head_down: HEAD_DOWN,
        }
    }
}

/// The statistics the table holds that [`measure`] recomputes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    pub residuals: Residuals,
    pub limb_centre_shares: [f64; 4],
}

impl Measured {
    /// The table's values as they stand.
    pub fn current() -> Self {
        Measured {
            residuals: Residuals::current(),
            limb_centre_shares: LIMB_CENTRE_SHARES,
        }
    }
}

/// Recomputes the table's statistics: the residual offsets over `rows` and the limb centres'
/// shares over the rows' distinct samples files.
pub fn measure(rows: &[Row], opts: &Options) -> Result<Measured> {
    let mut files: Vec<&Path> = Vec::new();
    for r in rows {
        if !files.contains(&r.data.as_path()) {
            files.push(&r.data);
        }
    }
    Ok(Measured {
        residuals: residuals(rows, opts)?,
        limb_centre_shares: limb_centre_shares(&files)?,
    })
}

/// Millimetres, rounded (a rounded −0 reads as 0).
fn round_mm(x: f64) -> f64 {
    (x * 1e3).round() / 1e3 + 0.0
}

/// The median of `v` (the upper middle of an even count; `None` when empty).
fn median(v: &[f64]) -> Option<f64> {
    let mut v = v.to_vec();
    dataset::stats::median(&mut v)
}

/// Samples of one quantity, per row and bin.
struct Binned {
    /// `[row][bin]`.
    cells: Vec<Vec<Vec<f64>>>,
}

impl Binned {
    fn new(rows: usize, bins: usize) -> Self {
        Binned {
            cells: vec![vec![Vec::new(); bins]; rows],
        }
    }

    fn add(&mut self, row: usize, bin: usize, x: f64) {
        self.cells[row][bin].push(x);
    }

    /// Per bin: the pooled median in millimetres; with `signed`, only where every row with
    /// samples there has a median of its sign (else 0).
    fn table<const N: usize>(&self, signed: bool) -> [f64; N] {
        std::array::from_fn(|b| {
            let pooled: Vec<f64> = self.cells.iter().flat_map(|r| &r[b]).copied().collect();
            let Some(m) = median(&pooled) else {
                return 0.0;
            };
            let agree = self
                .cells
                .iter()
                .filter_map(|r| median(&r[b]))
                .all(|rm| rm.signum() == m.signum());
            if agree || !signed {
                round_mm(m)
            } else {
                0.0
            }
        })
    }
}

/// The bin of `x` in 0..=1 among `n` even bins.
fn bin(x: f64, n: usize) -> usize {
    ((x * n as f64) as usize).min(n - 1)
}

/// The residual offsets over `rows`: every visible ground-truth person's matched skeleton,
/// fitted as `opts` says (a surface fit), with its centres leaned on its joints and its
/// shoulders moved, but before the residual offsets; each part's centre error (truth −
/// estimate) taken along the directions [`residual_offsets`](super::residual_offsets) moves it.
pub fn residuals(rows: &[Row], opts: &Options) -> Result<Residuals> {
    let n = rows.len();
    let [mut head_depth, mut head_out, mut torso_depth, mut arm_depth, mut torso_out] =
        std::array::from_fn(|_| Binned::new(n, 10));
    let [mut forearm, mut thigh] = std::array::from_fn(|_| Binned::new(n, 8));
    let [mut arm_back, mut leg_back, mut head_down] = std::array::from_fn(|_| Binned::new(n, 1));
    for (row, r) in rows.iter().enumerate() {
        let src = Source::open(&r.data, r.pred.as_deref())?;
        let meta = src.meta().clone();
        let count = opts.limit.map_or(src.len(), |l| l.min(src.len()));
        for k in 0..count {
            let fr = src.load(k)?;
            let people = fr.people(&meta, src.pred_path().is_none(), &opts.split);
            let instance = fr.instance.as_deref().unwrap_or(&[]);
            let min = opts.split.min_pixels(instance.len());
            for t in visible_people(instance, fr.truth.people.len(), min) {
                let Some(person) = people
                    .iter()
                    .filter(|p| p.truth == Some(t))
                    .max_by_key(|p| p.pixels.len())
                else {
                    continue;
                };
                let clouds = fr.person_clouds(&meta, person, &opts.cloud)?;
                let skel = before_residuals(&clouds, opts);
                let truth = &fr.truth.people[t];
                let (left, down, shares) = offset_frame(&skel);
                for (k, part) in skel.parts.iter().enumerate().take(NUM_PARTS) {
                    let (Some(c), Some(axis)) = (part.centre(), part.axis()) else {
                        continue;
                    };
                    let e = DVec3::from_array(truth.part_centre[k].map(f64::from)) - c;
                    let OffsetDirections {
                        ray,
                        out,
                        back,
                        slant,
                    } = OffsetDirections::of(k, c, axis, left);
                    match k {
                        0 | 1 => {
                            let s = bin(shares[k], 10);
                            head_depth.add(row, s, fit::HEAD_DEPTH + e.dot(ray));
                            head_out.add(row, s, e.dot(out));
                            head_down.add(row, 0, e.dot(down));
                        }
                        2 | 3 => {
                            let s = bin(shares[k], 10);
                            torso_depth.add(row, s, e.dot(ray));
                            torso_out.add(row, s, e.dot(out));
                        }
                        4 | 5 => {
                            arm_back.add(row, 0, e.dot(back));
                            let rest = e - back * UPPER_ARM_BACK;
                            arm_depth.add(row, bin(shares[k], 10), rest.dot(ray));
                        }
                        6 | 7 => forearm.add(row, bin(slant, 8), e.dot(ray)),
                        8 | 9 => thigh.add(row, bin(slant, 8), e.dot(ray)),
                        _ => leg_back.add(row, 0, e.dot(back)),
                    }
                }
            }
        }
    }
    let one = |b: &Binned| b.table::<1>(true)[0];
    Ok(Residuals {
        head_depth_by_share: head_depth.table(false),
        head_out_by_share: head_out.table(false),
        torso_depth_by_share: torso_depth.table(false),
        upper_arm_depth_by_share: arm_depth.table(false),
        torso_out_by_share: torso_out.table(false),
        forearm_depth_by_slant: forearm.table(false),
        thigh_depth_by_slant: thigh.table(false),
        upper_arm_back: one(&arm_back),
        lower_leg_back: one(&leg_back),
        head_down: one(&head_down),
    })
}

/// A person's skeleton as the surface fit leaves it before its residual offsets.
fn before_residuals(clouds: &crate::cloud::PartClouds, opts: &Options) -> Skeleton {
    let mut skel = fit_parts(clouds, &opts.fit);
    let mut joints = estimate_joints(clouds, &skel);
    shoulders_toward_arm_tops(&mut joints, &skel);
    centres_from_joints(&mut skel, &joints);
    skel
}

/// Where each limb's part centroid lies from its upper joint to its lower (upper arm, forearm,
/// thigh, lower leg): the share of the way along the joints' segment of the centroid's
/// projection, the median over every person of `files` and both sides, rounded to 0.005.
pub fn limb_centre_shares(files: &[&Path]) -> Result<[f64; 4]> {
    let limbs = [
        ([5usize, 6], ["shoulder", "elbow"]),
        ([7, 8], ["elbow", "wrist"]),
        ([9, 10], ["hip", "knee"]),
        ([11, 12], ["knee", "ankle"]),
    ];
    let mut shares: [Vec<f64>; 4] = Default::default();
    for file in files {
        let reader = Reader::open_samples(file)?;
        let names = reader.meta().joint_names.clone();
        let def = |n: String| JOINTS.iter().find(|d| d.name == n);
        for slot in 0..reader.len() {
            for person in &reader.truth(slot)?.people {
                for (l, (classes, joints)) in limbs.iter().enumerate() {
                    for (class, side) in classes.iter().zip(["left", "right"]) {
                        let at = |j: &str| true_joint(def(format!("{j}_{side}"))?, person, &names);
                        let (Some(a), Some(b)) = (at(joints[0]), at(joints[1])) else {
                            continue;
                        };
                        let c = DVec3::from_array(person.part_centre[class - 1].map(f64::from));
                        let ab = b - a;
                        if ab.length_squared() > 1e-12 {
                            shares[l].push((c - a).dot(ab) / ab.length_squared());
                        }
                    }
                }
            }
        }
    }
    Ok(std::array::from_fn(|l| {
        median(&shares[l]).map_or(0.0, |m| (m * 200.0).round() / 200.0)
    }))
}

/// A value as Rust source: the shortest text that reads back as the same `f64`.
fn lit(x: f64) -> String {
    format!("{x:?}")
}

fn list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|&x| lit(x)).collect();
    format!("[{}]", items.join(", "))
}

fn distal(d: Distal) -> String {
    format!(
        "Distal {{ from: {}, weight: {} }}",
        lit(d.from),
        lit(d.weight)
    )
}

/// The text of `constants.rs` with `m`'s statistics and every other constant as it stands.
pub fn render(m: &Measured) -> String {
    let r = &m.residuals;
    let pull: Vec<String> = FAR_SIDE_PULL
        .iter()
        .map(|(n, w)| format!("({n:?}, {})", lit(*w)))
        .collect();
    let entries: Vec<(&str, &str, String, &str)> = vec![
        ("CONTACT", "f64", lit(CONTACT), "Metres between points of two parts that count as their contact: fixed by hand, not tuned."),
        ("CONTACT_SAMPLE", "usize", CONTACT_SAMPLE.to_string(), "Most points of a part the contact search looks at (an even subsample): fixed by hand for speed; the contact's mean hardly moves."),
        ("FIRST_END_SHARE", "f64", lit(FIRST_END_SHARE), "Share of the way from the elbow's contact-and-forearm-end point to the upper arm's end: best of 0.1–0.4 on the five rows."),
        ("WRIST_SHARE", "f64", lit(WRIST_SHARE), "Wrist's share of the forearm's reach from the elbow: the share measured on generated people, scaled by the median truth/estimate ratio of hits on every row."),
        ("ANKLE_SHARE", "f64", lit(ANKLE_SHARE), "Ankle's share of the lower leg's reach from the knee: measured like [`WRIST_SHARE`]."),
        ("WRIST_DISTAL", "Distal", distal(WRIST_DISTAL), "Wrist's pull to the centroid of forearm points beyond `from` of the reach, taking `weight`: best of a grid (from 0.4–0.8, weight 0–1) on the five rows."),
        ("ANKLE_DISTAL", "Distal", distal(ANKLE_DISTAL), "Ankle's pull toward the lower leg's far end, as [`WRIST_DISTAL`]: best of the same grid."),
        ("HAND_PAST_WRIST", "f64", lit(HAND_PAST_WRIST), "Metres from a forearm's far reach back to a wrist whose elbow was guessed (the hand's length): best of 0.15–0.21 on the five rows."),
        ("SOLE_PAST_ANKLE", "f64", lit(SOLE_PAST_ANKLE), "Metres from a lower leg's far reach back to an ankle whose knee was guessed (heel and sole): best of 0.05–0.11 on the five rows."),
        ("SHOULDER_BODY_OFFSET", "[f64; 3]", list(&SHOULDER_BODY_OFFSET), "A shoulder's truth from its contact in the body frame (up, out, forward; metres): median error on 400 `room` samples of seed 78000, ground truth, both sides averaged."),
        ("HIP_BODY_OFFSET", "[f64; 3]", list(&HIP_BODY_OFFSET), "A hip's truth from its contact in the body frame (up, out, forward; metres): measured like [`SHOULDER_BODY_OFFSET`]."),
        ("LOPSIDED", "f64", lit(LOPSIDED), "A torso half under this share of the other's points shows the person side-on: best of 0–0.5 on the five rows (0.1–0.4 within 0.1 point)."),
        ("NECK_FROM_TORSO", "[f64; 3]", list(&NECK_FROM_TORSO), "The neck from the torso halves' middle in the body frame (up, out, forward; metres): median over the 400 samples of [`SHOULDER_BODY_OFFSET`]."),
        ("SHOULDER_FROM_TORSO", "[f64; 3]", list(&SHOULDER_FROM_TORSO), "A shoulder from the torso halves' middle in the body frame: median over the same samples, both sides averaged."),
        ("HIP_FROM_TORSO", "[f64; 3]", list(&HIP_FROM_TORSO), "A hip from the torso halves' middle in the body frame: median over the same samples, both sides averaged."),
        ("HIP_FLEXION_DROP", "f64", lit(HIP_FLEXION_DROP), "Metres a hip drops per unit of (1 − cos θ − [`HIP_FLEXION_FREE`]), θ the thigh's bend from the torso's down: best of 0.03–0.08 on the five rows."),
        ("HIP_FLEXION_FREE", "f64", lit(HIP_FLEXION_FREE), "The part of 1 − cos θ a thigh bends before its hip drops: best of 0–0.4 on the five rows, jointly with [`HIP_FLEXION_DROP`]."),
        ("HIP_TEMPLATE_SHARE", "f64", lit(HIP_TEMPLATE_SHARE), "Share of the way a hip from its contact moves to the torso template's hip: best of 0.1–0.4 on the five rows."),
        ("GUESS_CONFIDENCE", "f64", lit(GUESS_CONFIDENCE), "Confidence of a joint guessed without a contact: fixed below every found joint's, so a guess only adds to AP at the ranking's end."),
        ("SHIN_SHARE", "f64", lit(SHIN_SHARE), "Share of a lower leg's reach from the knee that shows the shin's own direction (the foot lies beyond): fixed by hand; the rule was checked on the calibration seeds' wrist AP."),
        ("SHIN_REACH", "f64", lit(SHIN_REACH), "Farthest a lower leg's points may lie from the knee for the ankle, metres: chosen on the calibration seeds' joint AP, floor cleared."),
        ("FOREARM_RADIUS", "f64", lit(FOREARM_RADIUS), "Farthest a forearm's points may lie from its fitted axis for the wrist, metres: chosen with [`SHIN_REACH`]."),
        ("FREE_END_POINTS", "f64", lit(FREE_END_POINTS), "A wrist's or ankle's confidence takes n / (n + this) of its n limb points: best of 30–5,000 (and ln(1 + n)) on the five rows."),
        ("CONTACT_PART_POINTS", "f64", lit(CONTACT_PART_POINTS), "A contact's confidence takes n / (n + this) of the smaller part's n points: best of 30–1,000 on the five rows."),
        ("MIN_FAR_POINTS", "usize", MIN_FAR_POINTS.to_string(), "Fewest points beyond [`Distal::from`] for a pull toward the far end: fixed by hand."),
        ("MIN_LIMB_POINTS", "usize", MIN_LIMB_POINTS.to_string(), "Fewest points within the limb for a wrist or ankle to use them rather than the whole part: fixed by hand."),
        ("NECK_BELOW_HEAD", "f64", lit(NECK_BELOW_HEAD), "Metres below the head's centre along the body's up of the point the neck leans toward: best of 0.04–0.25 on the five rows."),
        ("NECK_HEAD_WEIGHT", "f64", lit(NECK_HEAD_WEIGHT), "Share of the neck taken from that point: best of 0–0.7 on the five rows, jointly with [`NECK_BELOW_HEAD`]."),
        ("FAR_SIDE_RATIO", "(f64, f64)", format!("({}, {})", lit(FAR_SIDE_RATIO.0), lit(FAR_SIDE_RATIO.1)), "Torso-half point ratios (far / near) at and above which the far side takes its full and no pull: best of 0.1–0.3 and 0.4–0.8 on the five rows."),
        ("FAR_SIDE_PULL", "[(&str, f64); 2]", format!("[{}]", pull.join(", ")), "Most share of a far-side shoulder and hip taken from the near twin mirrored: best of 0.3–0.7 on the five rows."),
        ("SHOULDER_ARM_TOP_SHARE", "f64", lit(SHOULDER_ARM_TOP_SHARE), "Share of the way a surface fit's shoulder moves to its upper arm's top end: best of 0–0.4 on the seven rows."),
        ("LIMB_CENTRE_SHARES", "[f64; 4]", list(&m.limb_centre_shares), "Where the generator's part centroid lies from the upper joint to the lower (upper arm, forearm, thigh, lower leg): median over the four files' ground truth (`calibrate::limb_centre_shares`)."),
        ("LIMB_CENTRE_WEIGHTS", "[f64; 4]", list(&LIMB_CENTRE_WEIGHTS), "Share of a limb centre taken from that place (upper arm, forearm, thigh, lower leg): best of 0–1 (steps 0.125–0.25) for the seven rows' median centre error."),
        ("TORSO_HALF_FROM_JOINTS", "[f64; 4]", list(&TORSO_HALF_FROM_JOINTS), "A torso half's centroid as weights of its own shoulder and hip, then the other side's: least squares on the four files' ground-truth joints."),
        ("TORSO_CENTRE_WEIGHT", "f64", lit(TORSO_CENTRE_WEIGHT), "Share of a torso half's centre taken from that place: best of 0–1 (steps 0.125–0.25) for the seven rows' median centre error."),
        ("HEAD_DEPTH_BY_SHARE", "[f64; 10]", list(&r.head_depth_by_share), "Head half's depth behind its surface by its share of the head's points (bins at 0.05…0.95), metres: fixed depth plus the median error along the view ray on the seven rows, pooled per bin (`calibrate::residuals`)."),
        ("HEAD_OUT_BY_SHARE", "[f64; 10]", list(&r.head_out_by_share), "Head half's move out to its side by share, metres: median error along the body frame's out on the seven rows, pooled per bin."),
        ("TORSO_DEPTH_BY_SHARE", "[f64; 10]", list(&r.torso_depth_by_share), "Torso half's move along the view ray by share, metres: median error on the seven rows, pooled per bin."),
        ("UPPER_ARM_DEPTH_BY_SHARE", "[f64; 10]", list(&r.upper_arm_depth_by_share), "Upper arm's move along the view ray by share, after [`UPPER_ARM_BACK`], metres: median error on the seven rows, pooled per bin."),
        ("TORSO_OUT_BY_SHARE", "[f64; 10]", list(&r.torso_out_by_share), "Torso half's move out to its side by share, metres: median error on the seven rows, pooled per bin."),
        ("FOREARM_DEPTH_BY_SLANT", "[f64; 8]", list(&r.forearm_depth_by_slant), "Forearm's move along the view ray by slant (|cos| of axis and ray, bins at 0.0625…0.9375), metres: median error on the seven rows, pooled per bin."),
        ("THIGH_DEPTH_BY_SLANT", "[f64; 8]", list(&r.thigh_depth_by_slant), "Thigh's move along the view ray by slant, metres: median error on the seven rows, pooled per bin."),
        ("UPPER_ARM_BACK", "f64", lit(r.upper_arm_back), "Upper arm's move back, square to its axis, metres: pooled median error on the seven rows (every row the same sign)."),
        ("LOWER_LEG_BACK", "f64", lit(r.lower_leg_back), "Lower leg's move back, square to its axis, metres: pooled median error on the seven rows (every row the same sign)."),
        ("HEAD_DOWN", "f64", lit(r.head_down), "Head half's move down the body, metres: pooled median error on the seven rows (every row the same sign)."),
    ];
    let mut s = String::from(HEADER);
    for (name, ty, value, doc) in entries {
        let _ = write!(s, "/// {doc}\npub const {name}: {ty} = {value};\n");
    }
    s
}

/// The text above the constants.
const HEADER: &str = "\
//! The joint stage's tuned constants, one a line: what each measures and how it was chosen.
//! Written by `calibrate::render`; `calibrate::measure` recomputes the statistics of seeded
//! data among them. Calibration rows: ground-truth masks of set 1 seed 4000, set 2 seed 5000,
//! `room` seed 78000 and `room-people` seed 88000, and the shipped model's masks of the last
//! three (seven rows; \"five rows\" leaves out `room-people`). A grid's score is the rows' mean
//! joint AP.

use super::Distal;

";

#[cfg(test)]
mod tests {
    use super::*;

    /// The table on disk is what [`render`] writes from its own values.
    #[test]
    fn the_constants_file_is_rendered_from_its_values() {
        let want = render(&Measured::current());
        let have = include_str!("constants.rs");
        assert!(have == want, "constants.rs differs from render():\n{want}");
    }

    /// The table recomputed from the calibration rows in `$POSE_CALIBRATION_DIR` (`set1.h5`,
    /// `set2.h5`, `room.h5`, `room-people.h5` and the `-pred.h5` predictions of the last
    /// three), against the table on disk: `cargo test -p pose --lib -- --ignored
    /// --nocapture recomputed`.
    #[test]
    #[ignore = "needs the calibration files"]
    fn recomputed_table_matches() {
        let dir = PathBuf::from(std::env::var("POSE_CALIBRATION_DIR").expect("set the dir"));
        let row = |d: &str, p: Option<&str>| Row {
            data: dir.join(d),
            pred: p.map(|p| dir.join(p)),
        };
        let rows = [
            row("set1.h5", None),
            row("set2.h5", None),
            row("room.h5", None),
            row("room-people.h5", None),
            row("set2.h5", Some("set2-pred.h5")),
            row("room.h5", Some("room-pred.h5")),
            row("room-people.h5", Some("room-people-pred.h5")),
        ];
        let t = std::time::Instant::now();
        let m = measure(&rows, &Options::default()).unwrap();
        eprintln!("measured in {:.1} s:\n{m:#?}", t.elapsed().as_secs_f64());
        let (want, have) = (render(&m), include_str!("constants.rs"));
        for (a, b) in have.lines().zip(want.lines()) {
            if a != b {
                eprintln!("- {a}\n+ {b}");
            }
        }
        assert!(have == want);
    }

    /// A bin is kept only where every row's median has the pooled median's sign.
    #[test]
    fn a_bin_moves_only_where_every_row_agrees() {
        let mut b = Binned::new(2, 2);
        for x in [0.010, 0.012, 0.011] {
            b.add(0, 0, x);
            b.add(1, 0, x + 0.002);
        }
        b.add(0, 1, 0.02);
        b.add(1, 1, -0.01);
        assert_eq!(b.table::<2>(true), [0.012, 0.0]);
        assert_eq!(b.table::<2>(false)[1], 0.005);
        assert_eq!((bin(0.0, 10), bin(0.95, 10), bin(1.0, 10)), (0, 9, 9));
    }
}
