//! Rooms and camera mounts: the person stands on a floor (the lowest posed vertex touches it),
//! seen from a camera at a mount height and tilt, in front of a back wall with optional side
//! walls and ceiling, among furniture built from the clutter primitives. Everything is class 0.
//!
//! Frames: the *world* frame has Y up and the floor at y = 0, with the camera above the origin
//! looking along −Z when level (glTF-like, so a body at rest faces the level camera). The
//! *room* frame is the world turned about the vertical by the room's yaw. Walls are planes the
//! renderer meets in closed form (`render::Plane`); furniture are ordinary shapes in the BVH.
//!
//! Placement is written per body (`place_mounted` takes one body's vertices and returns where it
//! stands) so a second person could later be placed on the same floor the same way.

use std::f32::consts::FRAC_PI_2;

use glam::{Affine3A, Mat3, Quat, Vec3};
use rand::Rng;

use super::sets::{Camera, MountDef, RoomDef};
use super::shapes::Shape;
use super::{uniform, BodyHulls, FACING_CAMERA};
use crate::render::Plane;

/// Where the camera was mounted for one sample.
#[derive(Debug, Clone)]
pub struct Mounted {
    /// World (floor) frame -> camera frame.
    pub camera_from_world: Affine3A,
    pub height_m: f32,
    pub pitch_deg: f32,
    pub roll_deg: f32,
    /// Horizontal distance from the camera to the body's centre, metres.
    pub distance_m: f32,
    /// Whether this sample was drawn to be cut by the image edge.
    pub cut: bool,
    /// The floor in the camera frame (inside: normal · p + offset > 0).
    pub floor: Plane,
}

/// Which piece of furniture, for statistics and tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Furniture {
    Table,
    Chair,
    Cabinet,
    Box,
    Pole,
}

/// World <- camera for a camera at `height` above the floor, tilted `pitch` above the horizon
/// and rolled `roll` about its optical axis (radians).
fn world_from_camera(height: f32, pitch: f32, roll: f32) -> Affine3A {
    Affine3A::from_translation(Vec3::new(0.0, height, 0.0))
        * Affine3A::from_mat3(
            Mat3::from_rotation_x(pitch) * FACING_CAMERA * Mat3::from_rotation_z(roll),
        )
}

/// A plane given in `from` coordinates, moved into the camera frame by `camera_from`.
fn plane_to_camera(normal: Vec3, offset: f32, camera_from: &Affine3A) -> Plane {
    // p_from = A⁻¹ p_cam: n · (R⁻¹(p - t)) + o = (R n) · p + (o − (R n) · t).
    let n = camera_from.transform_vector3(normal).normalize();
    let t = Vec3::from(camera_from.translation);
    Plane {
        normal: n,
        offset: offset - n.dot(t),
    }
}

