//! A k×k convolution layer with bias ("same" zero padding for odd k).

use candle_core::Tensor;
use candle_nn::{Init, VarBuilder};

use crate::error::Result;
use crate::ops;

/// `weight` [c_out, c_in, k, k], `bias` [c_out]; input [n, c_in, h, w] -> [n, c_out, h, w].
#[derive(Debug, Clone)]
pub struct Conv {
    weight: Tensor,
    bias: Tensor,
    padding: usize,
}

impl Conv {
    /// Weights are created zero; [`crate::model::init`] fills them from the seed.
    pub fn new(vb: VarBuilder, c_in: usize, c_out: usize, k: usize) -> Result<Self> {
        let weight = vb.get_with_hints((c_out, c_in, k, k), "weight", Init::Const(0.0))?;
        let bias = vb.get_with_hints(c_out, "bias", Init::Const(0.0))?;
        Ok(Self {
            weight,
            bias,
            padding: k / 2,
        })
    }

    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        ops::conv2d(x, &self.weight, &self.bias, self.padding)
    }

    /// Convolution followed by ReLU.
    pub fn forward_relu(&self, x: &Tensor) -> Result<Tensor> {
        ops::conv2d_relu(x, &self.weight, &self.bias, self.padding)
    }

    /// Convolution, ReLU, then a 2×2 max pool (whose backward applies the ReLU's mask).
    pub fn forward_relu_pool2(&self, x: &Tensor) -> Result<Tensor> {
        ops::conv2d_relu_pool2(x, &self.weight, &self.bias, self.padding)
    }
}
