//! Stride-1 convolution with fused bias and optional ReLU (3×3 kernels with enough channels by
//! Winograd, [`super::winograd`]; the rest tiled so the im2col buffer stays in cache), and a fused log-softmax + weighted NLL loss, as candle CustomOps.
//!
//! The convolution runs over (image, band of output rows) tasks on rayon, each with a
//! thread-local column buffer of at most [`TILE_FLOATS`] and a single-threaded gemm whose
//! epilogue (bias, ReLU) runs while the band is hot. Its input gradient is the forward kernel
//! applied to the masked output gradient with the flipped, transposed kernel; the weight and bias
//! gradients are summed over bands in a fixed order (one partial per thread-sized chunk).

use candle_core::{bail, CpuStorage, CustomOp2, CustomOp3, Layout, Result, Shape, Tensor};
use rayon::prelude::*;

use super::custom::{inputs, output, SyncPtr};
use super::gemm::{matmul_ptr, matmul_rs, Mat};
use super::im2col::{im2col_rows, with_cols, Geom};
use super::winograd;

/// Target size of one band's column buffer, in floats (640 KiB: well inside a 2 MiB L2).
const TILE_FLOATS: usize = 160 * 1024;

/// Output rows per band for `rows` column-matrix rows per output pixel.
fn band_rows(rows: usize, ow: usize, oh: usize, n: usize) -> usize {
    let mut tr = (TILE_FLOATS / (rows * ow).max(1)).max(256usize.div_ceil(ow.max(1)));
    // Enough tasks for every thread (a batch of 1 still uses both cores).
    let want = (2 * rayon::current_num_threads()).div_ceil(n.max(1));
    tr = tr.min(oh.div_ceil(want).max(1));
    tr.clamp(1, oh.max(1))
}

/// Stride-1 convolution `x [n,c,h,w] * wt [o,c,k,k]` with zero padding `pad`, plus `bias`, then
/// ReLU when `relu`. Returns `(y [n,o,oh,ow], oh, ow)`.
#[allow(clippy::too_many_arguments)]
pub fn conv_fwd(
    x: &[f32],
    (n, c, h, w): (usize, usize, usize, usize),
    wt: &[f32],
    o: usize,
    k: usize,
    pad: usize,
    bias: Option<&[f32]>,
    relu: bool,
) -> (Vec<f32>, usize, usize) {
    if winograd::eligible(n, (c, h, w), o, k, pad) {
        return winograd::conv3x3_fwd(x, (n, c, h, w), wt, o, pad, bias, relu);
    }
    let g = Geom::conv(c, h, w, k, 1, pad);
    let p = g.cols();
    // Written by the gemms (which do not read it), not zero-filled first.
    let mut y = Vec::<f32>::with_capacity(n * o * p);
    let direct = k == 1 && pad == 0;
    let tr = band_rows(if direct { c } else { g.rows() }, g.ow, g.oh, n);
    let bands = g.oh.div_ceil(tr);
    let yp = SyncPtr(y.as_mut_ptr());
    (0..n * bands).into_par_iter().for_each(|t| {
        let (i, b) = (t / bands, t % bands);
        let (oy0, oy1) = (b * tr, ((b + 1) * tr).min(g.oh));
        let (c0, np) = (oy0 * g.ow, (oy1 - oy0) * g.ow);
        let xi = &x[i * c * h * w..(i + 1) * c * h * w];
        // SAFETY: band t alone writes columns c0..c0+np of image i's o output rows.
        let dst = unsafe { yp.add(i * o * p + c0) };
        let gemm = |b: Mat, kk: usize| unsafe {
            matmul_ptr(o, np, kk, dst, p, Mat::new(wt, kk), b, false, 1);
        };
        if direct {
            gemm(
                Mat {
                    data: &xi[c0..],
                    rs: p as isize,
                    cs: 1,
                },
                c,
            );
        } else {
            with_cols(g.rows() * np, |cols| {
                im2col_rows(xi, &g, oy0, oy1, cols);
                gemm(Mat::new(cols, np), g.rows());
            });
        }
        if bias.is_some() || relu {
            for oc in 0..o {
                // SAFETY: as above, one row segment of this band.
                let row = unsafe { std::slice::from_raw_parts_mut(dst.add(oc * p), np) };
                let bv = bias.map_or(0.0, |b| b[oc]);
                if relu {
                    row.iter_mut().for_each(|v| *v = (*v + bv).max(0.0));
                } else {
                    row.iter_mut().for_each(|v| *v += bv);
                }
            }
        }
    });
    // SAFETY: the bands cover every output row of every image, and each band's gemm wrote
    // its columns of all o channels.
    unsafe { y.set_len(n * o * p) };
    (y, g.oh, g.ow)
}

