//! The networks: [`Arch::Thesis`] (the thesis' plain FCN) and [`Arch::Skip`] (with skip
//! connections), behind one [`Model`] that takes any image size.

pub mod conv;
pub mod deconv;
pub mod encoder;
pub mod init;
pub mod skip;
pub mod thesis;

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Total downsampling of the encoder; inputs are zero-padded (= background) to a multiple of it.
pub const STRIDE: usize = 16;

/// Which network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Arch {
    /// Figure 4.1: 3×3 convs 32,32 | 64,64 | 128,128 | 256,256, 1×1 classifier, one 16× deconv.
    #[default]
    Thesis,
    /// The same encoder with FCN-style skip connections from 1/8 and 1/4 resolution.
    Skip,
}

impl Arch {
    pub fn as_str(self) -> &'static str {
        match self {
            Arch::Thesis => "thesis",
            Arch::Skip => "skip",
        }
    }
}

impl std::str::FromStr for Arch {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "thesis" => Ok(Self::Thesis),
            "skip" => Ok(Self::Skip),
            _ => Err(format!("unknown architecture '{s}' (thesis, skip)")),
        }
    }
}

impl std::fmt::Display for Arch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[derive(Debug, Clone)]
enum Net {
    Thesis(thesis::Thesis),
    Skip(skip::Skip),
}

/// A network with its variables.
pub struct Model {
    pub arch: Arch,
    pub varmap: VarMap,
    net: Net,
    device: Device,
}

impl Model {
    /// Builds `arch` on `device` with weights initialised from `seed` (see [`init`]).
    pub fn new(arch: Arch, device: &Device, seed: u64) -> Result<Self> {
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, device);
        let net = match arch {
            Arch::Thesis => Net::Thesis(thesis::Thesis::new(vb)?),
            Arch::Skip => Net::Skip(skip::Skip::new(vb)?),
        };
        init::initialise(&varmap, seed)?;
        Ok(Self {
            arch,
            varmap,
            net,
            device: device.clone(),
        })
    }

    /// Loads weights saved with [`Model::save`]; fails naming the file if any are missing.
    pub fn load(arch: Arch, device: &Device, path: &std::path::Path) -> Result<Self> {
        // Read whole rather than mapped: a file cut or replaced while mapped would fault
        // (SIGBUS), and the buffer is the file's own size, whatever its header claims.
        let bytes = std::fs::read(path).map_err(Error::io(path))?;
        Self::from_safetensors(arch, device, &bytes, path)
    }

    /// Loads weights held in memory (a safetensors file's bytes); `what` names them in errors.
    pub fn load_bytes(arch: Arch, device: &Device, bytes: &[u8], what: &str) -> Result<Self> {
        Self::from_safetensors(arch, device, bytes, std::path::Path::new(what))
    }

    /// `arch` with the weights of the safetensors `bytes` (of `path`). The safetensors parser
    /// checks every tensor's shape × dtype against its offsets and the offsets against the
    /// bytes, so a header cannot claim more than the file holds; each tensor's dtype and shape
    /// is then checked against the network's before anything is copied for it.
    fn from_safetensors(
        arch: Arch,
        device: &Device,
        bytes: &[u8],
        path: &std::path::Path,
    ) -> Result<Self> {
        use candle_core::safetensors::Load;
        use safetensors::SafeTensorError as E;
        let bad = |why: String| Error::Checkpoint {
            path: path.into(),
            why,
        };
        let file = safetensors::SafeTensors::deserialize(bytes).map_err(|e| {
            bad(match e {
                E::HeaderTooSmall | E::InvalidHeaderLength | E::MetadataIncompleteBuffer => {
                    format!(
                        "truncated or not a safetensors file ({} bytes; {e})",
                        bytes.len()
                    )
                }
                E::TensorInvalidInfo | E::InvalidOffset(_) | E::ValidationOverflow => format!(
                    "its header claims tensors its {} bytes do not hold ({e})",
                    bytes.len()
                ),
                e => format!("not a safetensors file: {e}"),
            })
        })?;
        let m = Self::new(arch, device, 0)?;
        let vars = m.varmap.data().lock().expect("no other user of the varmap");
        for (name, var) in vars.iter() {
            let view = file
                .tensor(name)
                .map_err(|_| bad(format!("no tensor '{name}' for a '{arch}' network")))?;
            let (dtype, shape) = (view.dtype(), view.shape());
            if dtype != safetensors::Dtype::F32 || shape != var.dims() {
                return Err(bad(format!(
                    "tensor '{name}' is {dtype:?} {shape:?}; a '{arch}' network's is F32 {:?}",
                    var.dims()
                )));
            }
            view.load(device)
                .and_then(|t| var.set(&t))
                .map_err(|e| bad(format!("tensor '{name}': {e}")))?;
        }
        drop(vars);
        Ok(m)
    }

    /// Writes the weights as safetensors at `path` (a checkpoint's staged file:
    /// [`crate::checkpoint::Checkpoint::save_with`] puts it in place).
    pub fn save(&self, path: &std::path::Path) -> Result<()> {
        let vars = self
            .varmap
            .data()
            .lock()
            .expect("no other user of the varmap");
        crate::checkpoint::write_safetensors(path, vars.iter().map(|(k, v)| (k, v.as_tensor())))
    }

    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Number of trainable parameters.
    pub fn parameters(&self) -> usize {
        self.varmap.all_vars().iter().map(|v| v.elem_count()).sum()
    }

    /// Normalised depth [n, 1, h, w] (any h, w) -> class scores [n, 13, h, w] (before softmax).
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let (_, _, h, w) = x.dims4()?;
        let (ph, pw) = (
            h.next_multiple_of(STRIDE) - h,
            w.next_multiple_of(STRIDE) - w,
        );
        let xp = if ph + pw > 0 {
            x.pad_with_zeros(2, 0, ph)?.pad_with_zeros(3, 0, pw)?
        } else {
            x.clone()
        };
        let y = match &self.net {
            Net::Thesis(n) => n.forward(&xp)?,
            Net::Skip(n) => n.forward(&xp)?,
        };
        Ok(if ph + pw > 0 {
            y.narrow(2, 0, h)?.narrow(3, 0, w)?
        } else {
            y
        })
    }

    /// Per-pixel log-probabilities [n, 13, h, w].
    pub fn log_probs(&self, x: &Tensor) -> Result<Tensor> {
        Ok(candle_nn::ops::log_softmax(&self.forward(x)?, 1)?)
    }
}

