//! The thesis network (§4.1, Figure 4.1): encoder, a 1×1 classifier to 13 classes at 1/16
//! resolution, and ONE 16× transposed convolution (kernel 32, stride 16) back to full size.
//!
//! 1,348,090 parameters; 0.99 GMAC per 160×120 forward.

use candle_core::Tensor;
use candle_nn::VarBuilder;
use dataset::NUM_CLASSES;

use crate::error::Result;
use crate::model::conv::Conv;
use crate::model::deconv::Deconv;
use crate::model::encoder::{Encoder, STAGES};

/// Weights: `enc.s{0..3}.c{0,1}`, `score`, `up`.
#[derive(Debug, Clone)]
pub struct Thesis {
    enc: Encoder,
    score: Conv,
    up: Deconv,
}

impl Thesis {
    pub fn new(vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            enc: Encoder::new(vb.pp("enc"))?,
            score: Conv::new(vb.pp("score"), STAGES[3], NUM_CLASSES, 1)?,
            up: Deconv::upsample(vb.pp("up"), NUM_CLASSES, NUM_CLASSES, 16)?,
        })
    }

    /// [n, 1, h, w] (multiples of 16) -> class scores [n, 13, h, w].
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let f = self.enc.forward(x)?;
        self.up.forward(&self.score.forward(&f[3])?)
    }
}
