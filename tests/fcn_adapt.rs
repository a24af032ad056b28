//! `fcn adapt` end to end at a small size: frames of a room with nobody in it become samples
//! (negatives, composites, generated) of the contract beside a fine-tuned model, and the share
//! called person is reported on the frame kept out.

use crate::common::{fcn_cli, s, stderr};

/// A 640×480 room seen from 1 m up: a floor, a back wall 4 m away and a box 2 m away, with
/// `shift` moving the box sideways from frame to frame.
fn room(shift: usize) -> Vec<f32> {
    let mut d = vec![4.0f32; 640 * 480];
    for v in 241..480 {
        let z = 525.0 / (v as f32 - 239.5);
        if z < 4.0 {
            d[v * 640..(v + 1) * 640].fill(z);
        }
    }
    for v in 200..330 {
        for u in 200 + shift..330 + shift {
            d[v * 640 + u] = 2.0;
        }
    }
    d
}

#[test]
fn adapt_writes_samples_and_a_model_and_reports_the_frame_kept_out() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for k in 0..3 {
        dataset::frames::write_png16(&d.join(format!("room{k}.png")), &room(40 * k), 640, 480)
            .unwrap();
    }
    let out = d.join("adapted");
    let o = fcn_cli(&[
        "adapt",
        "--input",
        &s(&d.join("room0.png")),
        &s(&d.join("room1.png")),
        &s(&d.join("room2.png")),
        "--camera",
        "kinect-v1",
        "--negatives",
        "6",
        "--composites",
        "6",
        "--cutouts",
        "2",
        "--generated",
        "4",
        "--epochs",
        "1",
        "--out",
        &s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    // Three frames: the last third (one) is kept out and reported.
    assert!(text.contains("on 1 frames it did not train on"), "{text}");
    assert!(
        text.contains("room2.png") && text.contains("room0.png"),
        "{text}"
    );
    let r = dataset::Reader::open_samples(out.join("adapt-samples.h5")).unwrap();
    assert_eq!(r.meta().len, 18);
    // The negatives are all background and hold nobody; the composites hold a person.
    assert!(r.label(0).unwrap().iter().all(|&l| l == 0));
    assert!(r.truth(0).unwrap().people.is_empty());
    assert!((6..12).any(|i| r.label(i).unwrap().iter().any(|&l| l > 0)));
    // The cutouts show a person and no reading anywhere else.
    for i in 12..14 {
        let (label, depth) = (r.label(i).unwrap(), r.depth(i).unwrap());
        assert!(label.iter().any(|&l| l > 0), "cutout {i} shows nobody");
        assert!(
            label.iter().zip(&depth).all(|(&l, &d)| l > 0 || d == 0.0),
            "cutout {i} has readings off the person"
        );
    }
    let dev = candle_core::Device::Cpu;
    let shipped = fcn::checkpoint::Checkpoint::load_or_shipped(None, &dev).unwrap();
    let ck = fcn::checkpoint::Checkpoint::load(&out, &dev).unwrap();
    assert_eq!(
        ck.config.epochs_done,
        shipped.config.epochs_done + 1,
        "the shipped model's epochs and one more"
    );
    // A model is there already: refused without --force, with the advice.
    let again = fcn_cli(&[
        "adapt",
        "--input",
        &s(&d.join("room0.png")),
        &s(&d.join("room1.png")),
        "--camera",
        "kinect-v1",
        "--out",
        &s(&out),
    ]);
    assert_eq!(again.status.code(), Some(2), "{}", stderr(&again));
    assert!(stderr(&again).contains("--force"), "{}", stderr(&again));
}
