//! Cross-module and CLI tests of the pose stage on synthetic shapes and tiny contract files.

use std::path::{Path, PathBuf};

use dataset::{test_util, Compression, Intrinsics, Kind, Writer};
use glam::DVec3;
use pose::cloud::{part_clouds, CloudParams, Frame};
use pose::fit::{fit_points, FitParams};
use pose::score::axis_angle_deg;
use pose::synth::{self, Rng, Tube};
use pose::Options;

/// Upper arm (class 5) hanging down at 2.5 m, 30 cm long, 4.5 cm radius.
fn upper_arm() -> Tube {
    Tube {
        centre: DVec3::new(0.2, 0.0, 2.5),
        axis: DVec3::Y,
        length: 0.30,
        radius: 0.045,
        class: 5,
    }
}

fn render_fit(tube: Tube, params: &FitParams) -> pose::fit::Fit {
    let (w, h) = (320, 240);
    let k = Intrinsics::kinect(w, h);
    let (depth, label) = synth::render(w, h, &k, 10.0, &[tube]);
    let clouds = part_clouds(
        &Frame {
            width: w,
            height: h,
            depth: &depth,
            label: &label,
        },
        &k,
        10.0,
        &CloudParams::default(),
        "render",
    )
    .unwrap();
    fit_points(clouds.part(tube.class), params).unwrap()
}

#[test]
fn rendered_cylinder_axis_and_visible_surface_bias() {
    let mut rng = Rng::new(21);
    let ray = upper_arm().centre.normalize();
    for params in [FitParams::plain(), FitParams::robust()] {
        let (mut bias, mut worst_axis) = (Vec::new(), 0.0f64);
        for trial in 0..12 {
            // First half: axis in the plane facing the camera; second half: tilted up to 30° out of it.
            let tilt = if trial < 6 {
                0.0
            } else {
                (rng.uniform() - 0.5) * 60f64.to_radians()
            };
            let q = glam::DQuat::from_axis_angle(ray, rng.uniform() * std::f64::consts::PI);
            let side = ray.cross(DVec3::Y).normalize();
            let axis = q * (glam::DQuat::from_axis_angle(side, tilt) * DVec3::Y);
            let tube = Tube {
                axis,
                ..upper_arm()
            };
            let f = render_fit(tube, &params);
            let err = axis_angle_deg(f.axis(), axis).unwrap();
            worst_axis = worst_axis.max(err);
            assert!(
                err < 1.0,
                "{:?} trial {trial}: axis off by {err:.2}°",
                params.method
            );
            if trial < 6 {
                // Only the front of the tube is seen, so the mean sits in front of the axis.
                let off = tube.centre - f.centre;
                assert!(
                    off.reject_from(ray).length() < 0.002,
                    "lateral offset {:.1} mm",
                    off.reject_from(ray).length() * 1e3
                );
                bias.push(off.dot(ray));
            }
        }
        // Pixels sample the visible half evenly in the image, i.e. with density ∝ cos(incidence),
        // so the offset toward the camera is π r / 4 = 35.3 mm for r = 45 mm.
        let mean = bias.iter().sum::<f64>() / bias.len() as f64;
        eprintln!("{:?}: worst axis error {worst_axis:.2}°, centre {:.1} mm nearer the camera than the axis", params.method, mean * 1e3);
        assert!(
            (mean - std::f64::consts::FRAC_PI_4 * 0.045).abs() < 0.003,
            "bias {:.1} mm",
            mean * 1e3
        );
    }
}

fn cutoff() -> f64 {
    FitParams::robust().cutoff
}

