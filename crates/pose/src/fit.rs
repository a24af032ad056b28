//! Pose skeleton from part clouds (thesis §5.2): per part a centre (mean) and an orientation
//! (first principal axis, eq 5.3), either plainly as in the thesis or robustly.
//!
//! The robust default is a reweighted minimum-covariance-determinant estimate (Rousseeuw &
//! Van Driessen 1999, "A fast algorithm for the minimum covariance determinant estimator",
//! <https://doi.org/10.1080/00401706.1999.10485670>): C-steps from a median start find the
//! `keep` share of points with the tightest covariance, then every point within a chi-square
//! Mahalanobis cutoff of that estimate is kept and fitted plainly. Mislabelled pixels lying off
//! the part (a bent forearm, a blob on the torso) fall outside the cutoff; clean points of the
//! part stay in, so on clean data it agrees with the plain fit. Mislabels that merely continue
//! the part (a straight arm's forearm) cannot be told apart this way and are kept.

use std::str::FromStr;

use dataset::{CLASSES, NUM_PARTS};
use glam::{DMat3, DVec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::cloud::PartClouds;

/// How a part's centre and axis are estimated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Reweighted MCD: outlier-resistant centre and axis.
    Robust,
    /// The thesis' estimator: mean and PCA of every point.
    Plain,
    /// Robust, then the centre moved from the visible surface onto the part's axis: the
    /// camera sees only the near half of a limb, so its points' centroid lies nearer the camera
    /// than the limb's centre (see [`surface_offset`]). Once the joints are placed, limb and
    /// torso centres lean on them too, and every centre moves by the error that was left on
    /// generated data (`joints::finish_surface_fit`).
    #[default]
    Surface,
}

impl Method {
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Robust => "robust",
            Method::Plain => "plain",
            Method::Surface => "surface",
        }
    }
}

impl FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "robust" => Ok(Method::Robust),
            "plain" => Ok(Method::Plain),
            "surface" => Ok(Method::Surface),
            _ => Err(format!("unknown method '{s}' (robust, plain, surface)")),
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Least share of the middle variance allowed for the smallest one (see [`mahalanobis2`]).
const THICKNESS_FLOOR: f64 = 0.5;

/// Median of the chi-square distribution with 3 degrees of freedom (consistency scaling).
const CHI2_3_MEDIAN: f64 = 2.365_974;

/// Estimator settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FitParams {
    pub method: Method,
    /// Parts with fewer points are reported missing: a handful of stray pixels is no part.
    pub min_points: usize,
    /// Robust only: share of points in the MCD subset (1 - breakdown point).
    pub keep: f64,
    /// Robust only: squared Mahalanobis cutoff of the reweighting steps (chi-square, 3 dof, 99%).
    /// With the shell-thickness floor of `mahalanobis2`, a clean rendered figure keeps every
    /// point; looser cutoffs (15, 20, 25) let more of a bent forearm back in (tests/pose.rs).
    pub cutoff: f64,
    /// Robust only: most C-steps (they usually converge in 3-6).
    pub max_iter: usize,
}

impl FitParams {
    /// The default: reweighted MCD keeping 75%.
    pub fn robust() -> Self {
        Self {
            method: Method::Robust,
            min_points: 10,
            keep: 0.75,
            cutoff: 11.34,
            max_iter: 20,
        }
    }

    /// The thesis' plain mean and PCA.
    pub fn plain() -> Self {
        Self {
            method: Method::Plain,
            ..Self::robust()
        }
    }

    pub fn with_method(method: Method) -> Self {
        Self {
            method,
            ..Self::robust()
        }
    }
}

impl Default for FitParams {
    /// The surface fit (robust, centres moved onto the parts' axes).
    fn default() -> Self {
        Self::with_method(Method::Surface)
    }
}

