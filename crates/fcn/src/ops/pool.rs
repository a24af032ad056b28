//! Fused 2×2 / stride 2 max pooling with its backward (gradient to the first maximum of each
//! window, as PyTorch), as candle CustomOps.

use candle_core::{CpuStorage, CustomOp1, CustomOp2, Layout, Result, Shape, Tensor};
use rayon::prelude::*;

use super::custom::{inputs, output};

/// `[n,c,h,w] -> [n,c,h/2,w/2]`.
#[derive(Debug, Clone, Copy)]
pub struct MaxPool2 {
    /// The input is a ReLU's output: the backward also applies the ReLU's mask (no gradient
    /// where the window's maximum is 0, the whole window cut off by the ReLU).
    pub relu_input: bool,
}

impl CustomOp1 for MaxPool2 {
    fn name(&self) -> &'static str {
        "fcn-max-pool2"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let [x] = inputs(self.name(), [(s, l)])?;
        let (n, c, h, w) = x.dims4()?;
        let (oh, ow) = (h / 2, w / 2);
        let x = x.data;
        let len = n * c * oh * ow;
        let mut y = Vec::<f32>::with_capacity(len);
        y.spare_capacity_mut()[..len]
            .par_chunks_mut((oh * ow).max(1))
            .enumerate()
            .for_each(|(p, yp)| pool_plane(&x[p * h * w..(p + 1) * h * w], (h, w), yp));
        // SAFETY: each of the n·c planes of oh·ow was written above.
        unsafe { y.set_len(len) };
        output(y, (n, c, oh, ow))
    }
    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        Ok(Some(super::profile::timed("max pool bwd", || {
            arg.apply_op2_no_bwd(
                &grad.contiguous()?,
                &MaxPool2Bwd {
                    relu_input: self.relu_input,
                },
            )
        })?))
    }
}

/// `(x [n,c,h,w], dy [n,c,h/2,w/2]) -> dx [n,c,h,w]`.
struct MaxPool2Bwd {
    relu_input: bool,
}

impl CustomOp2 for MaxPool2Bwd {
    fn name(&self) -> &'static str {
        "fcn-max-pool2-bwd"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let [x, dy] = inputs(self.name(), [(s1, l1), (s2, l2)])?;
        let (n, c, h, w) = x.dims4()?;
        let (oh, ow) = (h / 2, w / 2);
        let (x, dy) = (x.data, dy.data);
        let mut dx = Vec::<f32>::with_capacity(n * c * h * w);
        dx.spare_capacity_mut()
            .par_chunks_mut(h * w)
            .enumerate()
            .for_each(|(p, dxp)| {
                let xp = &x[p * h * w..(p + 1) * h * w];
                let dyp = &dy[p * oh * ow..(p + 1) * oh * ow];
                pool_bwd_plane(xp, dyp, (h, w), self.relu_input, dxp);
            });
        // SAFETY: every element of the n·c planes of h·w was written above.
        unsafe { dx.set_len(n * c * h * w) };
        output(dx, (n, c, h, w))
    }
}

avx2_dispatch! {
/// One plane of [`MaxPool2`]: `xp [h, w] -> yp [h/2, w/2]`, every element written.
fn pool_plane(xp: &[f32], hw: (usize, usize), yp: &mut [std::mem::MaybeUninit<f32>]) {
    let (h, w) = hw;
    let (oh, ow) = (h / 2, w / 2);
    for oy in 0..oh {
        let (r0, r1) = (&xp[2 * oy * w..][..w], &xp[(2 * oy + 1) * w..][..w]);
        for (ox, y) in yp[oy * ow..][..ow].iter_mut().enumerate() {
            y.write(r0[2 * ox].max(r0[2 * ox + 1]).max(r1[2 * ox]).max(r1[2 * ox + 1]));
        }
    }
}
}

avx2_dispatch! {
/// One plane of [`MaxPool2Bwd`]: every element of `dxp [h, w]` written once, row after row
/// (no zero fill, no scattered stores): each window's gradient goes to its first maximum, the
/// rest of it 0; with `relu_input`, none where that maximum is not positive.
fn pool_bwd_plane(
    xp: &[f32],
    dyp: &[f32],
    hw: (usize, usize),
    relu_input: bool,
    dxp: &mut [std::mem::MaybeUninit<f32>],
) {
    let (h, w) = hw;
    let (oh, ow) = (h / 2, w / 2);
    for oy in 0..oh {
        let (top, bottom) = dxp[2 * oy * w..(2 * oy + 2) * w].split_at_mut(w);
        let (r0, r1) = (&xp[2 * oy * w..][..w], &xp[(2 * oy + 1) * w..][..w]);
        let g = &dyp[oy * ow..][..ow];
        for ox in 0..ow {
            let (a, b, c2, d) =
                (r0[2 * ox], r0[2 * ox + 1], r1[2 * ox], r1[2 * ox + 1]);
            // The first maximum in reading order, as masks (no branches).
            let m = a.max(b).max(c2).max(d);
            let ea = a == m;
            let eb = !ea & (b == m);
            let ec = !ea & !eb & (c2 == m);
            let ed = !ea & !eb & !ec;
            let g = if relu_input && m <= 0.0 { 0.0 } else { g[ox] };
            top[2 * ox].write(if ea { g } else { 0.0 });
            top[2 * ox + 1].write(if eb { g } else { 0.0 });
            bottom[2 * ox].write(if ec { g } else { 0.0 });
            bottom[2 * ox + 1].write(if ed { g } else { 0.0 });
        }
        // An odd last column is in no window.
        for d in top[2 * ow..].iter_mut().chain(&mut bottom[2 * ow..]) {
            d.write(0.0);
        }
    }
    // So is an odd last row.
    for d in &mut dxp[2 * oh * w..] {
        d.write(0.0);
    }
}
}
