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

use std::f32::consts::{FRAC_PI_2, PI};

use glam::{Affine3A, Mat3, Quat, Vec2, Vec3};
use rand::Rng;

use super::furniture::{self, Piece};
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

pub use super::furniture::Furniture;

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
#[allow(clippy::too_many_arguments)]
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

/// A piece's footprint on the floor (room frame): an oriented rectangle with the height range
/// it fills, so a picture may hang above a desk but a chair not stand inside a bookcase.
#[derive(Debug, Clone, Copy)]
struct Footprint2 {
    centre: Vec2,
    half: Vec2,
    /// Unit images of the piece's x and z axes on the floor.
    ax: Vec2,
    az: Vec2,
    y: (f32, f32),
}

impl Footprint2 {
    fn of(piece: &Piece, room_from_piece: &Affine3A) -> Self {
        let (lo, hi) = piece.bounds();
        let c = room_from_piece.transform_point3((lo + hi) * 0.5);
        let ax = room_from_piece.transform_vector3(Vec3::X);
        let az = room_from_piece.transform_vector3(Vec3::Z);
        Self {
            centre: Vec2::new(c.x, c.z),
            half: Vec2::new(hi.x - lo.x, hi.z - lo.z) * 0.5,
            ax: Vec2::new(ax.x, ax.z),
            az: Vec2::new(az.x, az.z),
            y: (lo.y, hi.y),
        }
    }

    fn corners(&self) -> [Vec2; 4] {
        let (x, z) = (self.ax * self.half.x, self.az * self.half.y);
        [
            self.centre - x - z,
            self.centre + x - z,
            self.centre + x + z,
            self.centre - x + z,
        ]
    }

    fn radius_along(&self, n: Vec2) -> f32 {
        self.half.x * self.ax.dot(n).abs() + self.half.y * self.az.dot(n).abs()
    }

    /// Separating-axis test of two rectangles grown by `margin`, and of their height ranges.
    fn overlaps(&self, o: &Footprint2, margin: f32) -> bool {
        if self.y.1 <= o.y.0 || o.y.1 <= self.y.0 {
            return false;
        }
        let d = o.centre - self.centre;
        [self.ax, self.az, o.ax, o.az]
            .iter()
            .all(|&n| d.dot(n).abs() < self.radius_along(n) + o.radius_along(n) + margin)
    }

    /// Distance from a floor point to the rectangle (0 inside).
    fn distance_to(&self, p: Vec2) -> f32 {
        let d = p - self.centre;
        let (u, v) = (d.dot(self.ax), d.dot(self.az));
        Vec2::new(
            (u.abs() - self.half.x).max(0.0),
            (v.abs() - self.half.y).max(0.0),
        )
        .length()
    }
}

/// A wall to line with furniture: a point on it, the direction along it, its inward normal
/// and the stretch [s0, s1] worth furnishing.
#[derive(Debug, Clone, Copy)]
struct Wall {
    origin: Vec2,
    along: Vec2,
    inward: Vec2,
    span: (f32, f32),
}

impl Wall {
    /// The yaw that turns a piece's front (+Z) into the room.
    fn yaw(&self) -> f32 {
        self.inward.x.atan2(self.inward.y)
    }
}

/// The furniture placed so far, and what every new piece must keep clear of.
struct Layout<'a, 'h> {
    camera_from_room: Affine3A,
    hulls: &'a [BodyHulls<'h>],
    /// The room's extent: x in [xl, xr], z at least `back`.
    xl: f32,
    xr: f32,
    back: f32,
    /// The camera on the floor (room frame).
    eye: Vec2,
    taken: Vec<Footprint2>,
    shapes: Vec<Shape>,
    furniture: Vec<Furniture>,
}

/// Which piece to draw, from a weighted list.
fn pick(rng: &mut impl Rng, mix: &[(Furniture, f32)]) -> Furniture {
    let total: f32 = mix.iter().map(|m| m.1).sum();
    let mut x = rng.random::<f32>() * total;
    for &(k, w) in mix {
        if x < w {
            return k;
        }
        x -= w;
    }
    mix[mix.len() - 1].0
}

/// Along walls: storage, desks, seating, radiators and doors, as rooms are furnished.
const WALL_MIX: [(Furniture, f32); 13] = [
    (Furniture::Bookcase, 0.2),
    (Furniture::Cabinet, 0.15),
    (Furniture::Desk, 0.15),
    (Furniture::Radiator, 0.1),
    (Furniture::Door, 0.08),
    (Furniture::Sofa, 0.07),
    (Furniture::Plant, 0.05),
    (Furniture::CoatStand, 0.04),
    (Furniture::WallShelf, 0.04),
    (Furniture::Boxes, 0.04),
    (Furniture::Armchair, 0.04),
    (Furniture::Table, 0.03),
    (Furniture::FloorLamp, 0.03),
];