/// How much of a body (sampled vertices, camera frame) the image shows.
fn framing(q: &[Vec3], cam: &Camera) -> (f32, bool, f32) {
    let (w, h) = (cam.width as f32, cam.height as f32);
    let (mx, my) = (0.02 * w, 0.02 * h);
    let (fx, fy, cx, cy) = (cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
    let mut inside = 0usize;
    let mut min_z = f32::INFINITY;
    for p in q {
        min_z = min_z.min(p.z);
        if p.z > 1e-3 {
            let (u, v) = (fx * p.x / p.z + cx, fy * p.y / p.z + cy);
            if u >= mx && u <= w - 1.0 - mx && v >= my && v <= h - 1.0 - my {
                inside += 1;
            }
        }
    }
    let frac = inside as f32 / q.len().max(1) as f32;
    (frac, inside == q.len(), min_z)
}

/// Stands a body (rest-frame vertices, turned by `global`) on the floor before a mounted
/// camera. Returns camera <- body and the mount. Unless the sample is drawn to be cut, the
/// person is moved back and toward the image centre (and the camera aimed, within the
/// mount's pitch range) until the whole body is in frame with a 2 % margin; a cut sample is
/// moved toward the nearer side edge until the image edge cuts the body, keeping at least a
/// fifth of it in view.
pub fn place_mounted(
    vertices: &[Vec3],
    global: Quat,
    m: &MountDef,
    cam: &Camera,
    rng: &mut impl Rng,
) -> (Affine3A, Mounted) {
    let (lo, hi) = vertices.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(l, h), v| (l.min(*v), h.max(*v)),
    );
    let centre = (lo + hi) * 0.5;
    let turn = Affine3A::from_quat(global) * Affine3A::from_translation(-centre);
    let qw: Vec<Vec3> = vertices.iter().map(|v| turn.transform_point3(*v)).collect();
    let foot = qw.iter().map(|p| p.y).fold(f32::INFINITY, f32::min);
    let sub: Vec<Vec3> = qw.iter().step_by(5).copied().collect();

    let height = uniform(rng, m.height_m);
    let pitch_range = (m.pitch_deg.0.to_radians(), m.pitch_deg.1.to_radians());
    let mut pitch = uniform(rng, pitch_range);
    let roll = uniform(rng, m.roll_deg).to_radians();
    let mut d = uniform(rng, m.distance_m);
    let cut = rng.random::<f32>() < m.cut_share;
    let half_fov = (cam.cx as f32 / cam.fx as f32)
        .min((cam.width as f32 - 1.0 - cam.cx as f32) / cam.fx as f32)
        .atan();
    let mut az = uniform(rng, (-0.8, 0.8)) * half_fov;

    let world_from_body = |d: f32, az: f32| {
        Affine3A::from_translation(Vec3::new(d * az.sin(), -foot, -d * az.cos())) * turn
    };
    for _ in 0..80 {
        let cfw = world_from_camera(height, pitch, roll).inverse();
        let a = cfw * world_from_body(d, az);
        let q: Vec<Vec3> = sub.iter().map(|p| a.transform_point3(*p)).collect();
        let (frac, all_in, min_z) = framing(&q, cam);
        // Aim at the body's centre (y = −foot above the floor), within the mount's range.
        let aim = (-foot - height)
            .atan2(d)
            .clamp(pitch_range.0, pitch_range.1);
        if min_z < 0.3 {
            d *= 1.08;
        } else if cut {
            if !all_in && frac >= 0.2 {
                break;
            }
            if all_in {
                // Toward the nearer side edge.
                az += if az >= 0.0 { 0.08 } else { -0.08 } * half_fov;
            } else {
                az *= 0.85;
                pitch += 0.3 * (aim - pitch);
            }
        } else {
            if all_in {
                break;
            }
            pitch += 0.3 * (aim - pitch);
            az *= 0.9;
            d *= 1.05;
        }
    }
    let world_from_camera = world_from_camera(height, pitch, roll);
    let camera_from_world = world_from_camera.inverse();
    let camera_from_body = camera_from_world * world_from_body(d, az);
    let floor = plane_to_camera(Vec3::Y, 0.0, &camera_from_world);
    (
        camera_from_body,
        Mounted {
            camera_from_world,
            height_m: height,
            pitch_deg: pitch.to_degrees(),
            roll_deg: roll.to_degrees(),
            distance_m: d,
            cut,
            floor,
        },
    )
}

/// A standing body's footprint on the floor: its world-frame x and z extent.
pub(super) type Footprint = (f32, f32, f32, f32);

/// The floor footprint of a body placed by `world_from_body`, grown by `margin`.
pub(super) fn footprint(vertices: &[Vec3], world_from_body: &Affine3A, margin: f32) -> Footprint {
    let (mut x0, mut x1, mut z0, mut z1) = (
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::INFINITY,
        f32::NEG_INFINITY,
    );
    for v in vertices.iter().step_by(3) {
        let p = world_from_body.transform_point3(*v);
        (x0, x1, z0, z1) = (x0.min(p.x), x1.max(p.x), z0.min(p.z), z1.max(p.z));
    }
    (x0 - margin, x1 + margin, z0 - margin, z1 + margin)
}

