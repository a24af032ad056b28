//! Work and dining surfaces (EN 527-1 desks, EN 1730 / common dining and coffee tables) and
//! what stands on them: monitors, laptops, desk lamps, keyboards and small things. Things for
//! a surface have y = 0 on that surface. See docs/furniture.md.

use std::f32::consts::PI;

use glam::{Quat, Vec2, Vec3};
use rand::Rng;

use super::{chance, u, Furniture, Part, Piece, Top};

/// Legs under a rectangular top `hx` × `hz` (half extents) whose underside is at `under`.
fn legs(p: &mut Piece, rng: &mut impl Rng, hx: f32, hz: f32, under: f32) {
    let inset = u(rng, 0.03, 0.10);
    match rng.random_range(0..3) {
        // Four legs, square or round.
        0 => {
            let r = u(rng, 0.015, 0.03);
            let round = chance(rng, 0.4);
            for (sx, sz) in [(-1.0f32, -1.0f32), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
                let (x, z) = (sx * (hx - inset), sz * (hz - inset));
                p.add(
                    "leg",
                    if round {
                        Part::rod(Vec3::new(x, 0.0, z), Vec3::new(x, under, z), r)
                    } else {
                        Part::slab(x, 0.0, z, Vec3::new(r, under * 0.5, r))
                    },
                );
            }
            // An apron under the top.
            if chance(rng, 0.5) {
                p.add(
                    "apron",
                    Part::slab(
                        0.0,
                        under - 0.08,
                        -(hz - inset),
                        Vec3::new(hx - inset, 0.04, 0.01),
                    ),
                );
            }
        }
        // Panel ends (office desks, 18–30 mm boards).
        1 => {
            let t = u(rng, 0.009, 0.015);
            for s in [-1.0f32, 1.0] {
                p.add(
                    "leg",
                    Part::slab(
                        s * (hx - t - 0.005),
                        0.0,
                        0.0,
                        Vec3::new(t, under * 0.5, hz - 0.02),
                    ),
                );
            }
        }
        // C- or T-frames: an upright and a foot bar each side.
        _ => {
            for s in [-1.0f32, 1.0] {
                let x = s * (hx - inset);
                p.add(
                    "leg",
                    Part::slab(x, 0.03, -0.05, Vec3::new(0.03, (under - 0.03) * 0.5, 0.03)),
                );
                p.add(
                    "foot",
                    Part::slab(x, 0.0, 0.0, Vec3::new(0.03, 0.015, hz - 0.03)),
                );
                p.add(
                    "rail",
                    Part::slab(x, under - 0.04, 0.0, Vec3::new(0.02, 0.02, hz - 0.05)),
                );
            }
        }
    }
}

/// An office desk: a thin top at EN 527-1 height on legs, panel ends or frames; a modesty
/// panel and a drawer pedestal on some.
pub fn desk(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Desk);
    // EN 527-1: fixed-height desks 740 ± 20 mm (most 720–750); 1200–1800 × 600–900 mm tops,
    // 19–35 mm thick.
    let h = u(rng, 0.72, 0.76);
    let (hx, hz) = (u(rng, 0.6, 0.9), u(rng, 0.3, 0.45));
    let t = u(rng, 0.019, 0.035);
    p.add(
        "top",
        Part::slab(0.0, h - t, 0.0, Vec3::new(hx, t * 0.5, hz)),
    );
    legs(&mut p, rng, hx, hz, h - t);
    if chance(rng, 0.4) {
        let mh = u(rng, 0.3, 0.45);
        p.add(
            "modesty",
            Part::slab(
                0.0,
                h - t - mh,
                -hz + 0.05,
                Vec3::new(hx - 0.05, mh * 0.5, 0.01),
            ),
        );
    }
    if chance(rng, 0.4) {
        // A drawer pedestal under one end: ~400 × 580 × 560–620 mm on castors.
        let (w, d, ph) = (u(rng, 0.39, 0.43), u(rng, 0.5, 0.6), u(rng, 0.55, 0.62));
        let s = if chance(rng, 0.5) { 1.0 } else { -1.0 };
        let x = s * (hx - w * 0.5 - 0.06);
        p.add(
            "pedestal",
            Part::slab(
                x,
                0.03,
                -hz + d * 0.5 + 0.02,
                Vec3::new(w * 0.5, (ph - 0.03) * 0.5, d * 0.5),
            ),
        );
        for k in 0..3 {
            p.add(
                "handle",
                Part::block(
                    Vec3::new(x, ph - 0.06 - k as f32 * ph * 0.3, -hz + d + 0.035),
                    Vec3::new(0.05, 0.006, 0.008),
                ),
            );
        }
    }
    p.tops.push(Top {
        centre: Vec3::new(0.0, h, 0.0),
        half: Vec2::new(hx - 0.03, hz - 0.03),
    });
    p
}

