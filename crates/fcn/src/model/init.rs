//! Seeded weight initialisation, applied after the layers are built.
//!
//! * 3×3 and 1×1 convolutions: He (Kaiming) normal, `std = sqrt(2 / fan_in)` (He et al. 2015).
//!   The Torch7 default (uniform ±1/sqrt(fan_in)) leaves this plain 10-layer ReLU net stuck on
//!   "all background"; He init keeps activations at unit scale through the depth.
//! * Transposed convolutions (`up*`): bilinear interpolation per class, zero across classes
//!   (Long et al. 2015), so the untrained net already upsamples sensibly.
//! * Biases: zero.
//!
//! candle's CPU random generator cannot be seeded, so values come from a ChaCha8 stream seeded
//! with the run's seed and consumed in sorted variable-name order: the same seed gives the same
//! network on every device.

use candle_core::Tensor;
use candle_nn::VarMap;
use rand::{Rng, SeedableRng};

use crate::error::Result;

/// Bilinear upsampling kernel of size `k` (FCN's `upsample_filt`).
pub fn bilinear(k: usize) -> Vec<f32> {
    let factor = k.div_ceil(2) as f32;
    let centre = if k % 2 == 1 {
        factor - 1.0
    } else {
        factor - 0.5
    };
    let mut v = Vec::with_capacity(k * k);
    for r in 0..k {
        for c in 0..k {
            let fr = 1.0 - (r as f32 - centre).abs() / factor;
            let fc = 1.0 - (c as f32 - centre).abs() / factor;
            v.push(fr * fc);
        }
    }
    v
}

fn normal(rng: &mut impl Rng) -> f32 {
    // Box-Muller; u1 in (0, 1].
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// Fills every variable of `vm` from `seed` (rules in the module doc).
pub fn initialise(vm: &VarMap, seed: u64) -> Result<()> {
    let data = vm.data().lock().unwrap();
    let mut names: Vec<&String> = data.keys().collect();
    names.sort();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    for name in names {
        let var = &data[name];
        let dims = var.dims().to_vec();
        let n: usize = dims.iter().product();
        let is_up = name
            .rsplit('.')
            .nth(1)
            .is_some_and(|layer| layer.starts_with("up"));
        let values: Vec<f32> = if name.ends_with(".bias") {
            vec![0.0; n]
        } else if is_up {
            let (ci, co, k) = (dims[0], dims[1], dims[2]);
            let f = bilinear(k);
            let mut v = vec![0.0; n];
            for i in 0..ci.min(co) {
                v[(i * co + i) * k * k..(i * co + i + 1) * k * k].copy_from_slice(&f);
            }
            v
        } else {
            let fan_in: usize = dims[1..].iter().product();
            let std = (2.0 / fan_in as f32).sqrt();
            (0..n).map(|_| std * normal(&mut rng)).collect()
        };
        var.set(&Tensor::from_vec(values, dims, var.device())?)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_kernel_of_a_16x_upsampler_peaks_in_the_middle() {
        let f = bilinear(32);
        assert_eq!(f.len(), 1024);
        // Rows 15 and 16 straddle the centre 15.5: weight (1 - 0.5/16)^2.
        let expect = (1.0f32 - 0.5 / 16.0).powi(2);
        assert!((f[15 * 32 + 15] - expect).abs() < 1e-6 && (f[16 * 32 + 16] - expect).abs() < 1e-6);
        assert!(f[0] < 0.002);
    }
}
