//! The checkpoint directory: `config.json`, `model.safetensors` (or a sharded
//! `model.safetensors.index.json`), `tokenizer.json`, `stats.json`.
//!
//! Loading goes through [`CheckedTensors`], a VarBuilder backend that turns a missing or
//! mis-shaped tensor into an error naming the tensor, the expected and the found shape, and
//! converts bf16/f16 checkpoints to f32. A random-init checkpoint is made by building the
//! policy over [`SeededInit`], which draws every tensor from a generator seeded by
//! (seed, tensor name), so the values do not depend on construction order.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use candle_core::{DType, Device, Shape, Tensor};
use candle_nn::{Init, VarBuilder};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal, Uniform};

use crate::model::action_head::{ActionHead, MomentProjector};
use crate::model::backbone::Backbone;
use crate::model::config::PolicyConfig;
use crate::model::memory::MemoryModule;
use crate::model::preprocess::Stats;
use crate::model::tokenizer::InstructionTokenizer;

pub const CONFIG_FILE: &str = "config.json";
pub const WEIGHTS_FILE: &str = "model.safetensors";
pub const WEIGHTS_INDEX_FILE: &str = "model.safetensors.index.json";
pub const TOKENIZER_FILE: &str = "tokenizer.json";
pub const STATS_FILE: &str = "stats.json";

/// The name the built-in model's files are reported under in errors and metadata.
pub const BUILTIN_NAME: &str = "<built-in hamlet-tiny>";

/// The files of the built-in default model (see [`Checkpoint::builtin`]).
mod builtin {
    pub const CONFIG: &str = include_str!("builtin/config.json");
    pub const WEIGHTS: &[u8] = include_bytes!("builtin/model.safetensors");
    pub const TOKENIZER: &[u8] = include_bytes!("builtin/tokenizer.json");
    pub const STATS: &str = include_str!("builtin/stats.json");
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("cannot read {path}: {cause}")]
    Io {
        path: PathBuf,
        // Not named `source`: thiserror would make it the error's source, and `{:#}` would
        // print the OS error twice.
        cause: std::io::Error,
    },
    #[error("{path} is not a valid {what}: {message}")]
    Parse {
        path: PathBuf,
        what: &'static str,
        message: String,
    },
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
    /// Not a `#[source]`: the message already carries it, and `{err:#}` would print it twice.
    #[error("cannot build the model from the checkpoint: {0}")]
    Model(candle_core::Error),
}

impl From<candle_core::Error> for CheckpointError {
    fn from(err: candle_core::Error) -> Self {
        CheckpointError::Model(err)
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |cause| CheckpointError::Io {
        path: path.to_path_buf(),
        cause,
    }
}

/// Everything a checkpoint directory holds, in memory.
#[derive(Clone)]
pub struct Checkpoint {
    pub config: PolicyConfig,
    /// Tensors by checkpoint name, f32 on the CPU.
    pub tensors: HashMap<String, Tensor>,
    pub tokenizer: InstructionTokenizer,
    pub stats: Stats,
}

impl std::fmt::Debug for Checkpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Checkpoint")
            .field("model_name", &self.config.model_name)
            .field("tensors", &self.tensors.len())
            .finish()
    }
}

impl Checkpoint {
    /// Reads a checkpoint directory. Tensors are not checked against the model here: that
    /// happens when the model is built over [`Checkpoint::var_builder`].
    pub fn load(dir: &Path) -> Result<Self, CheckpointError> {
        let config_path = dir.join(CONFIG_FILE);
        let config = std::fs::read_to_string(&config_path).map_err(io_err(&config_path))?;
        let tensors = load_tensors(dir)?;
        let tok_path = dir.join(TOKENIZER_FILE);
        let tokenizer = std::fs::read(&tok_path).map_err(io_err(&tok_path))?;
        let stats_path = dir.join(STATS_FILE);
        let stats = std::fs::read_to_string(&stats_path).map_err(io_err(&stats_path))?;
        Self::from_parts(dir, &config, tensors, &tokenizer, &stats)
    }

