//! The scene of one sample: the posed body placed before the camera, clutter around it
//! (thesis §3.1.2) and, for set 3, an occluding plate.

pub mod furniture;
pub mod room;
pub mod sets;
pub mod shapes;

use glam::{Affine3A, EulerRot, Mat3, Quat, Vec3, Vec3A};
use obvhs::triangle::Triangle;
use parry3d::math::{Pose3, Rot3, Vector};
use parry3d::query::intersection_test;
use parry3d::shape::{Ball, ConvexPolyhedron, Cuboid, Shape as ParryShape};
use rand::Rng;

use crate::human::body::PosedBody;
use crate::human::collide::HullCandidates;
use crate::human::HumanModel;
use crate::render::Scene;
use sets::{Camera, SetDef};
use shapes::{Kind, Shape};

/// One placed person.
#[derive(Debug, Clone)]
pub struct Placed {
    /// Body (rest) frame -> camera frame.
    pub camera_from_body: Affine3A,
    /// Posed body vertices in the camera frame.
    pub vertices: Vec<Vec3>,
}

/// What was placed, for ground truth and statistics.
#[derive(Debug, Clone)]
pub struct Placement {
    /// Everyone in the scene, in instance order (person k has instance id k + 1). The first is
    /// there unless the sample was drawn to show nobody (`SetDef::empty_share`); others that
    /// found no free spot on the floor are left out.
    pub people: Vec<Placed>,
    /// Global rotation drawn for the first person (yaw, pitch, roll), degrees.
    pub rotation_deg: Vec3,
    pub clutter: Vec<Kind>,
    /// Fraction of image columns or rows the occluder covers, if any.
    pub occluder_fraction: Option<f32>,
    /// The camera mount and floor, for sets with a `mount`.
    pub mount: Option<room::Mounted>,
    /// Furniture placed in the room (its shapes follow the clutter in `Scene::shapes`).
    pub furniture: Vec<room::Furniture>,
}

/// Body axes (Y up, +Z front) to camera axes (y down, z forward), for a body facing the camera.
const FACING_CAMERA: Mat3 = Mat3::from_cols_array(&[1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0]);

fn uniform(rng: &mut impl Rng, (lo, hi): (f32, f32)) -> f32 {
    let u: f32 = rng.random();
    lo + (hi - lo) * u
}

fn random_rotation(rng: &mut impl Rng) -> Quat {
    // Shoemake's uniform random rotation.
    let (u1, u2, u3): (f32, f32, f32) = (rng.random(), rng.random(), rng.random());
    let tau = std::f32::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    Quat::from_xyzw(
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    )
    .normalize()
}

/// Convex hulls of the posed body per bone, in the camera frame, for clutter tests. Hulls are
/// built lazily, only for bones whose bounds a candidate object reaches.
struct BodyHulls<'a> {
    cands: &'a HullCandidates,
    vertices: &'a [Vec3],
    boxes: Vec<(Vec3, Vec3)>,
    hulls: Vec<std::cell::OnceCell<Option<ConvexPolyhedron>>>,
    bounds: (Vec3, Vec3),
}

fn overlap(a: (Vec3, Vec3), b: (Vec3, Vec3)) -> bool {
    !(a.0.cmpgt(b.1).any() || a.1.cmplt(b.0).any())
}