/// Weight and bias gradients of [`conv_fwd`] for output gradient `dy [n,o,oh,ow]` (already
/// masked by the ReLU): `[o, c·k·k + 1]`, the last column the bias gradient.
pub(crate) fn conv_bwd_weight(
    x: &[f32],
    (n, c, h, w): (usize, usize, usize, usize),
    dy: &[f32],
    o: usize,
    k: usize,
    pad: usize,
) -> Vec<f32> {
    if winograd::eligible(n, (c, h, w), o, k, pad) {
        return winograd::conv3x3_bwd_weight(x, (n, c, h, w), dy, o, pad);
    }
    let g = Geom::conv(c, h, w, k, 1, pad);
    let (p, r) = (g.cols(), g.rows());
    let direct = k == 1 && pad == 0;
    let tr = band_rows(r, g.ow, g.oh, n);
    let bands = g.oh.div_ceil(tr);
    let tasks = n * bands;
    let chunks = rayon::current_num_threads().clamp(1, tasks.max(1));
    let parts: Vec<(Vec<f32>, Vec<f64>)> = (0..chunks)
        .into_par_iter()
        .map(|ch| {
            let mut dw = vec![0f32; o * r];
            let mut db = vec![0f64; o];
            for t in ch * tasks / chunks..(ch + 1) * tasks / chunks {
                let (i, b) = (t / bands, t % bands);
                let (oy0, oy1) = (b * tr, ((b + 1) * tr).min(g.oh));
                let (c0, np) = (oy0 * g.ow, (oy1 - oy0) * g.ow);
                let xi = &x[i * c * h * w..(i + 1) * c * h * w];
                let dyi = &dy[i * o * p..(i + 1) * o * p];
                let a = Mat {
                    data: &dyi[c0..],
                    rs: p as isize,
                    cs: 1,
                };
                if direct {
                    let bm = Mat {
                        data: &xi[c0..],
                        rs: 1,
                        cs: p as isize,
                    };
                    matmul_rs(o, r, np, &mut dw, r, a, bm, true, 1);
                } else {
                    with_cols(r * np, |cols| {
                        im2col_rows(xi, &g, oy0, oy1, cols);
                        matmul_rs(o, r, np, &mut dw, r, a, Mat::t(cols, np), true, 1);
                    });
                }
                for (oc, d) in db.iter_mut().enumerate() {
                    *d += dyi[oc * p + c0..oc * p + c0 + np]
                        .iter()
                        .map(|&v| v as f64)
                        .sum::<f64>();
                }
            }
            (dw, db)
        })
        .collect();
    let mut out = vec![0f32; o * (r + 1)];
    for oc in 0..o {
        let row = &mut out[oc * (r + 1)..(oc + 1) * (r + 1)];
        let mut db = 0f64;
        for (dw, dbs) in &parts {
            for (d, s) in row[..r].iter_mut().zip(&dw[oc * r..(oc + 1) * r]) {
                *d += *s;
            }
            db += dbs[oc];
        }
        row[r] = db as f32;
    }
    out
}

/// `relu(conv2d(x, w, pad) + b)` (or without the ReLU), stride 1.
#[derive(Debug, Clone, Copy)]
pub struct ConvBiasAct {
    pub pad: usize,
    pub relu: bool,
    /// The output feeds only a [`super::pool::MaxPool2`] with `relu_input`, whose backward
    /// already zeroes the gradient where the ReLU cut: skip the mask.
    pub masked_by_pool: bool,
}

