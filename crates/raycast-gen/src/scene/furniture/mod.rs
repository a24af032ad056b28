//! Procedural furniture and clutter at real sizes, built from the analytic primitives of
//! `shapes` (boxes, cone frusta, spheres) so that no mesh and no licence is involved. Every
//! builder draws its sizes from the ranges written beside it (and in docs/furniture.md, with
//! where each range comes from) and returns a [`Piece`] in its own frame: Y up, the floor (or,
//! for things on a surface, that surface) at y = 0, its front toward +Z and its back at the
//! smallest z, so that a piece put against a wall turns its front into the room.
//!
//! Parts carry a role name ("leg", "seat", "book", ...) so tests can check a piece's make-up
//! and heights; the renderer sees only the shapes. Everything is class 0 (background).

pub mod fixtures;
pub mod floor;
pub mod seating;
pub mod standing;
pub mod storage;
pub mod tables;

use glam::{Affine3A, Quat, Vec2, Vec3};
use rand::Rng;

use super::shapes::Shape;

/// Which piece of furniture or clutter, for statistics and tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Furniture {
    OfficeChair,
    Chair,
    Desk,
    Table,
    CoffeeTable,
    Monitor,
    Laptop,
    DeskLamp,
    /// Keyboards, mugs, bottles, book piles, papers: the small things on a surface.
    Small,
    Bookcase,
    WallShelf,
    Cabinet,
    Sofa,
    Armchair,
    Door,
    Radiator,
    CoatStand,
    FloorLamp,
    Plant,
    Boxes,
    Bag,
    Bin,
    Picture,
    Whiteboard,
}

impl Furniture {
    /// Pieces about as tall and narrow as a standing person: the hard negatives.
    pub fn person_sized(self) -> bool {
        matches!(
            self,
            Furniture::CoatStand | Furniture::Plant | Furniture::Door | Furniture::Boxes
        )
    }
}

/// One solid of a piece, in the piece's frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Part {
    /// A box centred on `centre`, turned by `rot`, with half extents `half`.
    Block {
        centre: Vec3,
        rot: Quat,
        half: Vec3,
    },
    /// A cone frustum (a cylinder when r0 = r1) from `a` (radius r0) to `b` (radius r1).
    Rod {
        a: Vec3,
        b: Vec3,
        r0: f32,
        r1: f32,
    },
    Ball {
        centre: Vec3,
        radius: f32,
    },
}

impl Part {
    pub fn block(centre: Vec3, half: Vec3) -> Self {
        Part::Block {
            centre,
            rot: Quat::IDENTITY,
            half,
        }
    }

    /// An upright box standing on `y0` (its bottom face there).
    pub fn slab(x: f32, y0: f32, z: f32, half: Vec3) -> Self {
        Part::block(Vec3::new(x, y0 + half.y, z), half)
    }

    pub fn turned_block(centre: Vec3, rot: Quat, half: Vec3) -> Self {
        Part::Block { centre, rot, half }
    }

    pub fn rod(a: Vec3, b: Vec3, r: f32) -> Self {
        Part::Rod { a, b, r0: r, r1: r }
    }

    pub fn ball(centre: Vec3, radius: f32) -> Self {
        Part::Ball { centre, radius }
    }

    /// The part moved by the rigid transform `a` (rotation `q` = a's rotation).
    pub fn moved(&self, a: &Affine3A, q: Quat) -> Part {
        match self {
            Part::Block { centre, rot, half } => Part::Block {
                centre: a.transform_point3(*centre),
                rot: (q * *rot).normalize(),
                half: *half,
            },
            Part::Rod { a: p, b, r0, r1 } => Part::Rod {
                a: a.transform_point3(*p),
                b: a.transform_point3(*b),
                r0: *r0,
                r1: *r1,
            },
            Part::Ball { centre, radius } => Part::Ball {
                centre: a.transform_point3(*centre),
                radius: *radius,
            },
        }
    }

