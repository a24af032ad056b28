//! Storage: bookcases and wall shelves filled with books, files and boxes, and cabinets
//! (filing cabinets, sideboards, wardrobes). Backs at the smallest z, to stand against a wall.
//! See docs/furniture.md.

use glam::{Quat, Vec2, Vec3};
use rand::Rng;

use super::{chance, u, Furniture, Part, Piece, Top};

/// Fills one shelf board's free space (x in [x0, x1], standing on y0, at most `gap` tall,
/// `depth` deep with its back at z = zb) with books of varied heights and thicknesses, files,
/// boxes, leaning books, lying piles and gaps, as shelves are used.
fn fill_shelf(
    p: &mut Piece,
    rng: &mut impl Rng,
    (x0, x1): (f32, f32),
    y0: f32,
    gap: f32,
    zb: f32,
    depth: f32,
) {
    // Some shelves are bare, most hold a run or two.
    let fill = if chance(rng, 0.12) {
        0.0
    } else {
        u(rng, 0.4, 1.0)
    };
    let mut x = x0 + u(rng, 0.0, 0.05);
    let end = x0 + (x1 - x0) * fill;
    let tallest = (gap - 0.015).max(0.05);
    while x < end {
        let room = x1 - x;
        match rng.random_range(0..10) {
            // Books upright: 15–60 mm spines, 150–320 mm tall, 120–240 mm deep.
            0..=5 => {
                let n = rng.random_range(1..=8);
                let h0 = u(rng, 0.15, 0.32).min(tallest);
                let d = u(rng, 0.12, 0.24).min(depth - 0.01);
                for _ in 0..n {
                    let t = u(rng, 0.015, 0.06);
                    if t > x1 - x {
                        break;
                    }
                    let h = (h0 * u(rng, 0.85, 1.1)).min(tallest);
                    let dd = (d * u(rng, 0.9, 1.05)).min(depth - 0.005);
                    p.add(
                        "book",
                        Part::slab(
                            x + t * 0.5,
                            y0,
                            zb + dd * 0.5 + u(rng, 0.0, 0.015),
                            Vec3::new(t * 0.5 - 0.0005, h * 0.5, dd * 0.5),
                        ),
                    );
                    x += t;
                }
            }
            // A book leaning on the run, or a lying pile.
            6 => {
                let (t, h) = (u(rng, 0.015, 0.04), u(rng, 0.15, 0.3).min(tallest));
                let d = u(rng, 0.12, 0.22).min(depth - 0.01);
                let a = u(rng, 0.15, 0.5);
                if chance(rng, 0.5) && room > h * a.sin() + t + 0.01 {
                    let q = Quat::from_rotation_z(-a);
                    let c = Vec3::new(
                        x + (h * 0.5) * a.sin() + t * 0.5,
                        y0 + (h * 0.5) * a.cos() + t * 0.5 * a.sin(),
                        zb + d * 0.5,
                    );
                    p.add(
                        "book",
                        Part::turned_block(c, q, Vec3::new(t * 0.5, h * 0.5, d * 0.5)),
                    );
                    x += h * a.sin() + t + 0.02;
                } else {
                    let w = u(rng, 0.15, 0.25).min(room - 0.01);
                    if w < 0.1 {
                        break;
                    }
                    let mut y = y0;
                    for _ in 0..rng.random_range(1..=5) {
                        let tt = u(rng, 0.015, 0.05);
                        if y + tt > y0 + tallest {
                            break;
                        }
                        p.add(
                            "book",
                            Part::slab(
                                x + w * 0.5 + u(rng, -0.005, 0.005),
                                y,
                                zb + d * 0.5,
                                Vec3::new(w * 0.5 * u(rng, 0.8, 1.0), tt * 0.5, d * 0.5),
                            ),
                        );
                        y += tt;
                    }
                    x += w + 0.01;
                }
            }
            // Files and archive boxes, 70–100 mm wide.
            7 | 8 => {
                let w = u(rng, 0.07, 0.10);
                if w > room {
                    break;
                }
                let h = u(rng, 0.24, 0.32).min(tallest);
                let d = u(rng, 0.22, 0.3).min(depth - 0.005);
                p.add(
                    "file",
                    Part::slab(
                        x + w * 0.5,
                        y0,
                        zb + d * 0.5,
                        Vec3::new(w * 0.5 - 0.002, h * 0.5, d * 0.5),
                    ),
                );
                x += w;
            }
            // A box, a vase or a gap.
            _ => {
                let w = u(rng, 0.1, 0.35).min(room);
                if chance(rng, 0.5) {
                    let h = u(rng, 0.08, 0.3).min(tallest);
                    let d = u(rng, 0.1, depth - 0.01).max(0.05);
                    p.add(
                        "box",
                        Part::slab(
                            x + w * 0.5,
                            y0,
                            zb + d * 0.5,
                            Vec3::new(w * 0.5 - 0.005, h * 0.5, d * 0.5),
                        ),
                    );
                } else if chance(rng, 0.5) {
                    let r = (w * 0.3).min(0.06);
                    p.add(
                        "vase",
                        Part::Rod {
                            a: Vec3::new(x + w * 0.5, y0, zb + depth * 0.5),
                            b: Vec3::new(
                                x + w * 0.5,
                                y0 + u(rng, 0.1, 0.3).min(tallest),
                                zb + depth * 0.5,
                            ),
                            r0: r,
                            r1: r * u(rng, 0.5, 1.3),
                        },
                    );
                }
                x += w + u(rng, 0.0, 0.1);
            }
        }
        x += u(rng, 0.0, 0.01);
    }
}

