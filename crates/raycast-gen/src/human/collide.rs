//! Self-intersection check: tight convex proxies per bone, tested pairwise with parry3d.
//!
//! The thesis (§3.1.1) rejected a pose when "danger joints" (hands, elbows, feet, knees) came
//! within a radius of other joints. We test the surface instead: each bone gets the convex hull
//! of the vertices it dominates, in its own frame, shrunk toward the bone axis so that skin
//! merely touching skin (a hand on a hip, thighs together) is not counted, while a forearm
//! through the torso or one thigh through the other is. Proxies of anatomically adjacent
//! regions are never tested against each other.

use glam::{Affine3A, Vec3};
use parry3d::math::{Pose3, Rot3, Vector};
use parry3d::query::details::intersection_test_support_map_support_map;
use parry3d::shape::SupportMap;

use super::model::HumanModel;
use super::shape::Shaped;
use super::skeleton::Posed;

/// Body regions used for adjacency. Bones map to regions by name.
const REGIONS: &[(&str, &[&str])] = &[
    ("head", &["head", "neck_01"]),
    ("chest", &["spine_03", "clavicle_l", "clavicle_r"]),
    ("abdomen", &["spine_02", "spine_01"]),
    ("pelvis", &["pelvis", "Root"]),
    ("upperarm_l", &["upperarm_l"]),
    ("upperarm_r", &["upperarm_r"]),
    ("forearm_l", &["lowerarm_l"]),
    ("forearm_r", &["lowerarm_r"]),
    ("hand_l", &["hand_l"]),
    ("hand_r", &["hand_r"]),
    ("thigh_l", &["thigh_l"]),
    ("thigh_r", &["thigh_r"]),
    ("calf_l", &["calf_l"]),
    ("calf_r", &["calf_r"]),
    ("foot_l", &["foot_l", "ball_l"]),
    ("foot_r", &["foot_r", "ball_r"]),
];

/// Region pairs that touch by construction (joints between them, or soft tissue that may
/// press together in a valid pose).
const ADJACENT: &[(&str, &str)] = &[
    ("head", "chest"),
    ("chest", "abdomen"),
    ("abdomen", "pelvis"),
    ("chest", "upperarm_l"),
    ("chest", "upperarm_r"),
    ("upperarm_l", "forearm_l"),
    ("upperarm_r", "forearm_r"),
    ("forearm_l", "hand_l"),
    ("forearm_r", "hand_r"),
    ("pelvis", "thigh_l"),
    ("pelvis", "thigh_r"),
    ("abdomen", "thigh_l"),
    ("abdomen", "thigh_r"),
    ("thigh_l", "calf_l"),
    ("thigh_r", "calf_r"),
    ("calf_l", "foot_l"),
    ("calf_r", "foot_r"),
];

/// How far proxies are pulled toward their bone axis (1 = the skin itself).
pub const DEFAULT_SHRINK: f32 = 0.8;

fn finger(name: &str) -> Option<&'static str> {
    for f in ["thumb", "index", "middle", "ring", "pinky"] {
        if name.starts_with(f) {
            return Some(if name.ends_with("_l") {
                "hand_l"
            } else {
                "hand_r"
            });
        }
    }
    None
}

/// Which region each joint belongs to (fingers go with their hand, which stays rigid with them
/// while fingers are at rest).
fn region_of(name: &str) -> Option<usize> {
    let r = finger(name).unwrap_or("");
    REGIONS
        .iter()
        .position(|(reg, bones)| *reg == r || bones.contains(&name))
}

/// Which vertices can lie on each hull, found once per model on the bind pose: rebuilding a
/// hull from these few vertices per sample costs a fraction of hulling every vertex.
#[derive(Debug, Clone)]
pub struct HullCandidates {
    /// Per joint: hull vertices of the vertices that joint dominates.
    pub per_joint: Vec<Vec<u32>>,
    /// Proxy groups: (joint whose frame the hull is in, its region, candidate vertices).
    proxy_groups: Vec<(usize, usize, Vec<u32>)>,
}