/// Standing free in the room.
const MIDDLE_MIX: [(Furniture, f32); 14] = [
    (Furniture::OfficeChair, 0.18),
    (Furniture::Chair, 0.12),
    (Furniture::Table, 0.1),
    (Furniture::Desk, 0.08),
    (Furniture::Plant, 0.08),
    (Furniture::Boxes, 0.08),
    (Furniture::CoatStand, 0.07),
    (Furniture::Armchair, 0.06),
    (Furniture::FloorLamp, 0.05),
    (Furniture::Bag, 0.05),
    (Furniture::Bin, 0.05),
    (Furniture::Sofa, 0.03),
    (Furniture::CoffeeTable, 0.04),
    (Furniture::Cabinet, 0.03),
];

/// Close to the camera and cut by the image edge.
const NEAR_MIX: [(Furniture, f32); 10] = [
    (Furniture::OfficeChair, 0.25),
    (Furniture::Chair, 0.15),
    (Furniture::Plant, 0.1),
    (Furniture::Boxes, 0.1),
    (Furniture::Desk, 0.1),
    (Furniture::Table, 0.1),
    (Furniture::CoatStand, 0.05),
    (Furniture::Armchair, 0.05),
    (Furniture::Bin, 0.05),
    (Furniture::Cabinet, 0.05),
];

/// Between the camera and a person, hiding part of them.
const FRONT_MIX: [(Furniture, f32); 9] = [
    (Furniture::Desk, 0.2),
    (Furniture::Table, 0.15),
    (Furniture::OfficeChair, 0.15),
    (Furniture::Chair, 0.1),
    (Furniture::Sofa, 0.1),
    (Furniture::Boxes, 0.1),
    (Furniture::Armchair, 0.08),
    (Furniture::CoffeeTable, 0.06),
    (Furniture::Cabinet, 0.06),
];

/// Where a person would stand in a frame with nobody in it: the things as tall as one.
const STAND_IN_MIX: [(Furniture, f32); 6] = [
    (Furniture::CoatStand, 0.25),
    (Furniture::Plant, 0.2),
    (Furniture::Boxes, 0.2),
    (Furniture::OfficeChair, 0.15),
    (Furniture::FloorLamp, 0.1),
    (Furniture::Chair, 0.1),
];

/// A tall plant or a tall stack of boxes, for the stand-in spot (redrawn a few times).
fn tall(kind: Furniture, rng: &mut impl Rng) -> Piece {
    let mut p = furniture::build(kind, rng);
    if matches!(kind, Furniture::Plant | Furniture::Boxes) {
        for _ in 0..6 {
            if p.bounds().1.y > 1.1 {
                break;
            }
            p = furniture::build(kind, rng);
        }
    }
    p
}

/// Whether a piece can be seen and is cheap to render: some part in front of the camera and
/// none reaching back across the camera plane. The renderer casts each shape over the pixels
/// its projection covers, and a shape that reaches the camera plane has no bounded
/// projection, so it is cast over the whole image (pieces beside the camera that ran behind it
/// cost four to five images of rays a frame); a piece wholly behind is never seen.
fn fits_before_camera(shapes: &[Shape]) -> bool {
    let mut seen = false;
    for s in shapes {
        let a = s.aabb();
        if a.max.z > 0.0 && a.min.z <= 0.05 {
            return false;
        }
        seen |= a.max.z > 0.0;
    }
    seen
}

impl Layout<'_, '_> {
    /// Puts `piece` at room pose `room_from_piece` if it stays in the room, clear of the
    /// camera, of the pieces placed (except `host`, the piece it belongs with) and of every
    /// body. Returns its index in `taken`.
    fn place(
        &mut self,
        piece: &Piece,
        room_from_piece: &Affine3A,
        host: Option<usize>,
    ) -> Option<usize> {
        let fp = Footprint2::of(piece, room_from_piece);
        let eps = 2e-3;
        if fp.corners().iter().any(|c| {
            // Backs may touch a wall (doors, radiators, shelves hang on it), never pass it.
            c.x < self.xl - eps || c.x > self.xr + eps || c.y < self.back - eps
        }) {
            return None;
        }
        // The camera stands free: nothing within 0.3 m of it on the floor.
        if fp.distance_to(self.eye) < 0.3 {
            return None;
        }
        if self
            .taken
            .iter()
            .enumerate()
            .any(|(k, t)| Some(k) != host && t.overlaps(&fp, 0.02))
        {
            return None;
        }
        let shapes = piece.shapes(&(self.camera_from_room * *room_from_piece));
        if !fits_before_camera(&shapes) {
            return None;
        }
        if shapes
            .iter()
            .any(|s| self.hulls.iter().any(|h| h.overlaps(s)))
        {
            return None;
        }
        self.shapes.extend(shapes);
        self.furniture.push(piece.kind);
        self.taken.push(fp);
        Some(self.taken.len() - 1)
    }

