//! Scenes, ray casting and generation into HDF5: labels, depth, sets, determinism, shards, resume.

use glam::{Quat, Vec3};
use raycast_gen::generate::{run, Generator, RunConfig, Shard};
use raycast_gen::human::HumanModel;
use raycast_gen::render::{render, Scene};
use raycast_gen::scene::sets::{Camera, SetDef};
use raycast_gen::scene::shapes::Shape;

use dataset::test_util::assert_same_samples;
use dataset::{Compression, Reader};

fn model() -> HumanModel {
    HumanModel::default_human().unwrap()
}

fn small(set: u32, w: usize, h: usize) -> SetDef {
    let mut s = SetDef::preset(set).unwrap();
    s.camera = s.camera.resized(w, h);
    s
}

#[test]
fn a_sphere_renders_at_its_analytic_depth() {
    let cam = Camera::default().resized(160, 120);
    let (c, r) = (Vec3::new(0.1, -0.05, 3.0), 0.5f32);
    let scene = Scene {
        shapes: vec![Shape::sphere(c, r)],
        ..Default::default()
    };
    let f = render(&scene, &cam);
    let mut hits = 0;
    for y in 0..f.height {
        for x in 0..f.width {
            let d = Vec3::new(
                (x as f32 - cam.cx as f32) / cam.fx as f32,
                (y as f32 - cam.cy as f32) / cam.fy as f32,
                1.0,
            );
            // Ray t * d meets the sphere where |t d - c| = r; depth is z = t.
            let (a, b, cc) = (d.dot(d), d.dot(c), c.dot(c) - r * r);
            let disc = b * b - a * cc;
            let i = y * f.width + x;
            if disc > 1e-4 {
                let z = (b - disc.sqrt()) / a;
                assert!(
                    (f.depth[i] - z).abs() < 1e-3,
                    "pixel {x},{y}: {} vs analytic {z}",
                    f.depth[i]
                );
                assert_eq!(f.label[i], 0, "clutter is class 0");
                hits += 1;
            } else if disc < -1e-4 {
                assert_eq!(f.depth[i], cam.max_depth);
            }
        }
    }
    assert!(hits > 500, "{hits} sphere pixels");
    // Boxes and cones: the depth at the image centre is that of the near face / surface.
    let cube = Scene {
        shapes: vec![Shape::cuboid(
            Vec3::new(0.0, 0.0, 2.0),
            Quat::IDENTITY,
            Vec3::splat(0.25),
        )],
        ..Default::default()
    };
    let f = render(&cube, &Camera::default().resized(81, 61));
    assert!((f.depth[30 * 81 + 40] - 1.75).abs() < 1e-5);
    let cone = Scene {
        shapes: vec![Shape::cone(
            Vec3::new(0.0, 0.0, 2.0),
            Quat::IDENTITY,
            0.3,
            0.1,
            0.6,
        )],
        ..Default::default()
    };
    let f = render(&cone, &Camera::default().resized(81, 61));
    assert!(
        (f.depth[30 * 81 + 40] - 1.7).abs() < 1e-5,
        "cone cap at 1.7 m, got {}",
        f.depth[30 * 81 + 40]
    );
}

#[test]
fn set1_labels_mark_exactly_the_body_and_left_parts_fall_on_the_image_right() {
    let m = model();
    let g = Generator::new(&m, small(1, 160, 120), 11).unwrap();
    let mut seen = [0usize; 13];
    let (mut votes, mut agree) = ([0usize; 13], [0usize; 13]);
    for i in 0..6 {
        let s = g.generate(i).unwrap();
        let (d, l) = (&s.sample.depth, &s.sample.label);
        let mut count = [0usize; 13];
        let mut col_sum = [0f64; 13];
        for k in 0..d.len() {
            // No clutter in set 1: a pixel is labelled iff something (the body) was hit.
            assert_eq!(l[k] > 0, d[k] < 10.0, "sample {i} pixel {k}");
            seen[l[k] as usize] += 1;
            count[l[k] as usize] += 1;
            col_sum[l[k] as usize] += (k % 160) as f64;
        }
        assert!(s.placement.clutter.is_empty() && s.placement.occluder_fraction.is_none());
        assert_eq!(s.placement.rotation_deg, Vec3::ZERO);
        // Facing the camera, the person's left is on the image's right (larger column).
        for k in (1..=12).step_by(2) {
            if count[k] >= 10 && count[k + 1] >= 10 {
                votes[k] += 1;
                agree[k] +=
                    (col_sum[k] / count[k] as f64 > col_sum[k + 1] / count[k + 1] as f64) as usize;
            }
        }
    }
    for (k, &n) in seen.iter().enumerate().take(13).skip(1) {
        assert!(n > 0, "part {k} never appears");
    }
    // Head and torso halves never swap sides; limbs may cross (arms folded), but rarely.
    for k in [1, 3] {
        assert_eq!(agree[k], votes[k], "{}", dataset::CLASSES[k].name);
    }
    let (a, v): (usize, usize) = (
        (1..=12).map(|k| agree[k]).sum(),
        (1..=12).map(|k| votes[k]).sum(),
    );
    assert!(
        a as f64 >= 0.8 * v as f64,
        "left parts right of right parts in {a} of {v} cases"
    );
}

