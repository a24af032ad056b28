//! Splits a frame's labelled pixels into people, so that each person gets a skeleton (the pose
//! stage) and labelled blobs that are no person can be dropped from a prediction (fcn).
//!
//! With ground-truth masks the instance map says who is who. A predicted mask has no instance
//! map: its labelled pixels are split into image regions whose neighbouring depths are
//! continuous (two people overlap in the image only when one stands behind the other, and a
//! depth step of [`SplitParams::max_step`] parts them); regions that come within
//! [`SplitParams::join_within`] of each other in 3D are one person again (a forearm seen apart
//! from its upper arm, a head above a collar); and each person is matched to the ground-truth
//! person it overlaps most where the file has one.

/// Whether a predicted person is a plausible body in 3D (optional).
pub mod body_check;
/// The floor, found in the frame, and the labels on it cleared.
pub mod floor;
/// A fast-hashed map by 3D grid cell, and a dense grid of points for nearness queries.
pub mod grid;

use dataset::Intrinsics;
use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};

pub use crate::body_check::{BodyCheck, Implausible};
use crate::grid::{around, cell, CellOwners};

/// Camera-frame point of pixel `i` of a row-major image `width` wide at depth `z`.
fn back_project(k: &Intrinsics, i: usize, width: usize, z: f32) -> DVec3 {
    DVec3::from(k.back_project((i % width) as f64, (i / width) as f64, z as f64))
}

/// `label` with only the people of [`by_depth`] (with `params`) left labelled: blobs too small
/// to be a person, the network's stray labels on floor, walls and furniture, become background.
/// On the shipped model's held-out predictions this lifted the person IoU of every preset
/// (README "People only").
pub fn keep_people(
    label: &[u8],
    depth: &[f32],
    width: usize,
    k: &Intrinsics,
    max_depth: f32,
    params: &SplitParams,
) -> Vec<u8> {
    let mut out = vec![0u8; label.len()];
    for p in by_depth(label, depth, width, k, max_depth, params) {
        for i in p.pixels {
            out[i] = label[i];
        }
    }
    out
}

/// One person of a frame: its pixels, and the ground-truth person it is where known.
#[derive(Debug, Clone, PartialEq)]
pub struct Person {
    /// Row-major pixel indices.
    pub pixels: Vec<usize>,
    /// Index into the sample's ground-truth people (instance id − 1).
    pub truth: Option<usize>,
}

/// How a predicted mask is split into people.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SplitParams {
    /// Largest depth step (metres) between 4-neighbouring pixels of one person. An arm in
    /// front of its own torso steps 0.1–0.25 m at its edge; people standing one behind the
    /// other are at least half a metre apart.
    pub max_step: f32,
    /// Regions whose points lie in the same or neighbouring cubes of this size (metres) are
    /// joined: about this close, never more than twice √3 times it apart. People standing
    /// apart are further from each other than that.
    pub join_within: f32,
    /// People with a smaller share of the image's pixels are dropped: stray or mislabelled
    /// pixels, not people (0.5 %: 1,536 pixels at 640×480; a whole person 6 m away covers
    /// about 4,000).
    pub min_share: f32,
    /// People with a smaller share of their pixels on a head or torso are dropped: limbs
    /// alone, with hardly a head or torso pixel, are mislabelled things (a chair's legs), not
    /// a person, for whom a skeleton is fitted. 0 keeps them ([`SplitParams::cleanup`]).
    #[serde(default = "default_core_share")]
    pub core_share: f32,
    /// Labels on the frame's floor become background before the split ([`floor`]): the
    /// network's spill around the feet, which touches them in 3D.
    #[serde(default = "default_clear_floor")]
    pub clear_floor: bool,
    /// People that are no plausible body in 3D are dropped ([`body_check`]); `None` keeps
    /// every one (the default).
    #[serde(default)]
    pub body_check: Option<BodyCheck>,
}

fn default_core_share() -> f32 {
    0.1
}

fn default_clear_floor() -> bool {
    true
}

impl SplitParams {
    /// The fewest pixels a person may have in an image of `pixels` pixels.
    pub fn min_pixels(&self, pixels: usize) -> usize {
        ((self.min_share as f64 * pixels as f64).ceil() as usize).max(1)
    }