    /// Draws a piece of `kind` and tries it at the pose `pose` draws, up to `tries` times;
    /// then dresses its surfaces and gives desks and tables their chairs.
    fn put<R: Rng>(
        &mut self,
        kind: Furniture,
        tries: usize,
        rng: &mut R,
        mut pose: impl FnMut(&Piece, &mut R) -> Affine3A,
        build: fn(Furniture, &mut R) -> Piece,
    ) -> bool {
        for _ in 0..tries {
            let piece = build(kind, rng);
            let at = pose(&piece, rng);
            if let Some(k) = self.place(&piece, &at, None) {
                self.dress(&piece, &at, rng);
                self.seat(&piece, &at, k, rng);
                return true;
            }
        }
        false
    }

    /// Things on the piece's surfaces, each clear of the others and of every body.
    fn dress(&mut self, piece: &Piece, room_from_piece: &Affine3A, rng: &mut impl Rng) {
        for top in &piece.tops {
            if rng.random::<f32>() < 0.15 {
                // A bare surface now and then.
                continue;
            }
            let things = furniture::dress(piece.kind, rng);
            let mut on: Vec<Footprint2> = Vec::new();
            for thing in things {
                for _ in 0..6 {
                    let (lo, hi) = thing.bounds();
                    let half = Vec2::new(hi.x - lo.x, hi.z - lo.z) * 0.5;
                    // Screens and laptops face the front edge; the rest turn any way.
                    let facing = matches!(
                        thing.kind,
                        Furniture::Monitor | Furniture::Laptop | Furniture::DeskLamp
                    );
                    let yaw = if facing {
                        uniform(rng, (-0.4, 0.4))
                    } else {
                        uniform(rng, (-PI, PI))
                    };
                    let r = half.length();
                    if r > top.half.x.min(top.half.y) * 1.2 && !facing {
                        break;
                    }
                    let room_x = (top.half.x - r).max(0.0);
                    let room_z = (top.half.y - half.y).max(0.0);
                    let local = Vec3::new(
                        top.centre.x + uniform(rng, (-room_x, room_x)),
                        top.centre.y,
                        top.centre.z
                            + if facing {
                                uniform(rng, (-room_z, room_z * 0.2))
                            } else {
                                uniform(rng, (-room_z, room_z))
                            },
                    );
                    let at = *room_from_piece
                        * Affine3A::from_translation(local)
                        * Affine3A::from_rotation_y(yaw);
                    let fp = Footprint2::of(&thing, &at);
                    if on.iter().any(|o| o.overlaps(&fp, 0.01)) {
                        continue;
                    }
                    let shapes = thing.shapes(&(self.camera_from_room * at));
                    if !fits_before_camera(&shapes) {
                        break;
                    }
                    if shapes
                        .iter()
                        .any(|s| self.hulls.iter().any(|h| h.overlaps(s)))
                    {
                        continue;
                    }
                    self.shapes.extend(shapes);
                    self.furniture.push(thing.kind);
                    on.push(fp);
                    break;
                }
            }
        }
    }

    /// A desk gets a chair in front of it; a table one to four chairs around it.
    fn seat(&mut self, piece: &Piece, room_from_piece: &Affine3A, host: usize, rng: &mut impl Rng) {
        let (lo, hi) = piece.bounds();
        let spots: Vec<(Vec3, f32)> = match piece.kind {
            Furniture::Desk if rng.random::<f32>() < 0.8 => vec![(
                Vec3::new(
                    uniform(rng, (-0.3, 0.3)),
                    0.0,
                    hi.z + uniform(rng, (0.05, 0.45)),
                ),
                uniform(rng, (-0.8, 0.8)) + PI,
            )],
            Furniture::Table => {
                let all = [
                    (Vec3::new(0.0, 0.0, hi.z + 0.1), PI),
                    (Vec3::new(0.0, 0.0, lo.z - 0.1), 0.0),
                    (Vec3::new(hi.x + 0.1, 0.0, 0.0), -FRAC_PI_2),
                    (Vec3::new(lo.x - 0.1, 0.0, 0.0), FRAC_PI_2),
                ];
                let n = rng.random_range(0..=4);
                all.iter()
                    .take(n)
                    .map(|&(p, a)| (p, a + uniform(rng, (-0.5, 0.5))))
                    .collect()
            }
            _ => Vec::new(),
        };
        for (spot, yaw) in spots {
            let kind = if piece.kind == Furniture::Desk || rng.random::<f32>() < 0.3 {
                Furniture::OfficeChair
            } else {
                Furniture::Chair
            };
            let chair = furniture::build(kind, rng);
            // The chair's own front faces the table: its back toward the room.
            let at = *room_from_piece
                * Affine3A::from_translation(spot)
                * Affine3A::from_rotation_y(yaw + PI);
            self.place(&chair, &at, Some(host));
        }
    }