#[test]
fn set2_clutter_counts_stay_in_range_and_never_cut_the_body() {
    let m = model();
    let g = Generator::new(&m, small(2, 160, 120), 5).unwrap();
    let mut kinds = std::collections::HashSet::new();
    for i in 0..8 {
        let s = g.generate(i).unwrap();
        let n = s.placement.clutter.len();
        assert!((3..=5).contains(&n), "sample {i}: {n} clutter objects");
        kinds.extend(s.placement.clutter.iter().copied());
        let yaw = s.placement.rotation_deg.x;
        assert!((-15.0..=15.0).contains(&yaw));
        // Shapes are rebuilt exactly as placed: no body vertex lies inside any of them.
        let (scene, _) = {
            let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(
                raycast_gen::generate::sample_seed(5, i),
            );
            let body = g.bodies.sample(&mut rng, i).unwrap();
            raycast_gen::scene::compose(
                &m,
                &g.bodies.hulls,
                std::slice::from_ref(&body),
                &g.set,
                g.camera(),
                &mut rng,
            )
        };
        assert_eq!(scene.shapes.len(), n);
        for shape in &scene.shapes {
            assert!(
                !s.placement.people[0]
                    .vertices
                    .iter()
                    .any(|v| shape.contains(*v)),
                "sample {i}: clutter cuts the body"
            );
        }
        // Clutter is class 0 but present in depth.
        let clutter_px = s
            .sample
            .depth
            .iter()
            .zip(&s.sample.label)
            .filter(|(d, l)| **d < 10.0 && **l == 0)
            .count();
        assert!(clutter_px > 0, "sample {i}: no clutter visible");
    }
    assert_eq!(kinds.len(), 3, "cubes, spheres and cones all appear");
}

#[test]
fn set3_occluder_hides_the_fraction_it_drew() {
    let m = model();
    let (w, h) = (160, 120);
    let g = Generator::new(&m, small(3, w, h), 9).unwrap();
    for i in 0..6 {
        let s = g.generate(i).unwrap();
        let f = s
            .placement
            .occluder_fraction
            .expect("set 3 has an occluder");
        assert!((0.1 - 1.0 / w as f32..=0.5 + 1.0 / w as f32).contains(&f));
        // The plate is the nearest surface: its depth is the frame's minimum, and it covers
        // whole columns or rows.
        let zmin = s.sample.depth.iter().copied().fold(f32::INFINITY, f32::min);
        let covered = s
            .sample
            .depth
            .iter()
            .filter(|d| (**d - zmin).abs() < 1e-4)
            .count();
        let (cols, rows) = (
            (f * w as f32).round() as usize * h,
            (f * h as f32).round() as usize * w,
        );
        assert!(
            covered == cols || covered == rows,
            "sample {i}: {covered} pixels at the plate, fraction {f}"
        );
        assert!(s
            .sample
            .label
            .iter()
            .zip(&s.sample.depth)
            .all(|(l, d)| (*d - zmin).abs() >= 1e-4 || *l == 0));
    }
}

#[test]
fn set4_has_ten_to_thirty_objects_and_global_rotation() {
    let m = model();
    let g = Generator::new(&m, small(4, 80, 60), 2).unwrap();
    let mut yaws = Vec::new();
    for i in 0..5 {
        let s = g.generate(i).unwrap();
        assert!((10..=30).contains(&s.placement.clutter.len()));
        yaws.push(s.placement.rotation_deg.x);
        assert!(
            s.sample.label.iter().any(|&l| l > 0),
            "sample {i}: body hidden entirely"
        );
    }
    assert!(
        yaws.iter().any(|y| y.abs() > 30.0),
        "yaw spans the circle: {yaws:?}"
    );
}

