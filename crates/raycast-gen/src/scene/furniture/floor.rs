//! Things on the floor: stacked cardboard boxes, bags and bins. See docs/furniture.md.

use glam::{Quat, Vec3};
use rand::Rng;

use super::{chance, on_floor, u, Furniture, Part, Piece};

/// One to five cardboard boxes stacked, each a little off and turned (sizes of common moving
/// and archive boxes: 400 × 330 × 260 to 650 × 450 × 450 mm); a stack of four or five is as tall
/// as a person.
pub fn boxes(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Boxes);
    let sizes = [
        Vec3::new(0.40, 0.26, 0.33),
        Vec3::new(0.50, 0.30, 0.35),
        Vec3::new(0.60, 0.40, 0.40),
        Vec3::new(0.65, 0.45, 0.45),
        Vec3::new(0.35, 0.35, 0.35),
    ];
    let n = match rng.random_range(0..10) {
        0..=3 => 1,
        4..=5 => 2,
        6 => 3,
        7..=8 => 4,
        _ => 5,
    };
    let mut y = 0.0;
    let mut prev = Vec3::splat(1.0);
    for k in 0..n {
        let mut s = sizes[rng.random_range(0..sizes.len())] * u(rng, 0.9, 1.1);
        // Smaller on top of larger, as stacks are built.
        s = s.min(prev);
        prev = s;
        let yaw = u(rng, -0.25, 0.25);
        let off = if k == 0 {
            Vec3::ZERO
        } else {
            Vec3::new(u(rng, -0.05, 0.05), 0.0, u(rng, -0.05, 0.05))
        };
        p.add(
            "box",
            Part::turned_block(
                off + Vec3::Y * (y + s.y * 0.5),
                Quat::from_rotation_y(yaw),
                s * 0.5,
            ),
        );
        y += s.y;
        if k == n - 1 && chance(rng, 0.25) {
            // Flaps standing open on the top box.
            for side in [-1.0f32, 1.0] {
                let q = Quat::from_rotation_y(yaw) * Quat::from_rotation_z(side * u(rng, 0.3, 1.2));
                let hinge =
                    off + Vec3::Y * y + Quat::from_rotation_y(yaw) * Vec3::X * (side * s.x * 0.5);
                p.add(
                    "flap",
                    Part::turned_block(
                        hinge + q * Vec3::new(side * s.x * 0.25, 0.0, 0.0),
                        q,
                        Vec3::new(s.x * 0.25, 0.002, s.z * 0.5),
                    ),
                );
            }
        }
    }
    p
}

/// A bag: a backpack standing up (300 × 450 × 200 mm), a tote, or a sports holdall lying down.
pub fn bag(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Bag);
    match rng.random_range(0..3) {
        0 => {
            let (w, h, d) = (u(rng, 0.28, 0.34), u(rng, 0.40, 0.50), u(rng, 0.15, 0.25));
            let lean = Quat::from_rotation_x(u(rng, -0.25, 0.05));
            p.add(
                "body",
                Part::turned_block(
                    lean * Vec3::Y * (h * 0.45),
                    lean,
                    Vec3::new(w * 0.5, h * 0.45, d * 0.5),
                ),
            );
            p.add(
                "body",
                Part::rod(
                    lean * Vec3::new(-w * 0.4, h * 0.9, 0.0),
                    lean * Vec3::new(w * 0.4, h * 0.9, 0.0),
                    d * 0.45,
                ),
            );
            p.add(
                "pocket",
                Part::turned_block(
                    lean * Vec3::new(0.0, h * 0.25, d * 0.5 + 0.03),
                    lean,
                    Vec3::new(w * 0.35, h * 0.18, 0.035),
                ),
            );
        }
        1 => {
            let (w, h, d) = (u(rng, 0.3, 0.45), u(rng, 0.25, 0.4), u(rng, 0.1, 0.18));
            p.add(
                "body",
                Part::slab(0.0, 0.0, 0.0, Vec3::new(w * 0.5, h * 0.5, d * 0.5)),
            );
            for s in [-1.0f32, 1.0] {
                p.add(
                    "handle",
                    Part::rod(
                        Vec3::new(s * w * 0.3, h, 0.0),
                        Vec3::new(s * w * 0.15, h + 0.15, 0.0),
                        0.01,
                    ),
                );
            }
        }
        _ => {
            let (len, r) = (u(rng, 0.5, 0.7), u(rng, 0.12, 0.17));
            p.add(
                "body",
                Part::rod(
                    Vec3::new(-len * 0.5, r, 0.0),
                    Vec3::new(len * 0.5, r, 0.0),
                    r,
                ),
            );
        }
    }
    on_floor(p)
}

/// A waste bin (round or square, 280–450 mm high) or a large recycling bin (0.6–0.8 m).
pub fn bin(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Bin);
    match rng.random_range(0..3) {
        0 => {
            let rt = u(rng, 0.12, 0.17);
            p.add(
                "bin",
                Part::Rod {
                    a: Vec3::ZERO,
                    b: Vec3::Y * u(rng, 0.28, 0.45),
                    r0: rt * u(rng, 0.75, 0.95),
                    r1: rt,
                },
            );
        }
        1 => {
            let h = Vec3::new(u(rng, 0.12, 0.18), u(rng, 0.15, 0.23), u(rng, 0.1, 0.15));
            p.add("bin", Part::slab(0.0, 0.0, 0.0, h));
        }
        _ => {
            let h = Vec3::new(u(rng, 0.2, 0.3), u(rng, 0.3, 0.4), u(rng, 0.2, 0.3));
            p.add("bin", Part::slab(0.0, 0.0, 0.0, h));
            p.add(
                "lid",
                Part::slab(
                    0.0,
                    2.0 * h.y,
                    -0.01,
                    Vec3::new(h.x + 0.01, 0.015, h.z + 0.02),
                ),
            );
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::super::tests::draws;
    use super::*;

    #[test]
    fn boxes_stack_up_to_person_height_and_bags_and_bins_stay_low() {
        let mut tall = 0;
        for p in draws(boxes) {
            let n = p.count("box");
            assert!((1..=5).contains(&n));
            let h = p.bounds_of("box").unwrap().1.y;
            assert!(h <= 5.0 * 0.45 * 1.1 + 0.2, "{h}");
            tall += (h > 1.2) as usize;
        }
        assert!(tall > 10, "{tall} stacks over 1.2 m");
        for p in draws(bag) {
            assert!(p.bounds().1.y < 0.6 && p.count("body") >= 1);
        }
        for p in draws(bin) {
            assert!(p.bounds().1.y < 0.85);
        }
    }
}