/// A dining or meeting table: rectangular on legs, or round on a pedestal.
pub fn table(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Table);
    // Dining tables 720–780 mm high (EN 1730 tests them; makers list 740–760), tops 20–40 mm.
    let h = u(rng, 0.72, 0.78);
    let t = u(rng, 0.02, 0.04);
    if chance(rng, 0.3) {
        // Round, 0.8–1.2 m across, on a column and a foot.
        let r = u(rng, 0.4, 0.6);
        p.add("top", Part::rod(Vec3::Y * (h - t), Vec3::Y * h, r));
        p.add(
            "leg",
            Part::rod(Vec3::Y * 0.03, Vec3::Y * (h - t), u(rng, 0.03, 0.06)),
        );
        p.add(
            "foot",
            Part::Rod {
                a: Vec3::ZERO,
                b: Vec3::Y * 0.04,
                r0: u(rng, 0.22, 0.3),
                r1: 0.12,
            },
        );
        let s = r * std::f32::consts::FRAC_1_SQRT_2 - 0.03;
        p.tops.push(Top {
            centre: Vec3::Y * h,
            half: Vec2::splat(s),
        });
    } else {
        let (hx, hz) = (u(rng, 0.4, 1.0), u(rng, 0.35, 0.5));
        p.add(
            "top",
            Part::slab(0.0, h - t, 0.0, Vec3::new(hx, t * 0.5, hz)),
        );
        legs(&mut p, rng, hx, hz, h - t);
        p.tops.push(Top {
            centre: Vec3::new(0.0, h, 0.0),
            half: Vec2::new(hx - 0.03, hz - 0.03),
        });
    }
    p
}

/// A low coffee table, 380–480 mm high.
pub fn coffee_table(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::CoffeeTable);
    let h = u(rng, 0.38, 0.48);
    let t = u(rng, 0.02, 0.05);
    let (hx, hz) = (u(rng, 0.4, 0.65), u(rng, 0.25, 0.4));
    p.add(
        "top",
        Part::slab(0.0, h - t, 0.0, Vec3::new(hx, t * 0.5, hz)),
    );
    legs(&mut p, rng, hx, hz, h - t);
    if chance(rng, 0.4) {
        p.add(
            "shelf",
            Part::slab(0.0, 0.08, 0.0, Vec3::new(hx - 0.06, 0.01, hz - 0.06)),
        );
    }
    p.tops.push(Top {
        centre: Vec3::new(0.0, h, 0.0),
        half: Vec2::new(hx - 0.03, hz - 0.03),
    });
    p
}

/// A flat screen of 21.5–27" (16:9) on a foot and a neck, tilted a little.
pub fn monitor(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Monitor);
    let diag = u(rng, 21.5, 27.0) * 0.0254;
    let (w, h) = (diag * 0.8716 + 0.02, diag * 0.4903 + 0.02);
    let t = u(rng, 0.012, 0.025);
    let lift = u(rng, 0.05, 0.15);
    let (fw, fd) = (u(rng, 0.18, 0.26), u(rng, 0.14, 0.22));
    p.add(
        "foot",
        Part::slab(0.0, 0.0, 0.0, Vec3::new(fw * 0.5, 0.008, fd * 0.5)),
    );
    let neck_z = -fd * 0.5 + 0.04;
    p.add(
        "neck",
        Part::slab(
            0.0,
            0.016,
            neck_z,
            Vec3::new(0.03, (lift + h * 0.5) * 0.5, 0.012),
        ),
    );
    let tilt = u(rng, -3.0, 12.0).to_radians();
    let q = Quat::from_rotation_x(-tilt);
    let c = Vec3::new(0.0, 0.016 + lift + h * 0.5, neck_z + 0.012 + t * 0.5 + 0.03);
    p.add(
        "screen",
        Part::turned_block(c, q, Vec3::new(w * 0.5, h * 0.5, t * 0.5)),
    );
    // The electronics bulge at the back.
    p.add(
        "housing",
        Part::turned_block(
            c - q * Vec3::Z * (t * 0.5 + 0.015),
            q,
            Vec3::new(w * 0.3, h * 0.3, 0.015),
        ),
    );
    p
}

