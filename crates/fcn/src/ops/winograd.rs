//! 3×3 stride-1 convolution by Winograd's minimal filtering F(4×4, 3×3) (Lavin & Gray 2016,
//! "Fast algorithms for convolutional neural networks", <https://arxiv.org/abs/1509.09308>).
//!
//! Each 4×4 output tile of each channel pair costs 36 multiplies instead of 144: the input's
//! 6×6 tiles and the kernels are transformed (`V = Bᵀ d B`, `U = G g Gᵀ`), the 36 transformed
//! positions ξ each become one gemm over channels (`M_ξ = U_ξ · V_ξ`), and each output tile is
//! `Aᵀ M A`. The 3×3 convolutions are nearly all of the networks' multiply-adds, so this cuts
//! the gemm work of the forward pass and of the input gradient (itself a 3×3 convolution with
//! the flipped kernel) by 4× (F(2×2, 3×3), used until 2026-12-20, cut it by 2.25×, and its
//! transformed tiles were 1.8× as many floats per output pixel). The weight gradient uses the
//! same transforms: `dg = Gᵀ [Σ_tiles (A dY Aᵀ) ⊙ V] G`, one gemm per ξ over the tiles.
//!
//! Work runs over (image, block of tiles) tasks on rayon with thread-local buffers sized to stay
//! in L2, and single-threaded gemms, like the im2col path in [`super::fused`]; sums over tiles
//! in the weight gradient are reduced in a fixed order, so results do not depend on threads.
//! Rounding differs from direct convolution by 2e-6 to 1.3e-5 of the outputs' scale at 16 to 96
//! channels (the transforms' constants reach 8 and 1/24; F(2×2, 3×3) rounded about as well as
//! direct summation); the tests compare with a direct f64 convolution and with candle's
//! reference kernels.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use super::gemm::{matmul_ptr, Mat};

/// Fewer channels than this on either side: im2col is as fast (the transforms would dominate).
pub const MIN_CHANNELS: usize = 32;

/// Fewer output pixels than this over the batch: the kernel transform is not paid back (the
/// 16×20 stage of a single 160×120 frame ran 0.6× as fast as im2col with F(2×2, 3×3)).
pub const MIN_PIXELS: usize = 1024;

/// Output tile side, input tile side and transformed positions.
const TILE: usize = 4;
const ALPHA: usize = TILE + 2;
const XI: usize = ALPHA * ALPHA;

/// Target floats of one task's transformed tiles (input plus output side): ~1.5 MiB.
const BLOCK_FLOATS: usize = 384 * 1024;

/// Target length of one pass of the transforms, in floats (see [`group`]).
const PASS_FLOATS: usize = 512;

static ENABLED: AtomicBool = AtomicBool::new(true);

/// Turns the Winograd path on (the default) or off (im2col for every convolution, to compare).
pub fn set_enabled(on: bool) {
    ENABLED.store(on, Ordering::Relaxed);
}

/// Whether a stride-1 convolution of `n` images `h`×`w` with these channels, kernel and padding
/// goes through Winograd: where it was faster than im2col per layer of the networks
/// (`winograd_layer_times`, AVX-512 host of 2026-12-20: faster on every encoder layer at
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
    c >= MIN_CHANNELS && o >= MIN_CHANNELS && n * g.oh * g.ow >= MIN_PIXELS
}

