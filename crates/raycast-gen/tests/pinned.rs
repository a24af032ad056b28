//! The presets' bytes are a promise: the same (seed, i, set) gives the same sample forever.
//! These digests were taken from files written before the durability, room and sensor work;
//! a change here means set 1–4 data changed and is a bug unless the change is intended and said.

use raycast_gen::generate::{run, Generator, RunConfig};
use raycast_gen::human::HumanModel;
use raycast_gen::scene::sets::SetDef;
use sha2::{Digest, Sha256};

use dataset::Reader;

/// SHA-256 over every dataset's values in a fixed order (depth, label, then ground truth).
fn content_digest(path: &std::path::Path) -> String {
    let r = Reader::open_samples(path).unwrap();
    let mut h = Sha256::new();
    for i in 0..r.len() {
        for d in r.depth(i).unwrap() {
            h.update(d.to_le_bytes());
        }
        h.update(r.label(i).unwrap());
        let tr = r.truth(i).unwrap();
        let t = tr.person();
        let f = |h: &mut Sha256, v: &[f32]| v.iter().for_each(|x| h.update(x.to_le_bytes()));
        f(&mut h, &t.joints.concat());
        f(&mut h, &t.part_centre.concat());
        f(&mut h, &t.part_axis.concat());
        f(&mut h, &t.camera_from_body.concat());
        f(&mut h, &t.shape);
        f(&mut h, &t.pose.concat());
        h.update(tr.seed.to_le_bytes());
        h.update(tr.index.to_le_bytes());
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

fn digest_of(set: u32) -> String {
    let model = HumanModel::default_human().unwrap();
    let mut s = SetDef::preset(set).unwrap();
    s.camera = s.camera.resized(96, 72);
    let g = Generator::new(&model, s, 5).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join(format!("set{set}.h5"));
    let cfg = RunConfig {
        threads: 2,
        ..RunConfig::new(out.clone(), 6)
    };
    run(&g, &cfg, |_| {}, None).unwrap();
    content_digest(&out)
}

#[test]
fn presets_keep_their_bytes() {
    let got: Vec<String> = (1..=4).map(digest_of).collect();
    let pinned = [
        "b24ba999eb9ea8300a5c9745457404bce5962ec21262072afbcacfeefbc0d343",
        "cd5a36b86f6e25b4a73ea3f0377c624bb8619439078b56d3472c19bd9bf0f8ef",
        "27cb74d487a3108dc99bebcf892eb5a0561f4a42aaf927e751a09336dd719e01",
        "7c536455ead65d9bca32d59cabd735a93fc021cb423667c9ff97a10d1f3f93a5",
    ];
    assert_eq!(got, pinned, "set 1–4 samples changed");
}

#[test]
fn presets_keep_their_set_definition_json() {
    // Taken before the room and sensor work: new SetDef fields must stay out of sets 1–4's JSON.
    let pinned = [
        r#"{"name":"set1","yaw_deg":[0.0,0.0],"pitch_deg":[0.0,0.0],"roll_deg":[0.0,0.0],"distance_m":[1.5,4.5],"clutter_count":[0,0],"cube_side_m":[0.1,0.6],"sphere_radius_m":[0.05,0.35],"cone_length_m":[0.15,0.8],"cone_radius_m":[0.0,0.25],"clutter_depth_spread_m":[-1.5,1.5],"occluder_fraction":null,"camera":{"width":640,"height":480,"fx":525.0,"fy":525.0,"cx":319.5,"cy":239.5,"max_depth":10.0}}"#,
        r#"{"name":"set2","yaw_deg":[-15.0,15.0],"pitch_deg":[0.0,0.0],"roll_deg":[0.0,0.0],"distance_m":[1.5,4.5],"clutter_count":[3,5],"cube_side_m":[0.1,0.6],"sphere_radius_m":[0.05,0.35],"cone_length_m":[0.15,0.8],"cone_radius_m":[0.0,0.25],"clutter_depth_spread_m":[-1.5,1.5],"occluder_fraction":null,"camera":{"width":640,"height":480,"fx":525.0,"fy":525.0,"cx":319.5,"cy":239.5,"max_depth":10.0}}"#,
        r#"{"name":"set3","yaw_deg":[-180.0,180.0],"pitch_deg":[-30.0,30.0],"roll_deg":[-20.0,20.0],"distance_m":[1.5,4.5],"clutter_count":[0,0],"cube_side_m":[0.1,0.6],"sphere_radius_m":[0.05,0.35],"cone_length_m":[0.15,0.8],"cone_radius_m":[0.0,0.25],"clutter_depth_spread_m":[-1.5,1.5],"occluder_fraction":[0.1,0.5],"camera":{"width":640,"height":480,"fx":525.0,"fy":525.0,"cx":319.5,"cy":239.5,"max_depth":10.0}}"#,
        r#"{"name":"set4","yaw_deg":[-180.0,180.0],"pitch_deg":[-30.0,30.0],"roll_deg":[-20.0,20.0],"distance_m":[1.5,4.5],"clutter_count":[10,30],"cube_side_m":[0.1,0.6],"sphere_radius_m":[0.05,0.35],"cone_length_m":[0.15,0.8],"cone_radius_m":[0.0,0.25],"clutter_depth_spread_m":[-1.5,1.5],"occluder_fraction":null,"camera":{"width":640,"height":480,"fx":525.0,"fy":525.0,"cx":319.5,"cy":239.5,"max_depth":10.0}}"#,
    ];
    for (n, want) in (1..=4).zip(pinned) {
        assert_eq!(SetDef::preset(n).unwrap().to_json(), want, "set {n}");
    }
}