/// Centre and principal axes of one cloud.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    /// Mean of the kept points, camera frame, metres.
    pub centre: DVec3,
    /// Covariance eigenvalues (m²), largest first.
    pub eigenvalues: [f64; 3],
    /// Unit eigenvectors matching `eigenvalues`; `[0]` is the part axis. Sign is arbitrary;
    /// it is fixed so the largest component is positive, to keep output deterministic.
    pub eigenvectors: [DVec3; 3],
    /// Points the cloud had.
    pub points: usize,
    /// Points the estimate kept (all of them for `Plain`).
    pub inliers: usize,
}

impl Fit {
    pub fn axis(&self) -> DVec3 {
        self.eigenvectors[0]
    }

    /// Half the part's length along its axis, assuming points spread evenly along it
    /// (variance of a uniform segment of length L is L²/12).
    pub fn half_length(&self) -> f64 {
        (3.0 * self.eigenvalues[0].max(0.0)).sqrt()
    }

    /// 0..1: share of points kept times how well-defined the axis is (1 - λ2/λ1; 0 for a
    /// round blob whose "axis" is noise, 1 for a line).
    pub fn confidence(&self) -> f64 {
        let aniso = if self.eigenvalues[0] > 0.0 {
            1.0 - self.eigenvalues[1] / self.eigenvalues[0]
        } else {
            0.0
        };
        (self.inliers as f64 / self.points.max(1) as f64) * aniso.clamp(0.0, 1.0)
    }
}

/// Eigen-decomposition of a symmetric 3×3 matrix by cyclic Jacobi rotations.
/// Returns eigenvalues, largest first, and matching unit eigenvectors.
pub fn sym_eigen3(m: DMat3) -> ([f64; 3], [DVec3; 3]) {
    let mut a = m.to_cols_array_2d(); // symmetric, so rows vs columns does not matter
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let scale: f64 = a.iter().flatten().map(|x| x * x).sum();
    for _sweep in 0..32 {
        let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        if off <= 1e-30 * scale || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in a.iter_mut() {
                let (kp, kq) = (row[p], row[q]);
                row[p] = c * kp - s * kq;
                row[q] = s * kp + c * kq;
            }
            // Rows p and q of `a` change together, column by column.
            #[allow(clippy::needless_range_loop)]
            for k in 0..3 {
                let (pk, qk) = (a[p][k], a[q][k]);
                a[p][k] = c * pk - s * qk;
                a[q][k] = s * pk + c * qk;
            }
            for row in v.iter_mut() {
                let (kp, kq) = (row[p], row[q]);
                row[p] = c * kp - s * kq;
                row[q] = s * kp + c * kq;
            }
        }
    }
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&i, &j| a[j][j].total_cmp(&a[i][i]));
    let vals = idx.map(|i| a[i][i]);
    let vecs = idx.map(|i| {
        let e = DVec3::new(v[0][i], v[1][i], v[2][i]).normalize();
        let big = if e.x.abs() >= e.y.abs() && e.x.abs() >= e.z.abs() {
            e.x
        } else if e.y.abs() >= e.z.abs() {
            e.y
        } else {
            e.z
        };
        if big < 0.0 {
            -e
        } else {
            e
        }
    });
    (vals, vecs)
}

/// Mean and (population) covariance of the points where `keep` is true (all when `None`).
fn moments(points: &[DVec3], keep: Option<&[bool]>) -> (DVec3, DMat3, usize) {
    let sel = |i: usize| keep.is_none_or(|k| k[i]);
    let (mut sum, mut n) = (DVec3::ZERO, 0usize);
    for (i, p) in points.iter().enumerate() {
        if sel(i) {
            sum += *p;
            n += 1;
        }
    }
    let mean = sum / n.max(1) as f64;
    // Second pass about the mean: points sit metres from the origin, so raw sums lose digits.
    let mut c = [[0.0f64; 3]; 3];
    for (i, p) in points.iter().enumerate() {
        if sel(i) {
            let d = (*p - mean).to_array();
            for r in 0..3 {
                for s in r..3 {
                    c[r][s] += d[r] * d[s];
                }
            }
        }
    }
    let k = 1.0 / n.max(1) as f64;
    let cov = DMat3::from_cols_array_2d(&[
        [c[0][0] * k, c[0][1] * k, c[0][2] * k],
        [c[0][1] * k, c[1][1] * k, c[1][2] * k],
        [c[0][2] * k, c[1][2] * k, c[2][2] * k],
    ]);
    (mean, cov, n)
}