    /// The split that [`keep_people`] uses on predictions: the default without the head or
    /// torso share. Limbs cut off from their person by noise or holes are then kept; with the
    /// share, the person IoU of the held-out `room-tof` file fell below the raw labels' (83.8
    /// against 85.6 %; 86.8 % without it), most of the lost pixels forearms and shins (README
    /// "People only").
    pub fn cleanup() -> Self {
        Self {
            core_share: 0.0,
            ..Self::default()
        }
    }
}

impl Default for SplitParams {
    fn default() -> Self {
        Self {
            max_step: 0.3,
            join_within: 0.08,
            min_share: 0.005,
            core_share: default_core_share(),
            clear_floor: default_clear_floor(),
            body_check: None,
        }
    }
}

/// The people of an instance map (person k has id k + 1), each with its labelled pixels.
pub fn by_instance(label: &[u8], instance: &[u8], min_pixels: usize) -> Vec<Person> {
    let n = instance.iter().copied().max().unwrap_or(0) as usize;
    let mut people: Vec<Person> = (0..n)
        .map(|k| Person {
            pixels: Vec::new(),
            truth: Some(k),
        })
        .collect();
    for (i, (&l, &id)) in label.iter().zip(instance).enumerate() {
        if l > 0 && id > 0 {
            people[id as usize - 1].pixels.push(i);
        }
    }
    people.retain(|p| p.pixels.len() >= min_pixels.max(1));
    people
}

/// Splits the labelled pixels into people, largest first: 4-connected regions of continuous
/// depth, joined where they come close in 3D. Pixels without a reading (depth 0, NaN or at
/// `max_depth`) belong to no one.
pub fn by_depth(
    label: &[u8],
    depth: &[f32],
    width: usize,
    k: &Intrinsics,
    max_depth: f32,
    params: &SplitParams,
) -> Vec<Person> {
    // The floor is found once, for clearing it and for the body check's up and feet.
    let found_floor = (params.clear_floor || params.body_check.is_some())
        .then(|| {
            let fp = floor::FloorParams::default();
            floor::find_floor(label, depth, width, k, max_depth, &fp)
        })
        .flatten();
    let without_floor = found_floor
        .as_ref()
        .filter(|_| params.clear_floor)
        .map(|f| floor::cleared(label, depth, width, k, f));
    let label = without_floor.as_deref().unwrap_or(label);
    let ground = |i: usize| {
        let p = back_project(k, i, width, depth[i]);
        DVec2::new(p.x, p.z)
    };
    // One person per head: a region with several heads is split between them, a region with
    // none (legs below a table, a torso whose head is out of view) goes to the nearest head
    // across the floor when it is close enough, else stands alone.
    // The head blobs (over the whole frame at once, each handed to the region that holds it
    // below) do not depend on the regions: both are found at once, one per core.
    let (joined, head_blobs) = rayon::join(
        || {
            let pieces = regions(label, depth, width, max_depth, params.max_step);
            join_close(pieces, depth, width, k, params.join_within)
        },
        || {
            let heads: Vec<u8> = label.iter().map(|&l| matches!(l, 1 | 2) as u8).collect();
            regions(&heads, depth, width, max_depth, params.max_step)
        },
    );
    let mut owner = vec![u32::MAX; label.len()];
    for (r, pixels) in joined.iter().enumerate() {
        for &i in pixels {
            owner[i] = r as u32;
        }
    }
    let min_head = ((params.min_share as f64 / 10.0) * label.len() as f64).ceil() as usize;
    let mut blobs: Vec<Vec<Vec<usize>>> = vec![Vec::new(); joined.len()];
    for blob in head_blobs {
        if let Some(&r) = blob.first().map(|&i| &owner[i]) {
            if r != u32::MAX && blob.len() >= min_head.max(1) {
                blobs[r as usize].push(blob);
            }
        }
    }
    let (mut headed, mut orphans) = (Vec::new(), Vec::new());
    for (r, blobs) in joined.into_iter().zip(&blobs) {
        let seeds = head_seeds(blobs, ground, |i| back_project(k, i, width, depth[i]));
        match seeds.len() {
            0 => orphans.push(r),
            1 => headed.push((seeds[0], r)),
            _ => {
                let mut parts = vec![Vec::new(); seeds.len()];
                for i in r {
                    parts[nearest(&seeds, ground(i)).0].push(i);
                }
                headed.extend(seeds.into_iter().zip(parts));
            }
        }
    }
    let mut alone = Vec::new();
    for r in orphans {
        let centre = r.iter().map(|&i| ground(i)).sum::<DVec2>() / r.len() as f64;
        let heads: Vec<DVec2> = headed.iter().map(|h| h.0).collect();
        match (!heads.is_empty()).then(|| nearest(&heads, centre)) {
            Some((h, d)) if d <= ORPHAN_REACH => headed[h].1.extend(r),
            _ => alone.push(r),
        }
    }
    let kept: Vec<Vec<usize>> = headed
        .into_iter()
        .map(|h| h.1)
        .chain(alone)
        .filter(|p| p.len() >= params.min_pixels(label.len()))
        .filter(|p| {
            let core = p.iter().filter(|&&i| (1..=4).contains(&label[i])).count();
            core as f64 >= params.core_share as f64 * p.len() as f64
        })
        .filter(|p| {
            params.body_check.is_none_or(|c| {
                let height = label.len() / width.max(1);
                c.check(p, label, depth, width, height, k, found_floor.as_ref())
                    .is_ok()
            })
        })
        .collect();
    // Each person's pixels in image order: one pass over a per-pixel owner map is cheaper
    // than sorting every list.
    owner.fill(u32::MAX);
    for (r, pixels) in kept.iter().enumerate() {
        for &i in pixels {
            owner[i] = r as u32;
        }
    }
    let mut people: Vec<Person> = kept
        .iter()
        .map(|p| Person {
            pixels: Vec::with_capacity(p.len()),
            truth: None,
        })
        .collect();
    for (i, &r) in owner.iter().enumerate() {
        if r != u32::MAX {
            people[r as usize].pixels.push(i);
        }
    }
    people.sort_by_key(|p| std::cmp::Reverse(p.pixels.len()));
    people
}

