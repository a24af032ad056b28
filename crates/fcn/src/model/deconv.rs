//! Transposed convolution ("deconvolution", Long et al. 2015) that upsamples by its stride.

use candle_core::Tensor;
use candle_nn::{Init, VarBuilder};

use crate::error::Result;
use crate::ops;

/// `weight` [c_in, c_out, k, k], `bias` [c_out]. With `k = 2s` and padding `s/2` the output is
/// exactly `s` times the input: [n, c_in, h, w] -> [n, c_out, s·h, s·w]. Initialised bilinear.
#[derive(Debug, Clone)]
pub struct Deconv {
    weight: Tensor,
    bias: Tensor,
    stride: usize,
    padding: usize,
}

impl Deconv {
    /// An `s`× upsampler: kernel `2s`, stride `s`, padding `s/2`.
    pub fn upsample(vb: VarBuilder, c_in: usize, c_out: usize, s: usize) -> Result<Self> {
        let k = 2 * s;
        let weight = vb.get_with_hints((c_in, c_out, k, k), "weight", Init::Const(0.0))?;
        let bias = vb.get_with_hints(c_out, "bias", Init::Const(0.0))?;
        Ok(Self {
            weight,
            bias,
            stride: s,
            padding: s / 2,
        })
    }

    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        ops::conv_transpose2d(x, &self.weight, &self.bias, self.padding, self.stride)
    }
}
