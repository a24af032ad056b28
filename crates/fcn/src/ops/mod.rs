//! The network's hot operations behind one interface: candle's kernels everywhere, or (on CPU,
//! when enabled) the faster custom ops of this module.

use candle_core::{Module, Tensor};

use crate::error::Result;

/// 2-D convolution, stride 1, zero padding `padding`, plus a per-channel bias.
/// `x`: [n, c_in, h, w], `w`: [c_out, c_in, k, k], `b`: [c_out] -> [n, c_out, h', w'].
pub fn conv2d(x: &Tensor, w: &Tensor, b: &Tensor, padding: usize) -> Result<Tensor> {
    let y = x.conv2d(w, padding, 1, 1, 1)?;
    Ok(y.broadcast_add(&b.reshape((1, b.dim(0)?, 1, 1))?)?)
}

/// 2×2 max pooling, stride 2 (odd trailing rows/columns are dropped).
pub fn max_pool2(x: &Tensor) -> Result<Tensor> {
    Ok(x.max_pool2d(2)?)
}

/// ReLU.
pub fn relu(x: &Tensor) -> Result<Tensor> {
    Ok(candle_nn::Activation::Relu.forward(x)?)
}