/// Indices (into `positions`) of the convex hull vertices of the points `idx`.
fn hull_vertices(positions: &[Vec3], idx: &[u32]) -> Vec<u32> {
    if idx.len() < 4 {
        return idx.to_vec();
    }
    let pts: Vec<Vector> = idx
        .iter()
        .map(|&i| to_parry(positions[i as usize]))
        .collect();
    let (hull, _) = parry3d::transformation::convex_hull(&pts);
    let key = |v: &Vector| (v.x.to_bits(), v.y.to_bits(), v.z.to_bits());
    let on_hull: std::collections::HashSet<_> = hull.iter().map(key).collect();
    idx.iter()
        .zip(&pts)
        .filter(|(_, p)| on_hull.contains(&key(p)))
        .map(|(&i, _)| i)
        .collect()
}

fn dominant(w4: &[f32; 4]) -> usize {
    (0..4).fold(0, |b, k| if w4[k] > w4[b] { k } else { b })
}

impl HullCandidates {
    pub fn new(model: &HumanModel) -> Self {
        let nj = model.joint_names.len();
        let mut by_joint: Vec<Vec<u32>> = vec![Vec::new(); nj];
        for (v, (j4, w4)) in model.joints4.iter().zip(&model.weights4).enumerate() {
            by_joint[j4[dominant(w4)] as usize].push(v as u32);
        }
        let per_joint = by_joint
            .iter()
            .map(|idx| hull_vertices(&model.positions, idx))
            .collect();
        // Proxies: fingers join their hand's hull, in the hand's frame.
        let mut groups: Vec<Vec<u32>> = vec![Vec::new(); nj];
        for (j, idx) in by_joint.iter().enumerate() {
            let frame = finger(&model.joint_names[j])
                .and_then(|h| model.joint_index(h))
                .unwrap_or(j);
            groups[frame].extend(idx);
        }
        let proxy_groups = groups
            .into_iter()
            .enumerate()
            .filter_map(|(j, idx)| {
                region_of(&model.joint_names[j])
                    .map(|r| (j, r, hull_vertices(&model.positions, &idx)))
            })
            .filter(|(_, _, idx)| idx.len() >= 4)
            .collect();
        Self {
            per_joint,
            proxy_groups,
        }
    }
}

/// A convex proxy: the convex hull of its points, given by its support function alone.
///
/// GJK, which decides whether two proxies intersect, needs nothing but support points, and
/// the support point of a point cloud is a vertex of its hull (parry's `ConvexPolyhedron`
/// answers with the same brute-force search over its vertices). So the hull itself is never
/// built: the points are the bind pose's hull vertices of the group (`HullCandidates`), moved
/// to the shaped body, and building a hull from them per sample was a fifth of a sample's time.
#[derive(Debug, Clone)]
pub struct Cloud(Vec<Vector>);

impl SupportMap for Cloud {
    fn local_support_point(&self, dir: Vector) -> Vector {
        parry3d::utils::point_cloud_support_point(dir, &self.0)
    }
}

impl Cloud {
    fn points(&self) -> &[Vector] {
        &self.0
    }
}

/// Convex proxies of one shaped body, ready to be posed.
pub struct Proxies {
    /// (joint whose frame the hull is in, region, hull in that joint's shaped bind frame).
    hulls: Vec<(usize, usize, Cloud)>,
    /// Region pairs to test.
    pairs: Vec<(usize, usize)>,
}

/// A pair of regions found interpenetrating.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Collision {
    pub a: &'static str,
    pub b: &'static str,
}

fn to_parry(v: Vec3) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

fn pose_of(a: &Affine3A) -> Pose3 {
    let (_, r, t) = a.to_scale_rotation_translation();
    Pose3::from_parts(to_parry(t), Rot3::from_xyzw(r.x, r.y, r.z, r.w))
}