impl CustomOp3 for ConvBiasAct {
    fn name(&self) -> &'static str {
        "fcn-conv-bias-act"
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
        let (n, c, h, w) = x.dims4()?;
        let (o, c2, k, k2) = wt.dims4()?;
        if c != c2 || k != k2 || b.dims1()? != o {
            bail!("fcn-conv-bias-act: input {c} channels, kernel {c2}×{k}×{k2}, {o} outputs");
        }
        if h + 2 * self.pad < k || w + 2 * self.pad < k {
            bail!("fcn-conv-bias-act: {h}×{w} input smaller than the {k}×{k} kernel");
        }
        let (y, oh, ow) = conv_fwd(
            x.data,
            (n, c, h, w),
            wt.data,
            o,
            k,
            self.pad,
            Some(b.data),
            self.relu,
        );
        output(y, (n, o, oh, ow))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        _b: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let grad = grad.contiguous()?;
        let g = if self.relu && !self.masked_by_pool {
            super::profile::timed("relu mask", || grad.apply_op2_no_bwd(res, &ReluMask))?
        } else {
            grad
        };
        let (o, c, k, _) = w.dims4()?;
        let gx = if x.track_op() {
            let op = ConvBwdInput {
                pad: self.pad,
                h: x.dim(2)?,
                w: x.dim(3)?,
            };
            Some(super::profile::timed("conv bwd input", || {
                g.apply_op2_no_bwd(w, &op)
            })?)
        } else {
            None
        };
        let gwb = super::profile::timed("conv bwd weight", || {
            x.apply_op2_no_bwd(&g, &ConvBwdWeightBias { k, pad: self.pad })
        })?;
        let r = c * k * k;
        let gw = gwb.narrow(1, 0, r)?.reshape((o, c, k, k))?;
        let gb = gwb.narrow(1, r, 1)?.reshape(o)?;
        Ok((gx, Some(gw), Some(gb)))
    }
}

/// `(grad, y) -> grad · (y > 0)`.
struct ReluMask;

impl CustomOp2 for ReluMask {
    fn name(&self) -> &'static str {
        "fcn-relu-mask"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let [g, y] = inputs(self.name(), [(s1, l1), (s2, l2)])?;
        let (g, y) = (g.data, y.data);
        if g.len() != y.len() {
            bail!("fcn-relu-mask: sizes differ");
        }
        // Written once, not zero-filled first: one write pass over the gradient, not two.
        const CHUNK: usize = 1 << 14;
        let mut out = Vec::<f32>::with_capacity(g.len());
        out.spare_capacity_mut()[..g.len()]
            .par_chunks_mut(CHUNK)
            .zip(g.par_chunks(CHUNK).zip(y.par_chunks(CHUNK)))
            .for_each(|(o, (g, y))| relu_mask(g, y, o));
        // SAFETY: every element was written above.
        unsafe { out.set_len(g.len()) };
        output(out, l1.shape())
    }
}

/// `(dy [n,o,oh,ow], w [o,c,k,k]) -> dx [n,c,h,w]`: the forward kernel with the flipped,
/// transposed kernel and padding `k-1-pad`.
struct ConvBwdInput {
    pad: usize,
    h: usize,
    w: usize,
}

impl CustomOp2 for ConvBwdInput {
    fn name(&self) -> &'static str {
        "fcn-conv-bias-act-bwd-input"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let [dy, wt] = inputs(self.name(), [(s1, l1), (s2, l2)])?;
        let (n, o, oh, ow) = dy.dims4()?;
        let (_, c, k, _) = wt.dims4()?;
        let (dy, wt) = (dy.data, wt.data);
        let mut wf = vec![0f32; wt.len()];
        for oc in 0..o {
            for ci in 0..c {
                for ky in 0..k {
                    for kx in 0..k {
                        wf[((ci * o + oc) * k + ky) * k + kx] =
                            wt[((oc * c + ci) * k + k - 1 - ky) * k + k - 1 - kx];
                    }
                }
            }
        }
        let (dx, h, w) = conv_fwd(dy, (n, o, oh, ow), &wf, c, k, k - 1 - self.pad, None, false);
        if (h, w) != (self.h, self.w) {
            bail!(
                "fcn-conv-bias-act-bwd-input: {h}×{w}, expected {}×{}",
                self.h,
                self.w
            );
        }
        output(dx, (n, c, h, w))
    }
}

/// `(x [n,c,h,w], dy [n,o,oh,ow]) -> [o, c·k·k + 1]` (weight gradient, bias gradient last).
struct ConvBwdWeightBias {
    k: usize,
    pad: usize,
}

impl CustomOp2 for ConvBwdWeightBias {
    fn name(&self) -> &'static str {
        "fcn-conv-bias-act-bwd-weight"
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
        let (_, o, _, _) = dy.dims4()?;
        let out = conv_bwd_weight(x.data, (n, c, h, w), dy.data, o, self.k, self.pad);
        output(out, (o, c * self.k * self.k + 1))
    }
}

