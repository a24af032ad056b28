//! Tall things that stand alone: coat stands with coats, floor lamps and plants in pots —
//! person-sized and not people. See docs/furniture.md.

use std::f32::consts::TAU;

use glam::{Quat, Vec3};
use rand::Rng;

use super::{chance, u, Furniture, Part, Piece};

/// A coat stand 1.7–1.9 m high (a pole on three or four splayed feet or a round foot, hooks
/// at the top) with zero to four coats and jackets hanging from it, and sometimes a hat.
pub fn coat_stand(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::CoatStand);
    let h = u(rng, 1.7, 1.9);
    let r = u(rng, 0.015, 0.03);
    let spin = u(rng, 0.0, TAU);
    if chance(rng, 0.6) {
        let n = rng.random_range(3..=4);
        let reach = u(rng, 0.22, 0.3);
        for k in 0..n {
            let a = spin + k as f32 * TAU / n as f32;
            p.add(
                "foot",
                Part::rod(
                    Vec3::Y * 0.3,
                    Vec3::new(reach * a.cos(), 0.015, reach * a.sin()),
                    0.015,
                ),
            );
        }
    } else {
        let fr = u(rng, 0.18, 0.25);
        p.add(
            "foot",
            Part::Rod {
                a: Vec3::ZERO,
                b: Vec3::Y * u(rng, 0.02, 0.04),
                r0: fr,
                r1: fr * 0.95,
            },
        );
    }
    p.add("pole", Part::rod(Vec3::ZERO, Vec3::Y * h, r));
    p.add("knob", Part::ball(Vec3::Y * (h + 0.02), 0.03));
    let hooks = rng.random_range(4..=8);
    let mut hook_dirs = Vec::new();
    for k in 0..hooks {
        let a = spin + k as f32 * TAU / hooks as f32;
        let d = Vec3::new(a.cos(), 0.0, a.sin());
        let y = h - if k % 2 == 0 { 0.08 } else { 0.2 };
        p.add(
            "hook",
            Part::rod(Vec3::Y * y, Vec3::Y * (y + 0.06) + d * 0.1, 0.008),
        );
        hook_dirs.push((d, y));
    }
    // Coats: 380–500 mm across the shoulders, 100–200 mm deep, 0.6–1.1 m long (jackets to
    // long coats), hung by the collar from a hook so that they fall beside the pole.
    let coats = if chance(rng, 0.85) {
        rng.random_range(1..=4)
    } else {
        0
    };
    for k in 0..coats.min(hook_dirs.len()) {
        let (d, y) = hook_dirs[(k * 2) % hook_dirs.len()];
        let (w, dd, len) = (u(rng, 0.38, 0.5), u(rng, 0.1, 0.2), u(rng, 0.6, 1.1));
        let yaw = d.x.atan2(d.z);
        let q = Quat::from_rotation_y(yaw) * Quat::from_rotation_x(u(rng, -0.08, 0.08));
        let top = Vec3::Y * (y + 0.05) + d * (0.1 + dd * 0.5);
        let c = top - Vec3::Y * (len * 0.5);
        p.add(
            "coat",
            Part::turned_block(c, q, Vec3::new(w * 0.5, len * 0.5, dd * 0.5)),
        );
        // Shoulders rounder than the hem; sleeves hanging at the sides.
        p.add(
            "coat",
            Part::rod(
                top - Vec3::Y * 0.06 - q * Vec3::X * (w * 0.45),
                top - Vec3::Y * 0.06 + q * Vec3::X * (w * 0.45),
                dd * 0.5,
            ),
        );
        for s in [-1.0f32, 1.0] {
            let sh = top - Vec3::Y * 0.08 + q * Vec3::X * (s * w * 0.5);
            p.add(
                "sleeve",
                Part::Rod {
                    a: sh,
                    b: sh - Vec3::Y * u(rng, 0.5, 0.62),
                    r0: 0.055,
                    r1: 0.045,
                },
            );
        }
        if chance(rng, 0.4) {
            p.add(
                "hood",
                Part::ball(top - Vec3::Y * 0.02 + d * 0.05, u(rng, 0.09, 0.13)),
            );
        }
    }
    if chance(rng, 0.25) {
        p.add("hat", Part::ball(Vec3::Y * (h + 0.05), u(rng, 0.1, 0.13)));
    }
    p
}

