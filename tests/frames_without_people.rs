//! Frames that show nobody get a clear answer from the shipped model and the pose stage: no
//! reading at all, NaN everywhere, one wall filling the view, nothing but a floor. No person,
//! never a panic.

use dataset::Intrinsics;
use fcn::infer::Predictor;

const K: Intrinsics = Intrinsics {
    fx: 525.0,
    fy: 525.0,
    cx: 319.5,
    cy: 239.5,
};

/// A 640×480 frame seen from 1 m above a level floor: the floor's rows, nothing above.
fn floor_only() -> Vec<f32> {
    let mut d = vec![0f32; 640 * 480];
    for v in 241..480 {
        let z = 525.0 / (v as f32 - 239.5);
        if z < 9.5 {
            d[v * 640..(v + 1) * 640].fill(z);
        }
    }
    d
}

#[test]
fn empty_nan_wall_and_floor_frames_hold_no_person() {
    let p = Predictor::load_or_shipped(None, &candle_core::Device::Cpu).unwrap();
    let frames = [
        ("no reading", vec![0f32; 640 * 480]),
        ("NaN everywhere", vec![f32::NAN; 640 * 480]),
        ("a wall 0.5 m away", vec![0.5f32; 640 * 480]),
        ("a floor only", floor_only()),
    ];
    for (what, depth) in frames {
        // A NaN is what a PCD gives where the sensor read nothing; the readers make it 0.
        let depth: Vec<f32> = depth
            .iter()
            .map(|&d| if d.is_finite() { d } else { 0.0 })
            .collect();
        let (pred, _) = p.predict_camera(&depth, 1, 640, 480, &K, false).unwrap();
        let person = pred.labels.iter().filter(|&&l| l > 0).count();
        assert_eq!(person, 0, "{what}: {person} pixels called person");
        let people = pose::persons::by_depth(
            &pred.labels,
            &depth,
            640,
            &K,
            10.0,
            &pose::persons::SplitParams::default(),
        );
        assert!(people.is_empty(), "{what}: {} people", people.len());
    }
}
