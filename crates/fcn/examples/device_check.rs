//! The shipped model's class scores on fixed generated frames, on a device, against reference
//! scores computed on the CPU and stored beside tools/gpu-check.sh: the check that a CUDA
//! build computes what the CPU build does (max |Δ| of the scores, share of equal labels).
//!
//! cargo run --release -p fcn --example device_check [--features cuda] -- --device cuda|cpu REFERENCE
//! cargo run --release -p fcn --example device_check -- --write REFERENCE   (on the CPU)
//!
//! The frames are `room-people` samples 1 and 2 of seed 7 (both with people), as the network
//! sees them (160×120, normalised; `Predictor::resampled_input`), one pass, no mirror.

use std::path::Path;

use anyhow::{bail, Context};
use candle_core::{Device, Tensor};

/// Scores may differ by this much (kernels sum in other orders on a GPU).
const MAX_DELTA: f32 = 1e-3;
/// At least this share of labels (argmax) must agree.
const MIN_EQUAL: f64 = 0.999;

/// A batch's values and its [n, 1, h, w] shape.
type Batch = (Vec<f32>, (usize, usize, usize, usize));

fn inputs(p: &fcn::infer::Predictor) -> anyhow::Result<Batch> {
    let human = raycast_gen::human::HumanModel::default_human()?;
    let set = raycast_gen::scene::sets::SetDef::preset_named("room-people")?;
    let g = raycast_gen::generate::Generator::new(&human, set, 7)?;
    let c = g.camera();
    let k = c.intrinsics();
    let r = p
        .resampler(c.width, c.height, &k)
        .map_err(|why| anyhow::anyhow!("the frames cannot be resampled: {why}"))?;
    let mut x = Vec::new();
    for i in [1, 2] {
        x.extend(p.resampled_input(&r, &g.generate(i)?.sample.depth).0);
    }
    Ok((x, (2, 1, r.net_height, r.net_width)))
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (device, reference, write) = match &args[..] {
        [flag, path] if flag == "--write" => (Device::Cpu, path, true),
        [flag, dev, path] if flag == "--device" => {
            let d = fcn::device(dev.parse().map_err(anyhow::Error::msg)?)?;
            (d, path, false)
        }
        _ => bail!("usage: device_check --device cuda|cpu REFERENCE | --write REFERENCE"),
    };
    let p = fcn::infer::Predictor::load_or_shipped(None, &device)?;
    let (x, shape) = inputs(&p)?;
    let scores = p
        .checkpoint
        .model
        .forward(&Tensor::from_vec(x, shape, &device)?)?;
    let scores = scores.to_device(&Device::Cpu)?;
    if write {
        scores.save_safetensors("logits", Path::new(reference))?;
        println!("{reference}: the CPU's scores of {shape:?} inputs");
        return Ok(());
    }
    let want = candle_core::safetensors::load(reference, &Device::Cpu)
        .with_context(|| format!("{reference}: no reference scores"))?;
    let want = want
        .get("logits")
        .context("the reference holds no 'logits'")?;
    if want.dims() != scores.dims() {
        bail!(
            "the reference is {:?}, these scores {:?}: write it again (--write)",
            want.dims(),
            scores.dims()
        );
    }
    let delta = (&scores - want)?
        .abs()?
        .flatten_all()?
        .max(0)?
        .to_scalar::<f32>()?;
    let (a, b) = (
        scores.argmax(1)?.flatten_all()?.to_vec1::<u32>()?,
        want.argmax(1)?.flatten_all()?.to_vec1::<u32>()?,
    );
    let equal = a.iter().zip(&b).filter(|(x, y)| x == y).count() as f64 / a.len() as f64;
    println!(
        "{device:?} against the CPU reference: max |Δ| of the scores {delta:.2e} (at most {MAX_DELTA:.0e}), labels equal {:.4} % (at least {:.1} %)",
        100.0 * equal,
        100.0 * MIN_EQUAL
    );
    if !(delta <= MAX_DELTA && equal >= MIN_EQUAL) {
        bail!("the scores differ from the CPU's");
    }
    Ok(())
}