/// `-(1/norm) Σ target · log_softmax(logits, dim 1)` for `logits`, `target` `[n,C,h,w]`.
/// The forward also works out the gradient (one exp per element serves both) and keeps it for
/// the backward, which only scales it.
#[derive(Debug)]
pub struct SoftmaxNll {
    pub norm: f32,
    /// `target - softmax(logits) · Σ_c target`, from the forward.
    grad: std::sync::Mutex<Option<Vec<f32>>>,
}

impl SoftmaxNll {
    pub fn new(norm: f32) -> Self {
        Self {
            norm,
            grad: std::sync::Mutex::new(None),
        }
    }
}

/// `m[j]` = the largest of the `classes` scores of pixel `p0 + j`, `j < m.len()`.
#[inline]
fn block_max(z: &[f32], classes: usize, hw: usize, p0: usize, m: &mut [f32]) {
    let nb = m.len();
    m.copy_from_slice(&z[p0..p0 + nb]);
    for c in 1..classes {
        for (m, &v) in m.iter_mut().zip(&z[c * hw + p0..]) {
            *m = m.max(v);
        }
    }
}

/// Per pixel `p` of a `[C, hw]` plane pair: calls `f(p, max, log Σ exp(z - max))`.
#[inline]
pub(crate) fn per_pixel_lse(
    z: &[f32],
    classes: usize,
    hw: usize,
    mut f: impl FnMut(usize, f32, f32),
) {
    // Column blocks keep the C rows of a block in L1.
    const B: usize = 256;
    let mut m = [0f32; B];
    let mut s = [0f32; B];
    for p0 in (0..hw).step_by(B) {
        let nb = B.min(hw - p0);
        block_max(z, classes, hw, p0, &mut m[..nb]);
        s[..nb].fill(0.0);
        for c in 0..classes {
            for ((s, &m), &v) in s[..nb].iter_mut().zip(&m[..nb]).zip(&z[c * hw + p0..]) {
                *s += (v - m).exp();
            }
        }
        for j in 0..nb {
            f(p0 + j, m[j], s[j].ln());
        }
    }
}

/// `e^x` for `x <= 0` (a value minus its block's maximum), within 1e-7 of it, in straight-line
/// code that vectorises (libm's `expf` is a call per value): `2^n · e^f` with `n` the nearest
/// integer to `x·log2 e` and `e^f` by its Taylor series to degree 7 (|f| <= ln 2 / 2). Below
/// -87 it returns about `e^-87` (1.6e-38) instead of a subnormal: softmax terms that small
/// vanish against the maximum's 1.
#[inline(always)]
pub(super) fn exp_nonpositive(x: f32) -> f32 {
    // ln 2 in two parts (Cody & Waite): n·LN2_HI is exact, so f keeps its low bits.
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    let x = x.max(-87.0);
    let n = (x * std::f32::consts::LOG2_E).round();
    let f = (x - n * LN2_HI) - n * LN2_LO;
    let p = 1.0
        + f * (1.0
            + f * (1.0 / 2.0
                + f * (1.0 / 6.0
                    + f * (1.0 / 24.0
                        + f * (1.0 / 120.0 + f * (1.0 / 720.0 + f * (1.0 / 5040.0)))))));
    f32::from_bits(((n as i32 + 127) as u32) << 23) * p
}

avx2_dispatch! {
/// One image's loss term `Σ target · log_softmax` (returned) and its gradient factor
/// `target - softmax · Σ_c target` (into `g`), `[C, hw]` planes. Blocks of pixels keep the C
/// rows in L1, and each `exp` serves the sum and the softmax.
fn softmax_nll_plane(z: &[f32], t: &[f32], classes: usize, hw: usize, g: &mut [f32]) -> f64 {
    const B: usize = 256;
    let (mut m, mut s, mut ts) = ([0f32; B], [0f32; B], [0f32; B]);
    let mut acc = 0f64;
    for p0 in (0..hw).step_by(B) {
        let nb = B.min(hw - p0);
        block_max(z, classes, hw, p0, &mut m[..nb]);
        s[..nb].fill(0.0);
        ts[..nb].fill(0.0);
        for c in 0..classes {
            let (zc, tc) = (&z[c * hw + p0..][..nb], &t[c * hw + p0..][..nb]);
            let gc = &mut g[c * hw + p0..][..nb];
            for j in 0..nb {
                let e = exp_nonpositive(zc[j] - m[j]);
                gc[j] = e;
                s[j] += e;
                ts[j] += tc[j];
            }
        }
        // Per pixel: m + ln s is its log-sum-exp, Σ_c t / s the softmax's factor.
        let mut a = [0f32; B];
        for j in 0..nb {
            (m[j], s[j]) = (m[j] + s[j].ln(), ts[j] / s[j]);
        }
        for c in 0..classes {
            let (zc, tc) = (&z[c * hw + p0..][..nb], &t[c * hw + p0..][..nb]);
            let gc = &mut g[c * hw + p0..][..nb];
            for j in 0..nb {
                if tc[j] != 0.0 {
                    a[j] += tc[j] * (zc[j] - m[j]);
                }
                gc[j] = tc[j] - gc[j] * s[j];
            }
        }
        acc += a[..nb].iter().map(|&v| v as f64).sum::<f64>();
    }
    acc
}
}