    /// Lines `wall` with pieces side by side, backs to the wall, with gaps between, over a
    /// drawn share of its length; then hangs pictures and boards on it.
    fn line(&mut self, wall: Wall, fill: f32, decor: u32, rng: &mut impl Rng) {
        let yaw = wall.yaw();
        let turn = Affine3A::from_rotation_y(yaw);
        let len = wall.span.1 - wall.span.0;
        let mut s = wall.span.0 + uniform(rng, (0.0, 0.5));
        let mut used = 0.0;
        let at = |piece: &Piece, s: f32, gap: f32| {
            let (lo, _) = piece.bounds();
            let p = wall.origin + wall.along * (s - lo.x) + wall.inward * (gap - lo.z);
            Affine3A::from_translation(Vec3::new(p.x, 0.0, p.y)) * turn
        };
        while s < wall.span.1 && used < fill * len {
            let kind = pick(rng, &WALL_MIX);
            let piece = furniture::build(kind, rng);
            let (lo, hi) = piece.bounds();
            let w = hi.x - lo.x;
            if s + w > wall.span.1 {
                break;
            }
            let flat = matches!(
                kind,
                Furniture::Door | Furniture::Radiator | Furniture::WallShelf
            );
            let gap = if flat { 0.0 } else { uniform(rng, (0.0, 0.05)) };
            let pose = at(&piece, s, gap);
            if let Some(k) = self.place(&piece, &pose, None) {
                self.dress(&piece, &pose, rng);
                self.seat(&piece, &pose, k, rng);
                used += w;
                s += w + if rng.random::<f32>() < 0.5 {
                    uniform(rng, (0.0, 0.1))
                } else {
                    uniform(rng, (0.2, 1.2))
                };
            } else {
                s += 0.3;
            }
        }
        for _ in 0..decor {
            let kind = if rng.random::<f32>() < 0.7 {
                Furniture::Picture
            } else {
                Furniture::Whiteboard
            };
            let piece = furniture::build(kind, rng);
            for _ in 0..5 {
                let s = uniform(rng, wall.span);
                let pose = at(&piece, s, 0.0);
                if self.place(&piece, &pose, None).is_some() {
                    break;
                }
            }
        }
    }
}