/// Multiply-accumulates of one forward pass at `w`×`h` (after padding to multiples of 16).
pub fn macs(arch: Arch, w: usize, h: usize) -> u64 {
    let (w, h) = (
        w.next_multiple_of(STRIDE) as u64,
        h.next_multiple_of(STRIDE) as u64,
    );
    let n = dataset::NUM_CLASSES as u64;
    let mut total = 0u64;
    let mut c_in = 1u64;
    let mut px = w * h;
    let mut feats = Vec::new();
    for &c in &encoder::STAGES {
        let c = c as u64;
        total += px * 9 * (c_in * c + c * c);
        px /= 4;
        feats.push((px, c));
        c_in = c;
    }
    let (p16, c16) = feats[3];
    total += p16 * c16 * n;
    match arch {
        Arch::Thesis => total += p16 * n * n * 32 * 32,
        Arch::Skip => {
            total += feats[2].0 * feats[2].1 * n + feats[1].0 * feats[1].1 * n;
            total += p16 * n * n * 16 + feats[2].0 * n * n * 16 + feats[1].0 * n * n * 64;
        }
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_net_has_the_documented_size_and_shapes() {
        let dev = Device::Cpu;
        let m = Model::new(Arch::Thesis, &dev, 1).unwrap();
        assert_eq!(m.parameters(), 1_348_090);
        let g = macs(Arch::Thesis, 160, 128) as f64 / 1e9;
        assert!((g - 1.0).abs() < 0.1, "{g} GMAC");
        for (w, h) in [(640, 480), (160, 120), (40, 30), (20, 15)] {
            let x = Tensor::zeros((1, 1, h, w), DType::F32, &dev).unwrap();
            assert_eq!(m.log_probs(&x).unwrap().dims(), &[1, 13, h, w], "{w}×{h}");
        }
    }

    #[test]
    fn skip_net_gives_full_resolution_scores() {
        let dev = Device::Cpu;
        let m = Model::new(Arch::Skip, &dev, 1).unwrap();
        let x = Tensor::ones((2, 1, 30, 40), DType::F32, &dev).unwrap();
        assert_eq!(m.forward(&x).unwrap().dims(), &[2, 13, 30, 40]);
    }

    #[test]
    fn same_seed_same_weights() {
        let dev = Device::Cpu;
        let (a, b) = (
            Model::new(Arch::Thesis, &dev, 3).unwrap(),
            Model::new(Arch::Thesis, &dev, 3).unwrap(),
        );
        let x = Tensor::rand(0f32, 2.0, (1, 1, 32, 48), &dev).unwrap();
        let (ya, yb) = (a.forward(&x).unwrap(), b.forward(&x).unwrap());
        assert_eq!(
            ya.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            yb.flatten_all().unwrap().to_vec1::<f32>().unwrap()
        );
    }
}