impl Proxies {
    /// Builds the hulls of a shaped body. `shrink` < 1 pulls hull points toward the bone axis.
    pub fn build(model: &HumanModel, shaped: &Shaped, shrink: f32, cands: &HullCandidates) -> Self {
        let mut hulls = Vec::new();
        for (j, region, idx) in &cands.proxy_groups {
            let bind = Affine3A::from_translation(shaped.joint_offsets[*j])
                * Affine3A::from_mat4(model.bind[*j]);
            let inv = bind.inverse();
            let pts: Vec<Vector> = idx
                .iter()
                .map(|&v| {
                    let l = inv.transform_point3(shaped.positions[v as usize]);
                    // Along the bone (local Y) points keep their place; across it they move in.
                    to_parry(Vec3::new(l.x * shrink, l.y, l.z * shrink))
                })
                .collect();
            hulls.push((*j, *region, Cloud(pts)));
        }
        let idx = |name: &str| REGIONS.iter().position(|(r, _)| *r == name).unwrap();
        let adjacent: Vec<(usize, usize)> =
            ADJACENT.iter().map(|(a, b)| (idx(a), idx(b))).collect();
        let mut pairs = Vec::new();
        for a in 0..REGIONS.len() {
            for b in a + 1..REGIONS.len() {
                if !adjacent.contains(&(a, b)) && !adjacent.contains(&(b, a)) {
                    pairs.push((a, b));
                }
            }
        }
        Self { hulls, pairs }
    }

    /// The first pair of non-adjacent regions whose posed proxies intersect, if any.
    pub fn first_collision(&self, posed: &Posed) -> Option<Collision> {
        // What `parry3d::query::intersection_test` does for two support maps.
        self.first_collision_with(posed, |p1, a, p2, b| {
            intersection_test_support_map_support_map(&p1.inv_mul(p2), a, b)
        })
    }

    /// [`Self::first_collision`] with another test of whether two posed proxies intersect.
    pub(crate) fn first_collision_with(
        &self,
        posed: &Posed,
        intersect: impl Fn(&Pose3, &Cloud, &Pose3, &Cloud) -> bool,
    ) -> Option<Collision> {
        let poses: Vec<Pose3> = self
            .hulls
            .iter()
            .map(|(j, _, _)| pose_of(&posed.globals[*j]))
            .collect();
        // Broad phase: bounding spheres of the posed hulls.
        let spheres: Vec<(Vec3, f32)> = self
            .hulls
            .iter()
            .zip(&poses)
            .map(|((_, _, h), p)| {
                let pts = h.points();
                let c = pts.iter().fold(Vector::ZERO, |a, b| a + *b) / pts.len() as f32;
                let r = pts.iter().map(|q| (*q - c).length()).fold(0.0, f32::max);
                let w = *p * c;
                (Vec3::new(w.x, w.y, w.z), r)
            })
            .collect();
        for &(ra, rb) in &self.pairs {
            for (i, (_, a, ha)) in self.hulls.iter().enumerate() {
                if *a != ra {
                    continue;
                }
                for (k, (_, b, hb)) in self.hulls.iter().enumerate() {
                    if *b != rb {
                        continue;
                    }
                    let (ca, rad_a) = spheres[i];
                    let (cb, rad_b) = spheres[k];
                    if ca.distance(cb) > rad_a + rad_b {
                        continue;
                    }
                    if intersect(&poses[i], ha, &poses[k], hb) {
                        return Some(Collision {
                            a: REGIONS[ra].0,
                            b: REGIONS[rb].0,
                        });
                    }
                }
            }
        }
        None
    }
}

/// The test as it was before [`Cloud`]: parry's convex hull of each proxy's points, and
/// parry's intersection test of the two hulls.
#[cfg(test)]
pub(crate) fn convex_hulls_intersect(p1: &Pose3, a: &Cloud, p2: &Pose3, b: &Cloud) -> bool {
    use parry3d::shape::ConvexPolyhedron;
    let hull = |c: &Cloud| ConvexPolyhedron::from_convex_hull(c.points()).expect("a 3D hull");
    parry3d::query::intersection_test(p1, &hull(a), p2, &hull(b))
        .map(|r| r.intersecting)
        .unwrap_or(false)
}
