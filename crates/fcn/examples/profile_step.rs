//! Splits one CPU training step (160×120, batch 8) into forward, loss, backward and optimiser,
//! medians of 9 steps: `cargo run --release -p fcn --example profile_step [thesis|skip]`.
use std::time::Instant;

use candle_core::Device;
use fcn::optim::{Optimiser, State};
use fcn::{Arch, Model};

fn main() -> fcn::Result<()> {
    fcn::ops::tune_allocator();
    let arch = match std::env::args().nth(1).as_deref() {
        Some("thesis") => Arch::Thesis,
        _ => Arch::Skip,
    };
    let dev = Device::Cpu;
    let model = Model::new(arch, &dev, 0)?;
    let mut opt = State::new(Optimiser::adamw(), 0, &model.varmap);
    let b = fcn::bench::synthetic_batch(8, 160, 120);
    let weights = [1.0f32; 13];
    let mut t = vec![[0f64; 5]; 9];
    for s in 0..10 {
        // Per-op times over the 9 timed steps (the first warms up).
        fcn::ops::profile::enable(s > 0);
        let t0 = Instant::now();
        let x = b.input_tensor(&dev)?;
        let (tt, norm) = b.target_tensor(&weights, &dev)?;
        let t1 = Instant::now();
        let y = model.forward(&x)?;
        let t2 = Instant::now();
        let loss = fcn::ops::softmax_nll(&y, &tt, norm)?;
        let t3 = Instant::now();
        let grads = loss.backward()?;
        let t4 = Instant::now();
        opt.step(&grads)?;
        drop(grads);
        let t5 = Instant::now();
        if s > 0 {
            let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
            t[s - 1] = [ms(t0, t1), ms(t1, t2), ms(t2, t3), ms(t3, t4), ms(t4, t5)];
        }
    }
    let names = [
        "batch to tensors",
        "forward",
        "loss",
        "backward",
        "optimiser",
    ];
    let mut total = 0.0;
    for (k, name) in names.iter().enumerate() {
        let mut v: Vec<f64> = t.iter().map(|r| r[k]).collect();
        v.sort_by(f64::total_cmp);
        total += v[4];
        println!("{name:>18}: {:8.2} ms", v[4]);
    }
    println!(
        "{:>18}: {total:8.2} ms ({:.1} images/s)",
        "sum of medians",
        8e3 / total
    );
    fcn::ops::profile::enable(false);
    println!("per op, mean per step (forward and backward ops of fcn::ops):");
    let mut ops = 0.0;
    for (name, ms, calls) in fcn::ops::profile::take() {
        ops += ms / 9.0;
        println!(
            "{name:>18}: {:8.2} ms ({} calls a step)",
            ms / 9.0,
            calls / 9
        );
    }
    println!("{:>18}: {ops:8.2} ms", "ops in all");
    Ok(())
}
