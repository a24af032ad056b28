//! Scores models on a real frame without labels: person IoU, precision and recall of each
//! model's labels against the pixels standing 0.25–2.1 m above a known floor plane and nearer
//! than a depth cap (the check of tests/real_frame.rs, for comparing checkpoints).
//!
//! cargo run --release -p fcn --example ground_mask_score -- FRAME A,B,C,D MAX_DEPTH [MODEL_DIR|shipped]...
//! e.g. FRAME = ../shared/real/five_people.pcd, plane -0.0103586,0.997011,0.0765573,-1.26614, 3.6.

use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [frame, plane, max_depth, models @ ..] = &args[..] else {
        anyhow::bail!("usage: ground_mask_score FRAME A,B,C,D MAX_DEPTH [MODEL_DIR|shipped]...");
    };
    let plane: Vec<f64> = plane.split(',').map(str::parse).collect::<Result<_, _>>()?;
    let plane = dataset::GroundPlane(
        plane
            .try_into()
            .map_err(|_| anyhow::anyhow!("the plane takes four numbers a,b,c,d"))?,
    );
    let f = dataset::frames::read_frame(Path::new(frame))?;
    let k = f
        .intrinsics
        .ok_or_else(|| anyhow::anyhow!("{frame}: no intrinsics in the file"))?;
    let (mask, _) = plane.standing_mask(&f.depth, f.width, &k, (0.25, 2.1), max_depth.parse()?);
    let truth: Vec<u8> = mask.iter().map(|&m| m as u8).collect();
    for m in models {
        let dir = (m != "shipped").then(|| Path::new(m));
        let p = fcn::infer::Predictor::load_or_shipped(dir, &candle_core::Device::Cpu)?;
        let (pred, _) = p.predict_camera(&f.depth, 1, f.width, f.height, &k, false)?;
        let mut cm = fcn::metrics::ConfusionMatrix::default();
        cm.add(&truth, &pred.labels);
        let s = cm.metrics();
        println!(
            "{m}: person IoU {:.3} (precision {:.3}, recall {:.3})",
            s.person_iou, s.person_precision, s.person_recall
        );
    }
    Ok(())
}
