//! The shipped model on a real Kinect v1 frame (`../shared/real/five_people.pcd`, PCL's test
//! cloud: five people 2–3 m away, floor and a room reaching 9.8 m): what can be asserted
//! without labels. People are where the cloud stands above PCL's own ground plane within the
//! people's depth band; heads are above feet; no reading gets no label.

use crate::common;

/// PCL's ground plane for this cloud (ax + by + cz + d = 0, camera frame), from its people
/// detector test.
const GROUND: dataset::GroundPlane =
    dataset::GroundPlane([-0.0103586, 0.997011, 0.0765573, -1.26614]);

#[test]
fn the_shipped_model_finds_the_five_people_of_a_raw_kinect_frame() {
    let _hdf5 = common::hdf5_in_process();
    let path = &dataset::test_util::shared_real("five_people.pcd");
    let frame = dataset::frames::read_frame(path).unwrap();
    let k = frame
        .intrinsics
        .expect("an organised PCD implies its intrinsics");
    let (w, h) = (frame.width, frame.height);
    let predictor =
        fcn::infer::Predictor::load_or_shipped(None, &candle_core::Device::Cpu).unwrap();
    let (p, _) = predictor
        .predict_camera(&frame.depth, 1, w, h, &k, false)
        .unwrap();
    let labels = &p.labels;
    let raw = predictor
        .with_people_only(false)
        .predict_camera(&frame.depth, 1, w, h, &k, false)
        .unwrap()
        .0
        .labels;

    // No reading, no label.
    for (d, l) in frame.depth.iter().zip(labels) {
        assert!(*d > 0.0 || *l == 0, "a label on a pixel without a reading");
    }

    // The geometric person mask: above the floor, nearer than the room behind the people.
    let (geo, heights) = GROUND.standing_mask(&frame.depth, w, &k, (0.25, 2.1), 3.6);
    let mut cm = fcn::metrics::ConfusionMatrix::default();
    cm.add(&geo.iter().map(|&g| g as u8).collect::<Vec<_>>(), labels);
    let m = cm.metrics();
    let (iou, precision, recall) = (m.person_iou, m.person_precision, m.person_recall);
    eprintln!(
        "five_people.pcd: person IoU {iou:.3} against the above-the-floor mask (precision {precision:.3}, recall {recall:.3})"
    );
    // The shipped model gives 0.898 here (precision 0.945, recall 0.948; 0.890 before the
    // labels on the floor were cleared), and 0.861 with the network's labels as they are; the first shipped model (random poses, bare skin) gave 0.58.
    // For scale: a set-2 model scored 0.03 person IoU on other raw Kinect frames
    // (../shared/notes), not measured here.
    assert!(iou > 0.85, "person IoU {iou:.3}");
    assert!(
        precision > 0.9 && recall > 0.9,
        "precision {precision:.3}, recall {recall:.3}"
    );
    // Keeping only the people drops the stray labels on floor and walls, not the people.
    let mut cm_raw = fcn::metrics::ConfusionMatrix::default();
    cm_raw.add(&geo.iter().map(|&g| g as u8).collect::<Vec<_>>(), &raw);
    let raw_iou = cm_raw.metrics().person_iou;
    eprintln!("five_people.pcd: person IoU {raw_iou:.3} with the network's labels as they are");
    assert!(
        iou > raw_iou + 0.01,
        "people only {iou:.3}, raw {raw_iou:.3}"
    );

    // The floor the split clears labels from is PCL's ground plane: within 3 cm of it under
    // the people and across the room (PCL's plane is 1.27 m below the camera).
    let floor =
        pose::persons::floor::find_floor(&raw, &frame.depth, w, &k, 20.0, &Default::default())
            .unwrap();
    for at in [[0.0, 1.2, 2.5], [-1.0, 1.2, 4.0], [1.0, 1.2, 3.0]] {
        let (ours, pcl) = (floor.height(at), GROUND.height(at));
        assert!(
            (ours - pcl).abs() < 0.03,
            "{at:?}: {ours:.3} against PCL's {pcl:.3}"
        );
    }

    // Every person: PCL's people detector finds exactly five in this cloud; so does the pose
    // stage's split of the predicted mask, each with a head and most of its parts.
    let people = pose::persons::by_depth(labels, &frame.depth, w, &k, 20.0, &Default::default());
    let sizes: Vec<usize> = people.iter().map(|p| p.pixels.len()).collect();
    eprintln!("people found: {} ({sizes:?} pixels)", people.len());
    assert_eq!(people.len(), 5, "{sizes:?}");
    for p in &people {
        let parts: std::collections::BTreeSet<u8> = p.pixels.iter().map(|&i| labels[i]).collect();
        assert!(
            parts.contains(&1) || parts.contains(&2),
            "a person without a head"
        );
        assert!(parts.len() >= 8, "a person with only {} parts", parts.len());
    }

    // Heads above feet: head pixels stand far higher above the ground than lower legs.
    let mean_height = |classes: &[u8]| {
        let v: Vec<f64> = labels
            .iter()
            .zip(&heights)
            .filter(|(l, hh)| classes.contains(l) && hh.is_finite())
            .map(|(_, &hh)| hh)
            .collect();
        (v.len(), v.iter().sum::<f64>() / v.len().max(1) as f64)
    };
    let (nh, head) = mean_height(&[1, 2]);
    let (nt, torso) = mean_height(&[3, 4]);
    let (nl, legs) = mean_height(&[11, 12]);
    eprintln!(
        "mean height above the ground: head {head:.2} m ({nh} px), torso {torso:.2} m ({nt} px), lower legs {legs:.2} m ({nl} px)"
    );
    assert!(nh > 500 && nt > 2000, "heads and torsos found");
    assert!(head > torso + 0.2, "heads above torsos");
    if nl > 200 {
        assert!(torso > legs + 0.2, "torsos above lower legs");
    }
}