/// Rendered upper arm (class 5) whose cloud has `share` of its points replaced by points of a
/// forearm bent `elbow_deg` at the elbow, in the image plane (`toward_camera` false) or towards
/// the camera: Figure 6.5's failure. Forearm points come from its first `reach` share of length.
/// Returns the cloud, the clean cloud's plain centre (so the visible-surface bias cancels) and
/// the true axis.
fn contaminated(
    rng: &mut Rng,
    elbow_deg: f64,
    toward_camera: bool,
    share: f64,
    reach: f64,
) -> (Vec<DVec3>, DVec3, DVec3) {
    let (w, h) = (640, 480);
    let k = Intrinsics::kinect(w, h);
    let arm = upper_arm();
    let elbow = arm.centre + arm.axis * (arm.length / 2.0);
    let bend = if toward_camera {
        glam::DQuat::from_rotation_x(elbow_deg.to_radians())
    } else {
        glam::DQuat::from_rotation_z(elbow_deg.to_radians())
    };
    let fa = bend * arm.axis;
    let fore = Tube {
        centre: elbow + fa * 0.13,
        axis: fa,
        length: 0.26,
        radius: 0.035,
        class: 7,
    };
    let (depth, label) = synth::render(w, h, &k, 10.0, &[arm, fore]);
    let c = part_clouds(
        &Frame {
            width: w,
            height: h,
            depth: &depth,
            label: &label,
        },
        &k,
        10.0,
        &CloudParams::default(),
        "arm",
    )
    .unwrap();
    let clean = c.part(5).to_vec();
    let near: Vec<DVec3> = c
        .part(7)
        .iter()
        .copied()
        .filter(|p| (*p - elbow).dot(fa) <= reach * fore.length)
        .collect();
    let mut pts = clean.clone();
    let m = (share * pts.len() as f64) as usize;
    for i in 0..m {
        // Evenly spaced slots, so the clean remainder still covers the whole arm.
        pts[i * clean.len() / m] = near[rng.below(near.len())];
    }
    (
        pts,
        fit_points(&clean, &FitParams::plain()).unwrap().centre,
        arm.axis,
    )
}

#[test]
fn robust_beats_plain_when_a_tenth_of_an_upper_arm_is_forearm() {
    let mut rng = Rng::new(7);
    let robust_params = FitParams {
        cutoff: cutoff(),
        ..FitParams::robust()
    };
    // (elbow bend, towards the camera, forearm reach, required plain/robust error ratio)
    for (elbow, toward, reach, factor) in [
        (90.0, false, 1.0, 4.0),
        (90.0, false, 0.5, 1.5),
        (90.0, true, 1.0, 10.0),
        (45.0, false, 1.0, 2.0),
        (0.0, false, 1.0, 1.0),
    ] {
        let (pts, clean_centre, axis) = contaminated(&mut rng, elbow, toward, 0.10, reach);
        let plain = fit_points(&pts, &FitParams::plain()).unwrap();
        let robust = fit_points(&pts, &robust_params).unwrap();
        let (pe, re) = (
            plain.centre.distance(clean_centre) * 1e3,
            robust.centre.distance(clean_centre) * 1e3,
        );
        let (pa, ra) = (
            axis_angle_deg(plain.axis(), axis).unwrap(),
            axis_angle_deg(robust.axis(), axis).unwrap(),
        );
        eprintln!(
            "elbow {elbow}° (toward camera {toward}), reach {reach}: centre plain {pe:.1} mm robust {re:.1} mm; axis plain {pa:.2}° robust {ra:.2}°; kept {} of {}",
            robust.inliers, robust.points
        );
        // A straight arm's forearm just extends the upper arm: no estimator can tell them apart
        // without a length prior, so there robust need only be no worse.
        assert!(
            re * factor <= pe + 0.5,
            "elbow {elbow}: robust {re:.1} mm vs plain {pe:.1} mm"
        );
        assert!(
            ra <= pa + 0.1,
            "elbow {elbow}: robust axis {ra:.2}° vs plain {pa:.2}°"
        );
    }
}

// ---- files ----

fn predictions(path: &Path, labels: &[Vec<u8>], indices: &[u64], width: usize, height: usize) {
    let mut m = test_util::meta(labels.len(), width, height);
    m.kind = Kind::Predictions;
    let mut w = Writer::create(path, &m, Compression::Gzip1, true).unwrap();
    for (slot, (l, &i)) in labels.iter().zip(indices).enumerate() {
        w.write_prediction(slot, i, l, None).unwrap();
    }
    w.finish().unwrap();
}

fn fixture(dir: &Path) -> (PathBuf, dataset::Meta) {
    let p = dir.join("set.h5");
    let m = test_util::write_file(&p, 3, 32, 24).unwrap();
    (p, m)
}

