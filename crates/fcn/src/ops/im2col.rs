//! im2col / col2im (Chellapilla et al. 2006): a convolution becomes one matrix product.
//!
//! For an input plane stack `[c, h, w]`, kernel `k`, stride `s`, zero padding `p` and output
//! `[oh, ow]`, column matrix row `(ci·k + ky)·k + kx`, column `oy·ow + ox` holds
//! `x[ci, oy·s - p + ky, ox·s - p + kx]` (0 outside the image).

use std::cell::RefCell;

use super::custom::with_kept;

thread_local! {
    static COLS: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// The calling thread's column buffer ([`with_kept`]), shared by the convolutions and
/// the transposed convolutions: im2col and the gemms overwrite it.
pub(crate) fn with_cols<R>(len: usize, f: impl FnOnce(&mut [f32]) -> R) -> R {
    with_kept(&COLS, len, f)
}

/// Geometry of one im2col.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Geom {
    pub c: usize,
    pub h: usize,
    pub w: usize,
    pub k: usize,
    pub stride: usize,
    pub pad: usize,
    pub oh: usize,
    pub ow: usize,
}

impl Geom {
    /// Output size of a convolution over `h`×`w`.
    pub fn conv(c: usize, h: usize, w: usize, k: usize, stride: usize, pad: usize) -> Self {
        let oh = (h + 2 * pad - k) / stride + 1;
        let ow = (w + 2 * pad - k) / stride + 1;
        Self {
            c,
            h,
            w,
            k,
            stride,
            pad,
            oh,
            ow,
        }
    }
    pub fn rows(&self) -> usize {
        self.c * self.k * self.k
    }
    pub fn cols(&self) -> usize {
        self.oh * self.ow
    }

    /// Valid output range `[lo, hi)` along one axis for kernel offset `kk` (input size `n`).
    #[inline]
    fn valid(&self, kk: usize, n: usize, on: usize) -> (usize, usize) {
        // o·s - p + kk in [0, n)  <=>  o >= ceil((p - kk)/s), o <= (n - 1 + p - kk)/s
        let s = self.stride as isize;
        let off = self.pad as isize - kk as isize;
        let lo = if off > 0 { (off + s - 1) / s } else { 0 };
        let hi = (n as isize - 1 + off).div_euclid(s) + 1;
        (lo.max(0) as usize, (hi.max(0) as usize).min(on))
    }
}

/// `x` `[c,h,w]` -> `cols` `[c·k·k, oh·ow]` (overwritten).
pub fn im2col(x: &[f32], g: &Geom, cols: &mut [f32]) {
    im2col_rows(x, g, 0, g.oh, cols)
}

/// [`im2col`] for output rows `oy0..oy1` only: `cols` `[c·k·k, (oy1-oy0)·ow]` (overwritten).
pub fn im2col_rows(x: &[f32], g: &Geom, oy0: usize, oy1: usize, cols: &mut [f32]) {
    let n = (oy1 - oy0) * g.ow;
    for ci in 0..g.c {
        let plane = &x[ci * g.h * g.w..(ci + 1) * g.h * g.w];
        for ky in 0..g.k {
            let (ylo, yhi) = g.valid(ky, g.h, g.oh);
            for kx in 0..g.k {
                let (xlo, xhi) = g.valid(kx, g.w, g.ow);
                let row = &mut cols[((ci * g.k + ky) * g.k + kx) * n..][..n];
                for oy in oy0..oy1 {
                    let dst = &mut row[(oy - oy0) * g.ow..(oy - oy0 + 1) * g.ow];
                    if oy < ylo || oy >= yhi || xlo >= xhi {
                        dst.fill(0.0);
                        continue;
                    }
                    let iy = oy * g.stride + ky - g.pad;
                    let src = &plane[iy * g.w..(iy + 1) * g.w];
                    dst[..xlo].fill(0.0);
                    dst[xhi..].fill(0.0);
                    if g.stride == 1 {
                        let ix0 = xlo + kx - g.pad;
                        dst[xlo..xhi].copy_from_slice(&src[ix0..ix0 + xhi - xlo]);
                    } else {
                        for ox in xlo..xhi {
                            dst[ox] = src[ox * g.stride + kx - g.pad];
                        }
                    }
                }
            }
        }
    }
}

/// Adjoint of [`im2col`]: `x` `[c,h,w]` += scatter of `cols` (x must be zeroed by the caller to overwrite).
pub fn col2im(cols: &[f32], g: &Geom, x: &mut [f32]) {
    let n = g.cols();
    for ci in 0..g.c {
        let plane = &mut x[ci * g.h * g.w..(ci + 1) * g.h * g.w];
        for ky in 0..g.k {
            let (ylo, yhi) = g.valid(ky, g.h, g.oh);
            for kx in 0..g.k {
                let (xlo, xhi) = g.valid(kx, g.w, g.ow);
                if xlo >= xhi {
                    continue;
                }
                let row = &cols[((ci * g.k + ky) * g.k + kx) * n..][..n];
                for oy in ylo..yhi {
                    let iy = oy * g.stride + ky - g.pad;
                    let dst = &mut plane[iy * g.w..(iy + 1) * g.w];
                    let src = &row[oy * g.ow..(oy + 1) * g.ow];
                    if g.stride == 1 {
                        let ix0 = xlo + kx - g.pad;
                        for (d, s) in dst[ix0..ix0 + xhi - xlo].iter_mut().zip(&src[xlo..xhi]) {
                            *d += *s;
                        }
                    } else {
                        for ox in xlo..xhi {
                            dst[ox * g.stride + kx - g.pad] += src[ox];
                        }
                    }
                }
            }
        }
    }
}