    /// Parses and cross-checks the files of a checkpoint read from `dir` (a directory, or the
    /// name the built-in model's files are reported under).
    fn from_parts(
        dir: &Path,
        config_text: &str,
        tensors: HashMap<String, Tensor>,
        tokenizer_json: &[u8],
        stats_text: &str,
    ) -> Result<Self, CheckpointError> {
        let config_path = dir.join(CONFIG_FILE);
        let config: PolicyConfig =
            serde_json::from_str(config_text).map_err(|e| CheckpointError::Parse {
                path: config_path.clone(),
                what: "policy config",
                message: e.to_string(),
            })?;
        config
            .validate()
            .map_err(|message| CheckpointError::Invalid {
                path: config_path.clone(),
                message,
            })?;

        let tok_path = dir.join(TOKENIZER_FILE);
        let tokenizer = InstructionTokenizer::from_json_bytes(tokenizer_json).map_err(|e| {
            CheckpointError::Parse {
                path: tok_path.clone(),
                what: "tokenizer (Hugging Face tokenizer.json)",
                message: e.to_string(),
            }
        })?;
        if tokenizer.vocab_size() > config.language.vocab_size {
            return Err(CheckpointError::Invalid {
                path: tok_path,
                message: format!(
                    "tokenizer has {} words but language.vocab_size is {}",
                    tokenizer.vocab_size(),
                    config.language.vocab_size
                ),
            });
        }

        let stats_path = dir.join(STATS_FILE);
        let stats = Stats::from_json(stats_text).map_err(|e| CheckpointError::Parse {
            path: stats_path.clone(),
            what: "normalization statistics file",
            message: e.to_string(),
        })?;
        stats
            .validate(config.embodiment.state_dim, config.embodiment.action_dim)
            .map_err(|e| CheckpointError::Invalid {
                path: stats_path,
                message: e.to_string(),
            })?;

        Ok(Checkpoint {
            config,
            tensors,
            tokenizer,
            stats,
        })
    }

    /// Writes the directory with the weights stored as `dtype` (f16 or bf16 halve the file; the
    /// loader converts back to f32). Other files are as in [`Checkpoint::save`].
    pub fn save_as(&self, dir: &Path, dtype: DType) -> Result<(), CheckpointError> {
        let converted = self
            .tensors
            .iter()
            .map(|(name, t)| Ok((name.clone(), t.to_dtype(dtype)?)))
            .collect::<candle_core::Result<HashMap<_, _>>>()?;
        Checkpoint {
            tensors: converted,
            ..self.clone()
        }
        .save(dir)
    }

    /// Writes the directory (created if missing). Tensors are written as stored, so a
    /// save/load round trip is bit-exact.
    pub fn save(&self, dir: &Path) -> Result<(), CheckpointError> {
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        let config_path = dir.join(CONFIG_FILE);
        let json =
            serde_json::to_string_pretty(&self.config).map_err(|e| CheckpointError::Parse {
                path: config_path.clone(),
                what: "policy config",
                message: e.to_string(),
            })?;
        std::fs::write(&config_path, json + "\n").map_err(io_err(&config_path))?;
        let weights = dir.join(WEIGHTS_FILE);
        candle_core::safetensors::save(&self.tensors, &weights)?;
        let tok_path = dir.join(TOKENIZER_FILE);
        let tok = self
            .tokenizer
            .to_json_string()
            .map_err(|e| CheckpointError::Parse {
                path: tok_path.clone(),
                what: "tokenizer",
                message: e.to_string(),
            })?;
        std::fs::write(&tok_path, tok).map_err(io_err(&tok_path))?;
        let stats_path = dir.join(STATS_FILE);
        let stats = self.stats.to_json().map_err(|e| CheckpointError::Parse {
            path: stats_path.clone(),
            what: "normalization statistics",
            message: e.to_string(),
        })?;
        std::fs::write(&stats_path, stats).map_err(io_err(&stats_path))?;
        Ok(())
    }