#[test]
fn score_file_on_ground_truth_and_predictions() {
    let dir = tempfile::tempdir().unwrap();
    let (data, m) = fixture(dir.path());
    let opts = Options::default();
    let gt = pose::score_file(&data, None, &opts).unwrap();
    // Each test_util sample shows one part (a tilted rectangle); the other 11 are missing.
    assert_eq!(gt.samples, 3);
    assert_eq!((gt.overall.scored, gt.overall.missing), (3, 33));
    assert_eq!(gt.parts[0].summary.scored, 1);
    assert_eq!(gt.parts[4].summary.scored, 0);
    assert_eq!(gt.parts[4].summary.centre_mean_mm, None);
    assert!(gt.overall.centre_mean_mm.unwrap().is_finite());
    let json = serde_json::to_string(&gt).unwrap();
    assert!(!json.contains("NaN"));

    // Predictions for samples 2 and 0 only, in that order; sample 2's mask is all class 1.
    let pred = dir.path().join("pred.h5");
    let s0 = test_util::sample(&m, 0).label;
    predictions(
        &pred,
        &[vec![1u8; m.pixels()], s0],
        &[2, 0],
        m.width,
        m.height,
    );
    let sys = pose::score_file(&data, Some(&pred), &opts).unwrap();
    assert_eq!(sys.samples, 2);
    assert_eq!(sys.masks, "predicted");
    // Sample 2's class-1 pixels on the 10 m background are trimmed; only its rectangle remains.
    assert_eq!(sys.parts[0].summary.scored, 2);

    let est = pose::estimate_file(&data, Some(&pred), &opts).unwrap();
    assert_eq!(
        est.samples.iter().map(|s| s.index).collect::<Vec<_>>(),
        vec![2, 0]
    );
    let out = dir.path().join("poses.json");
    est.write(&out).unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.contains("\"centre\": null")
            && text.contains("\"missing\": true")
            && !text.contains("NaN")
    );
    // JSON floats round-trip to within an ulp or so, not bit-exactly.
    let back = pose::PoseFile::read(&out).unwrap();
    assert_eq!(back.samples.len(), 2);
    let (a, b) = (
        back.samples[1].people[0].parts[0].centre.unwrap(),
        est.samples[1].people[0].parts[0].centre.unwrap(),
    );
    assert!((0..3).all(|i| (a[i] - b[i]).abs() < 1e-12));
    assert_eq!(back.samples[1].people[0].parts[4].centre, None);
}

#[test]
fn bad_inputs_get_messages_that_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let (data, m) = fixture(dir.path());
    let opts = Options::default();
    let pred = dir.path().join("pred.h5");
    predictions(&pred, &[vec![0u8; m.pixels()]], &[0], m.width, m.height);

    // A predictions file where samples are needed.
    let e = pose::score_file(&pred, None, &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("pred.h5") && e.contains("samples file"), "{e}");
    // A samples file given as predictions.
    let e = pose::score_file(&data, Some(&data), &opts)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("set.h5") && e.contains("not a predictions file"),
        "{e}"
    );
    // Masks of another size.
    let small = dir.path().join("small.h5");
    predictions(&small, &[vec![0u8; 16 * 12]], &[0], 16, 12);
    let e = pose::score_file(&data, Some(&small), &opts)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("small.h5") && e.contains("16×12") && e.contains("32×24"),
        "{e}"
    );
    // Predictions of samples the data file does not hold.
    let other = dir.path().join("other.h5");
    predictions(&other, &[vec![0u8; m.pixels()]], &[42], m.width, m.height);
    let e = pose::score_file(&data, Some(&other), &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("other.h5") && e.contains("42"), "{e}");
    // Missing file.
    let e = pose::score_file(&dir.path().join("nope.h5"), None, &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("nope.h5"), "{e}");
    // Export of a sample the predictions do not cover.
    let e =
        pose::export::export_sample(&data, Some(&pred), 1, dir.path(), &opts, Default::default())
            .unwrap_err()
            .to_string();
    assert!(e.contains("pred.h5") && e.contains("sample 1"), "{e}");
}

fn read_ply_header(p: &Path) -> (String, usize) {
    let bytes = std::fs::read(p).unwrap();
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    (
        String::from_utf8(bytes[..end].to_vec()).unwrap(),
        bytes.len() - end,
    )
}

