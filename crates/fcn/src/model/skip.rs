//! The thesis encoder with FCN skip connections (Long et al. 2015, FCN-8s extended to 4s):
//! class scores from 1/16, 1/8 and 1/4 resolution are fused by 2× learned upsampling, then
//! one 4× transposed convolution returns to full size. The thesis (§6.1.1) suggests skip layers
//! against the confusion of neighbouring parts.

use candle_core::Tensor;
use candle_nn::VarBuilder;
use dataset::NUM_CLASSES;

use crate::error::Result;
use crate::model::conv::Conv;
use crate::model::deconv::Deconv;
use crate::model::encoder::{Encoder, STAGES};

/// Weights: `enc.*`, `score16`, `score8`, `score4`, `up16`, `up8`, `up4`.
#[derive(Debug, Clone)]
pub struct Skip {
    enc: Encoder,
    score16: Conv,
    score8: Conv,
    score4: Conv,
    up16: Deconv,
    up8: Deconv,
    up4: Deconv,
}

impl Skip {
    pub fn new(vb: VarBuilder) -> Result<Self> {
        let n = NUM_CLASSES;
        Ok(Self {
            enc: Encoder::new(vb.pp("enc"))?,
            score16: Conv::new(vb.pp("score16"), STAGES[3], n, 1)?,
            score8: Conv::new(vb.pp("score8"), STAGES[2], n, 1)?,
            score4: Conv::new(vb.pp("score4"), STAGES[1], n, 1)?,
            up16: Deconv::upsample(vb.pp("up16"), n, n, 2)?,
            up8: Deconv::upsample(vb.pp("up8"), n, n, 2)?,
            up4: Deconv::upsample(vb.pp("up4"), n, n, 4)?,
        })
    }

    /// [n, 1, h, w] (multiples of 16) -> class scores [n, 13, h, w].
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let f = self.enc.forward(x)?;
        let s8 =
            (self.up16.forward(&self.score16.forward(&f[3])?)? + self.score8.forward(&f[2])?)?;
        let s4 = (self.up8.forward(&s8)? + self.score4.forward(&f[1])?)?;
        self.up4.forward(&s4)
    }
}