    /// A VarBuilder over the stored tensors that checks every request by name and shape.
    pub fn var_builder(&self) -> VarBuilder<'static> {
        checked_var_builder(self.tensors.clone())
    }

    /// A random-init checkpoint of `config`: every tensor drawn from its init (Linear
    /// N(0, 0.02), norms 1, moment tokens 0.02·N(0, 1)) with a generator seeded by
    /// (seed, tensor name); the tokenizer's closed vocabulary is built from
    /// `config.embodiment.instructions`; identity normalization statistics.
    pub fn random_init(config: &PolicyConfig, seed: u64) -> Result<Self, CheckpointError> {
        config
            .validate()
            .map_err(|message| CheckpointError::Invalid {
                path: PathBuf::from(CONFIG_FILE),
                message,
            })?;
        let instructions: Vec<&str> = config
            .embodiment
            .instructions
            .iter()
            .map(String::as_str)
            .collect();
        let tokenizer = InstructionTokenizer::build_word_level(&instructions).map_err(|e| {
            CheckpointError::Invalid {
                path: PathBuf::from(TOKENIZER_FILE),
                message: e.to_string(),
            }
        })?;
        if tokenizer.vocab_size() > config.language.vocab_size {
            return Err(CheckpointError::Invalid {
                path: PathBuf::from(TOKENIZER_FILE),
                message: format!(
                    "the instructions need {} words but language.vocab_size is {}",
                    tokenizer.vocab_size(),
                    config.language.vocab_size
                ),
            });
        }
        let tensors = init_tensors(seed, |vb| {
            let d = config.feature_dim();
            Backbone::new(config, vb.clone())?;
            MemoryModule::new(&config.hamlet.memory, d, vb.pp("memory_transformer"))?;
            ActionHead::new(&config.action_head, d, vb.pp("action_head"))?;
            MomentProjector::new(d, vb.pp("action_head").pp("moment_to_repr"))?;
            Ok(())
        })?;
        let stats = Stats::identity(config.embodiment.state_dim, config.embodiment.action_dim);
        Ok(Checkpoint {
            config: config.clone(),
            tensors,
            tokenizer,
            stats,
        })
    }

    /// The built-in default model of `hamlet serve`: the trained hamlet-tiny HAMLET checkpoint
    /// for the simulator's embodiment, compiled into the binary from `src/model/builtin/`
    /// (weights stored as f16, loaded as f32). How it was trained: `src/model/builtin/README.md`.
    pub fn builtin() -> Result<Self, CheckpointError> {
        let name = Path::new(BUILTIN_NAME);
        let weights = name.join(WEIGHTS_FILE);
        let loaded = candle_core::safetensors::load_buffer(builtin::WEIGHTS, &Device::Cpu)
            .map_err(|e| CheckpointError::Parse {
                path: weights.clone(),
                what: "safetensors file",
                message: e.to_string(),
            })?;
        let tensors = to_f32(loaded, &weights)?;
        Self::from_parts(
            name,
            builtin::CONFIG,
            tensors,
            builtin::TOKENIZER,
            builtin::STATS,
        )
    }

    /// Number of f32 values stored.
    pub fn parameter_count(&self) -> usize {
        self.tensors.values().map(|t| t.elem_count()).sum()
    }
}

fn load_tensors(dir: &Path) -> Result<HashMap<String, Tensor>, CheckpointError> {
    let single = dir.join(WEIGHTS_FILE);
    let index = dir.join(WEIGHTS_INDEX_FILE);
    let files: Vec<PathBuf> = if single.exists() {
        vec![single]
    } else if index.exists() {
        let text = std::fs::read_to_string(&index).map_err(io_err(&index))?;
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| CheckpointError::Parse {
                path: index.clone(),
                what: "safetensors index",
                message: e.to_string(),
            })?;
        let map = value
            .get("weight_map")
            .and_then(|m| m.as_object())
            .ok_or_else(|| CheckpointError::Invalid {
                path: index.clone(),
                message:
                    "expected an object field \"weight_map\" mapping tensor names to shard files"
                        .into(),
            })?;
        let mut shards: Vec<String> = map
            .values()
            .filter_map(|v| v.as_str().map(String::from))
            .collect();
        shards.sort();
        shards.dedup();
        shards.into_iter().map(|s| dir.join(s)).collect()
    } else {
        return Err(CheckpointError::Invalid {
            path: dir.to_path_buf(),
            message: format!(
                "no {WEIGHTS_FILE} or {WEIGHTS_INDEX_FILE} in the checkpoint directory"
            ),
        });
    };
    let mut tensors = HashMap::new();
    for file in files {
        if !file.exists() {
            return Err(CheckpointError::Invalid {
                path: file,
                message: "weight shard listed in the index is missing".into(),
            });
        }
        let loaded = candle_core::safetensors::load(&file, &Device::Cpu).map_err(|e| {
            CheckpointError::Parse {
                path: file.clone(),
                what: "safetensors file",
                message: e.to_string(),
            }
        })?;
        tensors.extend(to_f32(loaded, &file)?);
    }
    Ok(tensors)
}