#[test]
fn export_writes_ply_pcd_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let (data, m) = fixture(dir.path());
    let out = dir.path().join("out");
    let paths = pose::export::export_sample(
        &data,
        None,
        1,
        &out,
        &Options::default(),
        Default::default(),
    )
    .unwrap();
    assert_eq!(paths.len(), 6);
    let n = (m.width / 2) * (m.height / 2); // test_util's rectangle
    let (h, body) = read_ply_header(&out.join("cloud.ply"));
    assert!(
        h.contains(&format!("element vertex {n}")) && h.contains("binary_little_endian"),
        "{h}"
    );
    assert_eq!(body, n * 16);
    let (h, body) = read_ply_header(&out.join("skeleton.ply"));
    assert!(
        h.contains("element vertex 3") && h.contains("element edge 1"),
        "{h}"
    );
    assert_eq!(body, 3 * 16 + 8);
    let pcd = std::fs::read(out.join("cloud.pcd")).unwrap();
    let text = String::from_utf8_lossy(&pcd);
    assert!(text.contains(&format!("POINTS {n}\nDATA binary\n")));
    let hdr = text.find("DATA binary\n").unwrap() + 12;
    assert_eq!(pcd.len() - hdr, n * 20);
    // Sample 1 is class 2 (head_right, dark red): its packed rgb is 0x800000.
    let rgb = u32::from_le_bytes(pcd[hdr + 12..hdr + 16].try_into().unwrap());
    assert_eq!(rgb, 0x80_00_00);
    let img = image::open(out.join("skeleton.png")).unwrap().to_rgb8();
    assert_eq!(
        (img.width() as usize, img.height() as usize),
        (m.width, m.height)
    );
    // The centre dot is white-ringed: some white pixel exists, and the label colours remain.
    assert!(img.pixels().any(|p| p.0 == [255, 255, 255]));
    assert!(img.pixels().any(|p| p.0 == [128, 0, 0]));
    // The joints picture: the depth's size, white bones where a person's joints were found.
    let joints = image::open(out.join("joints.png")).unwrap().to_rgb8();
    assert_eq!(joints.dimensions(), img.dimensions());

    pose::export::export_sample(
        &data,
        None,
        1,
        &out,
        &Options::default(),
        pose::export::PlyFormat::Ascii,
    )
    .unwrap();
    let text = std::fs::read_to_string(out.join("cloud.ply")).unwrap();
    assert!(text.contains("format ascii 1.0") && text.lines().count() > n);
}

/// A one-sample file of the synthetic stick figure, its truth taken from the tubes (a tube's
/// side has its centroid at its centre, like the contract's whole-surface centroid).
fn figure_file(path: &Path) -> dataset::Meta {
    let m = test_util::meta(1, 320, 240);
    let tubes = synth::figure(2.5);
    let (depth, label) = synth::render(m.width, m.height, &m.intrinsics, m.max_depth, &tubes);
    let mut s = test_util::sample(&m, 0);
    s.depth = depth;
    // One person: the instance map covers every labelled pixel, as the contract says.
    s.instance = label.iter().map(|&l| (l > 0) as u8).collect();
    s.label = label;
    for t in &tubes {
        s.truth.people[0].part_centre[t.class as usize - 1] = t.centre.as_vec3().to_array();
        s.truth.people[0].part_axis[t.class as usize - 1] = t.axis.as_vec3().to_array();
    }
    let mut w = Writer::create(path, &m, Compression::Gzip1, true).unwrap();
    w.write_sample(0, &s).unwrap();
    w.finish().unwrap();
    m
}

