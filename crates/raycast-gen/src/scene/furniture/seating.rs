//! Seats: office swivel chairs (EN 1335-1), four-legged chairs (EN 1729 / EN 16139 sizes),
//! sofas and armchairs (common upholstery sizes). See docs/furniture.md.

use std::f32::consts::{PI, TAU};

use glam::{Affine3A, Quat, Vec3};
use rand::Rng;

use super::{chance, on_floor, u, Furniture, Part, Piece};

/// An office swivel chair: five-star base on castors, gas column, seat, reclined back on a
/// spine, armrests on most; the upper part swivels freely on the base.
pub fn office_chair(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::OfficeChair);
    // EN 1335-1: seat height adjustable over at least 420–510 mm; castors 50–65 mm; star base
    // 600–700 mm across.
    let seat_h = u(rng, 0.42, 0.53);
    let base_r = u(rng, 0.30, 0.35);
    let caster = u(rng, 0.025, 0.0325);
    let phase = u(rng, 0.0, TAU);
    let hub_y = 2.0 * caster + 0.04;
    for k in 0..5 {
        let a = phase + k as f32 * TAU / 5.0;
        let dir = Vec3::new(a.cos(), 0.0, a.sin());
        let tip = dir * (base_r - 0.02) + Vec3::Y * (2.0 * caster + 0.01);
        p.add(
            "leg",
            Part::Rod {
                a: Vec3::Y * hub_y,
                b: tip,
                r0: 0.025,
                r1: 0.015,
            },
        );
        p.add(
            "caster",
            Part::ball(dir * (base_r - 0.02) + Vec3::Y * caster, caster),
        );
    }
    p.add(
        "hub",
        Part::Rod {
            a: Vec3::Y * (hub_y - 0.03),
            b: Vec3::Y * (hub_y + 0.04),
            r0: 0.045,
            r1: 0.04,
        },
    );
    // EN 1335-1: seat width ≥ 400 mm, depth 380–470 mm (sliding seats); cushions 6–10 cm.
    let (sw, sd, st) = (u(rng, 0.44, 0.52), u(rng, 0.40, 0.48), u(rng, 0.06, 0.10));
    let under = seat_h - st - 0.04;
    p.add(
        "column",
        Part::rod(
            Vec3::Y * (hub_y + 0.03),
            Vec3::Y * under,
            u(rng, 0.024, 0.03),
        ),
    );
    p.add(
        "column",
        Part::rod(
            Vec3::Y * (hub_y + 0.03),
            Vec3::Y * (hub_y + u(rng, 0.12, 0.22)),
            0.04,
        ),
    );
    // The upper part (seat, back, arms) turned on the column, any way.
    let mut top = Piece::new(Furniture::OfficeChair);
    top.add(
        "mechanism",
        Part::block(
            Vec3::new(0.0, under + 0.02, 0.0),
            Vec3::new(0.1, 0.02, 0.13),
        ),
    );
    let tilt = u(rng, -4.0, 2.0).to_radians();
    top.add(
        "seat",
        Part::turned_block(
            Vec3::new(0.0, seat_h - st * 0.5, 0.0),
            Quat::from_rotation_x(tilt),
            Vec3::new(sw * 0.5, st * 0.5, sd * 0.5),
        ),
    );
    // EN 1335-1: backrest upper edge ≥ 360 mm above the seat (high backs and headrests reach
    // 650–850 mm); reclined 5–18° at rest (the mechanism tilts it further under load).
    let recline = u(rng, 5.0, 18.0).to_radians();
    let back_h = u(rng, 0.40, 0.62);
    let gap = u(rng, 0.03, 0.12);
    let (bw, bt) = (u(rng, 0.40, 0.50), u(rng, 0.04, 0.08));
    let q = Quat::from_rotation_x(-recline);
    let foot = Vec3::new(0.0, seat_h + gap, -sd * 0.5 + 0.02);
    let axis = q * Vec3::Y;
    top.add(
        "back",
        Part::turned_block(
            foot + axis * (back_h * 0.5) - q * Vec3::Z * (bt * 0.5),
            q,
            Vec3::new(bw * 0.5, back_h * 0.5, bt * 0.5),
        ),
    );
    let mut back_top = foot + axis * back_h;
    if chance(rng, 0.25) {
        let hh = u(rng, 0.14, 0.2);
        let c = back_top + axis * (0.05 + hh * 0.5) - q * Vec3::Z * 0.03;
        top.add(
            "headrest",
            Part::turned_block(c, q, Vec3::new(u(rng, 0.13, 0.17), hh * 0.5, 0.04)),
        );
        top.add("spine", Part::rod(back_top, c, 0.012));
        back_top = c + axis * (hh * 0.5);
    }
    top.add(
        "spine",
        Part::rod(
            Vec3::new(0.0, under + 0.02, -sd * 0.5 + 0.05),
            foot + axis * 0.1 - q * Vec3::Z * bt,
            0.02,
        ),
    );
    let _ = back_top;
    // EN 1335-1: armrests 200–250 mm above the seat, at least 460 mm apart.
    if chance(rng, 0.7) {
        let ah = u(rng, 0.18, 0.27);
        let ax = sw * 0.5 + u(rng, 0.01, 0.04);
        let pad_len = u(rng, 0.20, 0.28);
        for s in [-1.0f32, 1.0] {
            top.add(
                "arm",
                Part::block(
                    Vec3::new(s * ax, seat_h - st * 0.5 + (ah + st * 0.5) * 0.5, -0.04),
                    Vec3::new(0.015, (ah + st * 0.5) * 0.5, 0.03),
                ),
            );
            top.add(
                "armpad",
                Part::block(
                    Vec3::new(s * ax, seat_h + ah, -0.02),
                    Vec3::new(0.04, 0.015, pad_len * 0.5),
                ),
            );
        }
    }
    let swivel = Affine3A::from_rotation_y(u(rng, -PI, PI));
    p.parts.extend(top.moved(&swivel).parts);
    p
}