/// Head width (metres) a head blob is sliced by: blobs 1⅓ to 4 heads wide are taken for heads
/// side by side (people standing shoulder to shoulder touch in the image and in depth).
const HEAD_WIDTH: f64 = 0.24;

/// How far across the floor (metres) a headless region may lie from a head to be that
/// person's: about a torso's half width plus an arm.
const ORPHAN_REACH: f64 = 0.45;

/// The seed nearest to `g` and its distance.
fn nearest(seeds: &[DVec2], g: DVec2) -> (usize, f64) {
    seeds
        .iter()
        .enumerate()
        .map(|(k, s)| (k, s.distance(g)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, f64::INFINITY))
}

/// Where across the floor (camera x, z) the head blobs of a region stand: one seed per blob,
/// or one per head width of a blob of heads side by side.
///
/// A blob's width is measured across the image (camera x) between its 2nd and 98th
/// percentiles. Heads side by side stand side by side in the image too (a row of two at 60°
/// to the camera still spans 0.3 m), while a single head is long only in depth: the sensor's
/// spread and mixed pixels at its rim, a hand before the face that took the head's labels.
/// Measured along the blob's longest direction across the floor, as before, 17 of the 317
/// real UTD-MHAD frames (one person each) had one head taken for two and the person cut in
/// two; across the image, no head there is over 0.28 m wide.
///
/// Head blobs of one region whose centres lie within [`HEAD_WIDTH`] of each other across the
/// image (camera x and y, whatever their depths) are one head: the largest blob's. Two
/// people's heads side by side are a shoulder width apart; a hand raised to the face or held
/// before it, labelled as head, is not (8 of the 317 UTD frames had a person cut in two by
/// one).
fn head_seeds(
    blobs: &[Vec<usize>],
    ground: impl Fn(usize) -> DVec2,
    point: impl Fn(usize) -> DVec3,
) -> Vec<DVec2> {
    let centre = |b: &Vec<usize>| {
        let c = b.iter().map(|&i| point(i)).sum::<DVec3>() / b.len() as f64;
        DVec2::new(c.x, c.y)
    };
    let mut by_size: Vec<&Vec<usize>> = blobs.iter().collect();
    by_size.sort_by_key(|b| std::cmp::Reverse(b.len()));
    let mut heads: Vec<(&Vec<usize>, DVec2)> = Vec::new();
    for b in by_size {
        let c = centre(b);
        if heads.iter().all(|(_, h)| h.distance(c) >= HEAD_WIDTH) {
            heads.push((b, c));
        }
    }
    let mut seeds = Vec::new();
    for (blob, _) in heads {
        let ground: Vec<DVec2> = blob.iter().map(|&i| ground(i)).collect();
        let mut xs: Vec<f64> = ground.iter().map(|g| g.x).collect();
        xs.sort_by(f64::total_cmp);
        let at = |q: f64| xs[((xs.len() - 1) as f64 * q).round() as usize];
        let (lo, hi) = (at(0.02), at(0.98));
        // Up to four heads side by side; anything wider is no row of heads.
        let n = if (HEAD_WIDTH * 4.0 / 3.0..HEAD_WIDTH * 4.0).contains(&(hi - lo)) {
            ((hi - lo) / HEAD_WIDTH).round().max(2.0) as usize
        } else {
            1
        };
        let mut sums = vec![(DVec2::ZERO, 0usize); n];
        for g in &ground {
            let s = (((g.x - lo) / (hi - lo).max(1e-9)) * n as f64).clamp(0.0, n as f64 - 1.0);
            let e = &mut sums[s as usize];
            (e.0, e.1) = (e.0 + *g, e.1 + 1);
        }
        seeds.extend(sums.iter().filter(|s| s.1 > 0).map(|s| s.0 / s.1 as f64));
    }
    seeds
}

