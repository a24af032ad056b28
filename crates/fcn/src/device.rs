//! The one place that turns `--device cpu|cuda` into a candle device; CUDA only with the `cuda` feature.

use candle_core::Device;

use crate::error::{Error, Result};

/// Where the network runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DeviceKind {
    #[default]
    Cpu,
    Cuda,
}

impl std::str::FromStr for DeviceKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "cpu" => Ok(Self::Cpu),
            "cuda" | "gpu" => Ok(Self::Cuda),
            _ => Err(format!("unknown device '{s}' (cpu, cuda)")),
        }
    }
}

/// Opens the device; `Cuda` fails with [`Error::CudaUnavailable`] in a build without the feature.
pub fn device(kind: DeviceKind) -> Result<Device> {
    match kind {
        DeviceKind::Cpu => Ok(Device::Cpu),
        DeviceKind::Cuda => cuda(),
    }
}

#[cfg(feature = "cuda")]
fn cuda() -> Result<Device> {
    Ok(Device::new_cuda(0)?)
}

#[cfg(not(feature = "cuda"))]
fn cuda() -> Result<Device> {
    Err(Error::CudaUnavailable)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_always_works_and_cuda_needs_the_feature() {
        assert!(device(DeviceKind::Cpu).unwrap().is_cpu());
        let r = device("cuda".parse().unwrap());
        if cfg!(feature = "cuda") {
            // With the feature, success depends on the machine having a GPU.
        } else {
            assert!(matches!(r, Err(Error::CudaUnavailable)));
            assert!(r.unwrap_err().to_string().contains("--features cuda"));
        }
    }
}
