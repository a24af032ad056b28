//! Things fixed to a wall: doors (frame and leaf, shut, ajar or open), radiators, pictures and
//! whiteboards. The wall is the plane z = 0 of the piece's frame, the room at z > 0.
//! See docs/furniture.md.

use glam::{Affine3A, Vec3};
use rand::Rng;

use super::{chance, u, Furniture, Part, Piece};

/// How far a door stands open.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Opening {
    Shut,
    /// 8–35°.
    Ajar(f32),
    /// 60–100°.
    Open(f32),
}

/// A door in a wall: the frame (two jambs and a head standing proud of the wall) and the leaf
/// on its hinges with a lever handle, shut, ajar or open into the room.
pub fn door(rng: &mut impl Rng) -> Piece {
    let opening = match rng.random_range(0..10) {
        0..=2 => Opening::Shut,
        3..=6 => Opening::Ajar(u(rng, 8.0, 35.0)),
        _ => Opening::Open(u(rng, 60.0, 100.0)),
    };
    door_with(rng, opening)
}

pub fn door_with(rng: &mut impl Rng, opening: Opening) -> Piece {
    let mut p = Piece::new(Furniture::Door);
    // DIN 18101: leaves 735–1110 mm wide (860 most common), 1985–2110 mm high, about 40 mm
    // thick; lever handles 1050 mm above the floor. Architraves 50–90 mm wide, 10–25 mm proud.
    let w = u(rng, 0.76, 0.96);
    let h = u(rng, 1.98, 2.11);
    let jamb = u(rng, 0.05, 0.09);
    let proud = u(rng, 0.01, 0.025);
    let t = 0.04;
    for s in [-1.0f32, 1.0] {
        p.add(
            "jamb",
            Part::slab(
                s * (w * 0.5 + jamb * 0.5),
                0.0,
                proud * 0.5,
                Vec3::new(jamb * 0.5, (h + jamb) * 0.5, proud * 0.5),
            ),
        );
    }
    p.add(
        "head",
        Part::slab(
            0.0,
            h,
            proud * 0.5,
            Vec3::new(w * 0.5 + jamb, jamb * 0.5, proud * 0.5),
        ),
    );
    let angle = match opening {
        Opening::Shut => 0.0,
        Opening::Ajar(a) | Opening::Open(a) => a.to_radians(),
    };
    // Hinged on one side at its room face, so the leaf swings into the room.
    let side = if chance(rng, 0.5) { 1.0 } else { -1.0 };
    let hinge = Vec3::new(side * w * 0.5, 0.0, t + 0.002);
    let swing = Affine3A::from_translation(hinge)
        * Affine3A::from_rotation_y(side * angle)
        * Affine3A::from_translation(-hinge);
    let mut leaf = Piece::new(Furniture::Door);
    leaf.add(
        "leaf",
        Part::slab(
            0.0,
            0.005,
            t * 0.5 + 0.002,
            Vec3::new(w * 0.5 - 0.003, (h - 0.01) * 0.5, t * 0.5),
        ),
    );
    let hx = -side * (w * 0.5 - 0.07);
    leaf.add(
        "handle",
        Part::rod(
            Vec3::new(hx, 1.05, t + 0.002),
            Vec3::new(hx, 1.05, t + 0.06),
            0.01,
        ),
    );
    leaf.add(
        "handle",
        Part::rod(
            Vec3::new(hx, 1.05, t + 0.06),
            Vec3::new(hx + side * 0.12, 1.05, t + 0.06),
            0.01,
        ),
    );
    p.parts.extend(leaf.moved(&swing).parts);
    p
}

/// A panel radiator (EN 442 types 10–33: one to three panels, 60–160 mm deep) or a column
/// radiator, 300–900 mm high, on brackets 30–50 mm off the wall and 100–150 mm above the floor.
pub fn radiator(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Radiator);
    let h = u(rng, 0.3, 0.9);
    let y0 = u(rng, 0.10, 0.15);
    let off = u(rng, 0.03, 0.05);
    if chance(rng, 0.7) {
        let len = u(rng, 0.4, 2.0);
        let panels = rng.random_range(1..=3);
        let depth = [0.06, 0.10, 0.16][panels - 1] * u(rng, 0.9, 1.05);
        p.add(
            "panel",
            Part::slab(
                0.0,
                y0,
                off + depth * 0.5,
                Vec3::new(len * 0.5, h * 0.5, depth * 0.5),
            ),
        );
        if chance(rng, 0.6) {
            // The grille on top, set in a little.
            p.add(
                "grille",
                Part::slab(
                    0.0,
                    y0 + h,
                    off + depth * 0.5,
                    Vec3::new(len * 0.5 - 0.01, 0.004, depth * 0.5 - 0.005),
                ),
            );
        }
        p.add(
            "valve",
            Part::rod(
                Vec3::new(len * 0.5 - 0.05, y0 + h, off + depth * 0.5),
                Vec3::new(len * 0.5 - 0.05, y0 + h + 0.09, off + depth * 0.5),
                0.025,
            ),
        );
    } else {
        // Columns 45–60 mm apart, up to a metre long.
        let pitch = u(rng, 0.045, 0.06);
        let n = rng.random_range(6..=20);
        let len = pitch * n as f32;
        let depth = u(rng, 0.06, 0.14);
        for k in 0..n {
            let x = -len * 0.5 + pitch * (k as f32 + 0.5);
            p.add(
                "column",
                Part::slab(
                    x,
                    y0,
                    off + depth * 0.5,
                    Vec3::new(pitch * 0.35, h * 0.5, depth * 0.5),
                ),
            );
        }
        for y in [y0 + 0.03, y0 + h - 0.03] {
            p.add(
                "header",
                Part::rod(
                    Vec3::new(-len * 0.5, y, off + depth * 0.5),
                    Vec3::new(len * 0.5, y, off + depth * 0.5),
                    0.02,
                ),
            );
        }
    }
    let (lo, hi) = p.bounds();
    for s in [-1.0f32, 1.0] {
        p.add(
            "bracket",
            Part::slab(
                s * (hi.x - lo.x) * 0.3,
                y0 + h * 0.6,
                off * 0.5,
                Vec3::new(0.015, 0.03, off * 0.5),
            ),
        );
    }
    p
}