/// A bookcase: two sides, top, plinth, back panel and 2–7 shelves, filled.
pub fn bookcase(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Bookcase);
    // Bookcases 0.8–2.2 m high, 0.4–1.0 m wide and 250–400 mm deep (shelves for books are
    // 250–300 mm deep; 400 for files), boards 16–25 mm, shelves 280–400 mm apart.
    let h = u(rng, 0.8, 2.2);
    let w = if chance(rng, 0.7) {
        u(rng, 0.6, 1.0)
    } else {
        u(rng, 0.4, 0.6)
    };
    let d = u(rng, 0.25, 0.40);
    let b = u(rng, 0.016, 0.025);
    let z0 = -d * 0.5;
    for s in [-1.0f32, 1.0] {
        p.add(
            "side",
            Part::slab(
                s * (w * 0.5 - b * 0.5),
                0.0,
                0.0,
                Vec3::new(b * 0.5, h * 0.5, d * 0.5),
            ),
        );
    }
    p.add(
        "board",
        Part::slab(0.0, h - b, 0.0, Vec3::new(w * 0.5, b * 0.5, d * 0.5)),
    );
    let plinth = u(rng, 0.05, 0.1);
    p.add(
        "plinth",
        Part::slab(
            0.0,
            0.0,
            0.01,
            Vec3::new(w * 0.5 - b, plinth * 0.5, d * 0.5 - 0.01),
        ),
    );
    p.add(
        "backpanel",
        Part::slab(0.0, 0.0, z0 + 0.003, Vec3::new(w * 0.5, h * 0.5, 0.003)),
    );
    let inner = (-w * 0.5 + b, w * 0.5 - b);
    let mut y = plinth;
    let spacing = u(rng, 0.28, 0.40);
    let shelves = (((h - b - plinth) / spacing).round() as usize).max(2);
    let step = (h - b - plinth) / shelves as f32;
    for k in 0..shelves {
        if k > 0 {
            p.add(
                "board",
                Part::slab(
                    0.0,
                    y - b,
                    0.0,
                    Vec3::new(w * 0.5 - b, b * 0.5, d * 0.5 - 0.005),
                ),
            );
        }
        fill_shelf(&mut p, rng, inner, y, step - b, z0 + 0.006, d - 0.02);
        y += step;
    }
    if h < 1.3 {
        p.tops.push(Top {
            centre: Vec3::new(0.0, h, 0.0),
            half: Vec2::new(w * 0.5 - 0.03, d * 0.5 - 0.03),
        });
    }
    p
}

/// One to three boards on a wall, 1.0–1.9 m up, 200–300 mm deep, with things on them.
pub fn wall_shelf(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::WallShelf);
    let w = u(rng, 0.6, 1.4);
    let d = u(rng, 0.2, 0.3);
    let t = u(rng, 0.018, 0.04);
    let mut y = u(rng, 1.0, 1.5);
    for _ in 0..rng.random_range(1..=3) {
        if y > 1.95 {
            break;
        }
        p.add(
            "board",
            Part::slab(0.0, y - t, 0.0, Vec3::new(w * 0.5, t * 0.5, d * 0.5)),
        );
        for s in [-1.0f32, 1.0] {
            p.add(
                "bracket",
                Part::slab(
                    s * w * 0.35,
                    y - t - 0.15,
                    -d * 0.5 + 0.01,
                    Vec3::new(0.01, 0.075, 0.01),
                ),
            );
        }
        fill_shelf(&mut p, rng, (-w * 0.5, w * 0.5), y, 0.33, -d * 0.5, d);
        y += u(rng, 0.3, 0.45);
    }
    p
}