fn fit_from(points: &[DVec3], keep: Option<&[bool]>) -> Fit {
    let (centre, cov, inliers) = moments(points, keep);
    let (eigenvalues, eigenvectors) = sym_eigen3(cov);
    Fit {
        centre,
        eigenvalues,
        eigenvectors,
        points: points.len(),
        inliers,
    }
}

/// The median of a non-empty sample (the robust fit only runs on parts with points).
fn median(v: &mut [f64]) -> f64 {
    dataset::stats::median(v).unwrap_or(0.0)
}

/// Marks the `h` smallest of `d` (ties at the threshold included).
fn smallest(d: &[f64], h: usize, scratch: &mut Vec<f64>) -> Vec<bool> {
    scratch.clear();
    scratch.extend_from_slice(d);
    let thr = *scratch.select_nth_unstable_by(h - 1, f64::total_cmp).1;
    d.iter().map(|&x| x <= thr).collect()
}

/// Squared Mahalanobis distances under `cov` with its thinnest direction widened.
///
/// A seen part is a curved shell: thin in depth, and its silhouette points bend away from the
/// camera by up to ~0.8 r. Under the raw covariance those clean points look like outliers
/// (d² ≈ 18 on a rendered tube), so the smallest variance is raised to at least
/// `THICKNESS_FLOOR` × the middle one: silhouettes then stay below the cutoff, while a forearm
/// bent towards the camera, tens of centimetres off the shell, still stands out.
fn mahalanobis2(points: &[DVec3], centre: DVec3, cov: DMat3) -> Vec<f64> {
    let (mut l, e) = sym_eigen3(cov);
    l[2] = l[2].max(THICKNESS_FLOOR * l[1]);
    // (1 mm)² keeps a degenerate cloud (a line, a point) invertible.
    let l = l.map(|x| 1.0 / (x + 1e-6));
    points
        .iter()
        .map(|p| {
            let d = *p - centre;
            (0..3).map(|i| d.dot(e[i]).powi(2) * l[i]).sum()
        })
        .collect()
}

/// Most points the C-steps and reweighting iterate over; a bigger part is fitted on an even
/// subsample of this many, then every point is classified once against that estimate and the
/// kept ones fitted (FAST-MCD's remedy for big samples too). A near person's torso half has
/// ~10,000 points at 640×480, and iterating over all of them was most of the pose stage's time.
pub const MCD_POINTS: usize = 1500;

