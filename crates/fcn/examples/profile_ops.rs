//! Times each hot op of the thesis net (forward and forward+backward) on CPU, candle vs fcn::ops.
use std::time::Instant;

use candle_core::{Device, Tensor, Var};

fn time<F: FnMut()>(mut f: F) -> f64 {
    f();
    let t = Instant::now();
    let n = 3;
    for _ in 0..n {
        f();
    }
    t.elapsed().as_secs_f64() * 1e3 / n as f64
}

fn main() {
    let dev = Device::Cpu;
    let (b, h, w) = (8usize, 128usize, 160usize);
    for (ci, co, s) in [
        (1, 32, 1),
        (32, 32, 1),
        (32, 64, 2),
        (64, 64, 2),
        (128, 128, 4),
        (256, 256, 8),
    ] {
        let (hh, ww) = (h / s, w / s);
        let x =
            Var::from_tensor(&Tensor::randn(0f32, 1.0, (b, ci, hh, ww), &dev).unwrap()).unwrap();
        let k = Var::from_tensor(&Tensor::randn(0f32, 0.1, (co, ci, 3, 3), &dev).unwrap()).unwrap();
        let bias =
            Var::from_tensor(&Tensor::zeros(co, candle_core::DType::F32, &dev).unwrap()).unwrap();
        let gmac = (b * hh * ww * ci * co * 9) as f64 / 1e9;
        let f = time(|| {
            fcn::ops::conv2d_relu(&x, &k, &bias, 1).unwrap();
        });
        let fb = time(|| {
            let y = fcn::ops::conv2d_relu(&x, &k, &bias, 1).unwrap();
            y.sum_all().unwrap().backward().unwrap();
        });
        println!(
            "conv+relu {ci}->{co} {ww}x{hh}: fwd {f:.1} ms ({:.1} GMAC/s), fwd+bwd {fb:.1} ms",
            gmac / f * 1e3
        );
    }
    let x = Var::from_tensor(&Tensor::randn(0f32, 1.0, (b, 32, h, w), &dev).unwrap()).unwrap();
    let f = time(|| {
        fcn::ops::max_pool2(&x).unwrap();
    });
    let fb = time(|| {
        fcn::ops::max_pool2(&x)
            .unwrap()
            .sum_all()
            .unwrap()
            .backward()
            .unwrap();
    });
    println!("maxpool 32ch {w}x{h}: fwd {f:.1} ms, fwd+bwd {fb:.1} ms");
    let x = Var::from_tensor(&Tensor::randn(0f32, 1.0, (b, 13, h / 16, w / 16), &dev).unwrap())
        .unwrap();
    let k = Var::from_tensor(&Tensor::randn(0f32, 0.1, (13, 13, 32, 32), &dev).unwrap()).unwrap();
    let kb = Tensor::zeros(13, candle_core::DType::F32, &dev).unwrap();
    let f = time(|| {
        fcn::ops::conv_transpose2d(&x, &k, &kb, 8, 16).unwrap();
    });
    let fb = time(|| {
        fcn::ops::conv_transpose2d(&x, &k, &kb, 8, 16)
            .unwrap()
            .sum_all()
            .unwrap()
            .backward()
            .unwrap();
    });
    println!("deconv 13->13 k32 s16: fwd {f:.1} ms, fwd+bwd {fb:.1} ms");
    let x = Var::from_tensor(&Tensor::randn(0f32, 1.0, (b, 13, h, w), &dev).unwrap()).unwrap();
    let t = Tensor::rand(0f32, 1.0, (b, 13, h, w), &dev).unwrap();
    let fb = time(|| {
        fcn::ops::softmax_nll(&x, &t, 1.0)
            .unwrap()
            .backward()
            .unwrap();
    });
    println!("softmax_nll fwd+bwd {fb:.1} ms");
}
