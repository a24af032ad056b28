//! The network's hot operations behind one interface. On CPU they run this module's CustomOps
//! (im2col + gemm convolutions, fused max pool: candle 0.11's CPU conv2d and its backward are
//! several times slower); on CUDA, and whenever [`set_fast_cpu_ops`]`(false)`, candle's own
//! kernels. The tests below check both paths agree.

/// Defines `fn $name` that runs its body compiled for AVX2 + FMA where the CPU has them: the
/// transforms are plain loops, which the default x86-64 target builds for 4-wide SSE. (The
/// body must not hand its loops to a closure that is not inlined: that one would be built
/// without the features.)
macro_rules! avx2_dispatch {
    ($(#[$m:meta])* fn $name:ident($($a:ident: $t:ty),* $(,)?) $(-> $r:ty)? $body:block) => {
        $(#[$m])*
        #[allow(clippy::too_many_arguments)]
        fn $name($($a: $t),*) $(-> $r)? {
            #[inline(always)]
            #[allow(clippy::too_many_arguments)]
            fn imp($($a: $t),*) $(-> $r)? $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn avx2($($a: $t),*) $(-> $r)? {
                    imp($($a),*)
                }
                if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                    // SAFETY: the CPU has both features.
                    return unsafe { avx2($($a),*) };
                }
            }
            imp($($a),*)
        }
    };
}

mod custom;
pub mod deconv;
pub mod fused;
pub mod gemm;
pub mod im2col;
pub mod pool;
pub mod profile;
pub mod winograd;

use std::cell::Cell;

use candle_core::{Module, Tensor};

use crate::error::Result;

thread_local! {
    static FAST_CPU: Cell<bool> = const { Cell::new(true) };
}

/// Chooses between this module's CPU kernels (default) and candle's, for the calling thread.
pub fn set_fast_cpu_ops(on: bool) {
    FAST_CPU.with(|f| f.set(on));
}

fn fast(x: &Tensor) -> bool {
    x.device().is_cpu() && x.dtype() == candle_core::DType::F32 && FAST_CPU.with(|f| f.get())
}

fn add_bias(y: Tensor, b: &Tensor) -> Result<Tensor> {
    Ok(y.broadcast_add(&b.reshape((1, b.dim(0)?, 1, 1))?)?)
}

/// 2-D convolution, stride 1, zero padding `padding`, plus a per-channel bias.
/// `x`: [n, c_in, h, w], `w`: [c_out, c_in, k, k], `b`: [c_out] -> [n, c_out, h', w'].
pub fn conv2d(x: &Tensor, w: &Tensor, b: &Tensor, padding: usize) -> Result<Tensor> {
    conv2d_act(x, w, b, padding, false)
}

/// `relu(conv2d(x, w, b, padding))`, fused on CPU.
pub fn conv2d_relu(x: &Tensor, w: &Tensor, b: &Tensor, padding: usize) -> Result<Tensor> {
    conv2d_act(x, w, b, padding, true)
}

/// `max_pool2(conv2d_relu(x, w, b, padding))`. On CPU the pool's backward applies the ReLU's
/// mask as it routes the gradient (a window's maximum is positive or the whole window was cut
/// off), so the convolution's backward skips its own pass over the full-size gradient.
pub fn conv2d_relu_pool2(x: &Tensor, w: &Tensor, b: &Tensor, padding: usize) -> Result<Tensor> {
    if fast(x) {
        let op = fused::ConvBiasAct {
            pad: padding,
            relu: true,
            masked_by_pool: true,
        };
        pool_op(&conv_op(x, w, b, op)?, true)
    } else {
        max_pool2(&conv2d_relu(x, w, b, padding)?)
    }
}

/// The fused convolution on CPU.
fn conv_op(x: &Tensor, w: &Tensor, b: &Tensor, op: fused::ConvBiasAct) -> Result<Tensor> {
    Ok(profile::timed("conv", || {
        x.contiguous()?
            .apply_op3(&w.contiguous()?, &b.contiguous()?, op)
    })?)
}