fn robust(points: &[DVec3], params: &FitParams) -> Fit {
    let step = points.len().div_ceil(MCD_POINTS).max(1);
    let sample: Vec<DVec3>;
    let sub = if step > 1 {
        sample = points.iter().step_by(step).copied().collect();
        &sample[..]
    } else {
        points
    };
    let n = sub.len();
    let h = ((params.keep * n as f64).ceil() as usize).clamp(4.min(n), n);
    let mut scratch = Vec::with_capacity(n);
    // Start from the coordinate-wise median: unlike the mean, a minority of strays cannot drag it.
    let mut col = |f: fn(&DVec3) -> f64| {
        scratch.clear();
        scratch.extend(sub.iter().map(f));
        median(&mut scratch)
    };
    let start = DVec3::new(col(|p| p.x), col(|p| p.y), col(|p| p.z));
    let d: Vec<f64> = sub.iter().map(|p| p.distance_squared(start)).collect();
    let mut subset = smallest(&d, h, &mut scratch);
    let (mut centre, mut cov, _) = moments(sub, Some(&subset));
    for _ in 0..params.max_iter {
        let d = mahalanobis2(sub, centre, cov);
        let next = smallest(&d, h, &mut scratch);
        if next == subset {
            break;
        }
        subset = next;
        (centre, cov, _) = moments(sub, Some(&subset));
    }
    // Reweighting: rescale so the median distance matches a Gaussian's, keep everything inside
    // the cutoff, then refit on the kept points with their own (untrimmed) covariance until the
    // set settles. This gives back the clean points the h-subset trimmed.
    let mut d = mahalanobis2(sub, centre, cov);
    scratch.clear();
    scratch.extend_from_slice(&d);
    let s = (median(&mut scratch) / CHI2_3_MEDIAN).max(1e-12);
    d.iter_mut().for_each(|x| *x /= s);
    let mut keep: Vec<bool> = d.iter().map(|&x| x <= params.cutoff).collect();
    for _ in 0..params.max_iter {
        let (c, cov, n) = moments(sub, Some(&keep));
        if n < 4 {
            break;
        }
        let d = mahalanobis2(sub, c, cov);
        let next: Vec<bool> = d.iter().map(|&x| x <= params.cutoff).collect();
        if next == keep {
            break;
        }
        keep = next;
    }
    if step > 1 {
        // Every point against the settled estimate of the subsample.
        let (c, cov, n) = moments(sub, Some(&keep));
        keep = if n < 4 {
            vec![true; points.len()]
        } else {
            mahalanobis2(points, c, cov)
                .iter()
                .map(|&x| x <= params.cutoff)
                .collect()
        };
    }
    fit_from(points, Some(&keep))
}

/// Fits one cloud; `None` when it has fewer than `params.min_points` points.
pub fn fit_points(points: &[DVec3], params: &FitParams) -> Option<Fit> {
    if points.len() < params.min_points.max(1) {
        return None;
    }
    // Too few points for a covariance worth trimming: the plain fit is all there is.
    let robust_fit = |points: &[DVec3]| {
        if points.len() >= 8 {
            robust(points, params)
        } else {
            fit_from(points, None)
        }
    };
    Some(match params.method {
        Method::Robust => robust_fit(points),
        Method::Surface => {
            let mut f = robust_fit(points);
            f.centre += surface_offset(&f, SURFACE_DEPTH_PER_RADIUS);
            f
        }
        Method::Plain => fit_from(points, None),
    })
}

/// How far behind its visible surface a round part's centre lies, in radii. A cylinder of
/// radius R seen side-on shows its near half; its pixels sample the width evenly, so the
/// visible points' centroid lies R·π/4 in front of the axis, and their spread across the
/// image (perpendicular to axis and view ray) has variance R²/3.
pub const SURFACE_DEPTH_PER_RADIUS: f64 = std::f64::consts::FRAC_PI_4;

/// How far the surface fit moves a part's robust centre back along its view ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Depth {
    /// This many radii, the radius implied by the spread across the image ([`surface_offset`]).
    PerRadius(f64),
    /// A fixed distance, metres.
    Metres(f64),
}

/// The surface fit's depth for each part (classes 1..=12), measured on ground-truth masks of
/// generated people (README "Pose"). Limbs move by a depth per radius: the shift that zeroes
/// the robust fit's mean toward-camera error on `train-1.h5` (800 set-1 samples, seed 4000);
/// they come out a little under π/4, not being quite round. Heads, torso halves and lower legs
/// move by fixed distances: the medians of that error on `train-1.h5` and on 400 `room`
/// samples (seed 78000), averaged over the two files and both sides: 52, 86 and 33 mm.
/// Their width says little about their depth (a torso half seen edge-on, loose clothing, a
/// foot reaching toward the camera), and a fixed shift errs less on both kinds of scene (head
/// 27 against 44–46 mm median error on `train-1.h5`, 33–38 against 64–67 on the `room` file;
/// torso 30–33 against 33–36 and 54–58 against 85).
pub const PART_DEPTH: [Depth; NUM_PARTS] = {
    use Depth::{Metres, PerRadius};
    [
        Metres(HEAD_DEPTH),
        Metres(HEAD_DEPTH),
        Metres(0.086),
        Metres(0.086),
        PerRadius(0.70),
        PerRadius(0.70),
        PerRadius(0.72),
        PerRadius(0.72),
        PerRadius(0.93),
        PerRadius(0.93),
        Metres(0.033),
        Metres(0.033),
    ]
};