    /// The renderer's shape of this part seen through `camera_from_piece` (rigid).
    pub fn shape(&self, camera_from_piece: &Affine3A, q: Quat) -> Shape {
        match self.moved(camera_from_piece, q) {
            Part::Block { centre, rot, half } => Shape::cuboid(centre, rot, half),
            Part::Rod { a, b, r0, r1 } => {
                let d = b - a;
                let len = d.length().max(1e-4);
                let rot = Quat::from_rotation_arc(Vec3::Z, d / len);
                Shape::cone((a + b) * 0.5, rot, r0, r1, len)
            }
            Part::Ball { centre, radius } => Shape::sphere(centre, radius),
        }
    }

    /// Axis-aligned bounds in the piece's frame.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        match self {
            Part::Block { centre, rot, half } => {
                let mut lo = Vec3::splat(f32::INFINITY);
                let mut hi = Vec3::splat(f32::NEG_INFINITY);
                for i in 0..8 {
                    let s = Vec3::new(
                        if i & 1 == 0 { -1.0 } else { 1.0 },
                        if i & 2 == 0 { -1.0 } else { 1.0 },
                        if i & 4 == 0 { -1.0 } else { 1.0 },
                    );
                    let p = *centre + *rot * (*half * s);
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
                (lo, hi)
            }
            Part::Rod { a, b, r0, r1 } => {
                // Each end is a disc; along axis i it reaches r·sqrt(1 − n_i²).
                let n = (*b - *a).normalize_or_zero();
                let e = (Vec3::ONE - n * n).max(Vec3::ZERO);
                let e = Vec3::new(e.x.sqrt(), e.y.sqrt(), e.z.sqrt());
                let (ea, eb) = (e * *r0, e * *r1);
                ((*a - ea).min(*b - eb), (*a + ea).max(*b + eb))
            }
            Part::Ball { centre, radius } => (*centre - *radius, *centre + *radius),
        }
    }
}

/// A surface other things can stand on, in the piece's frame: the centre of its top face and
/// its half extents along x and z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Top {
    pub centre: Vec3,
    pub half: Vec2,
}

/// One piece of furniture: its parts with their roles, and the surfaces on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    pub kind: Furniture,
    pub parts: Vec<(&'static str, Part)>,
    pub tops: Vec<Top>,
}

impl Piece {
    pub fn new(kind: Furniture) -> Self {
        Self {
            kind,
            parts: Vec::new(),
            tops: Vec::new(),
        }
    }

    pub fn add(&mut self, role: &'static str, part: Part) {
        self.parts.push((role, part));
    }

    /// The parts with one role.
    pub fn named<'a>(&'a self, role: &'a str) -> impl Iterator<Item = &'a Part> + 'a {
        self.parts
            .iter()
            .filter(move |(r, _)| *r == role)
            .map(|(_, p)| p)
    }

    pub fn count(&self, role: &str) -> usize {
        self.named(role).count()
    }

    /// Bounds of the parts with `role` (of all parts for ""), or None if there are none.
    pub fn bounds_of(&self, role: &str) -> Option<(Vec3, Vec3)> {
        self.parts
            .iter()
            .filter(|(r, _)| role.is_empty() || *r == role)
            .map(|(_, p)| p.bounds())
            .reduce(|(l, h), (a, b)| (l.min(a), h.max(b)))
    }

    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.bounds_of("").unwrap_or((Vec3::ZERO, Vec3::ZERO))
    }

    /// The same piece moved by the rigid transform `a` (for things put together, such as a
    /// chair pushed under a desk, or a piece turned within its own frame).
    pub fn moved(mut self, a: &Affine3A) -> Self {
        let q = rotation_of(a);
        for (_, p) in &mut self.parts {
            *p = p.moved(a, q);
        }
        for t in &mut self.tops {
            t.centre = a.transform_point3(t.centre);
        }
        self
    }

    /// Every part as a renderer shape, seen through `camera_from_piece` (rigid).
    pub fn shapes(&self, camera_from_piece: &Affine3A) -> Vec<Shape> {
        let q = rotation_of(camera_from_piece);
        self.parts
            .iter()
            .map(|(_, p)| p.shape(camera_from_piece, q))
            .collect()
    }
}