/// The fused max pool on CPU.
fn pool_op(x: &Tensor, relu_input: bool) -> Result<Tensor> {
    Ok(profile::timed("max pool", || {
        x.contiguous()?.apply_op1(pool::MaxPool2 { relu_input })
    })?)
}

fn conv2d_act(x: &Tensor, w: &Tensor, b: &Tensor, padding: usize, relu: bool) -> Result<Tensor> {
    if fast(x) {
        let op = fused::ConvBiasAct {
            pad: padding,
            relu,
            masked_by_pool: false,
        };
        conv_op(x, w, b, op)
    } else {
        let y = add_bias(x.conv2d(w, padding, 1, 1, 1)?, b)?;
        if relu {
            self::relu(&y)
        } else {
            Ok(y)
        }
    }
}

/// Weighted NLL of `log_softmax(logits, 1)` against `target` (one-hot × class weight, same
/// shape [n, C, h, w]) divided by `norm`: a scalar. Fused, with an analytic backward, on CPU.
pub fn softmax_nll(logits: &Tensor, target: &Tensor, norm: f32) -> Result<Tensor> {
    if fast(logits) {
        Ok(profile::timed("softmax nll", || {
            logits
                .contiguous()?
                .apply_op2(&target.contiguous()?, fused::SoftmaxNll::new(norm))
        })?)
    } else {
        let lp = candle_nn::ops::log_softmax(logits, 1)?;
        Ok(((lp * target)?.sum_all()? * (-1.0 / norm as f64))?)
    }
}

/// Transposed convolution plus bias. `x`: [n, c_in, h, w], `w`: [c_in, c_out, k, k] ->
/// [n, c_out, (h-1)·stride - 2·padding + k, ...].
pub fn conv_transpose2d(
    x: &Tensor,
    w: &Tensor,
    b: &Tensor,
    padding: usize,
    stride: usize,
) -> Result<Tensor> {
    if fast(x) {
        Ok(profile::timed("deconv", || {
            x.contiguous()?.apply_op3(
                &w.contiguous()?,
                &b.contiguous()?,
                deconv::ConvTranspose2dBias(deconv::ConvTranspose2d {
                    stride,
                    pad: padding,
                }),
            )
        })?)
    } else {
        add_bias(x.conv_transpose2d(w, padding, 0, stride, 1)?, b)
    }
}

/// 2×2 max pooling, stride 2 (odd trailing rows/columns are dropped).
pub fn max_pool2(x: &Tensor) -> Result<Tensor> {
    if fast(x) {
        pool_op(x, false)
    } else {
        max_pool2_generic(x)
    }
}

/// 2×2 max pool from tensor ops alone, for CUDA (and CPU with candle's kernels): candle 0.11's
/// own max-pool backward is wrong on every device (¼ of the gradient, misrouted with odd sizes).
/// The value is candle's max pool; the gradient flows through a selection mask of each window's
/// maxima (split evenly between ties) pooled by an average pool, whose backward is right for
/// even sizes. Odd last rows and columns are in no window and get no gradient, as on the CPU.
fn max_pool2_generic(x: &Tensor) -> Result<Tensor> {
    let (_, _, h, w) = x.dims4()?;
    let y = x.max_pool2d(2)?.detach();
    let (eh, ew) = (h / 2 * 2, w / 2 * 2);
    let xe = x.narrow(2, 0, eh)?.narrow(3, 0, ew)?;
    let at_max = xe
        .detach()
        .eq(&y.upsample_nearest2d(eh, ew)?)?
        .to_dtype(x.dtype())?;
    let ties = (at_max.avg_pool2d(2)? * 4.0)?.upsample_nearest2d(eh, ew)?;
    let pooled = ((xe * (at_max / ties)?)?.avg_pool2d(2)? * 4.0)?;
    // Exactly y's values (pooled - pooled is 0), pooled's gradient.
    Ok((y + (&pooled - pooled.detach())?)?)
}

/// ReLU.
pub fn relu(x: &Tensor) -> Result<Tensor> {
    Ok(candle_nn::Activation::Relu.forward(x)?)
}

