//! Row-major f32 matrix product on the `gemm` crate (the kernel candle's own CPU matmul uses).

/// A row-major matrix view, optionally transposed: element (i, j) at `i·rs + j·cs`.
#[derive(Clone, Copy)]
pub struct Mat<'a> {
    pub data: &'a [f32],
    pub rs: isize,
    pub cs: isize,
}

impl<'a> Mat<'a> {
    /// `rows × cols` row-major.
    pub fn new(data: &'a [f32], cols: usize) -> Self {
        Self {
            data,
            rs: cols as isize,
            cs: 1,
        }
    }
    /// The transpose of a row-major matrix with `cols` columns.
    pub fn t(data: &'a [f32], cols: usize) -> Self {
        Self {
            data,
            rs: 1,
            cs: cols as isize,
        }
    }
}

/// `dst [m,n] (row-major) = a [m,k] · b [k,n]` (+ `dst` when `accumulate`). `threads > 1` splits
/// the product over threads (deterministically: no split of the k sum).
#[allow(clippy::too_many_arguments)]
pub fn matmul(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    a: Mat,
    b: Mat,
    accumulate: bool,
    threads: usize,
) {
    matmul_rs(m, n, k, dst, n, a, b, accumulate, threads)
}

/// [`matmul`] into a destination with row stride `dst_rs` (>= n).
#[allow(clippy::too_many_arguments)]
pub fn matmul_rs(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    dst_rs: usize,
    a: Mat,
    b: Mat,
    accumulate: bool,
    threads: usize,
) {
    assert!(dst_rs >= n);
    assert!(m == 0 || n == 0 || dst.len() >= (m - 1) * dst_rs + n);
    // SAFETY: the destination was bounds-checked above.
    unsafe { matmul_ptr(m, n, k, dst.as_mut_ptr(), dst_rs, a, b, accumulate, threads) }
}

/// [`matmul_rs`] into a raw destination.
///
/// # Safety
/// `dst` must be valid for reads and writes of the `m` rows of `n` floats at stride `dst_rs`,
/// and nothing else may access those elements meanwhile.
#[allow(clippy::too_many_arguments)]
pub unsafe fn matmul_ptr(
    m: usize,
    n: usize,
    k: usize,
    dst: *mut f32,
    dst_rs: usize,
    a: Mat,
    b: Mat,
    accumulate: bool,
    threads: usize,
) {
    let par = if threads > 1 {
        gemm::Parallelism::Rayon(threads)
    } else {
        gemm::Parallelism::None
    };
    // The asserts below keep every read inside the slices.
    assert!(
        m == 0
            || n == 0
            || k == 0
            || (a.data.len() as isize) > ((m - 1) as isize * a.rs + (k - 1) as isize * a.cs)
    );
    assert!(
        m == 0
            || n == 0
            || k == 0
            || (b.data.len() as isize) > ((k - 1) as isize * b.rs + (n - 1) as isize * b.cs)
    );
    gemm::gemm(
        m,
        n,
        k,
        dst,
        1,
        dst_rs as isize,
        accumulate,
        a.data.as_ptr(),
        a.cs,
        a.rs,
        b.data.as_ptr(),
        b.cs,
        b.rs,
        1.0,
        1.0,
        false,
        false,
        false,
        par,
    );
}
