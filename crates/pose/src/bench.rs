//! Per-frame latency of the whole per-frame path on one real frame: the network (at the scale
//! it was trained for, with the resampling to and from it), the split into people, and each
//! person's clouds, part fits and joints. Medians over repetitions, single frame at a time, as
//! a camera delivers them.

use std::path::Path;
use std::time::Instant;

use crate::cloud::{part_clouds_of, CloudParams, Frame};
use crate::error::{Error, Result};
use crate::fit::{fit_parts, FitParams};
use crate::joints::estimate_joints;
use crate::persons::{self, SplitParams};

/// Medians in milliseconds.
#[derive(Debug, Clone, PartialEq)]
pub struct Latency {
    pub width: usize,
    pub height: usize,
    pub people: usize,
    pub repeat: usize,
    pub network_ms: f64,
    pub split_ms: f64,
    pub fits_ms: f64,
    pub total_ms: f64,
}

impl std::fmt::Display for Latency {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "one {}×{} frame, {} people, median of {}:",
            self.width, self.height, self.people, self.repeat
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
        writeln!(
            f,
            "  clouds, part fits and joints           {:7.2} ms",
            self.fits_ms
        )?;
        writeln!(
            f,
            "  total                                  {:7.2} ms ({:.1} frames/s; camera rate is 30)",
            self.total_ms,
            1e3 / self.total_ms
        )
    }
}

/// Times `repeat` passes over the frame at `path` with the model in `model` (the shipped one
/// when `None`).
pub fn frame_latency(
    path: &Path,
    model: Option<&Path>,
    intrinsics: Option<dataset::Intrinsics>,
    repeat: usize,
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
    let predictor = fcn::infer::Predictor::load_or_shipped(model, &cpu).map_err(fcn_err)?;
    let max_depth = 20.0;
    let (mut net, mut split, mut fits, mut total) = (vec![], vec![], vec![], vec![]);
    let mut people = 0;
    for _ in 0..repeat.max(1) {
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
        for person in &found {
            let clouds = part_clouds_of(
                &Frame {
                    width: w,
                    height: h,
                    depth: &frame.depth,
                    label: &p.labels,
                },
                &k,
                max_depth,
                &CloudParams::default(),
                "bench",
                person.pixels.iter().copied(),
            )?;
            let skel = fit_parts(&clouds, &FitParams::default());
            std::hint::black_box(estimate_joints(&clouds, &skel));
        }
        let t3 = Instant::now();
        people = found.len();
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
        net.push(ms(t0, t1));
        split.push(ms(t1, t2));
        fits.push(ms(t2, t3));
        total.push(ms(t0, t3));
    }
    let med = |v: &mut Vec<f64>| dataset::stats::median(v).unwrap_or(f64::NAN);
    Ok(Latency {
        width: w,
        height: h,
        people,
        repeat: repeat.max(1),
        network_ms: med(&mut net),
        split_ms: med(&mut split),
        fits_ms: med(&mut fits),
        total_ms: med(&mut total),
    })
}
