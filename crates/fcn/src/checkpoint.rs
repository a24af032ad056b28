//! Checkpoint directory: `model.safetensors` (the VarMap), `config.json` ([`ModelConfig`]: arch,
//! classes, normalisation, scale, training settings and history) and `optimiser.safetensors`.
//!
//! The three belong together: `--resume` takes the epoch count from the config, the weights
//! and the optimiser's moments from their files. So they are replaced as one
//! ([`dataset::atomic::Group`]): written under temporary names, then put in place through a
//! commit journal. A run killed at any instant of a save leaves the last whole checkpoint (the
//! old one, or the new one once its journal was written), and every read finishes an
//! interrupted commit first ([`read_config`]).

use std::path::{Path, PathBuf};

use candle_core::Device;

use crate::config::ModelConfig;
use crate::error::{Error, Result};
use crate::model::{Arch, Model};
use crate::optim::State;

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

/// Writes `tensors` as a safetensors file at `path`, in one write of bytes serialised in
/// memory. (The safetensors crate's own file writer goes through a temporary of its own,
/// `.tmpXXXXXX`, which a killed run leaves behind; the checkpoint's staging does that job.)
pub(crate) fn write_safetensors<'a>(
    path: &Path,
    tensors: impl IntoIterator<Item = (&'a String, &'a candle_core::Tensor)>,
) -> Result<()> {
    let bytes = safetensors::tensor::serialize(tensors, None).map_err(|e| Error::Checkpoint {
        path: path.into(),
        why: format!("cannot serialise the tensors: {e}"),
    })?;
    std::fs::write(path, bytes).map_err(Error::io(path))
}

/// The journal label of a checkpoint's commit (`.checkpoint.commit`).
const GROUP: &str = "checkpoint";

/// Finishes a checkpoint save that a killed run left after its commit point, so `dir` holds
/// one whole checkpoint; a no-op (no write) otherwise.
fn recover(dir: &Path) -> Result<()> {
    dataset::atomic::recover(dir, GROUP).map_err(|e| Error::Checkpoint {
        path: dir.into(),
        why: format!("cannot finish the checkpoint an interrupted run was saving: {e}"),
    })?;
    Ok(())
}