/// Builds the room around the placed people (vertices in the camera frame) and furnishes it:
/// furniture along the walls and in the middle, things on every surface, pieces near the
/// camera cut by the image edge and between the camera and the person. Nothing overlaps a body
/// (parry3d against the per-bone hulls). In a frame with nobody in it, `people` holds the
/// body that was placed to aim the camera but is not rendered, and `hulls` is empty: a
/// person-sized thing often stands where the person would have.
#[allow(clippy::too_many_arguments)]
pub(super) fn furnish(
    room: &RoomDef,
    mount: &Mounted,
    people: &[&[Vec3]],
    hulls: &[BodyHulls],
    stand_in: bool,
    cam: &Camera,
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

    let person = (blo + bhi) * 0.5;
    let eye = Vec2::new(cam_r.x, cam_r.z);
    let mut lay = Layout {
        camera_from_room,
        hulls,
        xl,
        xr,
        back,
        eye,
        taken: Vec::new(),
        shapes: Vec::new(),
        furniture: Vec::new(),
    };
    // The camera's heading on the floor and its half field of view across the image.
    let ahead = room_from_camera.transform_vector3(Vec3::Z);
    let heading = ahead.x.atan2(-ahead.z);
    let half_fov = (cam.cx as f32 / cam.fx as f32).atan();
    let floor_at = |d: f32, az: f32| eye + Vec2::new(d * az.sin(), -d * az.cos());
    let on_floor = |p: Vec2, yaw: f32| {
        Affine3A::from_translation(Vec3::new(p.x, 0.0, p.y)) * Affine3A::from_rotation_y(yaw)
    };

    // Where nobody stands, something person-sized often does (the hard negatives).
    if stand_in && rng.random::<f32>() < 0.7 {
        let kind = pick(rng, &STAND_IN_MIX);
        lay.put(
            kind,
            6,
            rng,
            |_, r| {
                let j = Vec2::new(uniform(r, (-0.25, 0.25)), uniform(r, (-0.25, 0.25)));
                on_floor(Vec2::new(person.x, person.z) + j, uniform(r, (-PI, PI)))
            },
            tall,
        );
    }

    // Between the camera and the person, hiding part of them.
    if rng.random::<f32>() < room.front_share {
        let kind = pick(rng, &FRONT_MIX);
        let to = Vec2::new(person.x, person.z) - eye;
        let (d, az) = (to.length(), to.x.atan2(-to.y));
        if d > 1.3 {
            lay.put(
                kind,
                12,
                rng,
                |_, r| {
                    let dd = (d - uniform(r, (0.45, 1.1))).max(0.6);
                    let p = floor_at(dd, az + uniform(r, (-0.3, 0.3)) / dd);
                    // Turned roughly across the line of sight, or any way.
                    on_floor(
                        p,
                        heading
                            + uniform(r, (-0.6, 0.6))
                            + if r.random::<bool>() { 0.0 } else { PI },
                    )
                },
                furniture::build,
            );
        }
    }

    // Close to the camera at the side of the image, so the image edge cuts it.
    if rng.random::<f32>() < room.near_camera_share {
        let kind = pick(rng, &NEAR_MIX);
        lay.put(
            kind,
            12,
            rng,
            |_, r| {
                let side = if r.random::<bool>() { 1.0 } else { -1.0 };
                let az = heading + side * uniform(r, (0.75, 1.25)) * half_fov;
                on_floor(floor_at(uniform(r, (0.5, 1.5)), az), uniform(r, (-PI, PI)))
            },
            furniture::build,
        );
    }

    // Along the walls: the back wall, and the side walls where there are any.
    let span = |a: f32, b: f32| (a.max(-6.0), b.min(6.0));
    let fill = uniform(rng, room.wall_fill);
    let (d0, d1) = room.decor_count;
    let decor = |rng: &mut _| {
        if d1 > 0 {
            Rng::random_range(rng, d0..=d1)
        } else {
            0
        }
    };
    let d = decor(rng);
    lay.line(
        Wall {
            origin: Vec2::new(0.0, back),
            along: Vec2::X,
            inward: Vec2::Y,
            span: span(xl.max(cam_r.x - 6.0), xr.min(cam_r.x + 6.0)),
        },
        fill,
        d,
        rng,
    );
    if sides {
        let reach = (back, cam_r.z + 1.0);
        // Left wall (x = xl, room to +x) runs toward −z along its piece x axis.
        let d = decor(rng);
        lay.line(
            Wall {
                origin: Vec2::new(xl, 0.0),
                along: Vec2::NEG_Y,
                inward: Vec2::X,
                span: span(-reach.1, -reach.0),
            },
            fill,
            d,
            rng,
        );
        let d = decor(rng);
        lay.line(
            Wall {
                origin: Vec2::new(xr, 0.0),
                along: Vec2::Y,
                inward: Vec2::NEG_X,
                span: span(reach.0, reach.1),
            },
            fill,
            d,
            rng,
        );
    }

    // In the middle of the room: near the person or anywhere the camera sees.
    let count = if room.furniture_count.1 > 0 {
        rng.random_range(room.furniture_count.0..=room.furniture_count.1)
    } else {
        0
    };
    let depth = (eye.y - back).max(0.8);
    for _ in 0..count {
        let kind = pick(rng, &MIDDLE_MIX);
        let near = rng.random::<f32>() < room.near_share;
        lay.put(
            kind,
            8,
            rng,
            |_, r| {
                let p = if near {
                    let a = uniform(r, (-PI, PI));
                    let rr = uniform(r, (0.3, 1.5));
                    Vec2::new(person.x + rr * a.cos(), person.z + rr * a.sin())
                } else {
                    let az = heading + uniform(r, (-1.1, 1.1)) * half_fov;
                    floor_at(uniform(r, (0.8, depth * 1.3)), az)
                };
                on_floor(p, uniform(r, (-PI, PI)))
            },
            furniture::build,
        );
    }

    Furnished {
        planes,
        shapes: lay.shapes,
        furniture: lay.furniture,
    }
}