/// A four-legged chair: legs, seat, and a back on two uprights (a panel or slats).
pub fn chair(rng: &mut impl Rng) -> Piece {
    let mut p = Piece::new(Furniture::Chair);
    // EN 1729-1 size 6 / EN 16139 dining and visitor chairs: seat 430–480 mm high, 400–460 mm
    // wide and deep; back top 800–950 mm above the floor.
    let seat_h = u(rng, 0.43, 0.48);
    let (sw, sd, st) = (u(rng, 0.40, 0.46), u(rng, 0.40, 0.45), u(rng, 0.02, 0.05));
    let top = u(rng, 0.80, 0.95);
    let leg = u(rng, 0.012, 0.022);
    let round = chance(rng, 0.4);
    let (hx, hz) = (sw * 0.5 - leg, sd * 0.5 - leg);
    for (sx, sz) in [(-1.0f32, -1.0f32), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
        // Splayed a little at the floor.
        let splay = 1.0 + u(rng, 0.0, 0.08);
        let foot = Vec3::new(sx * hx * splay, 0.0, sz * hz * splay);
        let knee = Vec3::new(sx * hx, seat_h - st, sz * hz);
        p.add(
            "leg",
            if round {
                Part::rod(foot, knee, leg)
            } else {
                let c = (foot + knee) * 0.5;
                Part::turned_block(
                    c,
                    Quat::from_rotation_arc(Vec3::Y, (knee - foot).normalize()),
                    Vec3::new(leg, (knee - foot).length() * 0.5, leg),
                )
            },
        );
    }
    p.add(
        "seat",
        Part::block(
            Vec3::new(0.0, seat_h - st * 0.5, 0.0),
            Vec3::new(sw * 0.5, st * 0.5, sd * 0.5),
        ),
    );
    let recline = u(rng, 3.0, 12.0).to_radians();
    let q = Quat::from_rotation_x(-recline);
    let up_len = (top - seat_h) / recline.cos();
    let base_z = -hz;
    for s in [-1.0f32, 1.0] {
        let a = Vec3::new(s * hx, seat_h, base_z);
        let b = a + q * Vec3::Y * up_len;
        p.add("upright", Part::rod(a, b, leg * 0.9));
    }
    let along = |t: f32| Vec3::new(0.0, seat_h, base_z) + q * Vec3::Y * (up_len * t);
    if chance(rng, 0.5) {
        let ph = u(rng, 0.12, 0.30);
        let c = along(1.0) - q * Vec3::Y * (ph * 0.5 + 0.01);
        p.add(
            "back",
            Part::turned_block(c, q, Vec3::new(hx + leg, ph * 0.5, 0.01)),
        );
    } else {
        let n = rng.random_range(2..=4);
        for k in 0..n {
            let t = 1.0 - 0.03 - k as f32 * u(rng, 0.12, 0.2);
            p.add(
                "back",
                Part::turned_block(along(t.max(0.3)), q, Vec3::new(hx, 0.025, 0.01)),
            );
        }
    }
    on_floor(p)
}