#[allow(clippy::too_many_arguments)]
fn gen_file(
    m: &HumanModel,
    dir: &std::path::Path,
    name: &str,
    n: usize,
    shard: Shard,
    threads: usize,
    stop: Option<usize>,
    resume: bool,
) -> std::path::PathBuf {
    let g = Generator::new(m, small(2, 80, 60), 77).unwrap();
    let out = dir.join(name);
    let cfg = RunConfig {
        shard,
        threads,
        resume,
        ..RunConfig::new(out.clone(), n)
    };
    run(&g, &cfg, |_| {}, stop).unwrap();
    out
}

#[test]
fn thread_count_shards_and_resume_do_not_change_the_data() {
    let m = model();
    let dir = tempfile::tempdir().unwrap();
    let n = 6;
    let one = gen_file(&m, dir.path(), "t1.h5", n, Shard::WHOLE, 1, None, false);
    let two = gen_file(&m, dir.path(), "t2.h5", n, Shard::WHOLE, 2, None, false);
    assert_same_samples(&one, &two);

    let s0 = gen_file(
        &m,
        dir.path(),
        "s0.h5",
        n,
        Shard { index: 0, count: 2 },
        2,
        None,
        false,
    );
    let s1 = gen_file(
        &m,
        dir.path(),
        "s1.h5",
        n,
        Shard { index: 1, count: 2 },
        2,
        None,
        false,
    );
    assert_eq!(Reader::open(&s1).unwrap().indices().unwrap(), vec![3, 4, 5]);
    let merged = dir.path().join("merged.h5");
    dataset::merge(&[&s1, &s0], &merged, Compression::Gzip1, false, |_, _| {}).unwrap();
    assert_same_samples(&one, &merged);

    // Interrupted after 2 samples: the file is refused, then --resume completes it.
    let part = gen_file(&m, dir.path(), "r.h5", n, Shard::WHOLE, 2, Some(2), false);
    let e = Reader::open(&part).err().expect("incomplete file refused");
    assert!(e.to_string().contains("incomplete"), "{e}");
    let resumed = gen_file(&m, dir.path(), "r.h5", n, Shard::WHOLE, 1, None, true);
    assert_same_samples(&one, &resumed);
}

#[test]
fn ground_truth_is_consistent_with_the_image() {
    let m = model();
    let g = Generator::new(&m, small(1, 160, 120), 4).unwrap();
    let s = g.generate(0).unwrap();
    let t = &s.sample.truth;
    assert_eq!(t.person().joints.len(), 53);
    let cam = g.camera();
    // The head joint projects onto a head-labelled pixel's neighbourhood, in front of the camera.
    let head = t.person().joints[m.joint_index("head").unwrap()];
    assert!(head[2] > 1.0);
    let (u, v) = (
        (cam.fx * head[0] as f64 / head[2] as f64 + cam.cx) as usize,
        (cam.fy * head[1] as f64 / head[2] as f64 + cam.cy) as usize,
    );
    let near: Vec<u8> = (v.saturating_sub(6)..v + 6)
        .flat_map(|y| (u.saturating_sub(6)..u + 6).map(move |x| (x, y)))
        .filter(|&(x, y)| x < 160 && y < 120)
        .map(|(x, y)| s.sample.label[y * 160 + x])
        .collect();
    assert!(
        near.iter().any(|&l| l == 1 || l == 2),
        "head joint projects near head pixels"
    );
    for k in 0..12 {
        let a = glam::Vec3::from(t.person().part_axis[k]);
        assert!((a.length() - 1.0).abs() < 1e-4);
        assert!(t.person().part_centre[k][2] > 0.5);
    }
    // camera_from_body maps the body's bind-pose pelvis near the image.
    let mm = glam::Mat4::from_cols_array_2d(&t.person().camera_from_body).transpose();
    let pelvis = m.joint_heads()[m.joint_index("pelvis").unwrap()];
    assert!(mm.transform_point3(pelvis).z > 1.0);
}

