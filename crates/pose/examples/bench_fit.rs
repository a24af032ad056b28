//! Times back-projection + skeleton fitting per 640×480 image of the synthetic stick figure,
//! plain and robust, median of 30 runs. Run with `cargo run --release -p pose --example bench_fit`.

use std::time::Instant;

use dataset::Intrinsics;
use pose::cloud::{part_clouds, CloudParams, Frame};
use pose::fit::{fit_parts, FitParams};

fn main() {
    let (w, h) = (640, 480);
    let k = Intrinsics::kinect(w, h);
    let (depth, label) = pose::synth::render(w, h, &k, 10.0, &pose::synth::figure(2.5));
    let frame = Frame {
        width: w,
        height: h,
        depth: &depth,
        label: &label,
    };
    let clouds = part_clouds(&frame, &k, 10.0, &CloudParams::default(), "figure").unwrap();
    println!("{} labelled points in {w}×{h}", clouds.len());
    for params in [FitParams::plain(), FitParams::robust()] {
        let mut ms: Vec<f64> = (0..30)
            .map(|_| {
                let t = Instant::now();
                let c = part_clouds(&frame, &k, 10.0, &CloudParams::default(), "figure").unwrap();
                let s = fit_parts(&c, &params);
                std::hint::black_box(s);
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        ms.sort_by(f64::total_cmp);
        println!(
            "{:>6}: {:.2} ms per image (median of {}; min {:.2}, max {:.2})",
            params.method,
            ms[ms.len() / 2],
            ms.len(),
            ms[0],
            ms[ms.len() - 1]
        );
    }
}