/// Lifts a floor piece whose tilted parts dip below the floor back onto it.
pub(crate) fn on_floor(p: Piece) -> Piece {
    let lo = p.bounds().0.y;
    if lo < 0.0 {
        p.moved(&Affine3A::from_translation(Vec3::Y * -lo))
    } else {
        p
    }
}

/// The rotation of a rigid transform.
pub fn rotation_of(a: &Affine3A) -> Quat {
    Quat::from_mat3a(&a.matrix3).normalize()
}

/// A draw from [lo, hi].
pub(crate) fn u(rng: &mut impl Rng, lo: f32, hi: f32) -> f32 {
    super::uniform(rng, (lo, hi))
}

/// True with probability `p`.
pub(crate) fn chance(rng: &mut impl Rng, p: f32) -> bool {
    rng.random::<f32>() < p
}

/// Draws a piece of `kind` (its own sizes and make-up).
pub fn build(kind: Furniture, rng: &mut impl Rng) -> Piece {
    match kind {
        Furniture::OfficeChair => seating::office_chair(rng),
        Furniture::Chair => seating::chair(rng),
        Furniture::Sofa => seating::sofa(rng),
        Furniture::Armchair => seating::armchair(rng),
        Furniture::Desk => tables::desk(rng),
        Furniture::Table => tables::table(rng),
        Furniture::CoffeeTable => tables::coffee_table(rng),
        Furniture::Monitor => tables::monitor(rng),
        Furniture::Laptop => tables::laptop(rng),
        Furniture::DeskLamp => tables::desk_lamp(rng),
        Furniture::Small => tables::small(rng),
        Furniture::Bookcase => storage::bookcase(rng),
        Furniture::WallShelf => storage::wall_shelf(rng),
        Furniture::Cabinet => storage::cabinet(rng),
        Furniture::Door => fixtures::door(rng),
        Furniture::Radiator => fixtures::radiator(rng),
        Furniture::Picture => fixtures::picture(rng),
        Furniture::Whiteboard => fixtures::whiteboard(rng),
        Furniture::CoatStand => standing::coat_stand(rng),
        Furniture::FloorLamp => standing::floor_lamp(rng),
        Furniture::Plant => standing::plant(rng),
        Furniture::Boxes => floor::boxes(rng),
        Furniture::Bag => floor::bag(rng),
        Furniture::Bin => floor::bin(rng),
    }
}

/// Every kind, for tests and previews.
pub const ALL: [Furniture; 24] = [
    Furniture::OfficeChair,
    Furniture::Chair,
    Furniture::Desk,
    Furniture::Table,
    Furniture::CoffeeTable,
    Furniture::Monitor,
    Furniture::Laptop,
    Furniture::DeskLamp,
    Furniture::Small,
    Furniture::Bookcase,
    Furniture::WallShelf,
    Furniture::Cabinet,
    Furniture::Sofa,
    Furniture::Armchair,
    Furniture::Door,
    Furniture::Radiator,
    Furniture::CoatStand,
    Furniture::FloorLamp,
    Furniture::Plant,
    Furniture::Boxes,
    Furniture::Bag,
    Furniture::Bin,
    Furniture::Picture,
    Furniture::Whiteboard,
];