/// A cabinet: a filing cabinet, a sideboard or a wardrobe; fronts proud of the carcass with
/// handles, the plinth set back.
pub fn cabinet(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Cabinet);
    // Filing cabinets 400–500 wide × 600–700 deep × 0.7–1.35 m (2–4 drawers); sideboards
    // 0.8–1.8 m × 400–500 × 0.5–0.9 m; wardrobes and tall cupboards 0.8–1.2 m × 500–600 ×
    // 1.8–2.1 m.
    let (w, d, h, drawers) = match rng.random_range(0..3) {
        0 => (
            u(rng, 0.40, 0.50),
            u(rng, 0.60, 0.70),
            u(rng, 0.70, 1.35),
            true,
        ),
        1 => (
            u(rng, 0.80, 1.80),
            u(rng, 0.40, 0.50),
            u(rng, 0.50, 0.90),
            chance(rng, 0.3),
        ),
        _ => (
            u(rng, 0.80, 1.20),
            u(rng, 0.50, 0.60),
            u(rng, 1.80, 2.10),
            false,
        ),
    };
    let plinth = u(rng, 0.0, 0.1);
    p.add(
        "plinth",
        Part::slab(
            0.0,
            0.0,
            -0.03,
            Vec3::new(w * 0.5 - 0.03, plinth * 0.5 + 0.001, d * 0.5 - 0.03),
        ),
    );
    p.add(
        "carcass",
        Part::slab(
            0.0,
            plinth,
            -0.01,
            Vec3::new(w * 0.5, (h - plinth) * 0.5, d * 0.5 - 0.01),
        ),
    );
    let zf = d * 0.5 - 0.01;
    let body = h - plinth;
    if drawers {
        let n = ((body / u(rng, 0.25, 0.33)).round() as usize).clamp(2, 5);
        let fh = body / n as f32;
        for k in 0..n {
            let y = plinth + fh * k as f32;
            p.add(
                "front",
                Part::slab(
                    0.0,
                    y + 0.002,
                    zf + 0.01,
                    Vec3::new(w * 0.5 - 0.003, fh * 0.5 - 0.003, 0.01),
                ),
            );
            p.add(
                "handle",
                Part::block(
                    Vec3::new(0.0, y + fh * 0.75, zf + 0.03),
                    Vec3::new(u(rng, 0.04, 0.1), 0.008, 0.01),
                ),
            );
        }
    } else {
        let n = ((w / u(rng, 0.4, 0.6)).round() as usize).clamp(1, 4);
        let fw = w / n as f32;
        for k in 0..n {
            let x = -w * 0.5 + fw * (k as f32 + 0.5);
            p.add(
                "front",
                Part::slab(
                    x,
                    plinth + 0.002,
                    zf + 0.01,
                    Vec3::new(fw * 0.5 - 0.003, body * 0.5 - 0.003, 0.01),
                ),
            );
            let side = if k % 2 == 0 { 1.0 } else { -1.0 };
            let hy = plinth + body * if h > 1.5 { 0.5 } else { 0.8 };
            p.add(
                "handle",
                Part::block(
                    Vec3::new(x + side * (fw * 0.5 - 0.05), hy, zf + 0.03),
                    Vec3::new(0.008, u(rng, 0.04, 0.12), 0.01),
                ),
            );
        }
    }
    if h < 1.3 {
        p.tops.push(Top {
            centre: Vec3::new(0.0, h, -0.01),
            half: Vec2::new(w * 0.5 - 0.03, d * 0.5 - 0.04),
        });
    }
    p
}

#[cfg(test)]
mod tests {
    use super::super::tests::{draws, top_y};
    use super::*;

    #[test]
    fn bookcases_are_shelved_at_real_depths_and_filled_with_books_of_varied_heights() {
        let mut books = 0;
        for p in draws(bookcase) {
            let (lo, hi) = p.bounds_of("side").unwrap();
            assert!(
                (0.25..=0.40).contains(&(hi.z - lo.z)),
                "depth {}",
                hi.z - lo.z
            );
            assert!((0.8..=2.2).contains(&hi.y));
            assert_eq!(p.count("side"), 2);
            assert!(p.count("board") >= 2);
            // Everything inside the carcass.
            let (blo, bhi) = p.bounds();
            assert!(blo.z >= lo.z - 1e-4 && bhi.z <= hi.z + 1e-4, "{blo} {bhi}");
            assert!(bhi.x <= hi.x + 1e-4 && blo.x >= lo.x - 1e-4);
            let heights: Vec<f32> = p
                .named("book")
                .map(|b| {
                    let (l, h) = b.bounds();
                    h.y - l.y
                })
                .collect();
            books += heights.len();
            if heights.len() > 10 {
                let (mn, mx) = heights
                    .iter()
                    .fold((f32::MAX, f32::MIN), |(a, b), &h| (a.min(h), b.max(h)));
                assert!(mx - mn > 0.02, "books all one height");
            }
        }
        assert!(books > 200 * 20, "{books} books in 200 bookcases");
    }

    #[test]
    fn cabinets_have_fronts_and_handles() {
        for p in draws(cabinet) {
            assert!(p.count("front") >= 1 && p.count("handle") == p.count("front"));
            let h = top_y(&p, "carcass");
            assert!((0.5..=2.1).contains(&h));
        }
        for p in draws(wall_shelf) {
            let lo = p.bounds_of("board").unwrap().0.y;
            assert!(lo > 0.95, "{lo}");
        }
    }
}
