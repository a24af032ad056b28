//! 3×3 stride-1 convolution by Winograd's minimal filtering F(2×2, 3×3) (Lavin & Gray 2016,
//! "Fast algorithms for convolutional neural networks", <https://arxiv.org/abs/1509.09308>).
//!
//! Each 2×2 output tile of each channel pair costs 16 multiplies instead of 36: the input's
//! 4×4 tiles and the kernels are transformed (`V = Bᵀ d B`, `U = G g Gᵀ`), the 16 transformed
//! positions ξ each become one gemm over channels (`M_ξ = U_ξ · V_ξ`), and each output tile is
//! `Aᵀ M A`. The 3×3 convolutions are nearly all of the networks' multiply-adds, so this cuts
//! the gemm work of the forward pass and of the input gradient (itself a 3×3 convolution with
//! the flipped kernel) by 2.25×. The weight gradient uses the same transforms:
//! `dg = Gᵀ [Σ_tiles (A dY Aᵀ) ⊙ V] G`, one gemm per ξ over the tiles.
//!
//! Work runs over (image, block of tiles) tasks on rayon with thread-local buffers sized to stay
//! in L2, and single-threaded gemms, like the im2col path in [`super::fused`]; sums over tiles
//! in the weight gradient are reduced in a fixed order, so results do not depend on threads.
//! Rounding differs from direct convolution by a few ulps of the sums (the tests compare with
//! candle's reference kernels).

use std::cell::RefCell;
use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use super::custom::{with_kept, SyncPtr};
use super::gemm::{matmul_ptr, Mat};

/// Fewer channels than this on either side: im2col is as fast (the transforms would dominate).
pub const MIN_CHANNELS: usize = 32;

/// Fewer 2×2 tiles than this over the batch: the kernel transform is not paid back (the
/// 16×20 stage of a single 160×120 frame ran 0.6× as fast as im2col).
pub const MIN_TILES: usize = 256;

/// Target floats of one task's transformed tiles (input plus output side): 3 MiB. Against
/// 1.5 MiB, per layer at 160×120 batch 8 (AVX-512 host of 2026-12-20, alternating in one
/// process): the deep layers' blocks hold a whole image (80 tiles, not 40–60), forward and
/// input gradient of the encoder 5 % faster, weight gradient 1–2 %; 6 MiB was slower.
const BLOCK_FLOATS: usize = 768 * 1024;

/// The weight gradient's accumulators (`16·o·c` floats) above this (1 MiB) no longer stay in
/// L2 while a task's 16 gemms cycle through them: [`conv3x3_bwd_weight`] then runs the gemms
/// by position instead.
const DW_ACC_FLOATS: usize = 256 * 1024;

/// At most this many floats (64 MiB) of transformed tiles for the whole batch, to run the
/// weight gradient's gemms by position.
const DW_ALL_TILES_FLOATS: usize = 16 << 20;

static ENABLED: AtomicBool = AtomicBool::new(true);

/// Turns the Winograd path on (the default) or off (im2col for every convolution, to compare).
pub fn set_enabled(on: bool) {
    ENABLED.store(on, Ordering::Relaxed);
}

/// Whether a stride-1 convolution of `n` images `h`×`w` with these channels, kernel and padding
/// goes through Winograd: where it was faster than im2col per layer of the networks
/// (`winograd_layer_times`, AVX-512 host of 2026-12-20: 1.1–1.5× on every encoder layer at
/// batch 8, the 32→32 one included; slower with fewer channels or few tiles).
pub fn eligible(
    n: usize,
    (c, h, w): (usize, usize, usize),
    o: usize,
    k: usize,
    pad: usize,
) -> bool {
    if k != 3 || pad > 2 || h + 2 * pad < 3 || w + 2 * pad < 3 || !ENABLED.load(Ordering::Relaxed) {
        return false;
    }
    let g = Tiles::new(h, w, pad);
    c >= MIN_CHANNELS && o >= MIN_CHANNELS && n * g.th * g.tw >= MIN_TILES
}