/// Things a surface carries: drawn for a desk, a table or a low cabinet by its kind.
pub fn dress(top_of: Furniture, rng: &mut impl Rng) -> Vec<Piece> {
    let mut out = Vec::new();
    match top_of {
        Furniture::Desk => {
            // Office desks: a screen or two with a keyboard, or a laptop; often a lamp.
            if chance(rng, 0.7) {
                let n = if chance(rng, 0.3) { 2 } else { 1 };
                for _ in 0..n {
                    out.push(tables::monitor(rng));
                }
                out.push(tables::keyboard(rng));
            } else {
                out.push(tables::laptop(rng));
            }
            if chance(rng, 0.35) {
                out.push(tables::desk_lamp(rng));
            }
            if chance(rng, 0.25) {
                out.push(standing::small_plant(rng));
            }
            for _ in 0..rng.random_range(0..4) {
                out.push(tables::small(rng));
            }
        }
        Furniture::Table | Furniture::CoffeeTable => {
            if chance(rng, 0.3) {
                out.push(tables::laptop(rng));
            }
            if chance(rng, 0.2) {
                out.push(standing::small_plant(rng));
            }
            for _ in 0..rng.random_range(0..5) {
                out.push(tables::small(rng));
            }
        }
        _ => {
            // Sideboards and low cabinets: a lamp, a plant, books, boxes.
            if chance(rng, 0.3) {
                out.push(tables::desk_lamp(rng));
            }
            if chance(rng, 0.35) {
                out.push(standing::small_plant(rng));
            }
            for _ in 0..rng.random_range(0..4) {
                out.push(tables::small(rng));
            }
        }
    }
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Many draws of one builder.
    pub fn draws(f: fn(&mut ChaCha8Rng) -> Piece) -> Vec<Piece> {
        (0..200)
            .map(|s| f(&mut ChaCha8Rng::seed_from_u64(s)))
            .collect()
    }

    pub fn top_y(p: &Piece, role: &str) -> f32 {
        p.bounds_of(role).unwrap_or_else(|| panic!("no {role}")).1.y
    }

    pub fn bottom_y(p: &Piece, role: &str) -> f32 {
        p.bounds_of(role).unwrap_or_else(|| panic!("no {role}")).0.y
    }

    #[test]
    fn every_kind_stands_on_its_floor_and_gives_finite_shapes() {
        for kind in ALL {
            for s in 0..50 {
                let p = build(kind, &mut ChaCha8Rng::seed_from_u64(s));
                assert_eq!(p.kind, kind);
                assert!(!p.parts.is_empty(), "{kind:?}");
                let (lo, hi) = p.bounds();
                assert!(lo.is_finite() && hi.is_finite(), "{kind:?}");
                // Nothing below the floor (wall things hang above it).
                assert!(lo.y >= -1e-4, "{kind:?} seed {s}: below the floor at {lo}");
                assert!(hi.y > 0.0, "{kind:?}");
                for sh in p.shapes(&Affine3A::from_translation(Vec3::new(0.0, 0.0, 3.0))) {
                    let a = sh.aabb();
                    assert!(Vec3::from(a.min).is_finite() && Vec3::from(a.max).is_finite());
                }
            }
        }
    }

    #[test]
    fn pieces_move_rigidly() {
        let p = seating::office_chair(&mut ChaCha8Rng::seed_from_u64(1));
        let a = Affine3A::from_rotation_translation(
            Quat::from_rotation_y(1.0),
            Vec3::new(1.0, 0.0, -2.0),
        );
        let m = p.clone().moved(&a);
        let h0 = p.bounds().1.y - p.bounds().0.y;
        let h1 = m.bounds().1.y - m.bounds().0.y;
        assert!((h0 - h1).abs() < 1e-4);
        assert_eq!(m.count("leg"), 5);
    }

    #[test]
    fn surfaces_get_things_that_fit_a_desk() {
        for s in 0..50 {
            let mut rng = ChaCha8Rng::seed_from_u64(s);
            let things = dress(Furniture::Desk, &mut rng);
            assert!(!things.is_empty());
            for t in things {
                let (lo, hi) = t.bounds();
                assert!(lo.y >= -1e-4 && hi.y < 0.9, "{:?} {lo} {hi}", t.kind);
            }
        }
    }
}
