//! Transposed convolution as candle CustomOps: col2im + gemm forward, and both backward
//! products (input: im2col + gemm, weight: gemm against the columns). The forward convolution
//! lives in [`super::fused`].
//!
//! Images of a batch run in parallel (one single-threaded gemm each) when there are at least as
//! many images as threads, else one image at a time with a threaded gemm. Weight gradients are
//! summed over images in a fixed order, so results do not depend on scheduling.

use candle_core::{
    bail, CpuStorage, CustomOp1, CustomOp2, CustomOp3, Layout, Result, Shape, Tensor,
};
use rayon::prelude::*;

use super::custom::{inputs, output, Input};
use super::gemm::{matmul, Mat};
use super::im2col::{col2im, im2col, with_cols, Geom};

/// Runs `f(image, out_chunk, gemm_threads)` for every image of the batch.
fn per_image(n: usize, out: &mut [f32], chunk: usize, f: impl Fn(usize, &mut [f32], usize) + Sync) {
    let threads = rayon::current_num_threads();
    if n >= threads && n > 1 {
        out.par_chunks_mut(chunk)
            .enumerate()
            .for_each(|(i, o)| f(i, o, 1));
    } else {
        for (i, o) in out.chunks_mut(chunk).enumerate() {
            f(i, o, threads);
        }
    }
}

/// `conv_transpose2d(x [n,ci,h,w], w [ci,co,k,k])`: output `(h-1)·stride - 2·pad + k`, no bias.
#[derive(Debug, Clone, Copy)]
pub struct ConvTranspose2d {
    pub stride: usize,
    pub pad: usize,
}

impl ConvTranspose2d {
    /// im2col geometry over the output (the adjoint convolution), for `co` planes.
    fn geom(&self, co: usize, h: usize, w: usize, k: usize) -> Geom {
        let (oh, ow) = (
            (h - 1) * self.stride + k - 2 * self.pad,
            (w - 1) * self.stride + k - 2 * self.pad,
        );
        Geom {
            c: co,
            h: oh,
            w: ow,
            k,
            stride: self.stride,
            pad: self.pad,
            oh: h,
            ow: w,
        }
    }
}

/// [`ConvTranspose2d`] plus a per-channel bias `b [co]`, added in the same pass.
#[derive(Debug, Clone, Copy)]
pub struct ConvTranspose2dBias(pub ConvTranspose2d);

impl CustomOp3 for ConvTranspose2dBias {
    fn name(&self) -> &'static str {
        "fcn-conv-transpose2d-bias"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let [x, wt, b] = inputs(self.name(), [(s1, l1), (s2, l2), (s3, l3)])?;
        let (_, co, _, _) = wt.dims4()?;
        if b.data.len() != co {
            bail!(
                "fcn-conv-transpose2d-bias: {} biases for {co} outputs",
                b.data.len()
            );
        }
        self.0.fwd(x, wt, Some(b.data))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        _b: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (gx, gw) = self.0.bwd(x, w, res, grad)?;
        let gb = super::profile::timed("deconv bwd bias", || {
            grad.contiguous()?.apply_op1_no_bwd(&ChannelSum)
        })?;
        Ok((gx, gw, Some(gb)))
    }
}

/// `[n,c,h,w] -> [c]`: the sum over images and pixels of each channel.
struct ChannelSum;

impl CustomOp1 for ChannelSum {
    fn name(&self) -> &'static str {
        "fcn-channel-sum"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let [x] = inputs(self.name(), [(s, l)])?;
        let (n, c, h, w) = x.dims4()?;
        let (x, px) = (x.data, h * w);
        let sums: Vec<f64> = (0..n * c)
            .into_par_iter()
            .map(|p| x[p * px..(p + 1) * px].iter().map(|&v| v as f64).sum())
            .collect();
        let mut out = vec![0f32; c];
        for (ch, o) in out.iter_mut().enumerate() {
            *o = (0..n).map(|i| sums[i * c + ch]).sum::<f64>() as f32;
        }
        output(out, c)
    }
}

