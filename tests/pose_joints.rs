//! The generator and the pose stage together: the joints of people in a T-pose, rendered from
//! the front on ground-truth masks, land within 5 cm of the generator's joints.

use crate::common;
use raycast_gen::generate::Generator;
use raycast_gen::human::body::PoseChoice;
use raycast_gen::human::HumanModel;
use raycast_gen::scene::sets::SetDef;

#[test]
fn the_joints_of_a_t_pose_land_within_5_cm() {
    let _hdf5 = common::hdf5_in_process();
    let model = HumanModel::load_or_default(None, None).unwrap();
    // Set 1: one person facing the camera 1.5–4.5 m away, nothing else in view.
    let set = SetDef::preset(1).unwrap().resized(320, 240);
    let mut g = Generator::new(&model, set, 11).unwrap();
    g.fixed_pose = Some(PoseChoice::parse(&model, "t-pose").unwrap());
    let n = 4;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t-pose.h5");
    let mut w =
        dataset::Writer::create(&path, &g.meta(n), dataset::Compression::Gzip1, true).unwrap();
    for i in 0..n {
        w.write_sample(i, &g.generate(i as u64).unwrap().sample)
            .unwrap();
    }
    w.finish().unwrap();
    let r = pose::score_file(&path, None, &pose::Options::default()).unwrap();
    eprint!("{r}");
    assert_eq!(r.joints.len(), 14);
    for j in &r.joints {
        assert_eq!((j.truths, j.estimates), (n, n), "{}", j.name);
        let e = j.error_mean_mm.unwrap();
        assert!(e < 50.0, "{}: {e:.1} mm from the truth", j.name);
    }
}