fn footprints_overlap(a: Footprint, b: Footprint) -> bool {
    a.0 < b.1 && b.0 < a.1 && a.2 < b.3 && b.2 < a.3
}

/// Stands another person on the floor of an already mounted camera: a drawn distance and
/// direction within the field of view, turned by `global`, never where its footprint meets
/// one of `taken` (so bodies cannot interpenetrate), and at least a fifth of it in frame.
/// Returns camera <- body and its footprint, or None when no free spot turned up.
pub(super) fn place_beside(
    vertices: &[Vec3],
    global: Quat,
    mount: &Mounted,
    m: &MountDef,
    taken: &[Footprint],
    near: Option<Footprint>,
    cam: &Camera,
    rng: &mut impl Rng,
) -> Option<(Affine3A, Footprint)> {
    let (lo, hi) = vertices.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(l, h), v| (l.min(*v), h.max(*v)),
    );
    let centre = (lo + hi) * 0.5;
    let turn = Affine3A::from_quat(global) * Affine3A::from_translation(-centre);
    let foot = vertices
        .iter()
        .map(|v| turn.transform_point3(*v).y)
        .fold(f32::INFINITY, f32::min);
    let sub: Vec<Vec3> = vertices.iter().step_by(5).copied().collect();
    let half_fov = (cam.cx as f32 / cam.fx as f32)
        .min((cam.width as f32 - 1.0 - cam.cx as f32) / cam.fx as f32)
        .atan();
    // The camera's heading on the floor: people stand along the view, not behind it.
    let world_from_camera = mount.camera_from_world.inverse();
    let ahead = world_from_camera.transform_vector3(Vec3::Z);
    let heading = ahead.x.atan2(-ahead.z);
    let eye = Vec3::from(world_from_camera.translation);
    // A group member stands 0.5–1.2 m to either side of its neighbour and up to 0.5 m nearer
    // or farther (the footprint test below still keeps bodies apart).
    let beside = near.map(|fp| {
        let c = Vec3::new(0.5 * (fp.0 + fp.1), 0.0, 0.5 * (fp.2 + fp.3)) - eye;
        (c.x.hypot(c.z), c.x.atan2(-c.z))
    });
    // 40 tries beside the neighbour (if any), then 40 anywhere in view, so a neighbour at the
    // image edge does not cost the person their place.
    let tries = if beside.is_some() { 80 } else { 40 };
    for attempt in 0..tries {
        let (d, az) = match beside.filter(|_| attempt < 40) {
            Some((d0, az0)) => {
                let d = (d0 + uniform(rng, (-0.5, 0.5))).max(m.distance_m.0);
                let side = if rng.random::<bool>() { 1.0 } else { -1.0 };
                (d, az0 + side * uniform(rng, (0.5, 1.2)) / d)
            }
            None => (
                uniform(rng, m.distance_m),
                heading + uniform(rng, (-1.1, 1.1)) * half_fov,
            ),
        };
        let place = Affine3A::from_translation(Vec3::new(
            eye.x + d * az.sin(),
            -foot,
            eye.z - d * az.cos(),
        )) * turn;
        let fp = footprint(vertices, &place, 0.05);
        if taken.iter().any(|t| footprints_overlap(*t, fp)) {
            continue;
        }
        let a = mount.camera_from_world * place;
        let q: Vec<Vec3> = sub.iter().map(|p| a.transform_point3(*p)).collect();
        let (frac, _, min_z) = framing(&q, cam);
        if min_z >= 0.3 && frac >= 0.2 {
            return Some((a, fp));
        }
    }
    None
}

/// What `furnish` built: the room's planes and furniture, in the camera frame.
pub struct Furnished {
    pub planes: Vec<Plane>,
    pub shapes: Vec<Shape>,
    pub furniture: Vec<Furniture>,
}

