//! Per-frame latency of the whole per-frame path on one real frame: reading the file, the
//! network (at the scale it was trained for, with the resampling to and from it), the split
//! into people, each person's clouds, part fits and joints, and writing the frame's poses as
//! JSON. Medians over repetitions, single frame at a time, as a camera delivers them; the
//! threads are rayon's (`RAYON_NUM_THREADS`), which the network's kernels use too.

use std::path::Path;
use std::time::Instant;

use rayon::prelude::*;

use pose::cloud::{part_clouds_of, CloudParams, Frame};
use pose::fit::{fit_parts, FitParams};
use pose::joints::{estimate_joints, finish_surface_fit};
use pose::persons::{self, SplitParams};
use pose::{Error, Result};

/// Medians in milliseconds.
#[derive(Debug, Clone, PartialEq)]
pub struct Latency {
    pub width: usize,
    pub height: usize,
    pub people: usize,
    pub repeat: usize,
    pub threads: usize,
    /// Reading and decoding the frame's file.
    pub read_ms: f64,
    pub network_ms: f64,
    pub split_ms: f64,
    /// Back-projection of each person's pixels.
    pub clouds_ms: f64,
    /// Part fits (centre and axes).
    pub fits_ms: f64,
    pub joints_ms: f64,
    /// The frame's people as poses.json's records, written whole to a file (renamed into
    /// place, not synced: a live stream of poses does not wait for the disk).
    pub write_ms: f64,
    pub total_ms: f64,
}

impl std::fmt::Display for Latency {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "one {}×{} frame, {} people, {} threads, median of {}:",
            self.width, self.height, self.people, self.threads, self.repeat
        )?;
        writeln!(
            f,
            "  read (the frame's file)                {:7.2} ms",
            self.read_ms
        )?;
        writeln!(
            f,
            "  network (fcn, resampled to its scale)  {:7.2} ms",
            self.network_ms
        )?;
        writeln!(
            f,
            "  people (split of the mask)             {:7.2} ms",
            self.split_ms
        )?;
        for (what, ms) in [
            ("clouds (back-projection)", self.clouds_ms),
            ("part fits", self.fits_ms),
            ("joints", self.joints_ms),
            ("write (the poses as JSON)", self.write_ms),
        ] {
            writeln!(f, "  {what:<38} {ms:7.2} ms")?;
        }
        writeln!(
            f,
            "  total                                  {:7.2} ms ({:.1} frames/s; camera rate is 30)",
            self.total_ms,
            1e3 / self.total_ms
        )
    }
}

/// Times `repeat` passes over the frame at `path` with the model in `model` (the shipped one
/// when `None`), its network averaged over the frame and its mirror image when `mirror` (as
/// `pose estimate` and `fcn predict` do by default) or in one pass.
pub fn frame_latency(
    path: &Path,
    model: Option<&Path>,
    intrinsics: Option<dataset::Intrinsics>,
    repeat: usize,
    mirror: bool,
) -> Result<Latency> {
    let frame = dataset::frames::read_frame(path)?;
    let k = frame.intrinsics.or(intrinsics).ok_or_else(|| {
        Error::input(
            path.display().to_string(),
            "holds no intrinsics; give them (a PCD or HDF5 frame has its own)",
        )
    })?;
    let (w, h) = (frame.width, frame.height);
    let fcn_err = |e: fcn::Error| Error::input(path.display().to_string(), e.to_string());
    let cpu = fcn::device(fcn::DeviceKind::Cpu).map_err(fcn_err)?;
    let predictor = fcn::infer::Predictor::load_or_shipped(model, &cpu)
        .map_err(fcn_err)?
        .with_mirror(mirror)
        // The split into people below drops the same blobs (and limbs without a torso).
        .with_people_only(false);
    let max_depth = 20.0;
    let (mut read, mut net, mut split, mut total) = (vec![], vec![], vec![], vec![]);
    let (mut clouds_t, mut fits_t, mut joints_t, mut write) = (vec![], vec![], vec![], vec![]);
    let mut people = 0;
    let out = std::env::temp_dir().join(format!("pose-bench-{}.json", std::process::id()));
    for _ in 0..repeat.max(1) {
        let tr = Instant::now();
        let frame = dataset::frames::read_frame(path)?;
        let t0 = Instant::now();
        let (p, _) = predictor
            .predict_camera(&frame.depth, 1, w, h, &k, false)
            .map_err(fcn_err)?;
        let t1 = Instant::now();
        let found = persons::by_depth(
            &p.labels,
            &frame.depth,
            w,
            &k,
            max_depth,
            &SplitParams::default(),
        );
        let t2 = Instant::now();
        let labelled = Frame {
            width: w,
            height: h,
            depth: &frame.depth,
            label: &p.labels,
        };
        // Each stage over the people in parallel, as `estimate` does.
        let clouds: Vec<_> = found
            .par_iter()
            .map(|person| {
                let pixels = person.pixels.iter().copied();
                part_clouds_of(
                    &labelled,
                    &k,
                    max_depth,
                    &CloudParams::default(),
                    "bench",
                    pixels,
                )
            })
            .collect::<Result<_>>()?;
        let t3 = Instant::now();
        let mut fitted: Vec<_> = clouds
            .par_iter()
            .map(|c| fit_parts(c, &FitParams::default()))
            .collect();
        let t4 = Instant::now();
        let joints: Vec<_> = clouds
            .par_iter()
            .zip(&mut fitted)
            .map(|(c, skel)| {
                let mut joints = estimate_joints(c, skel);
                finish_surface_fit(skel, &mut joints);
                joints
            })
            .collect();
        let t5 = Instant::now();
        let poses: Vec<pose::estimate::PersonPoses> = found
            .iter()
            .zip(fitted)
            .zip(joints)
            .map(|((person, skel), joints)| pose::estimate::PersonPoses {
                truth: None,
                pixels: person.pixels.len(),
                parts: skel.parts,
                joints,
            })
            .collect();
        let json = serde_json::to_vec(&poses).expect("poses serialise");
        dataset::atomic::write_unsynced(&out, &json).map_err(|e| Error::Io {
            path: out.clone(),
            source: e.into(),
        })?;
        let t6 = Instant::now();
        people = found.len();
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
        read.push(ms(tr, t0));
        net.push(ms(t0, t1));
        split.push(ms(t1, t2));
        clouds_t.push(ms(t2, t3));
        fits_t.push(ms(t3, t4));
        joints_t.push(ms(t4, t5));
        write.push(ms(t5, t6));
        total.push(ms(tr, t6));
    }
    let _ = std::fs::remove_file(&out);
    let med = |v: &mut Vec<f64>| dataset::stats::median(v).unwrap_or(f64::NAN);
    Ok(Latency {
        width: w,
        height: h,
        people,
        repeat: repeat.max(1),
        threads: rayon::current_num_threads(),
        read_ms: med(&mut read),
        network_ms: med(&mut net),
        split_ms: med(&mut split),
        clouds_ms: med(&mut clouds_t),
        fits_ms: med(&mut fits_t),
        joints_ms: med(&mut joints_t),
        write_ms: med(&mut write),
        total_ms: med(&mut total),
    })
}
