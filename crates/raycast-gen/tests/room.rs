//! Rooms, camera mounts and sensor models: the floor under the feet, furniture and walls that
//! never cut the body, Kinect v1 shadows, disparity steps and axial noise, ToF flying pixels,
//! no-reading pixels, determinism of the room preset and clear errors for bad sets.

use glam::{Quat, Vec3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use raycast_gen::generate::{run, Generator, RunConfig, Shard};
use raycast_gen::human::HumanModel;
use raycast_gen::render::{Plane, Scene};
use raycast_gen::scene::sets::{Camera, SetDef};
use raycast_gen::scene::shapes::Shape;
use raycast_gen::sensor::{capture, kinect, SensorKind, SensorParams};

use dataset::{Compression, Reader};

fn model() -> HumanModel {
    HumanModel::default_human().unwrap()
}

fn small(name: &str, w: usize, h: usize) -> SetDef {
    let mut s = SetDef::preset_named(name).unwrap();
    s.camera = s.camera.resized(w, h);
    s
}

/// A wall facing the camera at depth z (inside: z' < z).
fn wall(z: f32) -> Plane {
    Plane {
        normal: Vec3::new(0.0, 0.0, -1.0),
        offset: z,
    }
}

/// Kinect v1 with only the effect under test switched on.
fn quiet() -> SensorParams {
    SensorParams {
        noise_scale: Some(0.0),
        lateral_jitter_px: Some(0.0),
        edge_dropout: Some(0.0),
        min_range_m: Some(0.5),
        max_range_m: Some(9.0),
        border_share: Some(0.0),
        ..Default::default()
    }
}

#[test]
fn the_floor_touches_the_feet_and_nothing_cuts_the_body() {
    let m = model();
    let g = Generator::new(&m, small("room", 160, 120), 3).unwrap();
    let mut furniture = 0;
    let mut cut = 0;
    let mut placed = 0;
    for i in 0..12 {
        let s = g.generate(i).unwrap();
        let mount = s.placement.mount.as_ref().expect("room preset has a mount");
        furniture += s.placement.furniture.len();
        if s.placement.people.is_empty() {
            // Nobody in this frame (the room preset's empty share): nothing to cut.
            continue;
        }
        placed += 1;
        let f = mount.floor;
        let lowest = s.placement.people[0]
            .vertices
            .iter()
            .map(|v| f.normal.dot(*v) + f.offset)
            .fold(f32::INFINITY, f32::min);
        assert!(
            lowest.abs() < 0.01,
            "sample {i}: lowest vertex {lowest} m above the floor"
        );
        assert!((0.5..=2.2).contains(&mount.height_m));
        assert!(
            (f.offset - mount.height_m).abs() < 1e-4,
            "camera height above the floor"
        );
        cut += mount.cut as usize;
        let scene = &s.scene;
        assert!(scene.planes.len() >= 2, "floor and back wall");
        for p in &scene.planes {
            assert!(p.offset > 0.0, "sample {i}: camera outside the room");
            let worst = s.placement.people[0]
                .vertices
                .iter()
                .map(|v| p.normal.dot(*v) + p.offset)
                .fold(f32::INFINITY, f32::min);
            assert!(
                worst > -1e-3,
                "sample {i}: a wall cuts the body ({worst} m)"
            );
        }
        for shape in &scene.shapes {
            assert!(
                !s.placement.people[0]
                    .vertices
                    .iter()
                    .any(|v| shape.contains(*v)),
                "sample {i}: furniture cuts the body"
            );
        }
    }
    assert!(furniture > 12 * 5, "{furniture} pieces in 12 rooms");
    assert!(placed >= 6, "only {placed} of 12 frames with a person");
    let _ = cut;
}

#[test]
fn kinect_shadows_fall_away_from_the_projector_with_the_baseline_width() {
    let cam = Camera::default().resized(160, 120);
    let (fx, cx) = (cam.fx as f32, cam.cx as f32);
    for (zp, zw) in [(1.0f32, 3.5f32), (1.5, 4.0)] {
        // A thin board with its left edge between pixel centres, before a wall.
        let xl = (52.3 - cx) * zp / fx;
        let half = Vec3::new(0.25, 0.3, 0.01);
        let scene = Scene {
            shapes: vec![Shape::cuboid(
                Vec3::new(xl + half.x, 0.0, zp + half.z),
                Quat::IDENTITY,
                half,
            )],
            planes: vec![wall(zw)],
            ..Default::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let f = capture(&scene, &cam, SensorKind::KinectV1, &quiet(), &mut rng).unwrap();
        let y = 60;
        let row = &f.depth[y * 160..(y + 1) * 160];
        let zeros: Vec<usize> = (0..160).filter(|&x| row[x] == 0.0).collect();
        let want = fx * 0.075 * (1.0 / zp - 1.0 / zw);
        let left = zeros.iter().filter(|&&x| (x as f32) < 52.3).count() as f32;
        let right = zeros.len() as f32 - left;
        assert!(
            (left - want).abs() <= 1.0,
            "board at {zp} m, wall at {zw} m: {left} shadow pixels, geometry says {want:.2}"
        );
        assert_eq!(right, 0.0, "no shadow on the projector's side: {zeros:?}");
        // The band is contiguous and ends at the board's edge.
        assert_eq!(*zeros.last().unwrap(), 52);
    }
}

#[test]
fn kinect_depth_steps_follow_the_eighth_pixel_disparity_rule() {
    let cam = Camera::default().resized(160, 120);
    // One disparity step is 1/8 px at f = 525 (the 640-wide sensor's pixels), b = 7.5 cm.
    let bf = 0.075f32 * 525.0;
    for z0 in [2.0f32, 3.0] {
        // A plane slanted in x: z = z0 + 0.4 x.
        let n = Vec3::new(0.4, 0.0, -1.0);
        let scene = Scene {
            planes: vec![Plane {
                normal: n.normalize(),
                offset: z0 / n.length(),
            }],
            ..Default::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let f = capture(&scene, &cam, SensorKind::KinectV1, &quiet(), &mut rng).unwrap();
        let mut levels: Vec<f32> = f
            .depth
            .iter()
            .copied()
            .filter(|&z| (z - z0).abs() < 0.1)
            .collect();
        levels.sort_by(f32::total_cmp);
        levels.dedup();
        assert!(levels.len() >= 5, "{levels:?}");
        for z in &levels {
            let d8 = bf / z * 8.0;
            assert!(
                (d8 - d8.round()).abs() < 0.01,
                "{z} m is not a 1/8-px disparity level"
            );
        }
        let step = z0 * z0 / (8.0 * bf);
        for pair in levels.windows(2) {
            let gap = pair[1] - pair[0];
            let expect = (pair[0] + pair[1]) * 0.5;
            let expect = expect * expect / (8.0 * bf);
            assert!(
                (gap / expect - 1.0).abs() < 0.02,
                "gap {gap} at {} m, rule says {expect}",
                pair[0]
            );
        }
        let mid = levels.windows(2).map(|p| p[1] - p[0]).sum::<f32>() / (levels.len() - 1) as f32;
        assert!(
            (mid / step - 1.0).abs() < 0.05,
            "mean step {mid} vs {step} at {z0} m"
        );
    }
    // The numbers the model's comments quote.
    assert!((4.0 / (8.0 * bf) - 0.0127).abs() < 1e-4);
    assert!((9.0 / (8.0 * bf) - 0.0286).abs() < 1e-4);
}

#[test]
fn kinect_axial_noise_on_a_flat_wall_matches_the_model() {
    let cam = Camera::default().resized(160, 120);
    for z in [1.0f32, 2.0, 3.0] {
        let scene = Scene {
            planes: vec![wall(z)],
            ..Default::default()
        };
        let p = SensorParams {
            lateral_jitter_px: Some(0.0),
            edge_dropout: Some(0.0),
            border_share: Some(0.0),
            ..Default::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(z as u64);
        let f = capture(&scene, &cam, SensorKind::KinectV1, &p, &mut rng).unwrap();
        let v: Vec<f64> = f.depth.iter().map(|&d| d as f64).collect();
        assert!(
            v.iter().all(|&d| d > 0.0),
            "a flat wall at {z} m reads everywhere"
        );
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let sd = (v.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
        let model = kinect::axial_sigma(z) as f64;
        assert!(
            (sd / model - 1.0).abs() < 0.10,
            "wall at {z} m: σ {sd:.5} m, Nguyen et al. say {model:.5} m"
        );
        assert!(
            (mean - z as f64).abs() < 0.5 * model + 0.002,
            "mean {mean} at {z} m"
        );
    }
}

#[test]
fn tof_mixes_depths_along_edges_and_drops_out_of_range() {
    let cam = Camera::default().resized(160, 120);
    let scene = Scene {
        shapes: vec![Shape::cuboid(
            Vec3::new(0.0, 0.0, 1.5),
            Quat::IDENTITY,
            Vec3::new(0.3, 0.3, 0.01),
        )],
        planes: vec![wall(3.0)],
        ..Default::default()
    };
    let p = SensorParams {
        noise_scale: Some(0.0),
        ..Default::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let f = capture(&scene, &cam, SensorKind::Tof, &p, &mut rng).unwrap();
    let flying = f.depth.iter().filter(|&&z| z > 1.6 && z < 2.9).count();
    assert!(flying > 5, "{flying} flying pixels");
    // No projector: no shadow band, so only edge pixels differ from board or wall.
    assert!(flying < 600, "{flying} flying pixels");
    // Beyond 4.5 m: nothing.
    let far = Scene {
        planes: vec![wall(5.0)],
        ..Default::default()
    };
    let f = capture(&far, &cam, SensorKind::Tof, &p, &mut rng).unwrap();
    assert!(f.depth.iter().all(|&z| z == 0.0));
}

#[test]
fn sensors_write_zero_for_no_reading_and_keep_the_true_labels() {
    let m = model();
    for name in ["room", "room-tof"] {
        let real = Generator::new(&m, small(name, 160, 120), 8).unwrap();
        let mut ideal_set = small(name, 160, 120);
        ideal_set.sensor = Some(SensorKind::Ideal);
        let ideal = Generator::new(&m, ideal_set, 8).unwrap();
        let mut zeros = 0;
        for i in 0..3 {
            let a = real.generate(i).unwrap();
            let b = ideal.generate(i).unwrap();
            assert_eq!(
                a.sample.label, b.sample.label,
                "{name} {i}: labels are the truth"
            );
            assert_eq!(a.sample.truth, b.sample.truth);
            // The room preset reads out to 9.5 m (OpenNI's Kinect v1), room-tof to 4.5 m.
            let (lo, hi) = if name == "room" {
                (0.8, 9.5)
            } else {
                (0.5, 4.5)
            };
            let (w, h) = (160usize, 120usize);
            let out = |t: f32| t >= 10.0 || t < lo || t > hi;
            for (k, (&d, &t)) in a.sample.depth.iter().zip(&b.sample.depth).enumerate() {
                // Noise and disparity steps spread a reading past the range it was cut at
                // (σ ≈ 15 cm and 28 cm steps near 9.5 m).
                assert!(
                    d == 0.0 || (d > lo - 0.1 && d < hi * 1.1 + 0.1),
                    "{name}: depth {d}"
                );
                // Lateral jitter may read a neighbour, so the neighbourhood must be out.
                let (x, y) = (k % w, k / w);
                let hood = (y.saturating_sub(1)..(y + 2).min(h))
                    .flat_map(|yy| (x.saturating_sub(1)..(x + 2).min(w)).map(move |xx| yy * w + xx))
                    .all(|j| out(b.sample.depth[j]));
                if out(t) && hood {
                    assert_eq!(d, 0.0, "{name}: a reading where the device has none");
                }
            }
            zeros += a.sample.depth.iter().filter(|&&d| d == 0.0).count();
        }
        assert!(zeros > 0, "{name}: no pixel without a reading");
    }
}

#[test]
fn room_presets_do_not_depend_on_threads_shards_or_resume() {
    use dataset::test_util::assert_same_samples;
    let m = model();
    let dir = tempfile::tempdir().unwrap();
    for preset in ["room", "room-tof", "room-people"] {
        let g = Generator::new(&m, small(preset, 80, 60), 21).unwrap();
        let gen = |name: &str, shard: Shard, threads: usize, stop: Option<usize>, resume: bool| {
            let out = dir.path().join(format!("{preset}-{name}.h5"));
            let cfg = RunConfig {
                shard,
                threads,
                resume,
                ..RunConfig::new(out.clone(), 6)
            };
            run(&g, &cfg, |_| {}, stop).unwrap();
            out
        };
        let one = gen("t1", Shard::WHOLE, 1, None, false);
        let two = gen("t2", Shard::WHOLE, 2, None, false);
        assert_same_samples(&one, &two);
        let sensor = if preset == "room-tof" {
            "tof"
        } else {
            "kinect-v1"
        };
        assert!(Reader::open(&one).unwrap().meta().set_json.contains(sensor));
        let s0 = gen("s0", Shard { index: 0, count: 2 }, 2, None, false);
        let s1 = gen("s1", Shard { index: 1, count: 2 }, 2, None, false);
        let merged = dir.path().join(format!("{preset}-merged.h5"));
        dataset::merge(&[&s1, &s0], &merged, Compression::Gzip1, false, |_, _| {}).unwrap();
        assert_same_samples(&one, &merged);
        gen("r", Shard::WHOLE, 2, Some(2), false);
        let resumed = gen("r", Shard::WHOLE, 1, None, true);
        assert_same_samples(&one, &resumed);
    }
}

#[test]
fn presets_by_name_and_bad_sets_give_clear_errors() {
    assert_eq!(
        SetDef::preset_named("2").unwrap(),
        SetDef::preset(2).unwrap()
    );
    assert_eq!(
        SetDef::preset_named("set4").unwrap(),
        SetDef::preset(4).unwrap()
    );
    assert_eq!(
        SetDef::preset_named("room-tof").unwrap().sensor_kind(),
        SensorKind::Tof
    );
    let e = SetDef::preset_named("kitchen").unwrap_err().to_string();
    assert!(e.contains("room-tof"), "{e}");
    let e = "kinect-v2".parse::<SensorKind>().unwrap_err().to_string();
    assert!(
        e.contains("unknown sensor") && e.contains("kinect-v1"),
        "{e}"
    );

    let dir = tempfile::tempdir().unwrap();
    let base = r#"
name = "my-room"
yaw_deg = [-180.0, 180.0]
distance_m = [1.5, 4.5]
sensor = "kinect-v1"
[room]
back_wall_gap_m = [0.3, 4.0]
side_wall_share = 0.5
side_wall_gap_m = [0.3, 3.0]
ceiling_share = 0.5
ceiling_height_m = [2.4, 3.2]
furniture_count = [1, 4]
[mount]
height_m = [0.5, 2.2]
pitch_deg = [-35.0, 10.0]
distance_m = [0.8, 6.0]
cut_share = 0.2
"#
    .to_string();
    let check = |edit: &dyn Fn(&str) -> String, want: &str| {
        let p = dir.path().join("bad.toml");
        std::fs::write(&p, edit(&base)).unwrap();
        let e = SetDef::from_file(&p).unwrap_err().to_string();
        assert!(e.contains(want), "wanted '{want}' in: {e}");
    };
    let p = dir.path().join("ok.toml");
    std::fs::write(&p, &base).unwrap();
    let ok = SetDef::from_file(&p).unwrap();
    assert_eq!(ok.sensor_kind(), SensorKind::KinectV1);
    // The room preset round-trips through TOML.
    let room = SetDef::preset_named("room").unwrap();
    std::fs::write(&p, toml::to_string(&room).unwrap()).unwrap();
    assert_eq!(SetDef::from_file(&p).unwrap(), room);
    check(
        &|s| s.replace("sensor = \"kinect-v1\"", "sensor = \"lidar\""),
        "unknown variant",
    );
    check(
        &|s| s.replace("height_m = [0.5, 2.2]", "height_m = [-0.5, 2.2]"),
        "mount.height_m",
    );
    check(
        &|s| s.replace("distance_m = [0.8, 6.0]", "distance_m = [6.0, 0.8]"),
        "not an ordered",
    );
    check(
        &|s| {
            s.replace(
                "ceiling_height_m = [2.4, 3.2]",
                "ceiling_height_m = [1.5, 1.8]",
            )
        },
        "room too small for the camera",
    );
    check(
        &|s| {
            s.replace(
                "side_wall_gap_m = [0.3, 3.0]",
                "side_wall_gap_m = [0.0, 3.0]",
            )
        },
        "room too small for the camera",
    );
    check(
        &|s| {
            s.replace(
                "back_wall_gap_m = [0.3, 4.0]",
                "back_wall_gap_m = [-1.0, 4.0]",
            )
        },
        "must not be negative",
    );
    check(
        &|s| s.replace("[room]", "[sensor_params]\nmin_range_m = -1.0\n[room]"),
        "min_range_m",
    );
    check(
        &|s| {
            s.replace(
                "[room]",
                "[sensor_params]\nmin_range_m = 5.0\nmax_range_m = 1.0\n[room]",
            )
        },
        "not below",
    );
}

#[test]
fn preview_marks_no_reading_pixels() {
    let depth = [0.0f32, 1.0, 2.0, 10.0];
    let img = raycast_gen::preview::depth_image(&depth, 4, 1, 10.0);
    assert_eq!(img.get_pixel(0, 0).0, raycast_gen::preview::NO_READING);
    assert_eq!(img.get_pixel(3, 0).0, [0, 0, 0]);
    for x in 1..3 {
        assert_ne!(img.get_pixel(x, 0).0, raycast_gen::preview::NO_READING);
    }
}

#[test]
fn several_people_stand_on_the_floor_apart_labelled_and_in_the_instance_map() {
    let m = model();
    // Frames with nobody are tested apart (tests/furnished.rs); here every frame has people.
    let mut set = small("room-people", 160, 120);
    set.empty_share = None;
    let g = Generator::new(&m, set, 8).unwrap();
    let (mut crowds, mut seen_two) = (0, 0);
    for i in 0..10 {
        let s = g.generate(i).unwrap();
        let people = &s.placement.people;
        assert_eq!(s.sample.truth.people.len(), people.len());
        // Nobody (the empty share) or one to five.
        assert!(people.len() <= 5);
        crowds += (people.len() > 1) as usize;
        let mount = s.placement.mount.as_ref().unwrap();
        let f = mount.floor;
        let world = mount.camera_from_world.inverse();
        let mut footprints = Vec::new();
        for (k, p) in people.iter().enumerate() {
            let lowest = p
                .vertices
                .iter()
                .map(|v| f.normal.dot(*v) + f.offset)
                .fold(f32::INFINITY, f32::min);
            assert!(
                lowest.abs() < 0.01,
                "sample {i} person {k}: {lowest} m above the floor"
            );
            for plane in &s.scene.planes {
                let worst = p
                    .vertices
                    .iter()
                    .map(|v| plane.normal.dot(*v) + plane.offset)
                    .fold(f32::INFINITY, f32::min);
                assert!(worst > -1e-3, "sample {i} person {k}: a wall cuts the body");
            }
            for shape in &s.scene.shapes {
                assert!(
                    !p.vertices.iter().any(|v| shape.contains(*v)),
                    "sample {i} person {k}: furniture cuts the body"
                );
            }
            // Floor footprint in the world frame: disjoint footprints cannot interpenetrate.
            let (mut x0, mut x1, mut z0, mut z1) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
            for v in &p.vertices {
                let w = world.transform_point3(*v);
                (x0, x1, z0, z1) = (x0.min(w.x), x1.max(w.x), z0.min(w.z), z1.max(w.z));
            }
            for (k2, &(a0, a1, b0, b1)) in footprints.iter().enumerate() {
                let overlap = x0 < a1 && a0 < x1 && z0 < b1 && b0 < z1;
                assert!(
                    !overlap,
                    "sample {i}: persons {k2} and {k} overlap on the floor"
                );
            }
            footprints.push((x0, x1, z0, z1));
        }
        // Person pixels and instance pixels are the same pixels; ids name placed people.
        let (label, inst) = (&s.sample.label, &s.sample.instance);
        for (l, p) in label.iter().zip(inst) {
            assert_eq!(*l > 0, *p > 0, "sample {i}: label {l} with instance {p}");
            assert!((*p as usize) <= people.len());
        }
        let visible = (1..=people.len() as u8)
            .filter(|k| inst.contains(k))
            .count();
        seen_two += (visible >= 2) as usize;
    }
    assert!(
        crowds >= 5,
        "only {crowds} of 10 samples hold several people"
    );
    assert!(
        seen_two >= 3,
        "only {seen_two} of 10 samples show two people"
    );
}

#[test]
fn room_people_stand_in_everyday_poses_and_in_groups() {
    use raycast_gen::human::limits::Limits;
    let m = model();
    let mut set = small("room-people", 160, 120);
    set.standing_share = Some(1.0);
    set.group_share = Some(1.0);
    set.people = Some((2, 3));
    set.empty_share = None;
    let g = Generator::new(&m, set, 21).unwrap();
    let standing = Limits::standing(&m);
    let mut gaps = Vec::new();
    for i in 0..8 {
        let s = g.generate(i).unwrap();
        for b in &s.bodies {
            assert!(
                standing.contains(&b.pose),
                "sample {i}: a pose outside the standing table"
            );
        }
        // Placed beside someone: the nearest other body centre is within 1.5 m.
        let mount = s.placement.mount.as_ref().unwrap();
        let world = mount.camera_from_world.inverse();
        let centres: Vec<Vec3> = s
            .placement
            .people
            .iter()
            .map(|p| {
                let sum: Vec3 = p.vertices.iter().map(|v| world.transform_point3(*v)).sum();
                sum / p.vertices.len() as f32
            })
            .collect();
        for (k, c) in centres.iter().enumerate().skip(1) {
            let near = centres
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != k)
                .map(|(_, o)| Vec3::new(c.x - o.x, 0.0, c.z - o.z).length())
                .fold(f32::INFINITY, f32::min);
            gaps.push(near);
        }
    }
    // A person whose neighbour leaves no room in view stands elsewhere: most, not all, are near.
    assert!(gaps.len() >= 8, "only {} further people placed", gaps.len());
    let near = gaps.iter().filter(|&&g| g < 1.5).count();
    assert!(
        near * 4 >= gaps.len() * 3,
        "{near} of {} stand within 1.5 m of another: {gaps:?}",
        gaps.len()
    );
}

#[test]
fn kinect_frames_can_carry_a_no_reading_band_along_the_edges() {
    let cam = Camera::default().resized(160, 120);
    let scene = Scene {
        planes: vec![wall(2.0)],
        ..Default::default()
    };
    let p = SensorParams {
        border_share: Some(1.0),
        border_max_px: Some(32.0),
        ..quiet()
    };
    let mut banded = 0;
    for seed in 0..6 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let f = capture(&scene, &cam, SensorKind::KinectV1, &p, &mut rng).unwrap();
        // 32 native (640-wide) pixels are 8 at 160 wide: every zero lies within 8 px of an edge,
        // and the centre always reads.
        for y in 0..120 {
            for x in 0..160 {
                let edge = x.min(159 - x).min(y).min(119 - y);
                if f.depth[y * 160 + x] == 0.0 {
                    assert!(
                        edge < 8,
                        "seed {seed}: a hole at ({x}, {y}), {edge} px inside"
                    );
                }
            }
        }
        assert!(f.depth[60 * 160 + 80] > 0.0);
        banded += f.depth.contains(&0.0) as usize;
    }
    assert!(banded >= 4, "only {banded} of 6 frames have a band");
}