/// Converts stored f16/bf16/f64 tensors to the f32 the model computes in.
fn to_f32(
    loaded: HashMap<String, Tensor>,
    file: &Path,
) -> Result<HashMap<String, Tensor>, CheckpointError> {
    loaded
        .into_iter()
        .map(|(name, t)| {
            let t = match t.dtype() {
                DType::F32 => t,
                DType::F16 | DType::BF16 | DType::F64 => t.to_dtype(DType::F32)?,
                other => {
                    return Err(CheckpointError::Invalid {
                        path: file.to_path_buf(),
                        message: format!(
                            "tensor `{name}` has dtype {other:?}; expected a float type (f32, f16, bf16)"
                        ),
                    })
                }
            };
            Ok((name, t))
        })
        .collect()
}

/// A VarBuilder over `tensors` in which every request must name a stored tensor of exactly the
/// requested shape; a miss is an error naming the tensor and both shapes. Tensors already of
/// the requested dtype come back as themselves, so training `Var`s keep receiving gradients.
pub fn checked_var_builder(tensors: HashMap<String, Tensor>) -> VarBuilder<'static> {
    VarBuilder::from_backend(
        Box::new(CheckedTensors { tensors }),
        DType::F32,
        Device::Cpu,
    )
}

/// VarBuilder backend over loaded tensors: every request must name a stored tensor of exactly
/// the requested shape.
struct CheckedTensors {
    tensors: HashMap<String, Tensor>,
}

impl candle_nn::var_builder::SimpleBackend for CheckedTensors {
    fn get(
        &self,
        s: Shape,
        name: &str,
        _h: Init,
        dtype: DType,
        dev: &Device,
    ) -> candle_core::Result<Tensor> {
        let t = self.tensors.get(name).ok_or_else(|| {
            candle_core::Error::Msg(format!(
                "checkpoint is missing tensor `{name}` (expected shape {:?})",
                s.dims()
            ))
        })?;
        if t.shape() != &s {
            candle_core::bail!(
                "checkpoint tensor `{name}` has shape {:?}; expected {:?}",
                t.dims(),
                s.dims()
            );
        }
        t.to_dtype(dtype)?.to_device(dev)
    }

    fn get_unchecked(&self, name: &str, dtype: DType, dev: &Device) -> candle_core::Result<Tensor> {
        let t = self.tensors.get(name).ok_or_else(|| {
            candle_core::Error::Msg(format!("checkpoint is missing tensor `{name}`"))
        })?;
        t.to_dtype(dtype)?.to_device(dev)
    }

    fn contains_tensor(&self, name: &str) -> bool {
        self.tensors.contains_key(name)
    }
}

/// Creates every tensor that `build` requests from a [`SeededInit`] backend and returns them.
pub fn init_tensors(
    seed: u64,
    build: impl FnOnce(VarBuilder) -> candle_core::Result<()>,
) -> candle_core::Result<HashMap<String, Tensor>> {
    let created = Arc::new(Mutex::new(HashMap::new()));
    let backend = SeededInit {
        seed,
        created: created.clone(),
    };
    build(VarBuilder::from_backend(
        Box::new(backend),
        DType::F32,
        Device::Cpu,
    ))?;
    let mut guard = created
        .lock()
        .map_err(|_| candle_core::Error::Msg("init lock poisoned".into()))?;
    Ok(std::mem::take(&mut *guard))
}

/// VarBuilder backend that creates every requested tensor from its init hint with a generator
/// seeded by (seed, name), and records it so the result can be saved as a checkpoint.
struct SeededInit {
    seed: u64,
    created: Arc<Mutex<HashMap<String, Tensor>>>,
}

impl SeededInit {
    fn draw(&self, shape: &Shape, name: &str, init: Init) -> candle_core::Result<Tensor> {
        let n = shape.elem_count();
        let mut rng = rand::rngs::StdRng::seed_from_u64(
            self.seed ^ crate::model::policy::noise_seed(name, 0),
        );
        let values: Vec<f32> = match init {
            Init::Const(v) => vec![v as f32; n],
            Init::Randn { mean, stdev } => {
                let normal =
                    Normal::new(mean, stdev).map_err(|e| candle_core::Error::Msg(e.to_string()))?;
                (0..n).map(|_| normal.sample(&mut rng) as f32).collect()
            }
            Init::Uniform { lo, up } => {
                let uniform =
                    Uniform::new(lo, up).map_err(|e| candle_core::Error::Msg(e.to_string()))?;
                (0..n).map(|_| uniform.sample(&mut rng) as f32).collect()
            }
            Init::Kaiming { .. } => {
                // Only reached by candle_nn's own layers; ours pass explicit N(0, 0.02) hints.
                let fan_in = shape.dims().iter().skip(1).product::<usize>().max(1) as f64;
                let bound = (1.0 / fan_in).sqrt();
                let uniform = Uniform::new(-bound, bound)
                    .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
                (0..n).map(|_| uniform.sample(&mut rng) as f32).collect()
            }
        };
        Tensor::from_vec(values, shape.clone(), &Device::Cpu)
    }
}