/// The surface fit's depth for head halves, metres ([`PART_DEPTH`]); once the joints are
/// placed, each half's centre moves on by its share of the head's points
/// (`joints::HEAD_DEPTH_BY_SHARE`).
pub const HEAD_DEPTH: f64 = 0.052;

/// Part `k`'s (0-based) surface-fit shift for a fit `f` at `at` whose spread across the image
/// has variance `across_var`.
pub fn part_offset(k: usize, at: DVec3, across_var: f64) -> DVec3 {
    let ray = at.normalize_or_zero();
    match PART_DEPTH[k] {
        Depth::PerRadius(r) => ray * r * (3.0 * across_var.max(0.0)).sqrt(),
        Depth::Metres(d) => ray * d,
    }
}

/// The shift from a fit of visible points onto the part's axis: along the view ray through
/// the centre, by `per_radius` times the radius implied by the spread across the image. Zero
/// where the axis points along the view ray (no side to see).
pub fn surface_offset(f: &Fit, per_radius: f64) -> DVec3 {
    let ray = f.centre.normalize_or_zero();
    let across = f.axis().cross(ray);
    if across.length() < 0.3 {
        return DVec3::ZERO;
    }
    let across = across.normalize();
    // Variance along `across`: Σ λ_i (e_i·across)².
    let var: f64 = (0..3)
        .map(|i| f.eigenvalues[i].max(0.0) * f.eigenvectors[i].dot(across).powi(2))
        .sum();
    ray * per_radius * (3.0 * var).sqrt()
}

/// One part of the skeleton as written to JSON. A missing part has `missing: true` and nulls,
/// never NaN.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartPose {
    /// Class id 1..=12.
    pub class: u8,
    pub name: String,
    /// Points in the part's cloud.
    pub points: usize,
    /// Points the estimate kept.
    pub inliers: usize,
    /// True when the cloud had fewer than `min_points` points.
    pub missing: bool,
    /// Camera frame, metres.
    pub centre: Option<[f64; 3]>,
    /// Unit principal axis, camera frame; sign arbitrary.
    pub axis: Option<[f64; 3]>,
    /// sqrt(3 λ1), metres: half the part length under an even spread along the axis.
    pub half_length: Option<f64>,
    /// Covariance eigenvalues, m², largest first.
    pub eigenvalues: Option<[f64; 3]>,
    /// 0..1, see [`Fit::confidence`]; 0 when missing.
    pub confidence: f64,
}

impl PartPose {
    pub fn new(class: u8, points: usize, fit: Option<&Fit>) -> Self {
        Self {
            class,
            name: CLASSES[class as usize].name.to_string(),
            points,
            inliers: fit.map_or(0, |f| f.inliers),
            missing: fit.is_none(),
            centre: fit.map(|f| f.centre.to_array()),
            axis: fit.map(|f| f.axis().to_array()),
            half_length: fit.map(Fit::half_length),
            eigenvalues: fit.map(|f| f.eigenvalues),
            confidence: fit.map_or(0.0, Fit::confidence),
        }
    }

    pub fn centre(&self) -> Option<DVec3> {
        self.centre.map(DVec3::from_array)
    }

    pub fn axis(&self) -> Option<DVec3> {
        self.axis.map(DVec3::from_array)
    }
}

/// The pose skeleton of one frame: `parts[k - 1]` is class k.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skeleton {
    pub parts: Vec<PartPose>,
}

impl Skeleton {
    /// A skeleton with every part missing (a person nobody found).
    pub fn none_found() -> Self {
        Self {
            parts: (1..=NUM_PARTS as u8)
                .map(|c| PartPose::new(c, 0, None))
                .collect(),
        }
    }

    pub fn part(&self, class: u8) -> &PartPose {
        &self.parts[class as usize - 1]
    }