/// A laptop: open at 95–130° on 80 % of desks, shut on the rest.
pub fn laptop(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Laptop);
    // 13–16" machines: 300–360 × 210–250 mm, 15–20 mm thick base, 5–8 mm lid.
    let (w, d, bt, lt) = (
        u(rng, 0.30, 0.36),
        u(rng, 0.21, 0.25),
        u(rng, 0.012, 0.018),
        u(rng, 0.005, 0.008),
    );
    p.add(
        "base",
        Part::slab(0.0, 0.0, 0.0, Vec3::new(w * 0.5, bt * 0.5, d * 0.5)),
    );
    if chance(rng, 0.8) {
        let open = u(rng, 95.0, 130.0).to_radians();
        let q = Quat::from_rotation_x(open - PI * 0.5);
        // Hinged at the back edge, the lid rises and leans back.
        let hinge = Vec3::new(0.0, bt, -d * 0.5);
        let up = q * Vec3::Y;
        p.add(
            "lid",
            Part::turned_block(
                hinge + up * (d * 0.5) - q * Vec3::Z * (lt * 0.5),
                q,
                Vec3::new(w * 0.5, d * 0.5, lt * 0.5),
            ),
        );
    } else {
        p.add(
            "lid",
            Part::slab(0.0, bt, 0.0, Vec3::new(w * 0.5, lt * 0.5, d * 0.5)),
        );
    }
    p
}

/// An articulated desk lamp: a round foot, two arms and a conical shade facing down.
pub fn desk_lamp(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::DeskLamp);
    let fr = u(rng, 0.06, 0.09);
    p.add(
        "foot",
        Part::Rod {
            a: Vec3::ZERO,
            b: Vec3::Y * 0.025,
            r0: fr,
            r1: fr * 0.9,
        },
    );
    let (l1, l2) = (u(rng, 0.25, 0.40), u(rng, 0.25, 0.40));
    let a1 = u(rng, -20.0, 25.0).to_radians();
    // The upper arm reaches forward, never so far down that the shade meets the desk.
    let a2 = u(rng, 40.0, 90.0).to_radians();
    let j0 = Vec3::Y * 0.025;
    let j1 = j0 + Vec3::new(0.0, a1.cos(), -a1.sin()) * l1;
    let j2 = j1 + Vec3::new(0.0, a2.cos(), a2.sin()) * l2;
    p.add("arm", Part::rod(j0, j1, 0.008));
    p.add("arm", Part::rod(j1, j2, 0.007));
    let sl = u(rng, 0.10, 0.17);
    let dir = Vec3::new(0.0, -0.8, 0.6).normalize();
    p.add(
        "shade",
        Part::Rod {
            a: j2,
            b: j2 + dir * sl,
            r0: 0.03,
            r1: u(rng, 0.06, 0.09),
        },
    );
    p
}

/// A keyboard (430–460 × 130–160 mm) with a mouse beside it.
pub fn keyboard(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Small);
    let (w, d) = (u(rng, 0.43, 0.46), u(rng, 0.13, 0.16));
    p.add(
        "keyboard",
        Part::slab(
            0.0,
            0.0,
            0.22,
            Vec3::new(w * 0.5, u(rng, 0.01, 0.017), d * 0.5),
        ),
    );
    p.add(
        "mouse",
        Part::slab(w * 0.5 + 0.1, 0.0, 0.22, Vec3::new(0.03, 0.018, 0.055)),
    );
    p
}