/// Joins regions with points in the same or 26-neighbouring cubes of side `cube` (union-find
/// over a hash grid of the back-projected pixels).
fn join_close(
    regions: Vec<Vec<usize>>,
    depth: &[f32],
    width: usize,
    k: &Intrinsics,
    cube: f32,
) -> Vec<Vec<usize>> {
    let mut parent: Vec<usize> = (0..regions.len()).collect();
    fn root(parent: &mut [usize], mut a: usize) -> usize {
        while parent[a] != a {
            parent[a] = parent[parent[a]];
            a = parent[a];
        }
        a
    }
    // Every 4th pixel: still ~1 cm apart at 2 m, far finer than the cubes.
    let sampled: Vec<([i32; 3], u32)> = regions
        .iter()
        .enumerate()
        .flat_map(|(r, pixels)| {
            pixels.iter().step_by(4).map(move |&i| {
                let p = back_project(k, i, width, depth[i]);
                (cell(p, cube as f64), r as u32)
            })
        })
        .collect();
    let cells: Vec<[i32; 3]> = sampled.iter().map(|s| s.0).collect();
    let mut grid = CellOwners::new(&cells);
    let union = |parent: &mut [usize], o: u32, r: u32| {
        let (a, b) = (root(parent, o as usize), root(parent, r as usize));
        if a != b {
            parent[a.max(b)] = a.min(b);
        }
    };
    for (c, r) in sampled {
        let owner = grid.claim(c, r);
        union(&mut parent, owner, r);
    }
    // Neighbouring cubes of different regions join them too. Joining is symmetric, so each
    // cell looks at the half of its 26 neighbours that lie "after" it (the other half look
    // at it).
    for &(c, r) in &grid.occupied {
        for n in around(c).skip(14) {
            if let Some(o) = grid.get(n) {
                union(&mut parent, o, r);
            }
        }
    }
    let mut joined: Vec<Vec<usize>> = vec![Vec::new(); regions.len()];
    for (r, pixels) in regions.into_iter().enumerate() {
        let to = root(&mut parent, r);
        joined[to].extend(pixels);
    }
    joined.retain(|p| !p.is_empty());
    joined
}