/// A floor lamp: a heavy round foot, a thin pole to 1.4–1.9 m and a drum shade or an uplighter
/// bowl.
pub fn floor_lamp(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::FloorLamp);
    let fr = u(rng, 0.12, 0.18);
    p.add(
        "foot",
        Part::Rod {
            a: Vec3::ZERO,
            b: Vec3::Y * u(rng, 0.02, 0.04),
            r0: fr,
            r1: fr * 0.9,
        },
    );
    let h = u(rng, 1.4, 1.9);
    p.add(
        "pole",
        Part::rod(Vec3::ZERO, Vec3::Y * h, u(rng, 0.01, 0.016)),
    );
    if chance(rng, 0.65) {
        let sl = u(rng, 0.2, 0.35);
        p.add(
            "shade",
            Part::Rod {
                a: Vec3::Y * (h - sl * 0.6),
                b: Vec3::Y * (h + sl * 0.4),
                r0: u(rng, 0.16, 0.25),
                r1: u(rng, 0.10, 0.18),
            },
        );
    } else {
        p.add(
            "shade",
            Part::Rod {
                a: Vec3::Y * h,
                b: Vec3::Y * (h + u(rng, 0.08, 0.14)),
                r0: 0.05,
                r1: u(rng, 0.15, 0.22),
            },
        );
    }
    p
}

/// A pot: a frustum wider at the top, on a saucer sometimes.
fn pot(p: &mut Piece, rng: &mut impl Rng, r: f32, h: f32) {
    if chance(rng, 0.3) {
        p.add("pot", Part::rod(Vec3::ZERO, Vec3::Y * 0.02, r * 1.1));
    }
    p.add(
        "pot",
        Part::Rod {
            a: Vec3::ZERO,
            b: Vec3::Y * h,
            r0: r * u(rng, 0.7, 0.9),
            r1: r,
        },
    );
}

/// Irregular foliage: `n` overlapping balls scattered about `centre` within `spread`.
fn foliage(
    p: &mut Piece,
    rng: &mut impl Rng,
    centre: Vec3,
    spread: Vec3,
    r: (f32, f32),
    n: std::ops::RangeInclusive<usize>,
) {
    // Twice the balls, drawn nearer the middle (a sum of two draws), so that they merge into
    // one lumpy crown rather than a bunch of balloons.
    let n = 2 * rng.random_range(n);
    for _ in 0..n {
        let mut o = Vec3::ZERO;
        for _ in 0..2 {
            o += Vec3::new(u(rng, -0.5, 0.5), u(rng, -0.5, 0.5), u(rng, -0.5, 0.5)) * spread;
        }
        let rr = u(rng, r.0, r.1);
        let c = centre + o;
        // Leaves never hang below the pot's rim height zero.
        p.add("leaves", Part::ball(Vec3::new(c.x, c.y.max(rr), c.z), rr));
    }
}