    pub fn missing(&self) -> usize {
        self.parts.iter().filter(|p| p.missing).count()
    }
}

/// Fits every part of a frame.
pub fn fit_parts(clouds: &PartClouds, params: &FitParams) -> Skeleton {
    let parts = (0..NUM_PARTS)
        .into_par_iter()
        .map(|k| {
            let pts = &clouds.parts[k];
            let fit = match params.method {
                // Each part with its own measured depth per radius.
                Method::Surface => fit_points(
                    pts,
                    &FitParams {
                        method: Method::Robust,
                        ..*params
                    },
                )
                .map(|mut f| {
                    f.centre += match PART_DEPTH[k] {
                        Depth::PerRadius(r) => surface_offset(&f, r),
                        Depth::Metres(_) => part_offset(k, f.centre, 0.0),
                    };
                    f
                }),
                _ => fit_points(pts, params),
            };
            PartPose::new(k as u8 + 1, pts.len(), fit.as_ref())
        })
        .collect();
    let mut skel = Skeleton { parts };
    if params.method == Method::Surface {
        side_on_torso(&mut skel);
    }
    skel
}

/// How far a torso half's centre lies out from the torso's middle, metres: the median over
/// the `room` calibration seed's ground-truth masks (seed 78000; 0.07 on set 1's).
pub const TORSO_HALF_OUT: f64 = 0.08;

/// A fitted torso half with less than this share of the other's points is the far side of a
/// person seen side-on (see [`side_on_torso`]).
pub const SIDE_ON: f64 = 0.3;

/// The far torso half of a person seen side-on, placed by the near one. Seen from the side,
/// the far half shows a sliver at the silhouette's edge whose centre says little: on the
/// `room` calibration seed's ground-truth masks (seed 78000), halves with under 0.15 of the
/// other's points erred by a median 158 mm, under 0.3 by 102 mm, against 35–37 mm for even
/// halves. The fuller half faces the camera, so the person's left is toward the camera (away,
/// for a right half), square to the half's axis; the far centre is the near one moved
/// 2 · [`TORSO_HALF_OUT`] across. Torso-half median error there 54.9 → 49.7 mm on ground-truth
/// masks and 75.0 → 70.8 mm on predicted ones; set 2's halves unchanged (README "Pose").
fn side_on_torso(skel: &mut Skeleton) {
    let (l, r) = (&skel.parts[2], &skel.parts[3]);
    let (Some(cl), Some(cr)) = (l.centre(), r.centre()) else {
        return;
    };
    let (nl, nr) = (l.points as f64, r.points as f64);
    if nl.min(nr) >= SIDE_ON * nl.max(nr) {
        return;
    }
    // The near half, its side (+1: the person's left) and the far half's index.
    let (near, side, far) = if nl >= nr { (2, 1.0, 3) } else { (3, -1.0, 2) };
    let (c, Some(axis)) = (if near == 2 { cl } else { cr }, skel.parts[near].axis()) else {
        return;
    };
    let up = toward_head(skel, c, axis);
    let Some(left) = side_on_left(c, side, up) else {
        return;
    };
    skel.parts[far].centre = Some((c - left * (side * 2.0 * TORSO_HALF_OUT)).to_array());
}

/// `axis` (of a torso part at `from`) turned to point toward the head halves' centre, or up
/// the image (−y) where no head was fitted.
pub(crate) fn toward_head(skel: &Skeleton, from: DVec3, axis: DVec3) -> DVec3 {
    let heads: Vec<DVec3> = skel.parts[..2]
        .iter()
        .filter_map(PartPose::centre)
        .collect();
    let toward = if heads.is_empty() {
        DVec3::NEG_Y
    } else {
        heads.iter().sum::<DVec3>() / heads.len() as f64 - from
    };
    facing(axis, toward)
}

/// `axis` or its opposite, whichever points along `toward` (an axis' sign is arbitrary).
pub(crate) fn facing(axis: DVec3, toward: DVec3) -> DVec3 {
    if axis.dot(toward) < 0.0 {
        -axis
    } else {
        axis
    }
}

