//! Checkpoint directory: `model.safetensors` (the VarMap), `config.json` ([`ModelConfig`]: arch,
//! classes, normalisation, scale, training settings and history) and `optimiser.safetensors`.

use std::path::{Path, PathBuf};

use candle_core::Device;

use crate::config::ModelConfig;
use crate::error::{Error, Result};
use crate::model::{Arch, Model};

/// Value of [`ModelConfig::format`].
pub const FORMAT: &str = "fcn-checkpoint-1";
pub const CONFIG: &str = "config.json";
pub const WEIGHTS: &str = "model.safetensors";
pub const OPTIMISER: &str = "optimiser.safetensors";

/// A loaded checkpoint: its config and the network.
pub struct Checkpoint {
    pub dir: PathBuf,
    pub config: ModelConfig,
    pub model: Model,
}

/// The model shipped in `assets/models/` and embedded in every binary: what `fcn predict` uses
/// when no `--model` is given. How it was trained: `assets/models/room-skip/README.md`.
pub const SHIPPED: &str = "room-skip";
static SHIPPED_CONFIG: &str = include_str!("../../../assets/models/room-skip/config.json");
static SHIPPED_WEIGHTS: &[u8] =
    include_bytes!("../../../assets/models/room-skip/model.safetensors");

/// Reads and validates `dir/config.json`.
pub fn read_config(dir: &Path) -> Result<ModelConfig> {
    let path = dir.join(CONFIG);
    if !path.exists() {
        return Err(Error::Checkpoint {
            path,
            why: "no such file (not a model directory written by `fcn train`?)".into(),
        });
    }
    let text = std::fs::read_to_string(&path).map_err(Error::io(&path))?;
    parse_config(&text, &path)
}

fn parse_config(text: &str, path: &Path) -> Result<ModelConfig> {
    let path = path.to_path_buf();
    let config: ModelConfig = serde_json::from_str(text).map_err(|e| Error::Checkpoint {
        path: path.clone(),
        why: format!("not a checkpoint config: {e}"),
    })?;
    if config.format != FORMAT {
        return Err(Error::Checkpoint {
            path,
            why: format!("format '{}', this build reads '{FORMAT}'", config.format),
        });
    }
    let names: Vec<String> = dataset::CLASSES
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    if config.classes != names {
        return Err(Error::Checkpoint {
            path,
            why: format!(
                "trained for classes {:?}, this build has {:?}",
                config.classes, names
            ),
        });
    }
    Ok(config)
}

impl Checkpoint {
    /// The shipped model ([`SHIPPED`]), from the bytes embedded in the binary.
    pub fn shipped(device: &Device) -> Result<Self> {
        let name = format!("assets/models/{SHIPPED} (embedded)");
        let config = parse_config(SHIPPED_CONFIG, Path::new(&name))?;
        let model = Model::load_bytes(config.arch, device, SHIPPED_WEIGHTS, &name)?;
        Ok(Self {
            dir: name.into(),
            config,
            model,
        })
    }

    /// `dir`, or the shipped model when `None`.
    pub fn load_or_shipped(dir: Option<&Path>, device: &Device) -> Result<Self> {
        match dir {
            Some(d) => Self::load(d, device),
            None => Self::shipped(device),
        }
    }

    /// Loads `dir`; the architecture comes from its config.
    pub fn load(dir: &Path, device: &Device) -> Result<Self> {
        let config = read_config(dir)?;
        let weights = dir.join(WEIGHTS);
        if !weights.exists() {
            return Err(Error::Checkpoint {
                path: weights,
                why: "no such file".into(),
            });
        }
        let model = Model::load(config.arch, device, &weights)?;
        Ok(Self {
            dir: dir.into(),
            config,
            model,
        })
    }

    /// Loads `dir`, refusing a checkpoint of another architecture than `arch`.
    pub fn load_arch(dir: &Path, device: &Device, arch: Arch) -> Result<Self> {
        let config = read_config(dir)?;
        if config.arch != arch {
            return Err(Error::ArchMismatch {
                path: dir.join(CONFIG),
                found: config.arch.to_string(),
                expected: arch.to_string(),
            });
        }
        Self::load(dir, device)
    }

    /// Writes weights and config into `dir` (created if needed).
    pub fn save(dir: &Path, config: &ModelConfig, model: &Model) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(Error::io(dir))?;
        model.save(&dir.join(WEIGHTS))?;
        let path = dir.join(CONFIG);
        std::fs::write(&path, serde_json::to_string_pretty(config).unwrap())
            .map_err(Error::io(&path))?;
        Ok(())
    }
}