/// A plant in a pot: a bush, a tall tree (ficus or palm up to 1.9 m) or upright leaves (a
/// snake plant).
pub fn plant(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Plant);
    let (r, ph) = (u(rng, 0.1, 0.3), u(rng, 0.2, 0.5));
    pot(&mut p, rng, r, ph);
    match rng.random_range(0..3) {
        0 => {
            let h = u(rng, 0.3, 0.9);
            foliage(
                &mut p,
                rng,
                Vec3::Y * (ph + h * 0.5),
                Vec3::new(r * 1.5, h * 0.4, r * 1.5),
                (0.06, 0.2),
                6..=18,
            );
        }
        1 => {
            // A tree: a trunk or two, foliage high up (ficus, yucca, palms at 1.2–1.9 m).
            let h = u(rng, 1.2, 1.9);
            let lean = Vec3::new(u(rng, -0.1, 0.1), 0.0, u(rng, -0.1, 0.1));
            for k in 0..rng.random_range(1..=3) {
                let off = Vec3::new(u(rng, -0.03, 0.03), 0.0, u(rng, -0.03, 0.03)) * k as f32;
                p.add(
                    "trunk",
                    Part::rod(Vec3::Y * ph + off, Vec3::Y * (h * 0.8) + lean + off, 0.015),
                );
            }
            if chance(rng, 0.5) {
                let span = u(rng, 0.25, 0.45);
                foliage(
                    &mut p,
                    rng,
                    Vec3::Y * (h * 0.75) + lean,
                    Vec3::new(span, (h - ph) * 0.25, span),
                    (0.05, 0.15),
                    10..=25,
                );
            } else {
                // Palm fronds: long thin leaves arching out from the top.
                for _ in 0..rng.random_range(6..=12) {
                    let a = u(rng, 0.0, TAU);
                    let tilt = u(rng, 0.4, 1.2);
                    let len = u(rng, 0.4, 0.8);
                    let q = Quat::from_rotation_y(a) * Quat::from_rotation_x(tilt);
                    let base = Vec3::Y * (h * 0.8) + lean;
                    p.add(
                        "leaves",
                        Part::turned_block(
                            base + q * Vec3::Y * (len * 0.5),
                            q,
                            Vec3::new(u(rng, 0.04, 0.09), len * 0.5, 0.005),
                        ),
                    );
                }
            }
        }
        _ => {
            for _ in 0..rng.random_range(5..=12) {
                let len = u(rng, 0.3, 0.9);
                let q = Quat::from_rotation_y(u(rng, 0.0, TAU))
                    * Quat::from_rotation_x(u(rng, -0.25, 0.25));
                let base = Vec3::new(u(rng, -r, r) * 0.6, ph, u(rng, -r, r) * 0.6);
                p.add(
                    "leaves",
                    Part::turned_block(
                        base + q * Vec3::Y * (len * 0.5),
                        q,
                        Vec3::new(u(rng, 0.02, 0.04), len * 0.5, 0.004),
                    ),
                );
            }
        }
    }
    p
}

/// A small plant for a desk or a shelf: a pot 50–80 mm across and a few balls of leaves.
pub fn small_plant(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Plant);
    let (r, ph) = (u(rng, 0.05, 0.08), u(rng, 0.07, 0.14));
    pot(&mut p, rng, r, ph);
    foliage(
        &mut p,
        rng,
        Vec3::Y * (ph + 0.08),
        Vec3::new(r, 0.06, r),
        (0.03, 0.07),
        3..=6,
    );
    p
}

#[cfg(test)]
mod tests {
    use super::super::tests::{draws, top_y};
    use super::*;

    #[test]
    fn coat_stands_are_person_tall_and_carry_coats() {
        let mut with = 0;
        for p in draws(coat_stand) {
            let h = top_y(&p, "pole");
            assert!((1.7..=1.9).contains(&h));
            assert!(p.count("hook") >= 4 && p.count("foot") >= 1);
            if p.count("coat") > 0 {
                with += 1;
                let (lo, hi) = p.bounds_of("coat").unwrap();
                assert!(hi.y > 1.4 && lo.y >= 0.04, "coat {lo} {hi}");
                assert_eq!(p.count("sleeve"), p.count("coat"));
            }
        }
        assert!(with > 150, "{with} of 200 with coats");
    }

    #[test]
    fn floor_lamps_and_plants_have_their_parts() {
        for p in draws(floor_lamp) {
            assert!((1.4..2.1).contains(&p.bounds().1.y));
            assert_eq!(p.count("shade"), 1);
        }
        let mut tall = 0;
        for p in draws(plant) {
            assert!(p.count("pot") >= 1 && p.count("leaves") >= 1);
            let h = p.bounds().1.y;
            assert!((0.4..2.4).contains(&h), "{h}");
            tall += (h > 1.2) as usize;
        }
        assert!(tall > 30, "{tall} tall plants in 200");
    }
}