impl ConvTranspose2d {
    fn fwd(
        &self,
        x: Input<'_>,
        wt: Input<'_>,
        bias: Option<&[f32]>,
    ) -> Result<(CpuStorage, Shape)> {
        let (n, ci, h, w) = x.dims4()?;
        let (ci2, co, k, _) = wt.dims4()?;
        if ci != ci2 {
            bail!("fcn-conv-transpose2d: input has {ci} channels, kernel {ci2}");
        }
        let g = self.geom(co, h, w, k);
        let (x, wt) = (x.data, wt.data);
        let opx = g.h * g.w;
        let mut y = vec![0f32; n * co * opx];
        per_image(n, &mut y, co * opx, |i, yi, t| {
            let xi = &x[i * ci * h * w..(i + 1) * ci * h * w];
            with_cols(g.rows() * g.cols(), |cols| {
                matmul(
                    g.rows(),
                    g.cols(),
                    ci,
                    cols,
                    Mat::t(wt, g.rows()),
                    Mat::new(xi, g.cols()),
                    false,
                    t,
                );
                col2im(cols, &g, yi);
            });
            if let Some(b) = bias {
                for (plane, &bv) in yi.chunks_mut(opx).zip(b) {
                    plane.iter_mut().for_each(|v| *v += bv);
                }
            }
        });
        output(y, (n, co, g.h, g.w))
    }
}

impl CustomOp2 for ConvTranspose2d {
    fn name(&self) -> &'static str {
        "fcn-conv-transpose2d"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let [x, wt] = inputs(self.name(), [(s1, l1), (s2, l2)])?;
        self.fwd(x, wt, None)
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let grad = grad.contiguous()?;
        // Both gradients in one op: they share the im2col of dy, the larger part of the work.
        let both = super::profile::timed("deconv bwd", || {
            grad.apply_op3_no_bwd(w, &x.contiguous()?, &DeconvBwd { op: *self })
        })?;
        let (nx, nw) = (x.elem_count(), w.elem_count());
        let gx = both.narrow(0, 0, nx)?.reshape(x.shape())?;
        let gw = both.narrow(0, nx, nw)?.reshape(w.shape())?;
        Ok((Some(gx), Some(gw)))
    }
}

/// `(dy [n,co,OH,OW], w [ci,co,k,k], x [n,ci,h,w]) -> [dx, dw]` flattened: `dx` is a strided
/// convolution of dy, `dw` the product of x with the same im2col of dy.
struct DeconvBwd {
    op: ConvTranspose2d,
}

impl CustomOp3 for DeconvBwd {
    fn name(&self) -> &'static str {
        "fcn-conv-transpose2d-bwd"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let [dy, wt, x] = inputs(self.name(), [(s1, l1), (s2, l2), (s3, l3)])?;
        let (n, co, oh, ow) = dy.dims4()?;
        let (ci, _, k, _) = wt.dims4()?;
        let (_, _, h, w) = x.dims4()?;
        let g = Geom::conv(co, oh, ow, k, self.op.stride, self.op.pad);
        if (g.oh, g.ow) != (h, w) {
            bail!(
                "fcn-conv-transpose2d-bwd: {h}×{w} input for a {}×{} gradient",
                g.oh,
                g.ow
            );
        }
        let (dy, wt, x) = (dy.data, wt.data, x.data);
        let (px, wlen) = (ci * g.cols(), ci * g.rows());
        // Per image: its dx, then its share of dw (summed over images in order below).
        let mut parts = vec![0f32; n * (px + wlen)];
        per_image(n, &mut parts, px + wlen, |i, out, t| {
            let (dxi, dwi) = out.split_at_mut(px);
            with_cols(g.rows() * g.cols(), |cols| {
                im2col(&dy[i * co * oh * ow..(i + 1) * co * oh * ow], &g, cols);
                let xi = &x[i * ci * h * w..(i + 1) * ci * h * w];
                matmul(
                    ci,
                    g.cols(),
                    g.rows(),
                    dxi,
                    Mat::new(wt, g.rows()),
                    Mat::new(cols, g.cols()),
                    false,
                    t,
                );
                // dwᵀ = cols · xᵀ, then transposed: with the long rows of cols as the left
                // operand the gemm packs only the small xᵀ (3.6× faster for the skip net's 4×
                // layer at 160×120 than x · colsᵀ, which packed all of cols).
                let mut dwt = vec![0f32; wlen];
                matmul(
                    g.rows(),
                    ci,
                    g.cols(),
                    &mut dwt,
                    Mat::new(cols, g.cols()),
                    Mat::t(xi, g.cols()),
                    false,
                    t,
                );
                for (c, row) in dwi.chunks_exact_mut(g.rows()).enumerate() {
                    for (r, d) in row.iter_mut().enumerate() {
                        *d = dwt[r * ci + c];
                    }
                }
            });
        });
        let mut out = Vec::with_capacity(n * px + wlen);
        for p in parts.chunks(px + wlen) {
            out.extend_from_slice(&p[..px]);
        }
        let mut dw = parts[px..px + wlen].to_vec();
        for p in parts.chunks(px + wlen).skip(1) {
            dw.iter_mut().zip(&p[px..]).for_each(|(s, v)| *s += v);
        }
        out.extend_from_slice(&dw);
        let len = out.len();
        output(out, len)
    }
}
