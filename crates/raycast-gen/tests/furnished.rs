//! Furnished rooms: frames with nobody in them (valid end to end, all labels 0), the furniture
//! kinds a room holds, person-sized things that are not people, and things close to the camera.

use glam::Vec3;
use raycast_gen::generate::{run, Generator, RunConfig};
use raycast_gen::human::HumanModel;
use raycast_gen::scene::room::Furniture;
use raycast_gen::scene::sets::SetDef;

use dataset::Reader;

fn small(name: &str) -> SetDef {
    SetDef::preset_named(name).unwrap().resized(80, 60)
}

#[test]
fn three_in_ten_room_frames_show_nobody_and_label_nothing() {
    let m = HumanModel::default_human().unwrap();
    for name in ["room", "room-people"] {
        let g = Generator::new(&m, small(name), 4).unwrap();
        let n = 80;
        let mut empty = 0;
        for i in 0..n {
            let s = g.generate(i).unwrap();
            if s.placement.people.is_empty() {
                empty += 1;
                assert!(s.sample.truth.people.is_empty());
                assert!(s.sample.label.iter().all(|&l| l == 0), "{name} {i}");
                assert!(s.sample.instance.iter().all(|&p| p == 0), "{name} {i}");
                assert!(s.bodies.is_empty());
                // The room is still there: floor, walls and furniture.
                assert!(s.scene.planes.len() >= 2 && s.scene.triangles.is_empty());
                assert!(s.sample.depth.iter().any(|&d| d > 0.0 && d < 10.0));
            } else {
                assert!(!s.sample.truth.people.is_empty());
            }
        }
        let share = empty as f32 / n as f32;
        assert!(
            (0.22..0.40).contains(&share),
            "{name}: {empty} of {n} frames with nobody"
        );
    }
}

#[test]
fn frames_with_nobody_go_through_the_file_and_back() {
    let m = HumanModel::default_human().unwrap();
    let mut set = small("room-people");
    set.empty_share = Some(0.5);
    let g = Generator::new(&m, set, 9).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rooms.h5");
    let cfg = RunConfig {
        threads: 2,
        ..RunConfig::new(out.clone(), 12)
    };
    run(&g, &cfg, |_| {}, None).unwrap();
    let r = Reader::open_samples(&out).unwrap();
    let mut nobody = 0;
    for i in 0..r.len() {
        let want = g.generate(i as u64).unwrap().sample;
        let t = r.truth(i).unwrap();
        assert_eq!(t.people.len(), want.truth.people.len(), "sample {i}");
        assert_eq!(r.label(i).unwrap(), want.label);
        if t.people.is_empty() {
            nobody += 1;
            assert!(r.label(i).unwrap().iter().all(|&l| l == 0));
            assert!(r.instance(i).unwrap().iter().all(|&p| p == 0));
        }
    }
    assert!(nobody >= 3, "{nobody} of 12 with nobody");
}

#[test]
fn rooms_hold_many_kinds_hard_negatives_and_things_near_the_camera() {
    let m = HumanModel::default_human().unwrap();
    let g = Generator::new(&m, small("room"), 6).unwrap();
    let n = 40;
    let mut kinds = std::collections::HashSet::new();
    let (mut negatives, mut near, mut pieces) = (0, 0, 0);
    for i in 0..n {
        let s = g.generate(i).unwrap();
        let f = &s.placement.furniture;
        pieces += f.len();
        kinds.extend(f.iter().copied());
        negatives += f.iter().any(|k| k.person_sized()) as usize;
        // Something within 1.5 m of the camera (the camera frame's origin).
        near += s.scene.shapes.iter().any(|sh| {
            let a = sh.aabb();
            let (lo, hi) = (Vec3::from(a.min), Vec3::from(a.max));
            Vec3::ZERO.clamp(lo, hi).length() < 1.5
        }) as usize;
    }
    assert!(pieces > n as usize * 10, "{pieces} pieces in {n} rooms");
    for k in [
        Furniture::OfficeChair,
        Furniture::Desk,
        Furniture::Bookcase,
        Furniture::CoatStand,
        Furniture::Plant,
        Furniture::Door,
        Furniture::Monitor,
    ] {
        assert!(kinds.contains(&k), "no {k:?} in {n} rooms: {kinds:?}");
    }
    assert!(kinds.len() >= 18, "{} kinds: {kinds:?}", kinds.len());
    assert!(
        negatives * 2 >= n as usize,
        "{negatives} of {n} rooms with a hard negative"
    );
    assert!(
        near * 4 >= n as usize,
        "{near} of {n} rooms with something near the camera"
    );
}
