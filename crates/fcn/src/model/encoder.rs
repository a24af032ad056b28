//! The thesis' encoder (Figure 4.1): pairs of 3×3 conv + ReLU, each pair followed by a 2×2 max
//! pool, feature planes doubling as resolution halves (32, 64, 128, 256).

use candle_core::Tensor;
use candle_nn::VarBuilder;

use crate::error::Result;
use crate::model::conv::Conv;

/// Feature planes of each stage.
pub const STAGES: [usize; 4] = [32, 64, 128, 256];

/// Four stages; stage `i` is named `s{i}` with convs `c0`, `c1`.
#[derive(Debug, Clone)]
pub struct Encoder {
    stages: Vec<[Conv; 2]>,
}

impl Encoder {
    pub fn new(vb: VarBuilder) -> Result<Self> {
        let mut c_in = 1;
        let mut stages = Vec::new();
        for (i, &c) in STAGES.iter().enumerate() {
            let vs = vb.pp(format!("s{i}"));
            stages.push([
                Conv::new(vs.pp("c0"), c_in, c, 3)?,
                Conv::new(vs.pp("c1"), c, c, 3)?,
            ]);
            c_in = c;
        }
        Ok(Self { stages })
    }

    /// [n, 1, h, w] (h, w multiples of 16) -> the pooled output of every stage, at h/2 .. h/16.
    pub fn forward(&self, x: &Tensor) -> Result<Vec<Tensor>> {
        let mut x = x.clone();
        let mut out = Vec::with_capacity(self.stages.len());
        for [a, b] in &self.stages {
            x = b.forward_relu_pool2(&a.forward_relu(&x)?)?;
            out.push(x.clone());
        }
        Ok(out)
    }
}