#[test]
fn stick_figure_scores_every_part_with_only_the_visible_surface_bias() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("figure.h5");
    figure_file(&data);
    for method in [pose::Method::Plain, pose::Method::Robust] {
        let opts = Options {
            fit: FitParams {
                cutoff: cutoff(),
                ..FitParams::with_method(method)
            },
            ..Options::default()
        };
        let r = pose::score_file(&data, None, &opts).unwrap();
        eprint!("{r}");
        let est = pose::estimate_file(&data, None, &opts).unwrap();
        let (n, kept) = est.samples[0].people[0]
            .parts
            .iter()
            .fold((0, 0), |(n, k), p| (n + p.points, k + p.inliers));
        eprintln!("{method}: kept {kept} of {n} clean points");
        // The robust fit may drop a few silhouette points, never a real share of a clean part.
        assert!(
            kept as f64 >= 0.97 * n as f64,
            "{method}: kept {kept} of {n}"
        );
        let o = &r.overall;
        assert_eq!((o.scored, o.missing), (12, 0));
        assert_eq!(o.within_10cm, Some(1.0));
        assert!(o.axis_median_deg.unwrap() < 2.0, "{:?}", o.axis_median_deg);
        // Every error is the front-surface offset: r π/4 for radii of 35-80 mm.
        assert!(
            (20.0..70.0).contains(&o.toward_camera_mean_mm.unwrap()),
            "{:?}",
            o.toward_camera_mean_mm
        );
    }
    let out = dir.path().join("x");
    pose::export::export_sample(
        &data,
        None,
        0,
        &out,
        &Options::default(),
        Default::default(),
    )
    .unwrap();
    if let Ok(keep) = std::env::var("POSE_KEEP_EXPORT") {
        for f in [
            "skeleton.png",
            "joints.png",
            "cloud.ply",
            "cloud.pcd",
            "skeleton.ply",
            "skeleton.json",
        ] {
            std::fs::copy(out.join(f), Path::new(&keep).join(f)).unwrap();
        }
    }
}

/// Two stick figures standing apart (one 0.7 m left at 2.5 m, one 0.7 m right at 3.2 m): two
/// skeletons, each scored against its own person, from the instance map (ground-truth masks)
/// and from depth alone (the same labels given as predictions).
#[test]
fn two_people_standing_apart_give_two_skeletons() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("two.h5");
    let mut m = test_util::meta(1, 320, 240);
    m.max_people = 2;
    let shifted = |dx: f64, z: f64| -> Vec<Tube> {
        synth::figure(z)
            .into_iter()
            .map(|t| Tube {
                centre: t.centre + DVec3::X * dx,
                ..t
            })
            .collect()
    };
    let people = [shifted(-0.7, 2.5), shifted(0.7, 3.2)];
    let mut s = test_util::sample(&m, 0);
    s.depth = vec![m.max_depth; m.pixels()];
    s.label = vec![0; m.pixels()];
    s.instance = vec![0; m.pixels()];
    s.truth.people = vec![s.truth.people[0].clone(); 2];
    for (k, tubes) in people.iter().enumerate() {
        let (d, l) = synth::render(m.width, m.height, &m.intrinsics, m.max_depth, tubes);
        for i in 0..m.pixels() {
            if l[i] > 0 && d[i] < s.depth[i] {
                (s.depth[i], s.label[i], s.instance[i]) = (d[i], l[i], k as u8 + 1);
            }
        }
        for t in tubes {
            s.truth.people[k].part_centre[t.class as usize - 1] = t.centre.as_vec3().to_array();
            s.truth.people[k].part_axis[t.class as usize - 1] = t.axis.as_vec3().to_array();
        }
    }
    let mut w = Writer::create(&data, &m, Compression::Gzip1, true).unwrap();
    w.write_sample(0, &s).unwrap();
    w.finish().unwrap();
    let pred = dir.path().join("pred.h5");
    predictions(&pred, &[s.label.clone()], &[0], m.width, m.height);

    for p in [None, Some(pred.as_path())] {
        let est = pose::estimate_file(&data, p, &Options::default()).unwrap();
        let found = &est.samples[0].people;
        assert_eq!(
            found.len(),
            2,
            "{p:?}: {:?}",
            found
                .iter()
                .map(|f| (f.pixels, f.truth))
                .collect::<Vec<_>>()
        );
        let mut truths: Vec<_> = found.iter().map(|f| f.truth).collect();
        truths.sort();
        assert_eq!(truths, vec![Some(0), Some(1)], "{p:?}");
        for f in found {
            assert!(f.parts.iter().all(|q| !q.missing), "{p:?}");
        }
        let r = pose::score_file(&data, p, &Options::default()).unwrap();
        assert_eq!((r.samples, r.people), (1, 2));
        let o = &r.overall;
        assert_eq!((o.scored, o.missing), (24, 0), "{p:?}");
        // Every part lands on its own person: the surface fit leaves a few cm, a mix-up metres.
        assert!(o.centre_mean_mm.unwrap() < 30.0, "{p:?}: {r}");
    }
}