/// 4-connected regions of labelled pixels whose neighbouring depths differ by at most
/// `max_step`, in the order of their first pixel, each listing its pixels in image order.
///
/// Two-pass labelling (one raster pass joining each pixel to its left and upper neighbours
/// with union-find, one pass gathering): half the neighbour checks of a flood fill and no
/// stack, which made the split of a 640×480 frame faster.
fn regions(
    label: &[u8],
    depth: &[f32],
    width: usize,
    max_depth: f32,
    max_step: f32,
) -> Vec<Vec<usize>> {
    const NONE: u32 = u32::MAX;
    let valid = |i: usize| label[i] > 0 && depth[i] > 0.0 && depth[i] < max_depth;
    let mut id = vec![NONE; label.len()];
    let mut parent: Vec<u32> = Vec::new();
    fn root(parent: &mut [u32], mut a: u32) -> u32 {
        while parent[a as usize] != a {
            parent[a as usize] = parent[parent[a as usize] as usize];
            a = parent[a as usize];
        }
        a
    }
    for i in 0..label.len() {
        if !valid(i) {
            continue;
        }
        let z = depth[i];
        let joins = |j: usize, id: &[u32]| id[j] != NONE && (depth[j] - z).abs() <= max_step;
        let left = (i % width > 0 && joins(i - 1, &id)).then(|| id[i - 1]);
        let up = (i >= width && joins(i - width, &id)).then(|| id[i - width]);
        id[i] = match (left, up) {
            (Some(l), Some(u)) => {
                let (a, b) = (root(&mut parent, l), root(&mut parent, u));
                // The older label is the root: regions keep the order of their first pixel.
                parent[a.max(b) as usize] = a.min(b);
                a.min(b)
            }
            (Some(l), None) | (None, Some(l)) => l,
            (None, None) => {
                parent.push(parent.len() as u32);
                parent.len() as u32 - 1
            }
        };
    }
    // Roots to region numbers in the order of their first pixel (a root is its set's oldest
    // label, and labels are handed out in image order).
    let mut region = vec![NONE; parent.len()];
    let mut count = 0u32;
    for l in 0..parent.len() as u32 {
        let r = root(&mut parent, l);
        if region[r as usize] == NONE {
            region[r as usize] = count;
            count += 1;
        }
        region[l as usize] = region[r as usize];
    }
    let mut out: Vec<Vec<usize>> = vec![Vec::new(); count as usize];
    for (i, &l) in id.iter().enumerate() {
        if l != NONE {
            out[region[l as usize] as usize].push(i);
        }
    }
    out
}