impl<'a> BodyHulls<'a> {
    fn new(cands: &'a HullCandidates, vertices: &'a [Vec3]) -> Self {
        let boxes: Vec<(Vec3, Vec3)> = cands
            .per_joint
            .iter()
            .map(|idx| {
                idx.iter().map(|&v| vertices[v as usize]).fold(
                    (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
                    |(l, h), p| (l.min(p), h.max(p)),
                )
            })
            .collect();
        let lo = vertices
            .iter()
            .fold(Vec3::splat(f32::INFINITY), |a, b| a.min(*b));
        let hi = vertices
            .iter()
            .fold(Vec3::splat(f32::NEG_INFINITY), |a, b| a.max(*b));
        let hulls = (0..boxes.len())
            .map(|_| std::cell::OnceCell::new())
            .collect();
        Self {
            cands,
            vertices,
            boxes,
            hulls,
            bounds: (lo, hi),
        }
    }

    fn hull(&self, j: usize) -> Option<&ConvexPolyhedron> {
        self.hulls[j]
            .get_or_init(|| {
                let idx = &self.cands.per_joint[j];
                if idx.len() < 4 {
                    return None;
                }
                let pts: Vec<Vector> = idx
                    .iter()
                    .map(|&v| self.vertices[v as usize])
                    .map(|p| Vector::new(p.x, p.y, p.z))
                    .collect();
                ConvexPolyhedron::from_convex_hull(&pts)
            })
            .as_ref()
    }

    fn overlaps(&self, shape: &Shape) -> bool {
        let a = shape.aabb();
        let sb = (Vec3::from(a.min), Vec3::from(a.max));
        if !overlap(sb, self.bounds) {
            return false;
        }
        let id = Pose3::IDENTITY;
        let (pose, parry): (Pose3, Box<dyn ParryShape>) = match shape {
            Shape::Sphere { centre, radius } => (
                Pose3::from_translation(Vector::new(centre.x, centre.y, centre.z)),
                Box::new(Ball::new(*radius)),
            ),
            Shape::Cuboid { pose, half, .. } => {
                let (_, r, t) = pose.to_scale_rotation_translation();
                (
                    Pose3::from_parts(
                        Vector::new(t.x, t.y, t.z),
                        Rot3::from_xyzw(r.x, r.y, r.z, r.w),
                    ),
                    Box::new(Cuboid::new(Vector::new(half.x, half.y, half.z))),
                )
            }
            Shape::Cone { .. } => {
                let pts: Vec<Vector> = shape
                    .hull_points(12)
                    .iter()
                    .map(|p| Vector::new(p.x, p.y, p.z))
                    .collect();
                match ConvexPolyhedron::from_convex_hull(&pts) {
                    Some(h) => (id, Box::new(h)),
                    None => return true,
                }
            }
        };
        (0..self.boxes.len())
            .filter(|&j| overlap(sb, self.boxes[j]))
            .any(|j| match self.hull(j) {
                Some(h) => intersection_test(&id, h, &pose, parry.as_ref())
                    .map(|r| r.intersecting)
                    .unwrap_or(true),
                None => false,
            })
    }
}

/// Places a body floating before the camera (no mount): a drawn distance, raised until the
/// whole body fits in frame, and a lateral offset that keeps it there. Returns camera <- body
/// and the body centre's depth.
fn place_free(
    body: &PosedBody,
    global: Quat,
    set: &SetDef,
    cam: &Camera,
    rng: &mut impl Rng,
) -> (Affine3A, f32) {
    let (lo, hi) = body.vertices.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(l, h), v| (l.min(*v), h.max(*v)),
    );
    let centre = (lo + hi) * 0.5;
    // Rotated body about its centre, camera axes, before translation.
    let orient = Affine3A::from_mat3(FACING_CAMERA * Mat3::from_quat(global))
        * Affine3A::from_translation(-centre);
    let q: Vec<Vec3> = body
        .vertices
        .iter()
        .map(|v| orient.transform_point3(*v))
        .collect();