/// Reads and validates `dir/config.json`, after finishing a save a killed run left half done.
pub fn read_config(dir: &Path) -> Result<ModelConfig> {
    recover(dir)?;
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

/// The shipped model's config ([`SHIPPED`]), without loading its weights.
pub fn shipped_config() -> Result<ModelConfig> {
    let name = format!("assets/models/{SHIPPED} (embedded)");
    parse_config(SHIPPED_CONFIG, Path::new(&name))
}

impl Checkpoint {
    /// The shipped model ([`SHIPPED`]), from the bytes embedded in the binary.
    pub fn shipped(device: &Device) -> Result<Self> {
        let name = format!("assets/models/{SHIPPED} (embedded)");
        let config = shipped_config()?;
        let model = Model::load_bytes(config.arch, device, SHIPPED_WEIGHTS, &name)?;
        Ok(Self {
            dir: name.into(),
            config,
            model,
        })
    }

    /// An untrained `arch` network (weights initialised from `seed`, [`Model::new`]) with the
    /// shipped model's input preparation: for checking what handles any weights (an export).
    pub fn untrained(arch: Arch, seed: u64, device: &Device) -> Result<Self> {
        let mut config = shipped_config()?;
        config.arch = arch;
        let model = Model::new(arch, device, seed)?;
        config.parameters = model.parameters();
        config.history.clear();
        config.epochs_done = 0;
        config.steps_done = 0;
        Ok(Self {
            dir: format!("untrained {arch} (seed {seed})").into(),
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

    /// Writes weights and config into `dir` (created if needed), as one; an optimiser state
    /// there, which belonged to the weights replaced, goes with the commit.
    pub fn save(dir: &Path, config: &ModelConfig, model: &Model) -> Result<()> {
        Self::save_with(dir, config, model, None)
    }

    /// Writes weights, config and, when given, the optimiser's state into `dir` (created if
    /// needed), as one (see the module); without a state, one left there is removed.
    pub fn save_with(
        dir: &Path,
        config: &ModelConfig,
        model: &Model,
        optimiser: Option<&State>,
    ) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(Error::io(dir))?;
        // A journal left by a killed save is finished before a new one is written, and the
        // temporaries of saves killed before their commit point are cleared.
        recover(dir)?;
        dataset::atomic::remove_stale(dir).map_err(Error::io(dir))?;
        let mut group = dataset::atomic::Group::new(dir, GROUP);
        model.save(group.stage(WEIGHTS))?;
        match optimiser {
            Some(o) => o.save(group.stage(OPTIMISER))?,
            None => group.remove(OPTIMISER),
        }
        let json = serde_json::to_string_pretty(config).expect("a config serialises");
        let path = group.stage(CONFIG).to_path_buf();
        std::fs::write(&path, json).map_err(Error::io(dir.join(CONFIG)))?;
        group.commit().map_err(|e| Error::Checkpoint {
            path: dir.into(),
            why: format!("cannot put the new checkpoint in place: {e}"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Tensor;
    use std::collections::HashMap;

    /// A checkpoint folder of the shipped config and `weights` as its model.safetensors.
    fn with_weights(weights: &[u8]) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(CONFIG), SHIPPED_CONFIG).unwrap();
        std::fs::write(dir.path().join(WEIGHTS), weights).unwrap();
        dir
    }

    /// The error of loading `weights` as the shipped model, from a file and from memory.
    fn refusals(weights: &[u8]) -> [(PathBuf, String); 2] {
        let dir = with_weights(weights);
        let of = |r: Result<Checkpoint>| match r {
            Err(Error::Checkpoint { path, why }) => (path, why),
            Err(e) => panic!("not a checkpoint error: {e:?}"),
            Ok(_) => panic!("loaded"),
        };
        let arch = parse_config(SHIPPED_CONFIG, Path::new(CONFIG))
            .unwrap()
            .arch;
        let from_memory =
            Model::load_bytes(arch, &Device::Cpu, weights, "embedded").map(|model| Checkpoint {
                dir: PathBuf::new(),
                config: read_config(dir.path()).unwrap(),
                model,
            });
        [
            of(Checkpoint::load(dir.path(), &Device::Cpu)),
            of(from_memory),
        ]
    }

    fn shipped_tensors() -> HashMap<String, Tensor> {
        candle_core::safetensors::load_buffer(SHIPPED_WEIGHTS, &Device::Cpu).unwrap()
    }

    fn serialised(t: &HashMap<String, Tensor>) -> Vec<u8> {
        safetensors::tensor::serialize(t.iter(), None).unwrap()
    }

    /// Each refusal names its file (the checkpoint's weights, or the embedded bytes' name)
    /// and says `why`.
    fn assert_refused(weights: &[u8], why: &[&str]) {
        let [(file, file_why), (mem, mem_why)] = refusals(weights);
        assert!(file.ends_with(WEIGHTS), "{}", file.display());
        assert_eq!(mem, Path::new("embedded"));
        for e in [file_why, mem_why] {
            assert!(why.iter().all(|w| e.contains(w)), "{e}");
        }
    }

    #[test]
    fn a_truncated_weights_file_is_a_checkpoint_error_naming_it() {
        let n = SHIPPED_WEIGHTS.len();
        for cut in [n / 2, n - 1, 100, 4] {
            assert_refused(
                &SHIPPED_WEIGHTS[..cut],
                &[
                    "truncated or not a safetensors file",
                    &format!("({cut} bytes"),
                ],
            );
        }
    }

    #[test]
    fn a_header_claiming_tensors_beyond_the_file_is_refused() {
        // 10^15 f32 (4 PB) claimed over 16 bytes of data, and a shape whose product overflows.
        for shape in ["[1000000,1000000,1000]", "[4294967296,4294967296,16]"] {
            let header =
                format!(r#"{{"x":{{"dtype":"F32","shape":{shape},"data_offsets":[0,16]}}}}"#);
            let mut bytes = (header.len() as u64).to_le_bytes().to_vec();
            bytes.extend(header.as_bytes());
            bytes.extend([0u8; 16]);
            assert_refused(
                &bytes,
                &["its header claims tensors its", "bytes do not hold"],
            );
        }
        // A header length beyond the file, and one beyond the parser's 100 MB bound.
        for (len, why) in [
            (1u64 << 20, "truncated or not a safetensors file"),
            (1 << 40, "header too large"),
        ] {
            let mut bytes = len.to_le_bytes().to_vec();
            bytes.extend(b"{}");
            assert_refused(&bytes, &[why]);
        }
    }

    #[test]
    fn weights_of_another_shape_dtype_or_missing_are_named() {
        let shipped = shipped_tensors();
        let (name, first) = shipped.iter().find(|(_, v)| v.rank() == 4).unwrap();
        let mut dims = first.dims().to_vec();
        let want = format!("a 'skip' network's is F32 {dims:?}");
        dims[0] += 1;
        let mut t = shipped.clone();
        t.insert(
            name.clone(),
            Tensor::zeros(dims.clone(), first.dtype(), &Device::Cpu).unwrap(),
        );
        let is = format!("tensor '{name}' is F32 {dims:?}");
        assert_refused(&serialised(&t), &[&is, &want]);
        let mut t = shipped.clone();
        t.insert(
            name.clone(),
            first.to_dtype(candle_core::DType::F16).unwrap(),
        );
        let is = format!("tensor '{name}' is F16 {:?}", first.dims());
        assert_refused(&serialised(&t), &[&is, &want]);
        let mut t = shipped.clone();
        t.remove(name);
        assert_refused(
            &serialised(&t),
            &[&format!("no tensor '{name}' for a 'skip' network")],
        );
        // And the shipped weights, serialised again, load.
        let dir = with_weights(&serialised(&shipped));
        Checkpoint::load(dir.path(), &Device::Cpu).unwrap();
    }
}