/// The person's left, square to `up`, for someone seen side-on whose fuller torso half, on
/// side `side` (+1: their left), has its centre at `c`: that half faces the camera, so their
/// left points toward the camera for a left half and away for a right one.
pub(crate) fn side_on_left(c: DVec3, side: f64, up: DVec3) -> Option<DVec3> {
    (-c * side).reject_from_normalized(up).try_normalize()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{self, Rng};
    use dataset::Intrinsics;

    fn angle_deg(a: DVec3, b: DVec3) -> f64 {
        crate::score::axis_angle_deg(a, b).unwrap()
    }

    #[test]
    fn jacobi_recovers_a_known_spectrum() {
        let mut rng = Rng::new(3);
        for _ in 0..50 {
            let r = DMat3::from_quat(glam::DQuat::from_scaled_axis(DVec3::new(
                rng.normal(),
                rng.normal(),
                rng.normal(),
            )));
            let l = DVec3::new(3.0, 1.5, 0.01 + rng.uniform());
            let m = r * DMat3::from_diagonal(l) * r.transpose();
            let (vals, vecs) = sym_eigen3(m);
            let mut want = l.to_array();
            want.sort_by(|a, b| b.total_cmp(a));
            for i in 0..3 {
                assert!((vals[i] - want[i]).abs() < 1e-10, "{vals:?} vs {want:?}");
                assert!(((m * vecs[i]) - vecs[i] * vals[i]).length() < 1e-10);
            }
        }
        // Already diagonal and degenerate inputs.
        assert_eq!(
            sym_eigen3(DMat3::from_diagonal(DVec3::new(1.0, 5.0, 2.0))).0,
            [5.0, 2.0, 1.0]
        );
        assert_eq!(sym_eigen3(DMat3::ZERO).0, [0.0; 3]);
    }

    /// Limbs ray-cast from one side: the plain and robust centres sit on the visible surface,
    /// about π/4 of a radius nearer the camera; the surface fit puts them back on the axis.
    #[test]
    fn the_surface_fit_removes_the_visible_side_bias_of_cylinders() {
        let (w, h) = (320, 240);
        let k = Intrinsics::kinect(w, h);
        let mut rng = Rng::new(21);
        let (mut before, mut after) = (Vec::new(), Vec::new());
        for _ in 0..12 {
            let radius = 0.03 + 0.05 * rng.uniform();
            // Axes across the view, tilted up to 40° out of the image plane.
            let tilt = (rng.uniform() - 0.5) * 80f64.to_radians();
            let turn = rng.uniform() * std::f64::consts::PI;
            let axis = DVec3::new(turn.cos() * tilt.cos(), turn.sin() * tilt.cos(), tilt.sin());
            let centre = DVec3::new(
                0.3 * (rng.uniform() - 0.5),
                0.3 * (rng.uniform() - 0.5),
                1.5 + 2.0 * rng.uniform(),
            );
            let tube = synth::Tube {
                centre,
                axis,
                length: 0.35,
                radius,
                class: 5,
            };
            let (depth, label) = synth::render(w, h, &k, 10.0, &[tube]);
            let pts: Vec<DVec3> = (0..w * h)
                .filter(|&i| label[i] == 5)
                .map(|i| {
                    let (u, v) = ((i % w) as f64, (i / w) as f64);
                    crate::cloud::back_project(&k, u, v, depth[i] as f64)
                })
                .collect();
            // Distance from the limb's axis, in radii (perspective also shifts a tilted
            // limb's centroid along its axis, toward its nearer end; that is not this bias).
            let err = |m| {
                let f = fit_points(&pts, &FitParams::with_method(m)).unwrap();
                let d = f.centre - centre;
                (d - axis * d.dot(axis)).length() / radius
            };
            before.push(err(Method::Robust));
            after.push(err(Method::Surface));
            assert!(err(Method::Plain) > 0.6, "the plain fit is biased");
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        // In radii: about π/4 before, a small fraction after.
        assert!(mean(&before) > 0.6, "robust {before:?}");
        assert!(mean(&after) < 0.12, "surface {after:?}");
    }

    #[test]
    fn pca_of_a_cylinder_recovers_its_axis_within_a_degree() {
        let mut rng = Rng::new(11);
        for trial in 0..20 {
            let axis = DVec3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
            let centre = DVec3::new(0.2, -0.1, 2.5);
            // Upper-arm sized: 30 cm long, 4.5 cm radius, whole surface.
            let pts = synth::cylinder(&mut rng, centre, axis, 0.30, 0.045, 10_000, false);
            for params in [FitParams::plain(), FitParams::robust()] {
                let f = fit_points(&pts, &params).unwrap();
                let err = angle_deg(f.axis(), axis);
                assert!(
                    err < 1.0,
                    "trial {trial} {:?}: axis off by {err:.3}°",
                    params.method
                );
                assert!(
                    f.centre.distance(centre) < 0.005,
                    "centre off by {:.4} m",
                    f.centre.distance(centre)
                );
                assert!(f.confidence() > 0.8, "{}", f.confidence());
                assert!((f.half_length() - 0.15).abs() < 0.01, "{}", f.half_length());
            }
        }
    }

    #[test]
    fn robust_keeps_clean_points() {
        let mut rng = Rng::new(5);
        let pts = synth::cylinder(
            &mut rng,
            DVec3::new(0.0, 0.0, 2.0),
            DVec3::Y,
            0.3,
            0.045,
            2000,
            true,
        );
        let f = fit_points(&pts, &FitParams::robust()).unwrap();
        assert!(
            f.inliers as f64 >= 0.97 * pts.len() as f64,
            "kept {} of {}",
            f.inliers,
            pts.len()
        );
    }

    #[test]
    fn few_points_are_missing_and_serialise_as_null() {
        let clouds = PartClouds {
            parts: vec![vec![DVec3::ONE; 3]; NUM_PARTS],
            trimmed: [0; NUM_PARTS],
        };
        let s = fit_parts(&clouds, &FitParams::robust());
        assert_eq!(s.missing(), 12);
        let j = serde_json::to_string(&s.parts[0]).unwrap();
        assert!(
            j.contains("\"centre\":null") && j.contains("\"missing\":true") && !j.contains("NaN"),
            "{j}"
        );
        // Exactly coincident points: a centre, a zero spectrum, finite confidence.
        let f = fit_points(&[DVec3::ONE; 20], &FitParams::robust()).unwrap();
        assert_eq!(f.centre, DVec3::ONE);
        assert!(f.confidence().is_finite());
    }

    /// A person seen from their left, 3 m ahead: the right torso half, a sliver, is placed
    /// 2 · TORSO_HALF_OUT behind the left one along the view; even halves stay where they are.
    #[test]
    fn the_far_torso_half_of_a_side_view_is_placed_by_the_near_one() {
        let mut s = Skeleton::none_found();
        let set = |s: &mut Skeleton, k: usize, centre: DVec3, points: usize| {
            let p = &mut s.parts[k];
            (p.missing, p.points) = (false, points);
            p.centre = Some(centre.to_array());
            p.axis = Some([0.0, 1.0, 0.0]);
        };
        let near = DVec3::new(0.0, 0.0, 3.0);
        set(&mut s, 0, near - DVec3::Y * 0.5, 500);
        set(&mut s, 2, near, 2000);
        set(&mut s, 3, near + DVec3::new(0.1, 0.0, 0.0), 100);
        let mut side = s.clone();
        side_on_torso(&mut side);
        let far = side.parts[3].centre().unwrap();
        let want = near + DVec3::Z * (2.0 * TORSO_HALF_OUT);
        assert!(far.distance(want) < 1e-12, "{far}");
        assert_eq!(side.parts[2], s.parts[2]);
        s.parts[3].points = 1500;
        let mut even = s.clone();
        side_on_torso(&mut even);
        assert_eq!(even, s);
    }
}