    // Distance: drawn, then raised until the whole body fits with a 2 % margin.
    let (w, h) = (cam.width as f32, cam.height as f32);
    let (fx, fy, cx, cy) = (cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
    let (mx, my) = (0.02 * w, 0.02 * h);
    let fit = q
        .iter()
        .map(|p| {
            let dx = p.x.max(0.0) * fx / (w - 1.0 - mx - cx) - p.x.min(0.0) * fx / (cx - mx);
            let dy = p.y.max(0.0) * fy / (h - 1.0 - my - cy) - p.y.min(0.0) * fy / (cy - my);
            dx.max(dy) - p.z
        })
        .fold(0.0f32, f32::max);
    let min_z = q.iter().map(|p| p.z).fold(f32::INFINITY, f32::min);
    let d = uniform(rng, set.distance_m).max(fit).max(0.3 - min_z);
    // Lateral offset within what keeps every vertex in frame.
    let (mut x_lo, mut x_hi, mut y_lo, mut y_hi) = (
        f32::NEG_INFINITY,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::INFINITY,
    );
    for p in &q {
        let z = d + p.z;
        x_lo = x_lo.max((mx - cx) * z / fx - p.x);
        x_hi = x_hi.min((w - 1.0 - mx - cx) * z / fx - p.x);
        y_lo = y_lo.max((my - cy) * z / fy - p.y);
        y_hi = y_hi.min((h - 1.0 - my - cy) * z / fy - p.y);
    }
    let px = if x_lo < x_hi {
        uniform(rng, (x_lo, x_hi))
    } else {
        0.0
    };
    let py = if y_lo < y_hi {
        uniform(rng, (y_lo, y_hi))
    } else {
        0.0
    };
    (Affine3A::from_translation(Vec3::new(px, py, d)) * orient, d)
}

/// Clutter (thesis §3.1.2): drawn anywhere in view at about the body's depth `d`, never
/// overlapping a body.
fn scatter_clutter(
    scene: &mut Scene,
    set: &SetDef,
    cam: &Camera,
    d: f32,
    hulls: &[BodyHulls],
    rng: &mut impl Rng,
) -> Vec<Kind> {
    let (w, h) = (cam.width as f32, cam.height as f32);
    let (fx, fy, cx, cy) = (cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
    let mut clutter = Vec::new();
    let count = if set.clutter_count.1 > 0 {
        rng.random_range(set.clutter_count.0..=set.clutter_count.1)
    } else {
        0
    };
    if count > 0 {
        let mut attempts = 0;
        while clutter.len() < count as usize && attempts < 100 * count as usize {
            attempts += 1;
            let kind = [Kind::Cube, Kind::Sphere, Kind::Cone][rng.random_range(0..3)];
            let z = (d + uniform(rng, set.clutter_depth_spread_m)).clamp(0.8, cam.max_depth - 0.5);
            let (u, v) = (uniform(rng, (0.0, w)), uniform(rng, (0.0, h)));
            let c = Vec3::new((u - cx) * z / fx, (v - cy) * z / fy, z);
            let r = random_rotation(rng);
            let shape = match kind {
                Kind::Cube => Shape::cuboid(
                    c,
                    r,
                    Vec3::new(
                        uniform(rng, set.cube_side_m),
                        uniform(rng, set.cube_side_m),
                        uniform(rng, set.cube_side_m),
                    ) * 0.5,
                ),
                Kind::Sphere => Shape::sphere(c, uniform(rng, set.sphere_radius_m)),
                _ => {
                    let (r0, r1) = (
                        uniform(rng, set.cone_radius_m),
                        uniform(rng, set.cone_radius_m),
                    );
                    // A cone needs some width somewhere.
                    Shape::cone(c, r, r0.max(0.02), r1, uniform(rng, set.cone_length_m))
                }
            };
            let near = Vec3::from(shape.aabb().min).z;
            if near < 0.3 || hulls.iter().any(|h| h.overlaps(&shape)) {
                continue;
            }
            scene.shapes.push(shape);
            clutter.push(kind);
        }
    }

    clutter
}

/// An opaque plate between camera and body covering a drawn fraction of the image from one
/// side (set 3). Returns the fraction of columns or rows it covers.
fn place_occluder(
    scene: &mut Scene,
    set: &SetDef,
    cam: &Camera,
    vertices: &[Vec3],
    rng: &mut impl Rng,
) -> Option<f32> {
    let (cx, cy, fx, fy) = (cam.cx as f32, cam.cy as f32, cam.fx as f32, cam.fy as f32);
    let mut occluder_fraction = None;
    if let Some(range) = set.occluder_fraction {
        let f = uniform(rng, range);
        let side = rng.random_range(0..4u32);
        let body_near = vertices.iter().map(|p| p.z).fold(f32::INFINITY, f32::min);
        let z = uniform(
            rng,
            (
                0.5f32.min(body_near * 0.5),
                (body_near - 0.3).max(body_near * 0.6),
            ),
        );
        let (n, c, fl) = if side < 2 {
            (cam.width, cx, fx)
        } else {
            (cam.height, cy, fy)
        };
        let k = (f * n as f32).round() as usize;
        // Pixel k's centre is at k; the edge between pixels k-1 and k sits at k - 0.5.
        let from_low = side % 2 == 0;
        let edge_px = if from_low {
            k as f32 - 0.5
        } else {
            (n - k) as f32 - 0.5
        };
        let edge = (edge_px - c) * z / fl;
        let big = 100.0 * z;
        let (a, b) = if from_low { (-big, edge) } else { (edge, big) };
        let thick = 0.005;
        let (centre, half) = if side < 2 {
            (
                Vec3::new((a + b) * 0.5, 0.0, z + thick),
                Vec3::new((b - a) * 0.5, big, thick),
            )
        } else {
            (
                Vec3::new(0.0, (a + b) * 0.5, z + thick),
                Vec3::new(big, (b - a) * 0.5, thick),
            )
        };
        scene
            .shapes
            .push(Shape::cuboid(centre, Quat::IDENTITY, half));
        occluder_fraction = Some(k as f32 / n as f32);
    }
    occluder_fraction
}

/// The rotation of a standing or floating body drawn from the set's ranges.
fn draw_rotation(set: &SetDef, rng: &mut impl Rng) -> (Vec3, Quat) {
    let rot = Vec3::new(
        uniform(rng, set.yaw_deg),
        uniform(rng, set.pitch_deg),
        uniform(rng, set.roll_deg),
    );
    let q = Quat::from_euler(
        EulerRot::YXZ,
        rot.x.to_radians(),
        rot.y.to_radians(),
        rot.z.to_radians(),
    );
    (rot, q)
}

/// Places the bodies and draws room, clutter and occluder for one sample. `bodies[0]` is
/// placed as in every set; the others (sets with `people`) stand beside it on the floor.
pub fn compose(
    model: &HumanModel,
    hull_candidates: &HullCandidates,
    bodies: &[PosedBody],
    set: &SetDef,
    cam: &Camera,
    rng: &mut impl Rng,
) -> (Scene, Placement) {
    compose_with(model, hull_candidates, bodies, set, cam, false, rng)
}

/// [`compose`], or with `empty` a frame with nobody in it: `bodies[0]` is placed only to aim
/// the camera and lay out the room around where a person would stand, then left out of the
/// scene, the placement and the ground truth (the others are not placed at all).
pub fn compose_with(
    model: &HumanModel,
    hull_candidates: &HullCandidates,
    bodies: &[PosedBody],
    set: &SetDef,
    cam: &Camera,
    empty: bool,
    rng: &mut impl Rng,
) -> (Scene, Placement) {
    let body = &bodies[0];
    let (rot, global) = draw_rotation(set, rng);
    // Placement: today's floating body (sets 1–4), or standing on the floor before a mount.
    let (camera_from_body, d, mount) = match &set.mount {
        None => {
            let (a, d) = place_free(body, global, set, cam, rng);
            (a, d, None)
        }
        Some(m) => {
            let (a, mounted) = room::place_mounted(&body.vertices, global, m, cam, rng);
            let d = mounted.distance_m;
            (a, d, Some(mounted))
        }
    };
    let vertices: Vec<Vec3> = body
        .vertices
        .iter()
        .map(|v| camera_from_body.transform_point3(*v))
        .collect();
    let mut people = vec![Placed {
        camera_from_body,
        vertices,
    }];
    // Others on the same floor, each where no one stands yet (only sets with several people
    // draw here, so sets 1–4 and `room` keep their random streams).
    if let (Some(m), Some(mount_def)) = (&mount, &set.mount) {
        if bodies.len() > 1 && !empty {
            let world_from_camera = m.camera_from_world.inverse();
            let mut taken = vec![room::footprint(
                &body.vertices,
                &(world_from_camera * camera_from_body),
                0.05,
            )];
            for b in &bodies[1..] {
                let (_, q) = draw_rotation(set, rng);
                // A group: beside someone already there (draws only where the set asks).
                let near = match set.group_share {
                    Some(s) if rng.random::<f32>() < s => {
                        Some(taken[rng.random_range(0..taken.len())])
                    }
                    _ => None,
                };
                if let Some((a, fp)) =
                    room::place_beside(&b.vertices, q, m, mount_def, &taken, near, cam, rng)
                {
                    taken.push(fp);
                    people.push(Placed {
                        camera_from_body: a,
                        vertices: b.vertices.iter().map(|v| a.transform_point3(*v)).collect(),
                    });
                }
            }
        }
    }

    // Nobody in the frame: the placed body only told the camera where to look and the room
    // where to stand; it is kept apart to bound the walls and left out of everything else.
    let ghost = if empty {
        std::mem::take(&mut people)
    } else {
        Vec::new()
    };
    // Every person's triangles; the label byte carries the instance in its high bits until
    // `render` splits it (classes fit in 4 bits).
    let mut scene = Scene::default();
    for (k, p) in people.iter().enumerate() {
        scene.triangles.extend(model.triangles.iter().map(|t| {
            let [a, b, c] = t.map(|i| Vec3A::from(p.vertices[i as usize]));
            Triangle {
                v0: a,
                v1: b,
                v2: c,
            }
        }));
        let tag = ((k + 1) as u8) << 4;
        scene
            .triangle_label
            .extend(model.triangle_part.iter().map(|&l| l | tag));
    }
    let hulls: Vec<BodyHulls> = people
        .iter()
        .map(|p| BodyHulls::new(hull_candidates, &p.vertices))
        .collect();

    // Room: floor, walls and furniture around the standing people (or where one would stand).
    let mut furniture = Vec::new();
    if let (Some(r), Some(m)) = (&set.room, &mount) {
        let all: Vec<&[Vec3]> = people
            .iter()
            .chain(&ghost)
            .map(|p| p.vertices.as_slice())
            .collect();
        let f = room::furnish(r, m, &all, &hulls, empty, cam, rng);
        scene.planes = f.planes;
        scene.shapes = f.shapes;
        furniture = f.furniture;
    }

    let clutter = scatter_clutter(&mut scene, set, cam, d, &hulls, rng);
    let vertices = &people
        .first()
        .or(ghost.first())
        .expect("a placed body")
        .vertices;
    let occluder_fraction = place_occluder(&mut scene, set, cam, vertices, rng);
    (
        scene,
        Placement {
            rotation_deg: rot,
            clutter,
            occluder_fraction,
            mount,
            furniture,
            people,
        },
    )
}
