//! The one HDF5 data contract of the pipeline: dataset names, dtypes, shapes, units and attributes.
//!
//! `raycast-gen` writes sample files, `fcn` reads them and writes prediction files, `pose` reads
//! both. Nothing else in the workspace touches HDF5. The layout is documented once, here and in
//! the README ("Data contract"):
//!
//! Format `depthseg-2`. N samples of H×W pixels, at most P people each (attribute
//! `max_people`), J joints, S shape parameters:
//!
//! | dataset            | dtype   | shape      | meaning                                              |
//! |--------------------|---------|------------|------------------------------------------------------|
//! | `depth`            | f32     | [N,H,W]    | z in metres, camera frame; 0 = no reading (a sensor's hole); `max_depth` where an ideal sensor sees nothing |
//! | `label`            | u8      | [N,H,W]    | class id 0..=12 (see [`CLASSES`]) of what each ray hits, reading or not |
//! | `instance`         | u8      | [N,H,W]    | 0 = no person, k = person k (1-based, the order of the per-person rows) |
//! | `people`           | u8      | [N]        | persons in sample i (rows 0..people of the per-person datasets; later rows are 0) |
//! | `joints`           | f32     | [N,P,J,3]  | joint (bone head) positions, camera frame, metres    |
//! | `part_centre`      | f32     | [N,P,12,3] | centroid of each part's posed surface, camera frame  |
//! | `part_axis`        | f32     | [N,P,12,3] | unit principal axis of each part, camera frame       |
//! | `camera_from_body` | f32     | [N,P,4,4]  | row-major transform body (rest) frame -> camera      |
//! | `shape`            | f32     | [N,P,S]    | body-shape parameters (attribute `shape_names`)      |
//! | `pose`             | f32     | [N,P,J,3]  | per-bone XYZ Euler angles in radians                 |
//! | `seed`             | u64     | [N]        | the seed sample i was generated from                 |
//! | `index`            | u64     | [N]        | the sample's global index in its set                 |
//! | `digest`           | u64     | [N]        | XXH3-64 of sample i's images (see [`digest`])        |
//! | `done`             | u8      | [N]        | 1 once sample i is durably written (for `--resume`)  |
//!
//! Prediction files (`kind = "predictions"`) hold `label`, `index`, `digest` and `done`, plus
//! optional `prob` u8 [N,13,H,W] (probability × 255). Frame files (`kind = "frames"`: depth
//! from a real camera, no ground truth) hold `depth`, `index`, `digest` and `done`.
//! Files of format `depthseg-1` (one person, no instance map) are refused with a message.
//!
//! Beside the contract, the crate holds what every stage shares and must agree on: the class
//! table and its colours, label pictures, PLY output, the median and SplitMix64 ([`stats`]).
//!
//! The camera frame is OpenCV's: x right, y down, z forward; pixel (u, v) = (column, row) sees
//! the ray through ((u - cx) / fx, (v - cy) / fy, 1). A file is complete only once its `complete`
//! attribute is 1; readers refuse anything else.

pub mod atomic;
mod attrs;
mod camera;
pub mod child_check;
pub mod classes;
mod digest;
mod error;
pub mod frames;
mod merge;
mod meta;
#[cfg(test)]
mod mutation;
mod pack;
pub mod ply;
mod reader;
mod records;
pub mod stats;
pub mod test_util;
mod verify;
mod writer;

pub use camera::{Camera, GroundPlane, Intrinsics, Pinhole32};
pub use classes::{label_image, ClassInfo, BACKGROUND, CLASSES, NUM_CLASSES, NUM_PARTS};
pub use digest::digest;
pub use error::{Error, Result};
pub use merge::{merge, merge_virtual};
pub use meta::{Compression, Kind, Meta, FORMAT, OLDER_FORMATS};
pub use pack::{pack, Packed};
pub use reader::Reader;
pub use records::{GroundTruth, PersonTruth, Sample};
pub use verify::{verify, BadSample, VerifyReport};
pub use writer::{Durability, Writer};