thread_local! {
    static BUF: RefCell<(Vec<f32>, Vec<f32>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

fn with_bufs<R>(a: usize, b: usize, f: impl FnOnce(&mut [f32], &mut [f32]) -> R) -> R {
    BUF.with(|c| {
        let mut c = c.borrow_mut();
        let (x, y) = &mut *c;
        if x.len() < a {
            x.resize(a, 0.0);
        }
        if y.len() < b {
            y.resize(b, 0.0);
        }
        f(&mut x[..a], &mut y[..b])
    })
}

thread_local! {
    static SCRATCH: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// The calling thread's scratch buffer ([`with_kept`]): zeroing a fresh one cost
/// 1.2–1.7 ms a deep layer's weight gradient (10–20 MiB).
fn with_scratch<R>(len: usize, f: impl FnOnce(&mut [f32]) -> R) -> R {
    with_kept(&SCRATCH, len, f)
}

/// Tile geometry of one convolution: output `oh`×`ow` in 2×2 tiles, `th`×`tw` of them.
#[derive(Clone, Copy, Debug)]
struct Tiles {
    h: usize,
    w: usize,
    pad: usize,
    oh: usize,
    ow: usize,
    th: usize,
    tw: usize,
}

impl Tiles {
    fn new(h: usize, w: usize, pad: usize) -> Self {
        let (oh, ow) = (h + 2 * pad - 2, w + 2 * pad - 2);
        Self {
            h,
            w,
            pad,
            oh,
            ow,
            th: oh.div_ceil(2),
            tw: ow.div_ceil(2),
        }
    }

    /// Tile rows per task for `per_tile` floats of buffers per tile, with enough tasks for
    /// every thread even for one image.
    fn block_rows(&self, per_tile: usize, n: usize) -> usize {
        let want = (2 * rayon::current_num_threads()).div_ceil(n.max(1));
        (BLOCK_FLOATS / (per_tile * self.tw).max(1))
            .max(1)
            .min(self.th.div_ceil(want).max(1))
    }
}

/// `G g Gᵀ` of every kernel: `wt [o,c,3,3]` -> `U [16][o][c]`. Output channels in parallel,
/// input channels innermost so the 16 destination rows are written contiguously.
fn weight_transform(wt: &[f32], o: usize, c: usize) -> Vec<f32> {
    // Per output channel: [16][c], scattered into U below.
    let per: Vec<Vec<f32>> = (0..o)
        .into_par_iter()
        .map(|oc| {
            let mut u = vec![0f32; 16 * c];
            for ci in 0..c {
                let g: &[f32; 9] = wt[(oc * c + ci) * 9..][..9].try_into().expect("9 taps");
                let mut t = [0f32; 12]; // 4 rows of 3
                for q in 0..3 {
                    let (g0, g1, g2) = (g[q], g[3 + q], g[6 + q]);
                    t[q] = g0;
                    t[3 + q] = 0.5 * (g0 + g1 + g2);
                    t[6 + q] = 0.5 * (g0 - g1 + g2);
                    t[9 + q] = g2;
                }
                for r in 0..4 {
                    let (a, b, cc) = (t[3 * r], t[3 * r + 1], t[3 * r + 2]);
                    u[(4 * r) * c + ci] = a;
                    u[(4 * r + 1) * c + ci] = 0.5 * (a + b + cc);
                    u[(4 * r + 2) * c + ci] = 0.5 * (a - b + cc);
                    u[(4 * r + 3) * c + ci] = cc;
                }
            }
            u
        })
        .collect();
    let mut u = vec![0f32; 16 * o * c];
    for (oc, p) in per.iter().enumerate() {
        for xi in 0..16 {
            u[(xi * o + oc) * c..][..c].copy_from_slice(&p[xi * c..(xi + 1) * c]);
        }
    }
    u
}

/// `Gᵀ X G`: a 4×4 transformed weight gradient to its 3×3 kernel gradient.
#[inline]
fn weight_grad_transform(x: &[f32; 16]) -> [f32; 9] {
    let mut t = [0f32; 12]; // 3 rows of 4
    for q in 0..4 {
        let (x0, x1, x2, x3) = (x[q], x[4 + q], x[8 + q], x[12 + q]);
        t[q] = x0 + 0.5 * (x1 + x2);
        t[4 + q] = 0.5 * (x1 - x2);
        t[8 + q] = 0.5 * (x1 + x2) + x3;
    }
    let mut g = [0f32; 9];
    for r in 0..3 {
        let (a, b, c, d) = (t[4 * r], t[4 * r + 1], t[4 * r + 2], t[4 * r + 3]);
        g[3 * r] = a + 0.5 * (b + c);
        g[3 * r + 1] = 0.5 * (b - c);
        g[3 * r + 2] = 0.5 * (b + c) + d;
    }
    g
}

avx2_dispatch! {
/// Transformed input tiles of tile rows `ty0..ty1` of image `xi` into `v [16][c][tb]` (tile
/// `j` of the block at `(ty - ty0)·tw + tx`). `Bᵀ d B` is separable: the horizontal half runs
/// once per input row (each serves two tile rows), the vertical half on whole transformed
/// rows, so both vectorise.
fn transform_inputs(
    xi: &[f32],
    c: usize,
    g: &Tiles,
    rows: (usize, usize),
    tb: usize,
    v: &mut [f32],
) {
    let (ty0, ty1) = rows;
    let (tw, w2, plane) = (g.tw, 2 * g.tw + 2, g.h * g.w);
    let rows = 2 * (ty1 - ty0) + 2;
    let mut line = vec![0f32; w2];
    // Per input row: its four horizontal transforms, tw values each.
    let mut hr = vec![0f32; rows * 4 * tw];
    let n = g.w.min(w2 - g.pad);
    for ci in 0..c {
        let p = &xi[ci * plane..(ci + 1) * plane];
        for (rr, h4) in hr.chunks_exact_mut(4 * tw).enumerate() {
            let y = (2 * ty0 + rr) as isize - g.pad as isize;
            if y < 0 || y as usize >= g.h {
                h4.fill(0.0);
                continue;
            }
            // Columns -pad .. w2 - pad of the row, zero outside the image.
            line[g.pad..g.pad + n].copy_from_slice(&p[y as usize * g.w..][..n]);
            let (h0, rest) = h4.split_at_mut(tw);
            let (h1, rest) = rest.split_at_mut(tw);
            let (h2, h3) = rest.split_at_mut(tw);
            for m in 0..tw {
                let (a, b, cc, d) = (
                    line[2 * m],
                    line[2 * m + 1],
                    line[2 * m + 2],
                    line[2 * m + 3],
                );
                h0[m] = a - cc;
                h1[m] = b + cc;
                h2[m] = cc - b;
                h3[m] = b - d;
            }
        }
        for ty in ty0..ty1 {
            let base = 2 * (ty - ty0);
            let j0 = (ty - ty0) * tw;
            for q in 0..4 {
                let hq = |k: usize| &hr[((base + k) * 4 + q) * tw..][..tw];
                let (r0, r1, r2, r3) = (hq(0), hq(1), hq(2), hq(3));
                let at = |k: usize| ((4 * k + q) * c + ci) * tb + j0;
                for (d, (a, b)) in v[at(0)..][..tw].iter_mut().zip(r0.iter().zip(r2)) {
                    *d = a - b;
                }
                for (d, (a, b)) in v[at(1)..][..tw].iter_mut().zip(r1.iter().zip(r2)) {
                    *d = a + b;
                }
                for (d, (a, b)) in v[at(2)..][..tw].iter_mut().zip(r2.iter().zip(r1)) {
                    *d = a - b;
                }
                for (d, (a, b)) in v[at(3)..][..tw].iter_mut().zip(r1.iter().zip(r3)) {
                    *d = a - b;
                }
            }
        }
    }
}
}

/// Per ξ: `m_ξ [o, nb] = u_ξ [o, c] · v_ξ [c, nb]` (buffers of row stride `tb`).
fn gemm_positions(
    u: &[f32],
    v: &[f32],
    m: &mut [f32],
    (o, c): (usize, usize),
    nb: usize,
    tb: usize,
) {
    for xi in 0..16 {
        // SAFETY: m holds 16 blocks of o rows of tb floats; nb <= tb.
        unsafe {
            matmul_ptr(
                o,
                nb,
                c,
                m.as_mut_ptr().add(xi * o * tb),
                tb,
                Mat::new(&u[xi * o * c..(xi + 1) * o * c], c),
                Mat {
                    data: &v[xi * c * tb..(xi + 1) * c * tb],
                    rs: tb as isize,
                    cs: 1,
                },
                false,
                1,
            );
        }
    }
}

avx2_dispatch! {
/// `Aᵀ M A` of the products `m [16][o][tb]` of tile rows `rows` of one image, plus `bias`, then
/// ReLU when `relu`, into that image's output planes at `y` (`[o, oh, ow]`). Separable like the
/// input transform: vertical sums per column q of the tile (s[r][q]), then each output row's
/// even and odd pixels.
fn output_tiles(
    m: &[f32],
    o: usize,
    g: &Tiles,
    rows: (usize, usize),
    tb: usize,
    bias: Option<&[f32]>,
    relu: bool,
    y: SyncPtr,
) {
    let (ty0, ty1) = rows;
    let p = g.oh * g.ow;
    let tw = g.tw;
    let mut s = vec![0f32; 8 * tw];
    for oc in 0..o {
        let bv = bias.map_or(0.0, |b| b[oc]);
        for ty in ty0..ty1 {
            let j0 = (ty - ty0) * tw;
            let mk = |k: usize, q: usize| &m[((4 * k + q) * o + oc) * tb + j0..][..tw];
            for q in 0..4 {
                let (m0, m1, m2, m3) = (mk(0, q), mk(1, q), mk(2, q), mk(3, q));
                let (s0, s1) = s.split_at_mut(4 * tw);
                let (s0, s1) = (&mut s0[q * tw..][..tw], &mut s1[q * tw..][..tw]);
                for x in 0..tw {
                    s0[x] = m0[x] + m1[x] + m2[x];
                    s1[x] = m1[x] - m2[x] - m3[x];
                }
            }
            for r in 0..2 {
                let yy = 2 * ty + r;
                if yy >= g.oh {
                    break;
                }
                let sr = &s[r * 4 * tw..(r + 1) * 4 * tw];
                let (a, rest) = sr.split_at(tw);
                let (b, rest) = rest.split_at(tw);
                let (cc, d) = rest.split_at(tw);
                // SAFETY: output row yy of channel oc lies in this task's tile rows alone (it
                // may be uninitialised: it is only written).
                let row = unsafe {
                    std::slice::from_raw_parts_mut(
                        y.add(oc * p + yy * g.ow).cast::<MaybeUninit<f32>>(),
                        g.ow,
                    )
                };
                let act = |v: f32| if relu { v.max(0.0) } else { v };
                // Whole pairs in a loop without a branch (it vectorises), then an odd last pixel.
                for (x, pair) in row.chunks_exact_mut(2).enumerate() {
                    pair[0].write(act(a[x] + b[x] + cc[x] + bv));
                    pair[1].write(act(b[x] - cc[x] - d[x] + bv));
                }
                if g.ow % 2 == 1 {
                    let x = g.ow / 2;
                    row[g.ow - 1].write(act(a[x] + b[x] + cc[x] + bv));
                }
            }
        }
    }
}
}

/// Stride-1 3×3 convolution `x [n,c,h,w] * wt [o,c,3,3]`, zero padding `pad` (0 or 1), plus
/// `bias`, then ReLU when `relu`. Returns `(y [n,o,oh,ow], oh, ow)`, as
/// [`super::fused::conv_fwd`] does.
#[allow(clippy::too_many_arguments)]
pub fn conv3x3_fwd(
    x: &[f32],
    (n, c, h, w): (usize, usize, usize, usize),
    wt: &[f32],
    o: usize,
    pad: usize,
    bias: Option<&[f32]>,
    relu: bool,
) -> (Vec<f32>, usize, usize) {
    let g = Tiles::new(h, w, pad);
    let u = weight_transform(wt, o, c);
    let p = g.oh * g.ow;
    let rb = g.block_rows(16 * (c + o), n);
    let (blocks, tb) = (g.th.div_ceil(rb), rb * g.tw);
    // Written once by the output transform, not zero-filled first (a full-resolution layer's
    // output is 20 MiB at batch 8).
    let mut y = Vec::<f32>::with_capacity(n * o * p);
    let yp = SyncPtr(y.as_mut_ptr());
    (0..n * blocks).into_par_iter().for_each(|task| {
        let (i, b) = (task / blocks, task % blocks);
        let (ty0, ty1) = (b * rb, ((b + 1) * rb).min(g.th));
        let xi = &x[i * c * h * w..(i + 1) * c * h * w];
        with_bufs(16 * c * tb, 16 * o * tb, |v, m| {
            transform_inputs(xi, c, &g, (ty0, ty1), tb, v);
            gemm_positions(&u, v, m, (o, c), (ty1 - ty0) * g.tw, tb);
            // SAFETY: image i's output planes start at i·o·p.
            let yi = SyncPtr(unsafe { yp.add(i * o * p) });
            output_tiles(m, o, &g, (ty0, ty1), tb, bias, relu, yi);
        });
    });
    // SAFETY: the tasks cover every tile row of every image, and `output_tiles` writes every
    // pixel of each of their output rows, for every channel.
    unsafe { y.set_len(n * o * p) };
    (y, g.oh, g.ow)
}

avx2_dispatch! {
/// `A dY Aᵀ` of the 2×2 output-gradient tiles of tile rows `ty0..ty1` of one image into
/// `m [16][o][tb]`, and each channel's sum of `dY` (the bias gradient) added to `db`.
/// Separable: rows a, b of a tile row give a, a + b, a − b, −b, then each of those its even
/// and odd columns.
fn transform_output_grads(
    dyi: &[f32],
    o: usize,
    g: &Tiles,
    rows: (usize, usize),
    tb: usize,
    m: &mut [f32],
    db: &mut [f64],
) {
    let (ty0, ty1) = rows;
    let (tw, p) = (g.tw, g.oh * g.ow);
    let w2 = 2 * tw;
    let mut t = vec![0f32; 4 * w2];
    let (mut e, mut od) = (vec![0f32; tw], vec![0f32; tw]);
    for oc in 0..o {
        let plane = &dyi[oc * p..(oc + 1) * p];
        for ty in ty0..ty1 {
            let row = |yy: usize| (yy < g.oh).then(|| &plane[yy * g.ow..][..g.ow]);
            let (ra, rb) = (row(2 * ty), row(2 * ty + 1));
            t.fill(0.0);
            {
                let (t0, rest) = t.split_at_mut(w2);
                let (t1, rest) = rest.split_at_mut(w2);
                let (t2, t3) = rest.split_at_mut(w2);
                if let Some(a) = ra {
                    db[oc] += a.iter().map(|&v| v as f64).sum::<f64>();
                    t0[..g.ow].copy_from_slice(a);
                    t1[..g.ow].copy_from_slice(a);
                    t2[..g.ow].copy_from_slice(a);
                }
                if let Some(b) = rb {
                    db[oc] += b.iter().map(|&v| v as f64).sum::<f64>();
                    for x in 0..g.ow {
                        t1[x] += b[x];
                        t2[x] -= b[x];
                        t3[x] = -b[x];
                    }
                }
            }
            let j0 = (ty - ty0) * tw;
            for (k, tk) in t.chunks_exact(w2).enumerate() {
                for x in 0..tw {
                    (e[x], od[x]) = (tk[2 * x], tk[2 * x + 1]);
                }
                let at = |q: usize| ((4 * k + q) * o + oc) * tb + j0;
                m[at(0)..][..tw].copy_from_slice(&e);
                for (d, (a, b)) in m[at(1)..][..tw].iter_mut().zip(e.iter().zip(&od)) {
                    *d = a + b;
                }
                for (d, (a, b)) in m[at(2)..][..tw].iter_mut().zip(e.iter().zip(&od)) {
                    *d = a - b;
                }
                for (d, b) in m[at(3)..][..tw].iter_mut().zip(&od) {
                    *d = -b;
                }
            }
        }
    }
}
}

/// `acc [o,c] += M_ξ [o,nb] · V_ξᵀ [nb,c]` for one position ξ of buffers of row stride `tb`.
fn weight_grad_gemm(
    acc: &mut [f32],
    m: &[f32],
    v: &[f32],
    (o, c): (usize, usize),
    nb: usize,
    tb: usize,
) {
    assert!(acc.len() >= o * c);
    // SAFETY: acc holds o rows of c floats (checked above), this caller's alone.
    unsafe {
        matmul_ptr(
            o,
            c,
            nb,
            acc.as_mut_ptr(),
            c,
            Mat {
                data: &m[..o * tb],
                rs: tb as isize,
                cs: 1,
            },
            Mat {
                data: &v[..c * tb],
                rs: 1,
                cs: tb as isize,
            },
            true,
            1,
        );
    }
}

/// Weight and bias gradients of [`conv3x3_fwd`] for output gradient `dy [n,o,oh,ow]` (already
/// masked by the ReLU): `[o, c·9 + 1]`, the last column the bias gradient, as
/// `fused::conv_bwd_weight` returns them.
pub fn conv3x3_bwd_weight(
    x: &[f32],
    (n, c, h, w): (usize, usize, usize, usize),
    dy: &[f32],
    o: usize,
    pad: usize,
) -> Vec<f32> {
    let g = Tiles::new(h, w, pad);
    let p = g.oh * g.ow;
    let rb = g.block_rows(16 * (c + o), n);
    let (blocks, tb) = (g.th.div_ceil(rb), rb * g.tw);
    let tasks = n * blocks;
    let (pv, pm) = (16 * c * tb, 16 * o * tb);
    let block = |task: usize| {
        let b = task % blocks;
        (b * rb, ((b + 1) * rb).min(g.th))
    };
    let image = |task: usize| {
        let i = task / blocks;
        (
            &x[i * c * h * w..(i + 1) * c * h * w],
            &dy[i * o * p..(i + 1) * o * p],
        )
    };
    if 16 * o * c > DW_ACC_FLOATS && tasks * (pv + pm) <= DW_ALL_TILES_FLOATS {
        // Deep layers (many channels, few tiles): every task's transforms first, then per
        // position ξ, in parallel, its gemms over the tasks in order, so that its [o, c]
        // accumulator stays in cache for all of them. Task by task, the 16 gemms (k = 40
        // tiles for a 16×20 image) re-read and re-wrote all 16 accumulators, 4 MiB at 256
        // channels, from memory.
        let mut dbs = vec![0f64; tasks * o];
        let per: Vec<Vec<f32>> = with_scratch(tasks * (pv + pm), |buf| {
            let (vs, ms) = buf.split_at_mut(tasks * pv);
            vs.par_chunks_mut(pv)
                .zip(ms.par_chunks_mut(pm))
                .zip(dbs.par_chunks_mut(o))
                .enumerate()
                .for_each(|(task, ((v, m), db))| {
                    let (xi, dyi) = image(task);
                    transform_inputs(xi, c, &g, block(task), tb, v);
                    transform_output_grads(dyi, o, &g, block(task), tb, m, db);
                });
            let (vs, ms) = (&*vs, &*ms);
            (0..16)
                .into_par_iter()
                .map(|xi_| {
                    let mut a = vec![0f32; o * c];
                    for task in 0..tasks {
                        let (ty0, ty1) = block(task);
                        let (v, m) = (&vs[task * pv..][..pv], &ms[task * pm..][..pm]);
                        let (vx, mx) = (&v[xi_ * c * tb..], &m[xi_ * o * tb..]);
                        weight_grad_gemm(&mut a, mx, vx, (o, c), (ty1 - ty0) * g.tw, tb);
                    }
                    a
                })
                .collect()
        });
        let db: Vec<f64> = (0..o)
            .map(|oc| (0..tasks).map(|t| dbs[t * o + oc]).sum::<f64>())
            .collect();
        kernel_grads((o, c), &db, |xi_, j| per[xi_][j])
    } else {
        // Per chunk of tasks, summed over the chunks in order at the end.
        let chunks = rayon::current_num_threads().clamp(1, tasks.max(1));
        let parts: Vec<(Vec<f32>, Vec<f64>)> = (0..chunks)
            .into_par_iter()
            .map(|ch| {
                let mut acc = vec![0f32; 16 * o * c];
                let mut db = vec![0f64; o];
                for task in ch * tasks / chunks..(ch + 1) * tasks / chunks {
                    let (ty0, ty1) = block(task);
                    let (xi, dyi) = image(task);
                    with_bufs(pv, pm, |v, m| {
                        transform_inputs(xi, c, &g, (ty0, ty1), tb, v);
                        transform_output_grads(dyi, o, &g, (ty0, ty1), tb, m, &mut db);
                        for xi_ in 0..16 {
                            let a = &mut acc[xi_ * o * c..][..o * c];
                            let (vx, mx) = (&v[xi_ * c * tb..], &m[xi_ * o * tb..]);
                            weight_grad_gemm(a, mx, vx, (o, c), (ty1 - ty0) * g.tw, tb);
                        }
                    });
                }
                (acc, db)
            })
            .collect();
        let db: Vec<f64> = (0..o)
            .map(|oc| parts.iter().map(|(_, d)| d[oc]).sum::<f64>())
            .collect();
        kernel_grads((o, c), &db, |xi_, j| {
            parts[1..]
                .iter()
                .fold(parts[0].0[xi_ * o * c + j], |s, (a, _)| {
                    s + a[xi_ * o * c + j]
                })
        })
    }
}

/// `[o, c·9 + 1]` from the transformed kernel gradients (`acc(ξ, oc·c + ci)`) and the bias
/// sums, output channels in parallel.
fn kernel_grads(
    (o, c): (usize, usize),
    db: &[f64],
    acc: impl Fn(usize, usize) -> f32 + Sync,
) -> Vec<f32> {
    let r = c * 9;
    let mut out = vec![0f32; o * (r + 1)];
    out.par_chunks_mut(r + 1).enumerate().for_each(|(oc, row)| {
        for ci in 0..c {
            let x16: [f32; 16] = std::array::from_fn(|xi_| acc(xi_, oc * c + ci));
            row[ci * 9..][..9].copy_from_slice(&weight_grad_transform(&x16));
        }
        row[r] = db[oc] as f32;
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Direct convolution, in f64, as the reference.
    fn direct(
        x: &[f32],
        (n, c, h, w): (usize, usize, usize, usize),
        wt: &[f32],
        o: usize,
        pad: usize,
    ) -> Vec<f64> {
        let (oh, ow) = (h + 2 * pad - 2, w + 2 * pad - 2);
        let mut y = vec![0f64; n * o * oh * ow];
        for i in 0..n {
            for oc in 0..o {
                for oy in 0..oh {
                    for ox in 0..ow {
                        let mut s = 0f64;
                        for ci in 0..c {
                            for ky in 0..3 {
                                for kx in 0..3 {
                                    let (yy, xx) = (oy + ky, ox + kx);
                                    if yy < pad || xx < pad || yy - pad >= h || xx - pad >= w {
                                        continue;
                                    }
                                    s += x[((i * c + ci) * h + yy - pad) * w + xx - pad] as f64
                                        * wt[((oc * c + ci) * 3 + ky) * 3 + kx] as f64;
                                }
                            }
                        }
                        y[((i * o + oc) * oh + oy) * ow + ox] = s;
                    }
                }
            }
        }
        y
    }

    fn data(len: usize, seed: f32) -> Vec<f32> {
        (0..len)
            .map(|i| ((i as f32 * 0.731 + seed).sin() * 1.7).fract())
            .collect()
    }

    /// Forward and weight gradient against a direct f64 convolution, with odd sizes (partial
    /// tiles), both paddings, several tile blocks and images.
    #[test]
    fn winograd_matches_direct_convolution_and_its_weight_gradient() {
        for (n, c, o, h, w, pad) in [
            (2, 16, 17, 9, 7, 1),
            (1, 20, 16, 13, 30, 0),
            (3, 16, 16, 40, 33, 1),
            (1, 33, 40, 3, 4, 1),
            // Enough channels for the weight gradient's gemms by position.
            (3, 96, 90, 9, 11, 1),
        ] {
            let x = data(n * c * h * w, 0.1);
            let wt = data(o * c * 9, 0.7);
            let (y, oh, ow) = conv3x3_fwd(&x, (n, c, h, w), &wt, o, pad, None, false);
            let want = direct(&x, (n, c, h, w), &wt, o, pad);
            let scale = want.iter().fold(1e-3f64, |m, v| m.max(v.abs()));
            for (a, b) in y.iter().zip(&want) {
                assert!((*a as f64 - b).abs() <= 1e-5 * scale, "{a} vs {b}");
            }
            // d/dwt of Σ y·r is the correlation of x with r.
            let r = data(n * o * oh * ow, 0.3);
            let gw = conv3x3_bwd_weight(&x, (n, c, h, w), &r, o, pad);
            for oc in 0..o {
                let mut db = 0f64;
                for i in 0..n {
                    for q in 0..oh * ow {
                        db += r[(i * o + oc) * oh * ow + q] as f64;
                    }
                }
                let got = gw[oc * (c * 9 + 1) + c * 9] as f64;
                assert!(
                    (got - db).abs() <= 1e-4 * db.abs().max(1.0),
                    "bias {got} vs {db}"
                );
                for ci in 0..c {
                    for k in 0..9 {
                        let (ky, kx) = (k / 3, k % 3);
                        let mut s = 0f64;
                        for i in 0..n {
                            for oy in 0..oh {
                                for ox in 0..ow {
                                    let (yy, xx) = (oy + ky, ox + kx);
                                    if yy < pad || xx < pad || yy - pad >= h || xx - pad >= w {
                                        continue;
                                    }
                                    s += x[((i * c + ci) * h + yy - pad) * w + xx - pad] as f64
                                        * r[((i * o + oc) * oh + oy) * ow + ox] as f64;
                                }
                            }
                        }
                        let got = gw[oc * (c * 9 + 1) + ci * 9 + k] as f64;
                        assert!(
                            (got - s).abs() <= 1e-4 * s.abs().max(1.0),
                            "dw {got} vs {s}"
                        );
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod timing {
    /// (input channels, output channels, height, width) of the encoder's 3×3 layers at 160×120
    /// (padded to 160×128).
    const ENCODER_LAYERS: [(usize, usize, usize, usize); 8] = [
        (1, 32, 128, 160),
        (32, 32, 128, 160),
        (32, 64, 64, 80),
        (64, 64, 64, 80),
        (64, 128, 32, 40),
        (128, 128, 32, 40),
        (128, 256, 16, 20),
        (256, 256, 16, 20),
    ];

    /// Per-layer timing of both paths (not a check): `cargo test --release -p fcn --lib
    /// winograd_layer_times -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn winograd_layer_times() {
        use std::time::Instant;
        // Freed buffers reused, not mapped afresh, as the CLI runs.
        crate::ops::tune_allocator();
        let layers = &ENCODER_LAYERS[1..];
        for n in [1, 8] {
            for &(c, o, h, w) in layers {
                let x: Vec<f32> = (0..n * c * h * w)
                    .map(|i| (i as f32 * 0.37).sin())
                    .collect();
                let wt: Vec<f32> = (0..o * c * 9).map(|i| (i as f32 * 0.11).cos()).collect();
                let mut t = [[0f64; 5]; 2];
                // Repetition outermost: the cases take turns, so the host's load hits both.
                #[allow(clippy::needless_range_loop)]
                for rep in 0..5 {
                    for (k, on) in [true, false].into_iter().enumerate() {
                        super::set_enabled(on);
                        let s = Instant::now();
                        std::hint::black_box(crate::ops::fused::conv_fwd(
                            &x,
                            (n, c, h, w),
                            &wt,
                            o,
                            3,
                            1,
                            None,
                            true,
                        ));
                        t[k][rep] = s.elapsed().as_secs_f64() * 1e3;
                    }
                }
                super::set_enabled(true);
                let med = |v: &mut [f64; 5]| {
                    v.sort_by(f64::total_cmp);
                    v[2]
                };
                let (a, b) = (med(&mut t[0]), med(&mut t[1]));
                println!("n {n} c {c:3} o {o:3} {h:3}x{w:3}: winograd {a:7.3} ms  im2col {b:7.3} ms  ratio {:.2}", b / a);
            }
        }
    }

    /// Per-layer timing of one training step's convolutions (not a check): forward (with
    /// ReLU), input gradient and weight gradient of each 3×3 layer of the encoder at 160×120,
    /// batch 8: `cargo test --release -p fcn --lib training_layer_times -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn training_layer_times() {
        use std::time::Instant;
        // Freed buffers reused, not mapped afresh, as the CLI runs.
        crate::ops::tune_allocator();
        let n = 8;
        let layers = &ENCODER_LAYERS;
        let mut total = [0f64; 3];
        for &(c, o, h, w) in layers {
            let x: Vec<f32> = (0..n * c * h * w)
                .map(|i| (i as f32 * 0.37).sin())
                .collect();
            let wt: Vec<f32> = (0..o * c * 9).map(|i| (i as f32 * 0.11).cos()).collect();
            let dy: Vec<f32> = (0..n * o * h * w)
                .map(|i| (i as f32 * 0.23).sin())
                .collect();
            let d = (n, c, h, w);
            let runs: [&dyn Fn(); 3] = [
                &|| drop(crate::ops::fused::conv_fwd(&x, d, &wt, o, 3, 1, None, true)),
                // The input gradient is a forward convolution of dy (o -> c channels).
                &|| {
                    drop(crate::ops::fused::conv_fwd(
                        &dy,
                        (n, o, h, w),
                        &wt,
                        c,
                        3,
                        1,
                        None,
                        false,
                    ))
                },
                &|| drop(crate::ops::fused::conv_bwd_weight(&x, d, &dy, o, 3, 1)),
            ];
            let mut t = [[0f64; 5]; 3];
            // Repetition outermost: the cases take turns, so the host's load hits all.
            #[allow(clippy::needless_range_loop)]
            for rep in 0..5 {
                for (k, f) in runs.iter().enumerate() {
                    let s = Instant::now();
                    f();
                    t[k][rep] = s.elapsed().as_secs_f64() * 1e3;
                }
            }
            let med = |v: &mut [f64; 5]| {
                v.sort_by(f64::total_cmp);
                v[2]
            };
            let m: Vec<f64> = t.iter_mut().map(med).collect();
            for k in 0..3 {
                total[k] += m[k];
            }
            let gmac = (n * h * w * c * o * 9) as f64 / 1e9;
            println!(
                "c {c:3} o {o:3} {h:3}x{w:3}: fwd {:7.2} ms ({:5.1} GMAC/s)  dx {:7.2} ms  dw {:7.2} ms  wino {}",
                m[0], gmac / m[0] * 1e3, m[1], m[2], super::eligible(n, (c, h, w), o, 3, 1)
            );
        }
        println!(
            "total: fwd {:.1} ms  dx {:.1} ms  dw {:.1} ms",
            total[0], total[1], total[2]
        );
    }
}