/// Upholstered seating `seats` wide: plinth on feet, seat cushions, leaning back cushions,
/// arms (sofa sizes as furniture makers list them; see docs/furniture.md).
fn upholstered(rng: &mut impl Rng, kind: Furniture, seats: usize) -> Piece {
    let mut p = Piece::new(kind);
    // Seat 400–460 mm high and 500–600 mm deep, back top 750–900 mm, arms 550–650 mm high and
    // 80–250 mm wide, 550–700 mm of width per seat, 800–950 mm deep overall.
    let seat_h = u(rng, 0.40, 0.46);
    let depth = u(rng, 0.80, 0.95);
    let back_top = u(rng, 0.75, 0.90);
    let arm_h = u(rng, 0.55, 0.65).min(back_top - 0.05);
    let arm_w = u(rng, 0.08, 0.25);
    let per = u(rng, 0.55, 0.70);
    let inner = per * seats as f32;
    let width = inner + 2.0 * arm_w;
    let feet = u(rng, 0.04, 0.12);
    let cushion = u(rng, 0.10, 0.16);
    let frame_top = seat_h - cushion;
    let back_t = u(rng, 0.15, 0.25);
    let (z0, z1) = (-depth * 0.5, depth * 0.5);
    for (sx, sz) in [(-1.0f32, -1.0f32), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
        p.add(
            "foot",
            Part::slab(
                sx * (width * 0.5 - 0.05),
                0.0,
                sz * (depth * 0.5 - 0.05),
                Vec3::new(0.025, feet * 0.5 + 0.002, 0.025),
            ),
        );
    }
    p.add(
        "frame",
        Part::slab(
            0.0,
            feet,
            0.0,
            Vec3::new(width * 0.5, (frame_top - feet) * 0.5, depth * 0.5),
        ),
    );
    // The back frame behind the cushions, up to the back's top.
    p.add(
        "backframe",
        Part::slab(
            0.0,
            frame_top,
            z0 + 0.06,
            Vec3::new(width * 0.5, (back_top - 0.04 - frame_top) * 0.5, 0.06),
        ),
    );
    for s in [-1.0f32, 1.0] {
        p.add(
            "arm",
            Part::slab(
                s * (width * 0.5 - arm_w * 0.5),
                frame_top,
                0.0,
                Vec3::new(arm_w * 0.5, (arm_h - frame_top) * 0.5, depth * 0.5),
            ),
        );
        if kind == Furniture::Armchair && chance(rng, 0.3) {
            // A wing chair's wings.
            p.add(
                "wing",
                Part::slab(
                    s * (width * 0.5 - 0.04),
                    arm_h,
                    z0 + 0.2,
                    Vec3::new(0.04, (back_top + 0.1 - arm_h) * 0.5, 0.13),
                ),
            );
        }
    }
    let seat_z0 = z0 + 0.12 + back_t * 0.6;
    let seat_depth = z1 - seat_z0;
    for k in 0..seats {
        let x = -inner * 0.5 + per * (k as f32 + 0.5);
        p.add(
            "cushion",
            Part::slab(
                x,
                frame_top,
                seat_z0 + seat_depth * 0.5,
                Vec3::new(
                    per * 0.5 - 0.006,
                    cushion * 0.5 + u(rng, 0.0, 0.01),
                    seat_depth * 0.5,
                ),
            ),
        );
        let lean = u(rng, 8.0, 18.0).to_radians();
        let q = Quat::from_rotation_x(-lean);
        let h = back_top - seat_h + u(rng, -0.03, 0.03);
        let c = Vec3::new(x, seat_h + h * 0.5, z0 + 0.12 + back_t * 0.5);
        p.add(
            "backcushion",
            Part::turned_block(c, q, Vec3::new(per * 0.5 - 0.008, h * 0.5, back_t * 0.5)),
        );
    }
    // Throw cushions now and then.
    for _ in 0..rng.random_range(0..=seats.min(2)) {
        let x = u(rng, -inner * 0.4, inner * 0.4);
        let q = Quat::from_rotation_z(u(rng, -0.5, 0.5)) * Quat::from_rotation_x(-0.3);
        p.add(
            "pillow",
            Part::turned_block(
                Vec3::new(x, seat_h + 0.18, seat_z0 + 0.1),
                q,
                Vec3::new(0.2, 0.2, 0.06),
            ),
        );
    }
    p.tops.clear();
    p
}