#[test]
fn tracing_only_covered_pixels_gives_the_every_pixel_image() {
    use rand::SeedableRng;
    use raycast_gen::render::{trace, Bvh, Pixels};
    use raycast_gen::scene::compose;
    let m = model();
    for set in [2, 3, 4] {
        let g = Generator::new(&m, small(set, 160, 120), 3).unwrap();
        let cam = *g.camera();
        for i in 0..4 {
            let mut rng =
                rand_chacha::ChaCha8Rng::seed_from_u64(raycast_gen::generate::sample_seed(3, i));
            let body = g.bodies.sample(&mut rng, i).unwrap();
            let (scene, _) = compose(
                &m,
                &g.bodies.hulls,
                std::slice::from_ref(&body),
                &g.set,
                &cam,
                &mut rng,
            );
            let bvh = Bvh::build(&scene);
            let covered = trace(&scene, &cam, &bvh, Pixels::Covered);
            let all = trace(&scene, &cam, &bvh, Pixels::All);
            assert!(
                covered.rays < all.rays,
                "set {set} sample {i}: nothing skipped"
            );
            assert_eq!(covered.depth, all.depth, "set {set} sample {i}");
            assert_eq!(covered.label, all.label, "set {set} sample {i}");
        }
    }
}

/// `render` casts primary rays primitive by primitive; the BVH traversal is the reference.
/// Same depth bits, labels, persons, ray count and normals, on every preset with its rooms,
/// clutter, occluders and several people, at full 640×480 so that triangles cover few pixels.
#[test]
fn primitive_order_casting_gives_the_bvh_traversal_image_bit_for_bit() {
    use raycast_gen::render::{render, render_normals, trace, trace_normals, Bvh, Pixels};
    let m = model();
    for name in ["1", "2", "3", "4", "room", "room-tof", "room-people"] {
        let g = Generator::new(&m, SetDef::preset_named(name).unwrap(), 11).unwrap();
        let cam = *g.camera();
        for i in 0..3 {
            let x = g.generate(i).unwrap();
            let nobody = x.placement.people.is_empty();
            let scene = x.scene;
            let bvh = Bvh::build(&scene);
            let reference = trace(&scene, &cam, &bvh, Pixels::Covered);
            let binned = render(&scene, &cam);
            let bits = |f: &raycast_gen::render::Frame| {
                f.depth.iter().map(|d| d.to_bits()).collect::<Vec<_>>()
            };
            assert_eq!(bits(&binned), bits(&reference), "{name} sample {i}: depth");
            assert_eq!(binned, reference, "{name} sample {i}");
            assert_eq!(
                binned.label.iter().any(|&l| l > 0),
                !nobody,
                "{name} sample {i}: a person shows unless the frame has nobody"
            );
            let (fb, nb) = render_normals(&scene, &cam);
            let (fr, nr) = trace_normals(&scene, &cam, &bvh);
            assert_eq!(fb, fr, "{name} sample {i}: frame with normals");
            assert!(nb == nr, "{name} sample {i}: normals");
        }
    }
}

/// The Kinect's shadow rays, all at once without a BVH, answer as `Bvh::occluded` does for
/// each: surface points of room frames with several people and furniture, every 5th pixel,
/// towards the projector, plus starts beside and behind it (unbinned queries).
#[test]
fn batched_shadow_rays_answer_as_the_bvh_does() {
    use raycast_gen::render::{occluded_towards, render_normals, Bvh};
    let m = model();
    let mut blocked_total = 0;
    for name in ["room", "room-people"] {
        let g = Generator::new(&m, SetDef::preset_named(name).unwrap(), 21).unwrap();
        let cam = *g.camera();
        let k = cam.pinhole32();
        for i in 0..2 {
            let scene = g.generate(i).unwrap().scene;
            let (f, normals) = render_normals(&scene, &cam);
            let proj = Vec3::new(0.075, 0.0, 0.0);
            let mut starts: Vec<Vec3> = (0..f.depth.len())
                .step_by(5)
                .filter(|&p| f.depth[p] < cam.max_depth)
                .map(|p| {
                    let [x, y, _] = k.ray((p % cam.width) as f32, (p / cam.width) as f32);
                    let z = f.depth[p];
                    Vec3::new(x * z, y * z, z) + normals[p] * (1e-3 * z)
                })
                .collect();
            starts.extend([Vec3::new(0.5, 0.1, 0.0), Vec3::new(-0.3, 0.2, -0.5)]);
            let bvh = Bvh::build(&scene);
            let batched = occluded_towards(&scene, &starts, proj);
            for (q, &from) in starts.iter().enumerate() {
                assert_eq!(
                    batched[q],
                    bvh.occluded(&scene, from, proj),
                    "{name} sample {i}: query {q} from {from}"
                );
            }
            blocked_total += batched.iter().filter(|&&b| b).count();
        }
    }
    assert!(blocked_total > 100, "shadows occur: {blocked_total}");
}