/// Makes glibc's malloc keep freed blocks of up to 32 MiB in its heap instead of returning them
/// to the kernel: the network allocates and frees tens of MiB per layer, and fresh pages cost a
/// page fault and a kernel clear each (about a quarter of a CPU training step otherwise).
/// Call once at program start; a no-op outside glibc.
pub fn tune_allocator() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        extern "C" {
            fn mallopt(param: std::ffi::c_int, value: std::ffi::c_int) -> std::ffi::c_int;
        }
        const M_TRIM_THRESHOLD: std::ffi::c_int = -1;
        const M_TOP_PAD: std::ffi::c_int = -2;
        const M_MMAP_THRESHOLD: std::ffi::c_int = -3;
        // SAFETY: mallopt only changes allocator tunables; 32 MiB is glibc's mmap-threshold cap.
        unsafe {
            mallopt(M_MMAP_THRESHOLD, 32 << 20);
            mallopt(M_TRIM_THRESHOLD, 1 << 30);
            mallopt(M_TOP_PAD, 64 << 20);
        }
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{DType, Device, Var};

    use super::*;

    #[test]
    fn exp_nonpositive_is_within_a_few_ulp_of_exp() {
        let mut worst = 0f64;
        for i in 0..=200_000 {
            let x = -87.0 * i as f32 / 200_000.0;
            let (got, want) = (fused::exp_nonpositive(x) as f64, (x as f64).exp());
            worst = worst.max((got - want).abs() / want);
        }
        // f32's epsilon is 1.2e-7.
        assert!(worst < 2e-7, "worst relative error {worst:e}");
    }

    fn close(a: &Tensor, b: &Tensor, tol: f32) {
        assert_eq!(a.dims(), b.dims());
        let (a, b) = (
            a.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            b.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
        );
        let scale = b.iter().fold(1e-3f32, |m, v| m.max(v.abs()));
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            assert!((x - y).abs() <= tol * scale, "element {i}: {x} vs {y}");
        }
    }

    /// Runs `f` with fast ops and with candle's, returning (output, grads of inputs) of each.
    fn both(inputs: &[&Var], f: impl Fn() -> Tensor) -> [(Tensor, Vec<Tensor>); 2] {
        [true, false].map(|on| {
            set_fast_cpu_ops(on);
            let y = f();
            // A non-uniform upstream gradient.
            let r = Tensor::arange(0f32, y.elem_count() as f32, &Device::Cpu)
                .unwrap()
                .reshape(y.dims())
                .unwrap();
            let r = (r * 0.37).unwrap().sin().unwrap();
            let g = (&y * &r).unwrap().sum_all().unwrap().backward().unwrap();
            set_fast_cpu_ops(true);
            (
                y,
                inputs
                    .iter()
                    .map(|v| g.get(v.as_tensor()).unwrap().clone())
                    .collect(),
            )
        })
    }

    fn var(shape: &[usize], seed: f32) -> Var {
        let n: usize = shape.iter().product();
        let v: Vec<f32> = (0..n)
            .map(|i| ((i as f32 * 0.731 + seed).sin() * 1.7).fract())
            .collect();
        Var::from_tensor(&Tensor::from_vec(v, shape, &Device::Cpu).unwrap()).unwrap()
    }

    #[test]
    fn conv2d_matches_candle_forward_and_backward() {
        for (n, c, o, h, w, k, p) in [
            (3, 4, 5, 9, 7, 3, 1),
            (1, 1, 6, 8, 10, 3, 1),
            (2, 6, 3, 5, 4, 1, 0),
        ] {
            let (x, wt, b) = (
                var(&[n, c, h, w], 0.1),
                var(&[o, c, k, k], 0.7),
                var(&[o], 0.3),
            );
            let [(ya, ga), (yb, gb)] = both(&[&x, &wt, &b], || conv2d(&x, &wt, &b, p).unwrap());
            close(&ya, &yb, 1e-5);
            for (a, b) in ga.iter().zip(&gb) {
                close(a, b, 1e-4);
            }
        }
    }

    #[test]
    fn conv_relu_pool_with_the_mask_in_the_pool_matches_candle() {
        // Many windows cut off entirely by the ReLU (bias < 0), odd sizes, both conv paths
        // (im2col, then Winograd: 32 channels and 2·15·17 tiles).
        for (n, c, o, h, w) in [(2, 3, 4, 9, 7), (2, 32, 32, 29, 34)] {
            let (x, wt) = (var(&[n, c, h, w], 0.1), var(&[o, c, 3, 3], 0.7));
            let b = Var::from_tensor(&Tensor::full(-0.3f32, o, &Device::Cpu).unwrap()).unwrap();
            let [(ya, ga), (yb, gb)] = both(&[&x, &wt, &b], || {
                conv2d_relu_pool2(&x, &wt, &b, 1).unwrap()
            });
            assert_eq!(ya.dims(), &[n, o, h / 2, w / 2]);
            close(&ya, &yb, 1e-5);
            for (a, b) in ga.iter().zip(&gb) {
                close(a, b, 1e-4);
            }
        }
    }

    #[test]
    fn fused_conv_relu_matches_candle_forward_and_backward() {
        // Includes one input channel, 1×1 kernels, several row bands and a wide band.
        for (n, c, o, h, w, k, p) in [
            (2, 3, 4, 9, 7, 3, 1),
            (1, 1, 8, 20, 12, 3, 1),
            (1, 64, 5, 30, 40, 3, 1),
            // Winograd: enough channels on both sides, odd sizes, both paddings.
            (2, 32, 40, 30, 34, 3, 1),
            (1, 64, 32, 30, 44, 3, 0),
            (3, 6, 3, 5, 4, 1, 0),
            (1, 2, 3, 6, 5, 3, 0),
        ] {
            let (x, wt, b) = (
                var(&[n, c, h, w], 0.1),
                var(&[o, c, k, k], 0.7),
                var(&[o], 0.3),
            );
            let [(ya, ga), (yb, gb)] =
                both(&[&x, &wt, &b], || conv2d_relu(&x, &wt, &b, p).unwrap());
            close(&ya, &yb, 1e-5);
            for (a, b) in ga.iter().zip(&gb) {
                close(a, b, 1e-4);
            }
        }
    }

    #[test]
    fn fused_conv_skips_the_gradient_of_a_plain_input() {
        let x = var(&[1, 1, 6, 5], 0.1).as_tensor().detach();
        let (wt, b) = (var(&[4, 1, 3, 3], 0.7), var(&[4], 0.3));
        let [(ya, ga), (yb, gb)] = both(&[&wt, &b], || conv2d_relu(&x, &wt, &b, 1).unwrap());
        close(&ya, &yb, 1e-5);
        for (a, b) in ga.iter().zip(&gb) {
            close(a, b, 1e-4);
        }
    }

    #[test]
    fn softmax_nll_matches_candle_forward_and_backward() {
        let z = var(&[3, 13, 5, 7], 0.6);
        let z = Var::from_tensor(&(z.as_tensor() * 4.0).unwrap()).unwrap();
        // Weighted one-hot targets, one pixel unlabelled (all zero).
        let (n, c, hw) = (3, 13, 35);
        let mut t = vec![0f32; n * c * hw];
        let mut norm = 0f32;
        for i in 0..n {
            for p in 0..hw {
                if i == 1 && p == 4 {
                    continue;
                }
                let cl = (i * 7 + p * 3) % c;
                let wv = 0.5 + (cl as f32) * 0.1;
                t[(i * c + cl) * hw + p] = wv;
                norm += wv;
            }
        }
        let t = Tensor::from_vec(t, (n, c, 5, 7), &Device::Cpu).unwrap();
        let [(la, ga), (lb, gb)] = [true, false].map(|on| {
            set_fast_cpu_ops(on);
            let l = softmax_nll(z.as_tensor(), &t, norm).unwrap();
            let g = (&l * 1.7).unwrap().backward().unwrap();
            set_fast_cpu_ops(true);
            (l, g.get(z.as_tensor()).unwrap().clone())
        });
        assert_eq!(la.dims(), lb.dims());
        close(&la, &lb, 1e-5);
        close(&ga, &gb, 1e-5);
    }

    #[test]
    fn conv_transpose2d_matches_candle_forward_and_backward() {
        for (n, ci, co, h, w, s) in [
            (2, 3, 4, 3, 2, 16),
            (3, 2, 2, 4, 5, 2),
            (1, 13, 13, 2, 3, 4),
        ] {
            let (x, wt, b) = (
                var(&[n, ci, h, w], 0.2),
                var(&[ci, co, 2 * s, 2 * s], 0.5),
                var(&[co], 0.9),
            );
            let [(ya, ga), (yb, gb)] = both(&[&x, &wt, &b], || {
                conv_transpose2d(&x, &wt, &b, s / 2, s).unwrap()
            });
            assert_eq!(ya.dims(), &[n, co, s * h, s * w]);
            close(&ya, &yb, 1e-5);
            for (a, b) in ga.iter().zip(&gb) {
                close(a, b, 1e-4);
            }
        }
    }

    #[test]
    fn max_pool_of_odd_sizes_and_ties_routes_the_gradient_on_both_paths() {
        // Odd sizes: the last row and column are in no window (candle's own backward misroutes
        // them). Both paths agree on a tie-free input.
        let x = var(&[1, 2, 7, 9], 0.9);
        let [(ya, ga), (yb, gb)] = both(&[&x], || max_pool2(&x).unwrap());
        close(&ya, &yb, 0.0);
        close(&ga[0], &gb[0], 1e-6);
        let g = gb[0].flatten_all().unwrap().to_vec1::<f32>().unwrap();
        for p in 0..2 {
            for i in 0..9 {
                assert_eq!(g[p * 63 + 6 * 9 + i], 0.0, "last row");
            }
            for r in 0..7 {
                assert_eq!(g[p * 63 + r * 9 + 8], 0.0, "last column");
            }
        }
        // A window of four equal values: the generic path splits its gradient evenly (the CPU
        // kernel gives it all to the first); each sums to the upstream gradient.
        let t = Var::from_tensor(&Tensor::ones((1, 1, 2, 2), DType::F32, &Device::Cpu).unwrap())
            .unwrap();
        set_fast_cpu_ops(false);
        let y = max_pool2(&t).unwrap();
        let gs = y.sum_all().unwrap().backward().unwrap();
        set_fast_cpu_ops(true);
        assert_eq!(
            y.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            vec![1.0]
        );
        let split = gs.get(t.as_tensor()).unwrap().flatten_all().unwrap();
        assert_eq!(split.to_vec1::<f32>().unwrap(), vec![0.25; 4]);
    }

    #[test]
    fn max_pool_matches_candle_forward_and_the_true_gradient() {
        let x = var(&[2, 3, 6, 8], 0.4);
        let [(ya, ga), (yb, gb)] = both(&[&x], || max_pool2(&x).unwrap());
        close(&ya, &yb, 0.0);
        // The generic path (CUDA's) gives the true gradient too, not candle 0.11's ¼ of it.
        close(&ga[0], &gb[0], 1e-6);
        assert!(
            ga[0].sum_all().unwrap().to_scalar::<f32>().unwrap().abs() > 0.1,
            "a gradient at all"
        );
        // Direct check: each window's upstream gradient lands on its maximum only.
        let (xv, g) = (
            x.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            ga[0].flatten_all().unwrap().to_vec1::<f32>().unwrap(),
        );
        let y = ya.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let r: Vec<f32> = (0..y.len()).map(|i| (i as f32 * 0.37).sin()).collect();
        for (p, (&yv, &rv)) in y.iter().zip(&r).enumerate() {
            let (plane, oy, ox) = (p / 12, (p % 12) / 4, p % 4);
            let at = plane * 48 + 2 * oy * 8 + 2 * ox;
            let win = [at, at + 1, at + 8, at + 9];
            let best = win.iter().copied().find(|&i| xv[i] == yv).unwrap();
            for i in win {
                assert_eq!(g[i], if i == best { rv } else { 0.0 });
            }
        }
    }
}