pub fn sofa(rng: &mut impl Rng) -> Piece {
    let seats = rng.random_range(2..=3);
    upholstered(rng, Furniture::Sofa, seats)
}

pub fn armchair(rng: &mut impl Rng) -> Piece {
    upholstered(rng, Furniture::Armchair, 1)
}

#[cfg(test)]
mod tests {
    use super::super::tests::{bottom_y, draws, top_y};
    use super::*;

    #[test]
    fn office_chairs_stand_on_five_castors_with_seat_back_and_arms_at_en_1335_heights() {
        let mut arms = 0;
        for p in draws(office_chair) {
            assert_eq!(p.count("leg"), 5);
            assert_eq!(p.count("caster"), 5);
            assert!(p.count("column") >= 1 && p.count("seat") == 1 && p.count("back") == 1);
            assert!(bottom_y(&p, "caster").abs() < 1e-4, "castors on the floor");
            // The star base reaches 0.30–0.35 m from the column.
            let (lo, hi) = p.bounds_of("caster").unwrap();
            let reach = (hi - lo).x.max((hi - lo).z);
            assert!((0.45..0.71).contains(&reach), "base {reach}");
            let seat = top_y(&p, "seat");
            assert!((0.41..0.545).contains(&seat), "seat at {seat}");
            let back = top_y(&p, "back");
            assert!(
                back - seat >= 0.36 * 0.9,
                "back top {back} over seat {seat}"
            );
            assert!(bottom_y(&p, "back") > seat, "back above the seat");
            if p.count("armpad") > 0 {
                arms += 1;
                assert_eq!(p.count("armpad"), 2);
                let a = top_y(&p, "armpad") - seat;
                assert!((0.17..0.30).contains(&a), "armrest {a} above seat");
            }
        }
        assert!(arms > 100 && arms < 180, "{arms} of 200 with arms");
    }

    #[test]
    fn chairs_have_four_legs_a_seat_and_a_back() {
        for p in draws(chair) {
            assert_eq!(p.count("leg"), 4);
            assert_eq!(p.count("upright"), 2);
            assert!(p.count("back") >= 1);
            let seat = top_y(&p, "seat");
            // Lifted by at most a few millimetres where splayed legs' corners dip.
            assert!((0.43..=0.49).contains(&seat), "{seat}");
            let top = p.bounds().1.y;
            assert!((0.78..0.98).contains(&top), "{top}");
            assert!(bottom_y(&p, "leg").abs() < 0.03);
        }
    }

    #[test]
    fn sofas_and_armchairs_have_seats_backs_and_arms_at_their_heights() {
        for (f, kind, lo_w, hi_w) in [
            (sofa as fn(&mut _) -> Piece, Furniture::Sofa, 1.2, 2.6),
            (armchair, Furniture::Armchair, 0.6, 1.25),
        ] {
            for p in draws(f) {
                assert_eq!(p.kind, kind);
                assert_eq!(p.count("arm"), 2);
                assert!(p.count("cushion") >= 1);
                assert_eq!(p.count("cushion"), p.count("backcushion"));
                let seat = top_y(&p, "cushion");
                assert!((0.39..0.48).contains(&seat), "{seat}");
                let arm = top_y(&p, "arm");
                assert!((0.55..=0.65).contains(&arm), "{arm}");
                let (lo, hi) = p.bounds();
                let w = hi.x - lo.x;
                assert!((lo_w..hi_w).contains(&w), "{kind:?} width {w}");
                assert!((0.72..1.05).contains(&hi.y), "{kind:?} top {}", hi.y);
            }
        }
    }
}