impl candle_nn::var_builder::SimpleBackend for SeededInit {
    fn get(
        &self,
        s: Shape,
        name: &str,
        h: Init,
        dtype: DType,
        dev: &Device,
    ) -> candle_core::Result<Tensor> {
        let mut created = self
            .created
            .lock()
            .map_err(|_| candle_core::Error::Msg("init lock poisoned".into()))?;
        if let Some(t) = created.get(name) {
            if t.shape() != &s {
                candle_core::bail!(
                    "tensor `{name}` requested with shape {:?} and {:?}",
                    t.dims(),
                    s.dims()
                );
            }
            return t.to_dtype(dtype)?.to_device(dev);
        }
        let t = self.draw(&s, name, h)?;
        created.insert(name.to_string(), t.clone());
        t.to_dtype(dtype)?.to_device(dev)
    }

    fn get_unchecked(
        &self,
        name: &str,
        _dtype: DType,
        _dev: &Device,
    ) -> candle_core::Result<Tensor> {
        candle_core::bail!("random init cannot provide `{name}` without a shape")
    }

    fn contains_tensor(&self, _name: &str) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::policy::Policy;

    fn bytes(t: &Tensor) -> Vec<u32> {
        t.flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap()
            .into_iter()
            .map(f32::to_bits)
            .collect()
    }

    #[test]
    fn save_load_round_trip_is_bit_exact() {
        let ckpt = Checkpoint::random_init(&PolicyConfig::tiny(), 7).unwrap();
        let dir = tempfile::tempdir().unwrap();
        ckpt.save(dir.path()).unwrap();
        let back = Checkpoint::load(dir.path()).unwrap();
        assert_eq!(back.config, ckpt.config);
        assert_eq!(back.stats, ckpt.stats);
        assert_eq!(back.tensors.len(), ckpt.tensors.len());
        for (name, t) in &ckpt.tensors {
            let u = back
                .tensors
                .get(name)
                .unwrap_or_else(|| panic!("{name} lost in the round trip"));
            assert_eq!(t.dims(), u.dims(), "{name}");
            assert_eq!(bytes(t), bytes(u), "{name} changed in the round trip");
        }
        let words = "pick up the cube and place it on the other side, twice, then return";
        assert_eq!(
            back.tokenizer.encode(words).unwrap(),
            ckpt.tokenizer.encode(words).unwrap()
        );
    }

    #[test]
    fn random_init_is_deterministic_by_seed() {
        let a = Checkpoint::random_init(&PolicyConfig::tiny(), 1).unwrap();
        let b = Checkpoint::random_init(&PolicyConfig::tiny(), 1).unwrap();
        let c = Checkpoint::random_init(&PolicyConfig::tiny(), 2).unwrap();
        let name = "memory_transformer.blocks.0.attn.q_proj.weight";
        assert_eq!(bytes(&a.tensors[name]), bytes(&b.tensors[name]));
        assert_ne!(bytes(&a.tensors[name]), bytes(&c.tensors[name]));
        // Init hints are honoured: norms start at one, the memory module's Linear weights at
        // std 0.02 (the authors' init), other Linear weights at std 1/√fan_in.
        let norm = a.tensors["memory_transformer.final_norm.weight"]
            .to_vec1::<f32>()
            .unwrap();
        assert!(norm.iter().all(|v| *v == 1.0));
        let rms = |name: &str| {
            let w = a.tensors[name]
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap();
            (w.iter().map(|v| v * v).sum::<f32>() / w.len() as f32).sqrt()
        };
        let std = rms(name);
        assert!((std - 0.02).abs() < 0.002, "memory std {std}");
        let cfg = PolicyConfig::tiny();
        let fan_in = cfg.action_head.dit_inner_dim() as f32;
        let dit = "action_head.model.transformer_blocks.1.attn1.to_q.weight";
        let std = rms(dit);
        let want = 1.0 / fan_in.sqrt();
        assert!(
            (std - want).abs() < 0.1 * want,
            "{dit}: std {std}, want {want}"
        );
    }