/// Builds the room around the placed people (vertices in the camera frame) and fills it with
/// furniture that never overlaps a body (parry3d against the per-bone hulls).
pub(super) fn furnish(
    room: &RoomDef,
    mount: &Mounted,
    people: &[&[Vec3]],
    hulls: &[BodyHulls],
    rng: &mut impl Rng,
) -> Furnished {
    let yaw = uniform(rng, room.yaw_deg).to_radians();
    let room_rot = Affine3A::from_rotation_y(yaw);
    let camera_from_room = mount.camera_from_world * room_rot;
    let room_from_camera = camera_from_room.inverse();
    let (blo, bhi) = people.iter().flat_map(|v| v.iter()).fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(l, h), v| {
            let r = room_from_camera.transform_point3(*v);
            (l.min(r), h.max(r))
        },
    );
    let cam_r = room_from_camera.transform_point3(Vec3::ZERO);

    // Walls stand beyond the outermost of camera and body, so neither can cut through one.
    let back = blo.z.min(cam_r.z - 0.5) - uniform(rng, room.back_wall_gap_m);
    let sides = rng.random::<f32>() < room.side_wall_share;
    let (gl, gr) = (
        uniform(rng, room.side_wall_gap_m),
        uniform(rng, room.side_wall_gap_m),
    );
    let ceiling = rng.random::<f32>() < room.ceiling_share;
    let ceil_h = uniform(rng, room.ceiling_height_m)
        .max(cam_r.y + 0.3)
        .max(bhi.y + 0.2);
    let (xl, xr) = if sides {
        (blo.x.min(cam_r.x) - gl, bhi.x.max(cam_r.x) + gr)
    } else {
        (-20.0, 20.0)
    };
    let mut planes = vec![
        plane_to_camera(Vec3::Y, 0.0, &camera_from_room),
        plane_to_camera(Vec3::Z, -back, &camera_from_room),
    ];
    if sides {
        planes.push(plane_to_camera(Vec3::X, -xl, &camera_from_room));
        planes.push(plane_to_camera(-Vec3::X, xr, &camera_from_room));
    }
    if ceiling {
        planes.push(plane_to_camera(-Vec3::Y, ceil_h, &camera_from_room));
    }

    // Furniture on the floor between the camera and the back wall.
    let q_cr = Quat::from_mat3(&Mat3::from(camera_from_room.matrix3));
    let person = (blo + bhi) * 0.5;
    let count = if room.furniture_count.1 > 0 {
        rng.random_range(room.furniture_count.0..=room.furniture_count.1)
    } else {
        0
    };
    let mut shapes = Vec::new();
    let mut furniture = Vec::new();
    let mut footprints: Vec<(f32, f32, f32)> = Vec::new();
    let (x_lo, x_hi) = (xl.max(cam_r.x - 6.0), xr.min(cam_r.x + 6.0));
    let mut attempts = 0;
    while furniture.len() < count as usize && attempts < 30 * count as usize {
        attempts += 1;
        let kind = [
            Furniture::Table,
            Furniture::Chair,
            Furniture::Cabinet,
            Furniture::Box,
            Furniture::Pole,
        ][rng.random_range(0..5)];
        let turn = uniform(rng, (-180.0, 180.0)).to_radians();
        let near = rng.random::<f32>() < room.near_share;
        let (x, z) = if near {
            let a = uniform(rng, (-180.0, 180.0)).to_radians();
            let r = uniform(rng, (0.3, 1.5));
            (person.x + r * a.cos(), person.z + r * a.sin())
        } else {
            (
                uniform(rng, (x_lo, x_hi)),
                uniform(rng, (back, cam_r.z - 0.5)),
            )
        };
        // Parts in the piece's own frame (Y up, on the floor at its origin): (centre, half).
        let mut boxes: Vec<(Vec3, Vec3)> = Vec::new();
        let mut poles: Vec<(Vec3, f32, f32)> = Vec::new(); // (base, radius, length)
        let legs = |boxes: &mut Vec<(Vec3, Vec3)>, hx: f32, hz: f32, top: f32| {
            for (sx, sz) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
                boxes.push((
                    Vec3::new(sx * (hx - 0.04), top * 0.5, sz * (hz - 0.04)),
                    Vec3::new(0.02, top * 0.5, 0.02),
                ));
            }
        };
        match kind {
            Furniture::Table => {
                let (hx, hz) = (uniform(rng, (0.3, 0.8)), uniform(rng, (0.25, 0.5)));
                let top = uniform(rng, (0.68, 0.78));
                boxes.push((Vec3::new(0.0, top - 0.02, 0.0), Vec3::new(hx, 0.02, hz)));
                legs(&mut boxes, hx, hz, top - 0.04);
            }
            Furniture::Chair => {
                let s = uniform(rng, (0.2, 0.25));
                let seat = uniform(rng, (0.42, 0.48));
                boxes.push((Vec3::new(0.0, seat - 0.02, 0.0), Vec3::new(s, 0.02, s)));
                legs(&mut boxes, s, s, seat - 0.04);
                let back_h = uniform(rng, (0.35, 0.5));
                boxes.push((
                    Vec3::new(0.0, seat + back_h * 0.5, -s + 0.015),
                    Vec3::new(s, back_h * 0.5, 0.015),
                ));
            }
            Furniture::Cabinet => {
                let half = Vec3::new(
                    uniform(rng, (0.2, 0.6)),
                    uniform(rng, (0.25, 1.0)),
                    uniform(rng, (0.15, 0.3)),
                );
                boxes.push((Vec3::new(0.0, half.y, 0.0), half));
            }
            Furniture::Box => {
                let half = Vec3::new(
                    uniform(rng, (0.1, 0.3)),
                    uniform(rng, (0.1, 0.3)),
                    uniform(rng, (0.1, 0.3)),
                );
                boxes.push((Vec3::new(0.0, half.y, 0.0), half));
                if rng.random::<f32>() < 0.4 {
                    let top = half * uniform(rng, (0.5, 0.9));
                    boxes.push((Vec3::new(0.0, 2.0 * half.y + top.y, 0.0), top));
                }
            }
            Furniture::Pole => {
                let r = uniform(rng, (0.02, 0.05));
                let len = uniform(rng, (1.0, 2.5));
                poles.push((Vec3::ZERO, 0.15, 0.03));
                poles.push((Vec3::new(0.0, 0.03, 0.0), r, len));
            }
        }
        let radius = boxes
            .iter()
            .map(|(c, h)| Vec3::new(c.x.abs() + h.x, 0.0, c.z.abs() + h.z).length())
            .chain(poles.iter().map(|p| p.1))
            .fold(0.0f32, f32::max);
        let inside = x - radius >= xl
            && x + radius <= xr
            && z - radius >= back
            && Vec3::new(x - cam_r.x, 0.0, z - cam_r.z).length() >= radius + 0.4;
        let apart = footprints
            .iter()
            .all(|&(fx, fz, fr)| ((fx - x).powi(2) + (fz - z).powi(2)).sqrt() >= fr + radius);
        if !inside || !apart {
            continue;
        }
        let place =
            Affine3A::from_translation(Vec3::new(x, 0.0, z)) * Affine3A::from_rotation_y(turn);
        let rot = q_cr * Quat::from_rotation_y(turn);
        let mut parts: Vec<Shape> = boxes
            .iter()
            .map(|(c, h)| {
                Shape::cuboid(
                    camera_from_room.transform_point3(place.transform_point3(*c)),
                    rot,
                    *h,
                )
            })
            .collect();
        // Cones run along their local +Z; turned −90° about X it points up (+Y).
        let up = rot * Quat::from_rotation_x(-FRAC_PI_2);
        parts.extend(poles.iter().map(|(base, r, len)| {
            let mid = *base + Vec3::Y * (len * 0.5);
            Shape::cone(
                camera_from_room.transform_point3(place.transform_point3(mid)),
                up,
                *r,
                *r,
                *len,
            )
        }));
        if parts.iter().any(|s| hulls.iter().any(|h| h.overlaps(s))) {
            continue;
        }
        footprints.push((x, z, radius));
        shapes.extend(parts);
        furniture.push(kind);
    }
    Furnished {
        planes,
        shapes,
        furniture,
    }
}