impl SoftmaxNll {
    fn planes(l1: &Layout, l2: &Layout) -> Result<(usize, usize, usize)> {
        let (n, c, h, w) = l1.shape().dims4()?;
        if l2.shape().dims() != l1.shape().dims() {
            bail!(
                "fcn-softmax-nll: logits {:?}, target {:?}",
                l1.shape(),
                l2.shape()
            );
        }
        Ok((n, c, h * w))
    }
}

impl CustomOp2 for SoftmaxNll {
    fn name(&self) -> &'static str {
        "fcn-softmax-nll"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (n, classes, hw) = Self::planes(l1, l2)?;
        let [z, t] = inputs(self.name(), [(s1, l1), (s2, l2)])?;
        let (z, t) = (z.data, t.data);
        let per = classes * hw;
        let mut grad = vec![0f32; n * per];
        let total: f64 = grad
            .par_chunks_mut(per.max(1))
            .enumerate()
            .map(|(i, gi)| {
                let (zi, ti) = (&z[i * per..(i + 1) * per], &t[i * per..(i + 1) * per]);
                softmax_nll_plane(zi, ti, classes, hw, gi)
            })
            .collect::<Vec<f64>>()
            .iter()
            .sum();
        *self.grad.lock().unwrap() = Some(grad);
        let loss = (-total / self.norm as f64) as f32;
        output(vec![loss], ())
    }

    fn bwd(
        &self,
        z: &Tensor,
        t: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let g = grad.flatten_all()?.to_vec1::<f32>()?[0];
        let scale = -g / self.norm;
        let gz = super::profile::timed("softmax nll bwd", || {
            match self.grad.lock().unwrap().take() {
                Some(mut d) => {
                    d.par_chunks_mut(1 << 14)
                        .for_each(|d| d.iter_mut().for_each(|v| *v *= scale));
                    Tensor::from_vec(d, z.shape(), z.device())
                }
                // A second backward of the same loss.
                None => z.apply_op2_no_bwd(t, &SoftmaxNllBwd { scale }),
            }
        })?;
        Ok((Some(gz), None))
    }
}

/// `(logits, target) -> scale · (target - softmax(logits) · Σ_c target)`.
struct SoftmaxNllBwd {
    scale: f32,
}

impl CustomOp2 for SoftmaxNllBwd {
    fn name(&self) -> &'static str {
        "fcn-softmax-nll-bwd"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (_, classes, hw) = SoftmaxNll::planes(l1, l2)?;
        let [z, t] = inputs(self.name(), [(s1, l1), (s2, l2)])?;
        let (z, t) = (z.data, t.data);
        let mut out = vec![0f32; z.len()];
        out.par_chunks_mut(classes * hw)
            .enumerate()
            .for_each(|(i, oi)| {
                let (zi, ti) = (
                    &z[i * classes * hw..(i + 1) * classes * hw],
                    &t[i * classes * hw..(i + 1) * classes * hw],
                );
                per_pixel_lse(zi, classes, hw, |p, m, lse| {
                    let tsum: f32 = (0..classes).map(|c| ti[c * hw + p]).sum();
                    for c in 0..classes {
                        let q = c * hw + p;
                        oi[q] = self.scale * (ti[q] - (zi[q] - m - lse).exp() * tsum);
                    }
                });
            });
        output(out, l1.shape())
    }
}

avx2_dispatch! {
/// `out = g · (y > 0)`.
fn relu_mask(g: &[f32], y: &[f32], out: &mut [std::mem::MaybeUninit<f32>]) {
    for (o, (&g, &y)) in out.iter_mut().zip(g.iter().zip(y)) {
        o.write(if y > 0.0 { g } else { 0.0 });
    }
}
}
