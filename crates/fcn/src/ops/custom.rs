//! What every CustomOp of this module shares: the checks its CPU kernel needs on each input
//! (f32, contiguous: the kernels run on raw slices), the storage it hands back, the pointer its
//! parallel tasks write disjoint parts of one output through, and the per-thread buffers it
//! works in.

use std::cell::RefCell;
use std::thread::LocalKey;

use candle_core::{bail, CpuStorage, Layout, Result, Shape};

/// One input of a CustomOp's `cpu_fwd`: its elements, contiguous, and its shape.
pub(super) struct Input<'a> {
    pub data: &'a [f32],
    pub shape: &'a Shape,
}

impl Input<'_> {
    pub fn dims4(&self) -> Result<(usize, usize, usize, usize)> {
        self.shape.dims4()
    }

    pub fn dims1(&self) -> Result<usize> {
        self.shape.dims1()
    }
}

/// The inputs of the op named `op`, each checked to be f32 and contiguous, in order.
pub(super) fn inputs<'a, const N: usize>(
    op: &str,
    given: [(&'a CpuStorage, &'a Layout); N],
) -> Result<[Input<'a>; N]> {
    let mut out = Vec::with_capacity(N);
    for (s, l) in given {
        let CpuStorage::F32(v) = s else {
            bail!("{op}: f32 tensors only")
        };
        let Some((a, b)) = l.contiguous_offsets() else {
            bail!("{op}: contiguous tensors expected")
        };
        out.push(Input {
            data: &v[a..b],
            shape: l.shape(),
        });
    }
    Ok(out
        .try_into()
        .unwrap_or_else(|_| unreachable!("one input per storage")))
}

/// A kernel's f32 result as a CustomOp's output.
pub(super) fn output(v: Vec<f32>, shape: impl Into<Shape>) -> Result<(CpuStorage, Shape)> {
    Ok((CpuStorage::F32(v), shape.into()))
}

/// A buffer of `len` floats kept in the calling thread's `key` from call to call, grown on
/// demand: its contents are whatever the last user left (zeroing a fresh one each call cost as
/// much as a pass over the data). A call nested in one on the same thread, as rayon's work
/// stealing could make it, gets a fresh buffer.
pub(super) fn with_kept<R>(
    key: &'static LocalKey<RefCell<Vec<f32>>>,
    len: usize,
    f: impl FnOnce(&mut [f32]) -> R,
) -> R {
    key.with(|b| match b.try_borrow_mut() {
        Ok(mut b) => {
            if b.len() < len {
                b.resize(len, 0.0);
            }
            f(&mut b[..len])
        }
        Err(_) => f(&mut vec![0f32; len]),
    })
}

/// A pointer into one output buffer whose disjoint parts parallel tasks write (each write
/// says which part is its task's alone).
#[derive(Clone, Copy)]
pub(super) struct SyncPtr(pub *mut f32);
// SAFETY: used only to write disjoint regions from different tasks.
unsafe impl Send for SyncPtr {}
unsafe impl Sync for SyncPtr {}

impl SyncPtr {
    /// The pointer `count` floats further. A task's closure reaches the buffer through this
    /// method, so it captures the whole `SyncPtr`: naming the field would capture the bare
    /// pointer, which is not `Send`.
    ///
    /// # Safety
    /// As [`pointer::add`]: the result stays inside the buffer.
    pub unsafe fn add(self, count: usize) -> *mut f32 {
        // SAFETY: the caller keeps the offset inside the buffer.
        unsafe { self.0.add(count) }
    }
}