thread_local! {
    static BUF: RefCell<(Vec<f32>, Vec<f32>)> = const { RefCell::new((Vec::new(), Vec::new())) };
    static SCRATCH: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// The transforms' working rows: `len` floats of `buf`, not zeroed (every value read is
/// written first, except in rows past a block's last tile row, whose results are never used).
/// The buffer is passed in, not taken from a thread-local inside: a closure would not be
/// compiled for the features [`avx2_dispatch`] enables.
#[inline(always)]
fn scratch(buf: &mut Vec<f32>, len: usize) -> &mut [f32] {
    if buf.len() < len {
        buf.resize(len, 0.0);
    }
    &mut buf[..len]
}

/// Runs `f` with this thread's scratch buffer.
fn with_scratch<R>(f: impl FnOnce(&mut Vec<f32>) -> R) -> R {
    SCRATCH.with(|c| f(&mut c.borrow_mut()))
}

/// `a_j[m] = line[4m + j]` for `m < a_j.len()`: a row split by place in its tiles (one loop
/// over the tiles with four contiguous loads, which vectorises; four strided loops do not).
#[inline(always)]
fn split4(line: &[f32], a0: &mut [f32], a1: &mut [f32], a2: &mut [f32], a3: &mut [f32]) {
    let n = a0.len();
    let (a1, a2, a3) = (&mut a1[..n], &mut a2[..n], &mut a3[..n]);
    for (m, q) in line.chunks_exact(TILE).take(n).enumerate() {
        a0[m] = q[0];
        a1[m] = q[1];
        a2[m] = q[2];
        a3[m] = q[3];
    }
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

#[derive(Clone, Copy)]
struct SyncPtr(*mut f32);
// SAFETY: used only to write disjoint output tiles from different tasks.
unsafe impl Send for SyncPtr {}
unsafe impl Sync for SyncPtr {}

/// Tile geometry of one convolution: output `oh`×`ow` in 4×4 tiles, `th`×`tw` of them.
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
            th: oh.div_ceil(TILE),
            tw: ow.div_ceil(TILE),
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

// The transforms of F(4×4, 3×3), points 0, ±1, ±2, ∞ (as wincnn prints them). Each 2-D
// transform runs as 1-D passes along rows, then columns, over whole rows of tiles at once.

/// `Bᵀ` (6×6): input tile `d` to `Bᵀ d B`.
const BT: [[f32; ALPHA]; ALPHA] = [
    [4.0, 0.0, -5.0, 0.0, 1.0, 0.0],
    [0.0, -4.0, -4.0, 1.0, 1.0, 0.0],
    [0.0, 4.0, -4.0, -1.0, 1.0, 0.0],
    [0.0, -2.0, -1.0, 2.0, 1.0, 0.0],
    [0.0, 2.0, -1.0, -2.0, 1.0, 0.0],
    [0.0, 4.0, 0.0, -5.0, 0.0, 1.0],
];

/// `Aᵀ` (4×6): transformed products `M` to the output tile `Aᵀ M A`.
const AT: [[f32; ALPHA]; TILE] = [
    [1.0, 1.0, 1.0, 1.0, 1.0, 0.0],
    [0.0, 1.0, -1.0, 2.0, -2.0, 0.0],
    [0.0, 1.0, 1.0, 4.0, 4.0, 0.0],
    [0.0, 1.0, -1.0, 8.0, -8.0, 1.0],
];

/// `A` (6×4), the transpose of [`AT`]: an output gradient tile to `A dY Aᵀ`.
const A: [[f32; TILE]; ALPHA] = [
    [1.0, 0.0, 0.0, 0.0],
    [1.0, 1.0, 1.0, 1.0],
    [1.0, -1.0, 1.0, -1.0],
    [1.0, 2.0, 4.0, 8.0],
    [1.0, -2.0, 4.0, -8.0],
    [0.0, 0.0, 0.0, 1.0],
];

/// `out = Σ_i coef[i] · ins[i]` elementwise over `out.len()` values, in one pass over
/// contiguous rows (zero coefficients cost a multiply-add each, less than another pass).
#[inline(always)]
fn lin<const N: usize>(out: &mut [f32], ins: &[&[f32]; N], coef: &[f32; N]) {
    let n = out.len();
    let ins: [&[f32]; N] = ins.map(|x| &x[..n]);
    for (j, o) in out.iter_mut().enumerate() {
        let mut s = 0.0;
        for i in 0..N {
            s += coef[i] * ins[i][j];
        }
        *o = s;
    }
}

/// Channels per pass of the transforms for blocks of `tb` floats per channel: each pass runs
/// over rows of about [`PASS_FLOATS`] floats (a block of one 16×20 image is only 25).
fn group(tb: usize, c: usize) -> usize {
    (PASS_FLOATS / tb.max(1)).clamp(1, c.max(1))
}

/// Defines `fn $name` that runs its body compiled for AVX2 + FMA where the CPU has them:
/// the transforms are plain loops, which the default x86-64 target builds for 4-wide SSE.
macro_rules! avx2_dispatch {
    ($(#[$m:meta])* fn $name:ident($($a:ident: $t:ty),* $(,)?) $body:block) => {
        $(#[$m])*
        #[allow(clippy::too_many_arguments)]
        fn $name($($a: $t),*) {
            #[inline(always)]
            #[allow(clippy::too_many_arguments)]
            fn imp($($a: $t),*) $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn avx2($($a: $t),*) {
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

/// `G g` for one 3-tap kernel line: 6 transformed taps.
#[inline(always)]
fn g_(g: [f32; 3]) -> [f32; 6] {
    let [g0, g1, g2] = g;
    let (s, t) = (g0 + g2, g0 / 24.0 + g2 / 6.0);
    [
        g0 / 4.0,
        -(s + g1) / 6.0,
        -(s - g1) / 6.0,
        t + g1 / 12.0,
        t - g1 / 12.0,
        g2,
    ]
}

/// `Gᵀ x` for one 6-point transformed gradient line: 3 kernel taps.
#[inline(always)]
fn gt(x: [f32; 6]) -> [f32; 3] {
    let [x0, x1, x2, x3, x4, x5] = x;
    let (p12, m12) = (x1 + x2, x1 - x2);
    let (p34, m34) = (x3 + x4, x3 - x4);
    [
        x0 / 4.0 - p12 / 6.0 + p34 / 24.0,
        -m12 / 6.0 + m34 / 12.0,
        -p12 / 6.0 + p34 / 6.0 + x5,
    ]
}

/// `G g Gᵀ` of every kernel: `wt [o,c,3,3]` -> `U [36][o][c]`. Output channels in parallel,
/// input channels innermost so the 36 destination rows are written contiguously.
fn weight_transform(wt: &[f32], o: usize, c: usize) -> Vec<f32> {
    // Per output channel: [36][c], scattered into U below.
    let per: Vec<Vec<f32>> = (0..o)
        .into_par_iter()
        .map(|oc| {
            let mut u = vec![0f32; XI * c];
            for ci in 0..c {
                let g: &[f32; 9] = wt[(oc * c + ci) * 9..][..9].try_into().expect("9 taps");
                // Columns first: t[r][q] for transformed row r of kernel column q.
                let cols = [0, 1, 2].map(|q| g_([g[q], g[3 + q], g[6 + q]]));
                for r in 0..ALPHA {
                    let row = g_([cols[0][r], cols[1][r], cols[2][r]]);
                    for (q, v) in row.into_iter().enumerate() {
                        u[(ALPHA * r + q) * c + ci] = v;
                    }
                }
            }
            u
        })
        .collect();
    let mut u = vec![0f32; XI * o * c];
    for (oc, p) in per.iter().enumerate() {
        for xi in 0..XI {
            u[(xi * o + oc) * c..][..c].copy_from_slice(&p[xi * c..(xi + 1) * c]);
        }
    }
    u
}

/// `Gᵀ X G`: a 6×6 transformed weight gradient to its 3×3 kernel gradient.
#[inline]
fn weight_grad_transform(x: &[f32; XI]) -> [f32; 9] {
    // Rows first: t[k][q] for kernel row k of transformed column q.
    let mut t = [[0f32; ALPHA]; 3];
    for q in 0..ALPHA {
        let col = gt([0, 1, 2, 3, 4, 5].map(|r| x[ALPHA * r + q]));
        for k in 0..3 {
            t[k][q] = col[k];
        }
    }
    let mut g = [0f32; 9];
    for (k, tk) in t.iter().enumerate() {
        g[3 * k..3 * k + 3].copy_from_slice(&gt(*tk));
    }
    g
}

avx2_dispatch! {
/// Transformed input tiles of tile rows `rows` = `ty0..ty1` of image `xi` into `v [36][c][tb]`
/// (tile `j` of the block at `(ty - ty0)·tw + tx`; `tb` leaves room for one more tile row).
/// `Bᵀ d B` is separable. Per group of channels, the input rows are first gathered by their
/// place in a tile: `P[rp][i]` holds, for each tile row `t'` and tile `m`, the pixel at row
/// `4t' + rp`, column `4m + i` of the block. The horizontal pass is then `H[rp][q] = Σ_i
/// Bᵀ[q][i] P[rp][i]` and the vertical one `V[k][q] = Σ Bᵀ[k][k'] H[k'][q]`, rows 4 and 5 of
/// a tile being rows 0 and 1 of the next tile row: every pass is one loop over the group.
fn transform_inputs(
    xi: &[f32],
    c: usize,
    g: &Tiles,
    rows: (usize, usize),
    tb: usize,
    v: &mut [f32],
    buf: &mut Vec<f32>,
) {
    let (ty0, ty1) = rows;
    let (tw, plane, ntr) = (g.tw, g.h * g.w, ty1 - ty0);
    debug_assert!((ntr + 1) * tw <= tb);
    let cg = group(tb, c);
    let seg = cg * tb;
    // P, then H (with one tile row of slack for the vertical pass' shifted reads), then the
    // row being split.
    let (np, nh) = (TILE * ALPHA * seg, TILE * ALPHA * seg + tw);
    let w6 = TILE * (tw + 1);
    let buf = scratch(buf, np + nh + w6);
    let (pb, rest) = buf.split_at_mut(np);
    let (hb, line) = rest.split_at_mut(nh);
    // Columns -pad .. of an input row, zero outside the image.
    line.fill(0.0);
    let n = g.w.min(w6 - g.pad);
    for c0 in (0..c).step_by(cg) {
        let len = cg.min(c - c0) * tb;
        for cc in 0..cg.min(c - c0) {
            let p = &xi[(c0 + cc) * plane..][..plane];
            for tt in 0..=ntr {
                for rp in 0..TILE {
                    let y = (TILE * (ty0 + tt) + rp) as isize - g.pad as isize;
                    let at = |i: usize| (rp * ALPHA + i) * seg + cc * tb + tt * tw;
                    if y < 0 || y as usize >= g.h {
                        for i in 0..ALPHA {
                            pb[at(i)..][..tw].fill(0.0);
                        }
                        continue;
                    }
                    line[g.pad..g.pad + n].copy_from_slice(&p[y as usize * g.w..][..n]);
                    // Tile m reads columns 4m .. 4m + 5.
                    let (d0, r_) = pb[at(0)..].split_at_mut(seg);
                    let (d1, r_) = r_.split_at_mut(seg);
                    let (d2, r_) = r_.split_at_mut(seg);
                    let (d3, r_) = r_.split_at_mut(seg);
                    let (d4, d5) = r_.split_at_mut(seg);
                    let (d0, d1, d2) = (&mut d0[..tw], &mut d1[..tw], &mut d2[..tw]);
                    let (d3, d4, d5) = (&mut d3[..tw], &mut d4[..tw], &mut d5[..tw]);
                    for m in 0..tw {
                        let q = &line[TILE * m..TILE * m + 6];
                        (d0[m], d1[m], d2[m]) = (q[0], q[1], q[2]);
                        (d3[m], d4[m], d5[m]) = (q[3], q[4], q[5]);
                    }
                }
            }
        }
        for rp in 0..TILE {
            let ins = [0, 1, 2, 3, 4, 5].map(|i| &pb[(rp * ALPHA + i) * seg..][..len]);
            for (q, bt) in BT.iter().enumerate() {
                lin(&mut hb[(rp * ALPHA + q) * seg..][..len], &ins, bt);
            }
        }
        for q in 0..ALPHA {
            let h = |rp: usize, next: usize| &hb[(rp * ALPHA + q) * seg + next..][..len];
            let ins = [h(0, 0), h(1, 0), h(2, 0), h(3, 0), h(0, tw), h(1, tw)];
            for (k, bt) in BT.iter().enumerate() {
                lin(&mut v[((ALPHA * k + q) * c + c0) * tb..][..len], &ins, bt);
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
    for xi in 0..XI {
        // SAFETY: m holds 36 blocks of o rows of tb floats; nb <= tb.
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
/// `Aᵀ M A` of the products `m [36][o][tb]` of tile rows `rows` of one image, plus `bias`, then
/// ReLU when `relu`, into that image's output planes at `y` (`[o, oh, ow]`). Separable like the
/// input transform, and per group of channels: `S[r][q] = Σ_k Aᵀ[r][k] M[k][q]`, then pixel
/// `j` of row `r` of each tile `Σ_q Aᵀ[j][q] S[r][q]`, each pass one loop over the group;
/// output tiles do not overlap, so no gather is needed until the pixels go to their rows.
fn output_tiles(
    m: &[f32],
    o: usize,
    g: &Tiles,
    rows: (usize, usize),
    tb: usize,
    bias: Option<&[f32]>,
    relu: bool,
    y: SyncPtr,
    buf: &mut Vec<f32>,
) {
    let (ty0, ty1) = rows;
    let (tw, ntr) = (g.tw, ty1 - ty0);
    let og = group(tb, o);
    let seg = og * tb;
    let full = g.ow / TILE;
    let ns = TILE * ALPHA * seg;
    let buf = scratch(buf, ns + TILE * TILE * seg);
    let (s, px) = buf.split_at_mut(ns);
    for o0 in (0..o).step_by(og) {
        let go = og.min(o - o0);
        let len = go * tb;
        for q in 0..ALPHA {
            let ins = [0, 1, 2, 3, 4, 5].map(|k| &m[((ALPHA * k + q) * o + o0) * tb..][..len]);
            for (r, at) in AT.iter().enumerate() {
                lin(&mut s[(r * ALPHA + q) * seg..][..len], &ins, at);
            }
        }
        for r in 0..TILE {
            let ins = [0, 1, 2, 3, 4, 5].map(|q| &s[(r * ALPHA + q) * seg..][..len]);
            for (j, at) in AT.iter().enumerate() {
                lin(&mut px[(r * TILE + j) * seg..][..len], &ins, at);
            }
        }
        for oo in 0..go {
            let oc = o0 + oo;
            let bv = bias.map_or(0.0, |b| b[oc]);
            let act = |v: f32| if relu { (v + bv).max(0.0) } else { v + bv };
            for tt in 0..ntr {
                for r in 0..TILE {
                    let yy = TILE * (ty0 + tt) + r;
                    if yy >= g.oh {
                        break;
                    }
                    // SAFETY: output row yy of channel oc lies in this task's tile rows alone.
                    let row = unsafe {
                        std::slice::from_raw_parts_mut(y.0.add((oc * g.oh + yy) * g.ow), g.ow)
                    };
                    let src = |j: usize| &px[(r * TILE + j) * seg + oo * tb + tt * tw..][..tw];
                    let (s0, s1, s2, s3) = (src(0), src(1), src(2), src(3));
                    for (x, out) in row.chunks_exact_mut(TILE).enumerate() {
                        out[0] = act(s0[x]);
                        out[1] = act(s1[x]);
                        out[2] = act(s2[x]);
                        out[3] = act(s3[x]);
                    }
                    for (j, d) in row[TILE * full..].iter_mut().enumerate() {
                        *d = act(src(j)[full]);
                    }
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
    let rb = g.block_rows(XI * (c + o), n);
    let (blocks, tb) = (g.th.div_ceil(rb), (rb + 1) * g.tw);
    let mut y = vec![0f32; n * o * p];
    let yp = SyncPtr(y.as_mut_ptr());
    (0..n * blocks).into_par_iter().for_each(|task| {
        let yp = yp;
        let (i, b) = (task / blocks, task % blocks);
        let (ty0, ty1) = (b * rb, ((b + 1) * rb).min(g.th));
        let xi = &x[i * c * h * w..(i + 1) * c * h * w];
        with_bufs(XI * c * tb, XI * o * tb, |v, m| {
            // SAFETY: image i's output planes start at i·o·p.
            let yi = SyncPtr(unsafe { yp.0.add(i * o * p) });
            with_scratch(|s| {
                transform_inputs(xi, c, &g, (ty0, ty1), tb, v, s);
                gemm_positions(&u, v, m, (o, c), (ty1 - ty0) * g.tw, tb);
                output_tiles(m, o, &g, (ty0, ty1), tb, bias, relu, yi, s);
            });
        });
    });
    (y, g.oh, g.ow)
}

avx2_dispatch! {
/// `A dY Aᵀ` of the 4×4 output-gradient tiles of tile rows `rows` of one image into
/// `m [36][o][tb]`, and each channel's sum of `dY` (the bias gradient) added to `db`. Per group
/// of channels: `D[r][j]` gathers pixel `j` of row `r` of every tile (zero past the image),
/// then `T[k][j] = Σ_r A[k][r] D[r][j]` and `M[k][q] = Σ_j A[q][j] T[k][j]`, one loop each.
fn transform_output_grads(
    dyi: &[f32],
    o: usize,
    g: &Tiles,
    rows: (usize, usize),
    tb: usize,
    m: &mut [f32],
    db: &mut [f64],
    buf: &mut Vec<f32>,
) {
    let (ty0, ty1) = rows;
    let (tw, p, ntr) = (g.tw, g.oh * g.ow, ty1 - ty0);
    let og = group(tb, o);
    let seg = og * tb;
    let (nd, nt, w4) = (TILE * TILE * seg, ALPHA * TILE * seg, TILE * tw);
    let buf = scratch(buf, nd + nt + w4);
    let (d, rest) = buf.split_at_mut(nd);
    let (t, line) = rest.split_at_mut(nt);
    // A row, zero past the image's columns.
    line.fill(0.0);
    for o0 in (0..o).step_by(og) {
        let go = og.min(o - o0);
        let len = go * tb;
        for oo in 0..go {
            let plane = &dyi[(o0 + oo) * p..][..p];
            for tt in 0..ntr {
                for r in 0..TILE {
                    let yy = TILE * (ty0 + tt) + r;
                    let at = |j: usize| (r * TILE + j) * seg + oo * tb + tt * tw;
                    if yy >= g.oh {
                        for j in 0..TILE {
                            d[at(j)..][..tw].fill(0.0);
                        }
                        continue;
                    }
                    let row = &plane[yy * g.ow..][..g.ow];
                    db[o0 + oo] += row.iter().map(|&v| v as f64).sum::<f64>();
                    line[..g.ow].copy_from_slice(row);
                    let (d0, r_) = d[at(0)..].split_at_mut(seg);
                    let (d1, r_) = r_.split_at_mut(seg);
                    let (d2, d3) = r_.split_at_mut(seg);
                    split4(line, &mut d0[..tw], d1, d2, d3);
                }
            }
        }
        for j in 0..TILE {
            let ins = [0, 1, 2, 3].map(|r| &d[(r * TILE + j) * seg..][..len]);
            for (k, a) in A.iter().enumerate() {
                lin(&mut t[(k * TILE + j) * seg..][..len], &ins, a);
            }
        }
        for k in 0..ALPHA {
            let ins = [0, 1, 2, 3].map(|j| &t[(k * TILE + j) * seg..][..len]);
            for (q, a) in A.iter().enumerate() {
                lin(&mut m[((ALPHA * k + q) * o + o0) * tb..][..len], &ins, a);
            }
        }
    }
}
}

/// The weight gradient's accumulators (`36·o·c` floats) above this no longer stay in L2 while
/// a task's 36 gemms cycle through them: [`bwd_weight_by_position`] takes over.
const DW_ACC_FLOATS: usize = 256 * 1024;

/// At most this many floats of transformed tiles for the whole batch (64 MiB) in
/// [`bwd_weight_by_position`].
const DW_ALL_TILES_FLOATS: usize = 16 << 20;

/// [`conv3x3_bwd_weight`] for the deep layers (many channels, few tiles): every task's
/// transforms first, then per position ξ (in parallel) its gemms over the tasks in order,
/// so each `[o, c]` accumulator stays in cache for all of them. Before, each task's 36 gemms
/// (k = 20 tiles for a 16×20 image) re-read and re-wrote all 36 accumulators, 9 MiB at 256
/// channels, from memory. Sums run in task order: the result does not depend on threads.
fn bwd_weight_by_position(
    x: &[f32],
    (n, c, h, w): (usize, usize, usize, usize),
    dy: &[f32],
    o: usize,
    g: &Tiles,
    rb: usize,
) -> Vec<f32> {
    let p = g.oh * g.ow;
    let (blocks, tb) = (g.th.div_ceil(rb), (rb + 1) * g.tw);
    let tasks = n * blocks;
    let (pv, pm) = (XI * c * tb, XI * o * tb);
    let mut vs = vec![0f32; tasks * pv];
    let mut ms = vec![0f32; tasks * pm];
    let mut dbs = vec![0f64; tasks * o];
    vs.par_chunks_mut(pv)
        .zip(ms.par_chunks_mut(pm))
        .zip(dbs.par_chunks_mut(o))
        .enumerate()
        .for_each(|(task, ((v, m), db))| {
            let (i, b) = (task / blocks, task % blocks);
            let rows = (b * rb, ((b + 1) * rb).min(g.th));
            let xi = &x[i * c * h * w..(i + 1) * c * h * w];
            let dyi = &dy[i * o * p..(i + 1) * o * p];
            with_scratch(|s| {
                transform_inputs(xi, c, g, rows, tb, v, s);
                transform_output_grads(dyi, o, g, rows, tb, m, db, s);
            });
        });
    let acc: Vec<Vec<f32>> = (0..XI)
        .into_par_iter()
        .map(|xi_| {
            let mut a = vec![0f32; o * c];
            for task in 0..tasks {
                let b = task % blocks;
                let nb = (((b + 1) * rb).min(g.th) - b * rb) * g.tw;
                let (v, m) = (&vs[task * pv..][..pv], &ms[task * pm..][..pm]);
                // a [o,c] += M_ξ [o,nb] · V_ξᵀ [nb,c].
                // SAFETY: a is o rows of c floats, this closure's alone.
                unsafe {
                    matmul_ptr(
                        o,
                        c,
                        nb,
                        a.as_mut_ptr(),
                        c,
                        Mat {
                            data: &m[xi_ * o * tb..(xi_ + 1) * o * tb],
                            rs: tb as isize,
                            cs: 1,
                        },
                        Mat {
                            data: &v[xi_ * c * tb..(xi_ + 1) * c * tb],
                            rs: 1,
                            cs: tb as isize,
                        },
                        true,
                        1,
                    );
                }
            }
            a
        })
        .collect();
    let r = c * 9;
    let mut out = vec![0f32; o * (r + 1)];
    for oc in 0..o {
        for ci in 0..c {
            let x36: [f32; XI] = std::array::from_fn(|xi_| acc[xi_][oc * c + ci]);
            out[oc * (r + 1) + ci * 9..][..9].copy_from_slice(&weight_grad_transform(&x36));
        }
        out[oc * (r + 1) + r] = (0..tasks).map(|t| dbs[t * o + oc]).sum::<f64>() as f32;
    }
    out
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
    let rb = g.block_rows(XI * (c + o), n);
    let (blocks, tb) = (g.th.div_ceil(rb), (rb + 1) * g.tw);
    let tasks = n * blocks;
    if XI * o * c > DW_ACC_FLOATS && tasks * XI * (c + o) * tb <= DW_ALL_TILES_FLOATS {
        return bwd_weight_by_position(x, (n, c, h, w), dy, o, &g, rb);
    }
    let chunks = rayon::current_num_threads().clamp(1, tasks.max(1));
    // Per chunk of tasks: the transformed gradient Σ (A dY Aᵀ)_ξ Vᵀ_ξ as [36][o][c], and the
    // bias gradient.
    let parts: Vec<(Vec<f32>, Vec<f64>)> = (0..chunks)
        .into_par_iter()
        .map(|ch| {
            let mut acc = vec![0f32; XI * o * c];
            let mut db = vec![0f64; o];
            for task in ch * tasks / chunks..(ch + 1) * tasks / chunks {
                let (i, b) = (task / blocks, task % blocks);
                let (ty0, ty1) = (b * rb, ((b + 1) * rb).min(g.th));
                let nb = (ty1 - ty0) * g.tw;
                let xi = &x[i * c * h * w..(i + 1) * c * h * w];
                let dyi = &dy[i * o * p..(i + 1) * o * p];
                with_bufs(XI * c * tb, XI * o * tb, |v, m| {
                    with_scratch(|s| {
                        transform_inputs(xi, c, &g, (ty0, ty1), tb, v, s);
                        transform_output_grads(dyi, o, &g, (ty0, ty1), tb, m, &mut db, s);
                    });
                    for xi_ in 0..XI {
                        // acc_ξ [o,c] += M_ξ [o,nb] · V_ξᵀ [nb,c].
                        // SAFETY: acc_ξ is o rows of c floats, this closure's alone.
                        unsafe {
                            matmul_ptr(
                                o,
                                c,
                                nb,
                                acc.as_mut_ptr().add(xi_ * o * c),
                                c,
                                Mat {
                                    data: &m[xi_ * o * tb..(xi_ + 1) * o * tb],
                                    rs: tb as isize,
                                    cs: 1,
                                },
                                Mat {
                                    data: &v[xi_ * c * tb..(xi_ + 1) * c * tb],
                                    rs: 1,
                                    cs: tb as isize,
                                },
                                true,
                                1,
                            );
                        }
                    }
                });
            }
            (acc, db)
        })
        .collect();
    let r = c * 9;
    let mut out = vec![0f32; o * (r + 1)];
    for oc in 0..o {
        let mut db = 0f64;
        for ci in 0..c {
            let mut x36 = [0f32; XI];
            for (acc, _) in &parts {
                for (xi_, e) in x36.iter_mut().enumerate() {
                    *e += acc[(xi_ * o + oc) * c + ci];
                }
            }
            let k = weight_grad_transform(&x36);
            out[oc * (r + 1) + ci * 9..][..9].copy_from_slice(&k);
        }
        for (_, dbs) in &parts {
            db += dbs[oc];
        }
        out[oc * (r + 1) + r] = db as f32;
    }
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
            // Enough channels for the weight gradient by position (bwd_weight_by_position).
            (3, 96, 90, 9, 11, 1),
        ] {
            let x = data(n * c * h * w, 0.1);
            let wt = data(o * c * 9, 0.7);
            let (y, oh, ow) = conv3x3_fwd(&x, (n, c, h, w), &wt, o, pad, None, false);
            let want = direct(&x, (n, c, h, w), &wt, o, pad);
            let scale = want.iter().fold(1e-3f64, |m, v| m.max(v.abs()));
            // F(4×4, 3×3) rounds worse than direct summation: 2–4e-6 of the outputs' scale at
            // 16–40 channels, 1.1–1.3e-5 at 64–96 (f32 throughout).
            for (a, b) in y.iter().zip(&want) {
                assert!((*a as f64 - b).abs() <= 5e-5 * scale, "{a} vs {b}");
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
                        // The sum and the sum of its terms' sizes, which bounds rounding.
                        let (mut s, mut l1) = (0f64, 0f64);
                        for i in 0..n {
                            for oy in 0..oh {
                                for ox in 0..ow {
                                    let (yy, xx) = (oy + ky, ox + kx);
                                    if yy < pad || xx < pad || yy - pad >= h || xx - pad >= w {
                                        continue;
                                    }
                                    let t = x[((i * c + ci) * h + yy - pad) * w + xx - pad] as f64
                                        * r[((i * o + oc) * oh + oy) * ow + ox] as f64;
                                    s += t;
                                    l1 += t.abs();
                                }
                            }
                        }
                        let got = gw[oc * (c * 9 + 1) + ci * 9 + k] as f64;
                        // F(4×4, 3×3) reached 1.6e-7 to 1.3e-6 of the terms' sizes, 6.7e-6 on
                        // the 3×4 image (partial tiles, 12 terms).
                        assert!(
                            (got - s).abs() <= 2e-5 * l1.max(1e-3),
                            "dw {got} vs {s} ({l1})"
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
        let layers = &ENCODER_LAYERS[1..];
        for n in [1, 8] {
            for &(c, o, h, w) in layers {
                let x: Vec<f32> = (0..n * c * h * w)
                    .map(|i| (i as f32 * 0.37).sin())
                    .collect();
                let wt: Vec<f32> = (0..o * c * 9).map(|i| (i as f32 * 0.11).cos()).collect();
                let mut t = [[0f64; 5]; 2];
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