/// Names each person by the ground-truth person whose instance pixels it overlaps most (none
/// where it overlaps no one); a ground-truth person is given to one region only, the one that
/// overlaps it most.
pub fn match_truth(people: &mut [Person], instance: &[u8]) {
    let n = instance.iter().copied().max().unwrap_or(0) as usize;
    // overlap[p][k]: pixels of region p on person k.
    let overlap: Vec<Vec<usize>> = people
        .iter()
        .map(|p| {
            let mut o = vec![0usize; n];
            for &i in &p.pixels {
                if let Some(k) = (instance[i] as usize).checked_sub(1) {
                    o[k] += 1;
                }
            }
            o
        })
        .collect();
    for p in people.iter_mut() {
        p.truth = None;
    }
    for k in 0..n {
        let best = (0..people.len())
            .filter(|&p| overlap[p][k] > 0)
            .max_by_key(|&p| (overlap[p][k], std::cmp::Reverse(p)));
        if let Some(p) = best {
            // A region that is mostly someone else stays that someone's.
            let own = overlap[p]
                .iter()
                .enumerate()
                .max_by_key(|&(j, &o)| (o, std::cmp::Reverse(j)));
            if own.map(|(j, _)| j) == Some(k) {
                people[p].truth = Some(k);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two people side by side at 2 m and 3.5 m, and a few stray pixels.
    fn frame() -> (Vec<u8>, Vec<f32>, Vec<u8>, usize) {
        let (w, h) = (40, 30);
        let mut label = vec![0u8; w * h];
        let mut depth = vec![10f32; w * h];
        let mut inst = vec![0u8; w * h];
        for y in 5..25 {
            for x in 5..15 {
                let i = y * w + x;
                label[i] = 3;
                depth[i] = 2.0 + 0.001 * x as f32;
                inst[i] = 1;
            }
            // The second person overlaps the first's right edge, 1.5 m behind it.
            for x in 14..26 {
                let i = y * w + x;
                if inst[i] == 0 {
                    label[i] = 4;
                    depth[i] = 3.5;
                    inst[i] = 2;
                }
            }
        }
        label[w * h - 1] = 5;
        depth[w * h - 1] = 1.0;
        (label, depth, inst, w)
    }

    #[test]
    fn depth_steps_part_people_that_touch_in_the_image() {
        let (label, depth, inst, w) = frame();
        let k = Intrinsics::kinect(w, depth.len() / w);
        let mut people = by_depth(&label, &depth, w, &k, 10.0, &SplitParams::default());
        assert_eq!(people.len(), 2, "the stray pixel is no person");
        assert_eq!(people[0].pixels.len(), 20 * 11);
        assert_eq!(people[1].pixels.len(), 20 * 10);
        match_truth(&mut people, &inst);
        assert_eq!((people[0].truth, people[1].truth), (Some(1), Some(0)));
        let by_id = by_instance(&label, &inst, 1);
        assert_eq!(by_id.len(), 2);
        assert_eq!(by_id[0].pixels, people[1].pixels);
    }

    /// The cleanup keeps people and drops blobs too small to be one; unlike the pose split it
    /// keeps a large blob of limbs alone (a person's legs cut off from their torso by holes).
    #[test]
    fn keeping_people_drops_stray_blobs_and_keeps_limbs() {
        let (mut label, mut depth, _, w) = frame();
        // Legs alone, apart from both people.
        for y in 26..30 {
            for x in 28..38 {
                label[y * w + x] = 11;
                depth[y * w + x] = 2.5;
            }
        }
        let k = Intrinsics::kinect(w, depth.len() / w);
        let kept = keep_people(&label, &depth, w, &k, 10.0, &SplitParams::cleanup());
        assert_eq!(kept[w * 30 - 1], 0, "the stray pixel is dropped");
        assert_eq!(kept[26 * w + 30], 11, "the legs stay");
        let n = |l: &[u8]| l.iter().filter(|&&v| v > 0).count();
        assert_eq!(n(&kept), n(&label) - 1);
        let strict = keep_people(&label, &depth, w, &k, 10.0, &SplitParams::default());
        assert_eq!(strict[26 * w + 30], 0, "limbs alone are no person to fit");
        assert_eq!(n(&strict), n(&label) - 1 - 40);
    }

    #[test]
    fn a_region_is_given_to_one_person_only() {
        let (label, depth, inst, w) = frame();
        // Everything at one depth: the two people merge into one region, which is person 2's
        // (more of its pixels are person 2's); person 1 is left without one.
        let flat: Vec<f32> = depth
            .iter()
            .map(|&d| if d < 10.0 { 2.0 } else { d })
            .collect();
        let k = Intrinsics::kinect(w, flat.len() / w);
        let mut people = by_depth(&label, &flat, w, &k, 10.0, &SplitParams::default());
        assert_eq!(people.len(), 1);
        match_truth(&mut people, &inst);
        assert_eq!(people[0].truth, Some(1));
    }

    /// One upright person at `x0` (image column of the torso's left edge) and depth `z` in a
    /// 160×120 frame: a head 9 px (0.17 m at 2.5 m) wide over a torso 21 px wide.
    fn person(label: &mut [u8], depth: &mut [f32], x0: usize, z: f32) {
        let w = 160;
        for y in 10..20 {
            for x in x0 + 6..x0 + 15 {
                (label[y * w + x], depth[y * w + x]) = (1, z);
            }
        }
        for y in 20..70 {
            for x in x0..x0 + 21 {
                (label[y * w + x], depth[y * w + x]) = (3, z);
            }
        }
    }

    #[test]
    fn one_head_is_one_person_and_heads_a_shoulder_apart_are_two() {
        let (w, h) = (160, 120);
        let k = Intrinsics::kinect(w, h);
        let split = |label: &[u8], depth: &[f32]| {
            by_depth(label, depth, w, &k, 10.0, &SplitParams::default()).len()
        };
        let (mut label, mut depth) = (vec![0u8; w * h], vec![10f32; w * h]);
        person(&mut label, &mut depth, 60, 2.5);
        assert_eq!(split(&label, &depth), 1);
        // A hand before the chest labelled as head: a second head blob 0.17 m beside the
        // head's centre and 0.13 m below it, 5 cm nearer the camera.
        let hand = |label: &mut [u8], depth: &mut [f32]| {
            for y in 20..25 {
                for x in 77..82 {
                    (label[y * w + x], depth[y * w + x]) = (2, 2.45);
                }
            }
        };
        let (mut l2, mut d2) = (label.clone(), depth.clone());
        hand(&mut l2, &mut d2);
        assert_eq!(split(&l2, &d2), 1, "a hand at the face is no second head");
        // The head spreads 0.36 m in depth from its left to its right (a sensor's mixed
        // pixels, a head turned): still one head.
        let (l3, mut d3) = (label.clone(), depth.clone());
        for y in 10..20 {
            for x in 66..75 {
                d3[y * w + x] = 2.3 + 0.045 * (x - 66) as f32;
            }
        }
        assert_eq!(split(&l3, &d3), 1, "a head long in depth is one head");
        // A second person shoulder to shoulder: their heads 0.44 m apart, torsos touching.
        person(&mut label, &mut depth, 81, 2.5);
        assert_eq!(split(&label, &depth), 2);
    }
}