/// A framed picture, 0.2–1.0 m wide, its centre at 1.3–1.7 m (gallery hanging puts it near
/// 1.45–1.55 m), 15–45 mm off the wall.
pub fn picture(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Picture);
    let (w, h) = (u(rng, 0.2, 1.0), u(rng, 0.2, 0.8));
    let c = u(rng, 1.3, 1.7).max(h * 0.5 + 0.9);
    let d = u(rng, 0.015, 0.045);
    let fw = u(rng, 0.015, 0.06).min(w * 0.2);
    p.add(
        "canvas",
        Part::block(
            Vec3::new(0.0, c, d * 0.3),
            Vec3::new(w * 0.5, h * 0.5, d * 0.3),
        ),
    );
    for s in [-1.0f32, 1.0] {
        p.add(
            "frame",
            Part::block(
                Vec3::new(s * (w * 0.5 - fw * 0.5), c, d * 0.5),
                Vec3::new(fw * 0.5, h * 0.5, d * 0.5),
            ),
        );
        p.add(
            "frame",
            Part::block(
                Vec3::new(0.0, c + s * (h * 0.5 - fw * 0.5), d * 0.5),
                Vec3::new(w * 0.5, fw * 0.5, d * 0.5),
            ),
        );
    }
    p
}

/// A whiteboard or pin board (common sizes 0.9 × 0.6 to 2.4 × 1.2 m), its lower edge at
/// 0.8–1.0 m, 15–20 mm thick, with a pen tray along the bottom.
pub fn whiteboard(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Whiteboard);
    let sizes = [(0.9, 0.6), (1.2, 0.9), (1.5, 1.0), (1.8, 1.2), (2.4, 1.2)];
    let (w, h) = sizes[rng.random_range(0..sizes.len())];
    let y0 = u(rng, 0.8, 1.0);
    let t = u(rng, 0.015, 0.02);
    p.add(
        "board",
        Part::slab(0.0, y0, t * 0.5, Vec3::new(w * 0.5, h * 0.5, t * 0.5)),
    );
    p.add(
        "tray",
        Part::slab(0.0, y0 - 0.03, 0.04, Vec3::new(w * 0.4, 0.015, 0.04)),
    );
    p
}

#[cfg(test)]
mod tests {
    use super::super::tests::{draws, top_y};
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn doors_have_a_frame_and_a_leaf_that_swings_into_the_room() {
        for p in draws(door) {
            assert_eq!(p.count("jamb"), 2);
            assert_eq!(p.count("head"), 1);
            assert_eq!(p.count("leaf"), 1);
            let leaf = p.bounds_of("leaf").unwrap();
            assert!((1.95..2.12).contains(&leaf.1.y), "leaf {}", leaf.1.y);
            assert!(leaf.0.z >= -1e-3, "the leaf stays in the room: {leaf:?}");
            let handle = p.bounds_of("handle").unwrap();
            assert!((1.0..1.1).contains(&(0.5 * (handle.0.y + handle.1.y))));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let shut = door_with(&mut rng, Opening::Shut)
            .bounds_of("leaf")
            .unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let open = door_with(&mut rng, Opening::Open(90.0))
            .bounds_of("leaf")
            .unwrap();
        assert!(shut.1.z < 0.05 && open.1.z > 0.7, "{shut:?} {open:?}");
    }

    #[test]
    fn radiators_pictures_and_boards_hang_at_their_heights() {
        for p in draws(radiator) {
            let (lo, hi) = p.bounds();
            assert!(lo.y >= 0.09 && hi.y <= 1.15, "{lo} {hi}");
            assert!(hi.z <= 0.22 && lo.z >= -1e-4, "depth {}", hi.z);
        }
        for p in draws(picture) {
            let (lo, hi) = p.bounds();
            let c = 0.5 * (lo.y + hi.y);
            assert!((1.3..=1.75).contains(&c), "{c}");
            assert!(hi.z <= 0.05);
        }
        for p in draws(whiteboard) {
            let y0 = p.bounds_of("board").unwrap().0.y;
            assert!((0.8..=1.0).contains(&y0));
            assert!(top_y(&p, "board") <= 2.21);
        }
    }
}