    #[test]
    fn the_builtin_model_is_a_hamlet_checkpoint_for_the_simulator() {
        let ckpt = Checkpoint::builtin().expect("the embedded files load");
        assert_eq!(ckpt.config.memory_mode, crate::model::MemoryMode::Hamlet);
        let cams: Vec<&str> = ckpt
            .config
            .embodiment
            .cameras
            .iter()
            .map(|c| c.name.as_str())
            .collect();
        assert_eq!(cams, ["table", "wrist"]);
        for text in crate::model::config::SIM_INSTRUCTIONS {
            assert!(
                ckpt.tokenizer.encode(text).is_ok(),
                "the built-in tokenizer cannot encode {text:?}"
            );
        }
        // Trained statistics, not the identity of a fresh init ([-1, 1]): the sim clips the
        // gripper's x to [0, 1], and the training data reaches both edges.
        let (lo, hi) = (ckpt.stats.state.min[0], ckpt.stats.state.max[0]);
        assert!(
            0.0 <= lo && lo < hi && hi <= 1.0,
            "state x range [{lo}, {hi}]"
        );
        // The serving settings its results were measured with (README, Results).
        let head = &ckpt.config.action_head;
        assert_eq!(head.inference_noise_scale, 0.0);
        assert_eq!((head.action_horizon, head.actions_per_call), (16, Some(4)));
        Policy::from_checkpoint(&ckpt, None).expect("the policy builds");
    }

    #[test]
    fn a_missing_tensor_is_named() {
        let mut ckpt = Checkpoint::random_init(&PolicyConfig::tiny(), 0).unwrap();
        ckpt.tensors.remove("action_head.model.proj_out_2.weight");
        let err = Policy::from_checkpoint(&ckpt, None)
            .err()
            .expect("must fail")
            .to_string();
        assert!(
            err.contains("action_head.model.proj_out_2.weight") && err.contains("missing"),
            "{err}"
        );
    }

    #[test]
    fn a_misshaped_tensor_names_expected_and_found_shapes() {
        let mut ckpt = Checkpoint::random_init(&PolicyConfig::tiny(), 0).unwrap();
        let name = "memory_transformer.blocks.1.ffn.up_proj.weight";
        ckpt.tensors.insert(
            name.into(),
            Tensor::zeros((3, 5), DType::F32, &Device::Cpu).unwrap(),
        );
        let err = Policy::from_checkpoint(&ckpt, None)
            .err()
            .expect("must fail")
            .to_string();
        assert!(
            err.contains(name) && err.contains("[3, 5]") && err.contains("[512, 128]"),
            "{err}"
        );
    }

    #[test]
    fn single_frame_checkpoints_need_no_memory_module() {
        let mut ckpt = Checkpoint::random_init(&PolicyConfig::tiny(), 0).unwrap();
        ckpt.tensors
            .retain(|name, _| !name.starts_with("memory_transformer."));
        assert!(Policy::from_checkpoint(&ckpt, None).is_err());
        let policy =
            Policy::from_checkpoint(&ckpt, Some(crate::model::MemoryMode::SingleFrame)).unwrap();
        assert_eq!(policy.history_length(), 1);
    }

    #[test]
    fn loading_errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let err = Checkpoint::load(dir.path()).unwrap_err().to_string();
        assert!(err.contains("config.json"), "{err}");
        let ckpt = Checkpoint::random_init(&PolicyConfig::tiny(), 0).unwrap();
        ckpt.save(dir.path()).unwrap();
        std::fs::write(dir.path().join(STATS_FILE), "{\"action\": 3}").unwrap();
        let err = Checkpoint::load(dir.path()).unwrap_err().to_string();
        assert!(err.contains("stats.json"), "{err}");
        std::fs::remove_file(dir.path().join(WEIGHTS_FILE)).unwrap();
        ckpt.stats
            .to_json()
            .map(|s| std::fs::write(dir.path().join(STATS_FILE), s))
            .unwrap()
            .unwrap();
        let err = Checkpoint::load(dir.path()).unwrap_err().to_string();
        assert!(err.contains("model.safetensors"), "{err}");
    }
}