/// One small thing on a surface: a mug, a bottle, a pile of books or papers, a box.
pub fn small(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Small);
    match rng.random_range(0..5) {
        0 => {
            let r = u(rng, 0.035, 0.045);
            p.add(
                "mug",
                Part::rod(Vec3::ZERO, Vec3::Y * u(rng, 0.08, 0.11), r),
            );
        }
        1 => {
            let (r, h) = (u(rng, 0.03, 0.045), u(rng, 0.18, 0.32));
            p.add("bottle", Part::rod(Vec3::ZERO, Vec3::Y * (h * 0.7), r));
            p.add(
                "bottle",
                Part::Rod {
                    a: Vec3::Y * (h * 0.7),
                    b: Vec3::Y * h,
                    r0: r,
                    r1: 0.013,
                },
            );
        }
        2 => {
            // A pile of 1–6 books lying flat, each turned a little.
            let mut y = 0.0;
            for _ in 0..rng.random_range(1..=6) {
                let t = u(rng, 0.015, 0.05);
                let q = Quat::from_rotation_y(u(rng, -0.3, 0.3));
                p.add(
                    "book",
                    Part::turned_block(
                        Vec3::new(0.0, y + t * 0.5, 0.0),
                        q,
                        Vec3::new(u(rng, 0.07, 0.12), t * 0.5, u(rng, 0.1, 0.15)),
                    ),
                );
                y += t;
            }
        }
        3 => {
            // A stack of A4 paper, 2–20 mm.
            let t = u(rng, 0.001, 0.01);
            p.add(
                "paper",
                Part::turned_block(
                    Vec3::new(0.0, t, 0.0),
                    Quat::from_rotation_y(u(rng, -0.5, 0.5)),
                    Vec3::new(0.105, t, 0.1485),
                ),
            );
        }
        _ => {
            let h = Vec3::new(u(rng, 0.05, 0.2), u(rng, 0.03, 0.15), u(rng, 0.05, 0.15));
            p.add("box", Part::slab(0.0, 0.0, 0.0, h));
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::super::tests::{bottom_y, draws, top_y};
    use super::*;

    #[test]
    fn desks_have_thin_tops_at_en_527_height_on_legs_that_reach_the_floor() {
        for p in draws(desk) {
            let top = top_y(&p, "top");
            assert!((0.70..=0.78).contains(&top), "desk top at {top}");
            let (lo, hi) = p.bounds_of("top").unwrap();
            assert!(hi.y - lo.y <= 0.036, "top {} thick", hi.y - lo.y);
            assert!((1.19..1.81).contains(&(hi.x - lo.x)));
            assert!(p.count("leg") >= 2);
            assert!(bottom_y(&p, "leg") < 0.035);
            assert!(top_y(&p, "leg") <= lo.y + 1e-4, "legs end under the top");
            assert_eq!(p.tops.len(), 1);
            assert!((p.tops[0].centre.y - top).abs() < 1e-5);
        }
    }

    #[test]
    fn tables_and_coffee_tables_stand_at_their_heights() {
        for p in draws(table) {
            let top = top_y(&p, "top");
            assert!((0.72..=0.78).contains(&top), "{top}");
            assert!(p.count("leg") >= 1 && bottom_y(&p, "leg") < 0.04);
        }
        for p in draws(coffee_table) {
            let top = top_y(&p, "top");
            assert!((0.38..=0.48).contains(&top), "{top}");
        }
    }

    #[test]
    fn monitors_laptops_and_lamps_have_their_parts_at_desk_scale() {
        for p in draws(monitor) {
            let (lo, hi) = p.bounds_of("screen").unwrap();
            let w = hi.x - lo.x;
            assert!((0.48..0.62).contains(&w), "screen {w} wide");
            assert!(bottom_y(&p, "screen") > 0.04 && hi.y < 0.62);
            assert_eq!(p.count("foot"), 1);
        }
        for p in draws(laptop) {
            assert_eq!(p.count("lid"), 1);
            assert!(p.bounds().1.y < 0.28);
        }
        for p in draws(desk_lamp) {
            assert_eq!(p.count("arm"), 2);
            assert_eq!(p.count("shade"), 1);
            let h = p.bounds().1.y;
            assert!((0.15..0.85).contains(&h), "{h}");
        }
    }
}