/// Dataset and attribute names, defined once.
pub mod names {
    pub const DEPTH: &str = "depth";
    pub const LABEL: &str = "label";
    pub const PROB: &str = "prob";
    pub const JOINTS: &str = "joints";
    pub const PART_CENTRE: &str = "part_centre";
    pub const PART_AXIS: &str = "part_axis";
    pub const CAMERA_FROM_BODY: &str = "camera_from_body";
    pub const SHAPE: &str = "shape";
    pub const POSE: &str = "pose";
    pub const SEED: &str = "seed";
    pub const INDEX: &str = "index";
    pub const DONE: &str = "done";
    pub const DIGEST: &str = "digest";
    pub const INSTANCE: &str = "instance";
    pub const PEOPLE: &str = "people";

    pub const A_FORMAT: &str = "format";
    pub const A_KIND: &str = "kind";
    pub const A_COMPLETE: &str = "complete";
    pub const A_WIDTH: &str = "width";
    pub const A_HEIGHT: &str = "height";
    pub const A_INTRINSICS: &str = "intrinsics";
    pub const A_MAX_DEPTH: &str = "max_depth";
    pub const A_CLASS_NAMES: &str = "class_names";
    pub const A_CLASS_COLOURS: &str = "class_colours";
    pub const A_JOINT_NAMES: &str = "joint_names";
    pub const A_SHAPE_NAMES: &str = "shape_names";
    pub const A_MAX_PEOPLE: &str = "max_people";
    pub const A_SET: &str = "set_definition";
    pub const A_GENERATOR: &str = "generator";
    pub const A_GLOBAL_SEED: &str = "global_seed";
    pub const A_SOURCE: &str = "source";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_then_read_round_trips_every_dataset() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.h5");
        let m = test_util::write_file(&p, 3, 16, 12).unwrap();
        let r = Reader::open_samples(&p).unwrap();
        assert_eq!(r.meta(), &m);
        for i in 0..3 {
            let s = test_util::sample(&m, i);
            assert_eq!(r.depth(i).unwrap(), s.depth);
            assert_eq!(r.label(i).unwrap(), s.label);
            assert_eq!(r.truth(i).unwrap(), s.truth);
        }
        assert_eq!(r.label_range(1..3).unwrap().len(), 2 * 16 * 12);
        assert!(matches!(r.depth(3), Err(Error::OutOfRange { .. })));
    }

    #[test]
    fn unfinished_file_is_refused_and_resumable() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("b.h5");
        let m = test_util::meta(4, 8, 6);
        {
            let mut w = Writer::create(&p, &m, Compression::Lzf, false).unwrap();
            w.write_sample(0, &test_util::sample(&m, 0)).unwrap();
            // Dropped without finish(): simulates an interrupted run.
        }
        let e = Reader::open(&p).err().unwrap();
        assert!(
            matches!(
                e,
                Error::Incomplete {
                    done: 1,
                    total: 4,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("b.h5"));
        assert!(matches!(
            Writer::create(&p, &m, Compression::Lzf, false),
            Err(Error::Exists { .. })
        ));
        let mut w = Writer::resume(&p, &m).unwrap();
        assert_eq!(w.done(), &[true, false, false, false]);
        for i in 1..4 {
            w.write_sample(i, &test_util::sample(&m, i)).unwrap();
        }
        w.finish().unwrap();
        assert_eq!(
            Reader::open(&p).unwrap().label(3).unwrap(),
            test_util::sample(&m, 3).label
        );
    }

    #[test]
    fn verify_finds_zeroed_and_truncated_samples_and_resume_rewrites_them() {
        use test_util::{damage, Damage};
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("v.h5");
        let m = test_util::write_file(&p, 5, 16, 12).unwrap();
        let clean = verify(&p).unwrap();
        assert!(clean.is_ok() && clean.complete && clean.has_digests && clean.done == 5);
        damage(&p, 1, Damage::Zeroed).unwrap();
        damage(&p, 3, Damage::Truncated).unwrap();
        let r = verify(&p).unwrap();
        let bad: Vec<usize> = r.bad.iter().map(|b| b.slot).collect();
        assert_eq!(bad, vec![1, 3], "{r:?}");
        assert!(r.bad[0].why.contains("digest"), "{}", r.bad[0].why);
        assert!(r.bad[1].why.contains("cannot be read"), "{}", r.bad[1].why);
        // Resume clears the damaged samples' marks; writing them again gives a clean file.
        let mut w = Writer::resume(&p, &m).unwrap();
        assert_eq!(w.repaired(), &[1, 3]);
        assert_eq!(w.done(), &[true, false, true, false, true]);
        for i in [1, 3] {
            w.write_sample(i, &test_util::sample(&m, i)).unwrap();
        }
        w.finish().unwrap();
        assert!(verify(&p).unwrap().is_ok());
        let r = Reader::open(&p).unwrap();
        assert_eq!(r.depth(1).unwrap(), test_util::sample(&m, 1).depth);
    }

    #[test]
    fn merge_refuses_a_damaged_shard() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.h5");
        test_util::write_file(&p, 3, 16, 12).unwrap();
        test_util::damage(&p, 2, test_util::Damage::Zeroed).unwrap();
        let out = dir.path().join("m.h5");
        let e = merge(&[&p], &out, Compression::Gzip1, false, |_, _| {})
            .err()
            .unwrap();
        assert!(e.to_string().contains("digest"), "{e}");
        assert!(Reader::open(&out).is_err(), "no complete-looking output");
    }

    #[test]
    fn a_complete_file_with_missing_images_is_refused() {
        // What a kill used to leave: every mark and flag set, some image chunks never stored.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("holes.h5");
        let m = test_util::meta(3, 8, 6);
        {
            let mut w = Writer::create(&p, &m, Compression::Gzip1, false).unwrap();
            w.write_sample(0, &test_util::sample(&m, 0)).unwrap();
        }
        let f = hdf5::File::open_rw(&p).unwrap();
        f.dataset(names::DONE)
            .unwrap()
            .write_raw(&[1u8, 1, 1])
            .unwrap();
        f.attr(names::A_COMPLETE)
            .unwrap()
            .write_scalar(&1u8)
            .unwrap();
        drop(f);
        let e = Reader::open(&p).err().unwrap();
        assert!(e.to_string().contains("only 1 of 3 images"), "{e}");
        let r = verify(&p).unwrap();
        assert_eq!(r.bad.iter().map(|b| b.slot).collect::<Vec<_>>(), vec![1, 2]);
        assert!(
            r.bad[0].why.contains("no depth or label or instance chunk"),
            "{}",
            r.bad[0].why
        );
    }

    #[test]
    fn several_people_and_bare_frames_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("crowd.h5");
        let mut m = test_util::meta(2, 16, 12);
        m.max_people = 3;
        let mut s = test_util::sample(&m, 0);
        let mut second = s.truth.people[0].clone();
        second.part_centre[4] = [1.0, 2.0, 3.0];
        second.joints[1] = [0.5, 0.5, 4.0];
        s.truth.people.push(second);
        s.instance[0] = 2;
        let mut w = Writer::create(&p, &m, Compression::Gzip1, false).unwrap();
        w.write_sample(0, &s).unwrap();
        w.write_sample(1, &test_util::sample(&m, 1)).unwrap();
        let mut four = s.clone();
        four.truth.people = vec![s.truth.people[0].clone(); 4];
        assert!(
            w.write_sample(1, &four).is_err(),
            "more people than the file holds"
        );
        w.finish().unwrap();
        let r = Reader::open_samples(&p).unwrap();
        assert_eq!(r.truth(0).unwrap(), s.truth);
        assert_eq!(r.truth(1).unwrap().people.len(), 1);
        assert_eq!(r.instance(0).unwrap(), s.instance);
        assert!(verify(&p).unwrap().is_ok());

        let f = dir.path().join("frames.h5");
        let fm = Meta {
            kind: Kind::Frames,
            max_people: 0,
            joint_names: vec![],
            shape_names: vec![],
            ..test_util::meta(2, 16, 12)
        };
        let mut w = Writer::create(&f, &fm, Compression::Gzip1, false).unwrap();
        let depth: Vec<f32> = (0..16 * 12).map(|k| (k % 7) as f32 * 0.5).collect();
        w.write_frame(0, 10, &depth).unwrap();
        w.write_frame(1, 11, &depth).unwrap();
        assert!(
            w.write_sample(0, &s).is_err(),
            "a frames file holds no samples"
        );
        w.finish().unwrap();
        let r = Reader::open(&f).unwrap();
        assert_eq!(r.depth(1).unwrap(), depth);
        assert_eq!(r.indices().unwrap(), vec![10, 11]);
        assert!(r
            .truth(0)
            .unwrap_err()
            .to_string()
            .contains("frames file holds no ground truth"));
        assert!(Reader::open_samples(&f).is_err());
        assert!(verify(&f).unwrap().is_ok());
    }

    #[test]
    fn files_of_the_older_format_are_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("old.h5");
        test_util::write_file(&p, 1, 8, 6).unwrap();
        let f = hdf5::File::open_rw(&p).unwrap();
        f.delete_attr(names::A_FORMAT).unwrap();
        let v: hdf5::types::VarLenUnicode = "depthseg-1".parse().unwrap();
        f.new_attr::<hdf5::types::VarLenUnicode>()
            .shape(())
            .create(names::A_FORMAT)
            .unwrap()
            .write_scalar(&v)
            .unwrap();
        drop(f);
        let e = Reader::open(&p).err().unwrap().to_string();
        assert!(
            e.contains("depthseg-1") && e.contains("older version") && e.contains("regenerate"),
            "{e}"
        );
    }

    #[test]
    fn bad_files_get_errors_that_name_them() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nope.h5");
        assert!(matches!(Reader::open(&missing), Err(Error::Missing { .. })));
        let junk = dir.path().join("junk.h5");
        std::fs::write(&junk, b"not hdf5").unwrap();
        let e = Reader::open(&junk).err().unwrap();
        assert!(e.to_string().contains("junk.h5"), "{e}");
    }

    #[test]
    fn merge_orders_shards_by_index() {
        let dir = tempfile::tempdir().unwrap();
        let m = test_util::meta(2, 8, 6);
        let (a, b) = (dir.path().join("a.h5"), dir.path().join("b.h5"));
        for (p, start) in [(&b, 2usize), (&a, 0)] {
            let mut w = Writer::create(p, &m, Compression::Gzip1, false).unwrap();
            for k in 0..2 {
                w.write_sample(k, &test_util::sample(&m, start + k))
                    .unwrap();
            }
            w.finish().unwrap();
        }
        let out = dir.path().join("all.h5");
        merge(&[&b, &a], &out, Compression::Gzip1, false, |_, _| {}).unwrap();
        let r = Reader::open(&out).unwrap();
        assert_eq!(r.indices().unwrap(), vec![0, 1, 2, 3]);
        let m4 = test_util::meta(4, 8, 6);
        assert_eq!(r.label(2).unwrap(), test_util::sample(&m4, 2).label);
    }

    #[test]
    fn virtual_merge_reads_like_a_copy_moves_with_its_folder_and_refuses_a_lost_shard() {
        let dir = tempfile::tempdir().unwrap();
        let shards = dir.path().join("shards");
        std::fs::create_dir(&shards).unwrap();
        let m = test_util::meta(2, 8, 6);
        let paths: Vec<_> = [4usize, 0, 2]
            .iter()
            .map(|&start| {
                let p = shards.join(format!("s{start}.h5"));
                let mut w = Writer::create(&p, &m, Compression::Gzip1, false).unwrap();
                for k in 0..2 {
                    w.write_sample(k, &test_util::sample(&m, start + k))
                        .unwrap();
                }
                w.finish().unwrap();
                p
            })
            .collect();
        let inputs: Vec<&std::path::Path> = paths.iter().map(|p| p.as_path()).collect();
        let copy = dir.path().join("copy.h5");
        merge(&inputs, &copy, Compression::Gzip1, false, |_, _| {}).unwrap();
        let virt = dir.path().join("virtual.h5");
        merge_virtual(&inputs, &virt, false).unwrap();
        test_util::assert_same_samples(&copy, &virt);
        assert_eq!(
            Reader::open(&virt).unwrap().indices().unwrap(),
            vec![0, 1, 2, 3, 4, 5]
        );
        assert!(verify(&virt).unwrap().bad.is_empty());
        assert!(matches!(
            merge_virtual(&inputs, &virt, false),
            Err(Error::Exists { .. })
        ));

        // Shards are named relative to the file: the folder moves as a whole.
        let moved = dir.path().join("moved");
        std::fs::create_dir(&moved).unwrap();
        std::fs::rename(&shards, moved.join("shards")).unwrap();
        std::fs::rename(&virt, moved.join("virtual.h5")).unwrap();
        test_util::assert_same_samples(&copy, &moved.join("virtual.h5"));

        std::fs::remove_file(moved.join("shards/s2.h5")).unwrap();
        let e = Reader::open(moved.join("virtual.h5"))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("shards/s2.h5") && e.contains("missing"), "{e}");
    }
}
