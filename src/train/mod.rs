//! `hamlet train base|tcl|hamlet|multiframe`: the training stages of DESIGN §2 on LeRobot
//! datasets, writing a checkpoint directory that `hamlet serve --checkpoint DIR` serves.
//!
//! - [`stages`]: what each stage trains and how its loss is computed (the model composed exactly
//!   as [`crate::model::policy::Policy`] serves it).
//! - [`optim`]: AdamW with saveable state, warm-up + cosine schedule, gradient clipping.
//! - [`params`]: a checkpoint's tensors split into variables (trained) and frozen tensors.
//! - [`cache`]: per-frame outputs of the frozen backbone, computed once (stage 2's speed lever).
//! - [`feature_store`]: those outputs kept on disk between runs (`--feature-cache DIR`).
//! - [`lead_weight`]: `--lead-weight N:W`, the flow-matching loss weighted towards a chunk's head.
//! - [`ema`]: `--ema-decay D`, the checkpoints' weights an exponential moving average.
//! - [`args`]: the flags of `hamlet train <stage>`.
//! - [`run_state`]: `trainer_state.json` (what a run is fixed to, its loss history) and the
//!   `--resume` check.
//! - [`report`]: the summary a run ends with.
//!
//! The output directory `--out` is itself the checkpoint directory (`config.json`,
//! `model.safetensors`, `tokenizer.json`, `stats.json`) plus `trainer_state.json` and
//! `optimizer.safetensors` (with `--ema-decay`, also `training_weights.safetensors`), rewritten
//! at every periodic checkpoint and at the end. Every random
//! draw is a pure function of the seed and the step (batch order of (seed, epoch), noise, flow
//! times, TCL negatives and augmentations of (seed, step)), and cached values are pure functions
//! of their frame, so `--resume` from a checkpoint continues bit for bit as if never stopped.

pub mod args;
pub mod cache;
pub mod ema;
pub mod feature_store;
pub mod lead_weight;
pub mod optim;
pub mod params;
pub mod replay;
pub mod report;
pub mod run_state;
pub mod scene;
pub mod stages;

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::{Deserialize, Serialize};

use crate::data::{DataError, FrameRef, LeRobotDataset, MultiDataset, SampleConfig};
use crate::model::action_head::{ActionHead, MomentProjector, INSTRUCTION_PROJ, STATE_MASK_TOKEN};
use crate::model::checkpoint::{init_tensors, Checkpoint, CheckpointError};
use crate::model::config::{MemoryMode, PolicyConfig};
use crate::model::memory::MemoryModule;
use crate::model::tokenizer::TokenizerError;

use ema::Ema;
use lead_weight::LeadWeight;
use optim::{clip_scale, AdamW, AdamWConfig, LrSchedule, OptimError};
use params::Params;
use scene::{MemoryProbe, MEMORY_PROBE_PREFIX};
use stages::{is_trainable, StageInputs, StageModel};

pub use args::TrainArgs;
pub use report::{PhaseTimes, TrainReport};
use run_state::check_resume;
pub use run_state::{
    RunConfig, StepLog, TrainerState, OPTIMIZER_FILE, TRAINER_STATE_FILE, TRAINING_WEIGHTS_FILE,
};

/// A training stage (DESIGN §2, "Training stages").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// Vision pretraining (before base; hamlet-tiny has no pretrained VLM): the backbone learns
    /// to make the simulator's scene vector linearly readable from its output. Saved as
    /// `single_frame` (its action head is untrained).
    Scene,
    /// Stage 0: single-frame VLA, everything trainable, flow matching (hamlet-tiny has no
    /// pretrained weights). Saved as `single_frame`.
    Base,
    /// Stage 1: time-contrastive learning of the moment tokens (+ projector); backbone frozen.
    Tcl,
    /// Stage 2: memory module + action head on T-frame samples; backbone and moment tokens
    /// frozen, their per-frame outputs cached. Saved as `hamlet`.
    Hamlet,
    /// The multi-frame baseline: the backbone sees T frames' image tokens; saved as `multi_frame`.
    Multiframe,
}

impl Stage {
    pub fn as_str(&self) -> &'static str {
        match self {
            Stage::Scene => "scene",
            Stage::Base => "base",
            Stage::Tcl => "tcl",
            Stage::Hamlet => "hamlet",
            Stage::Multiframe => "multiframe",
        }
    }

    /// The memory mode the stage's checkpoint is served in. A TCL checkpoint has trained moment
    /// tokens but an untrained memory module, so it serves as single-frame.
    pub fn memory_mode(&self) -> MemoryMode {
        match self {
            Stage::Scene | Stage::Base | Stage::Tcl => MemoryMode::SingleFrame,
            Stage::Hamlet => MemoryMode::Hamlet,
            Stage::Multiframe => MemoryMode::MultiFrame,
        }
    }

    /// Whether a sample carries T history frames.
    fn uses_history(&self) -> bool {
        matches!(self, Stage::Hamlet | Stage::Multiframe)
    }
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The dtype the frozen backbone's cached per-frame outputs are kept in (`--cache-dtype`).
///
/// The cache holds every training frame's prefix rows and moment outputs for the whole run, so
/// it is what bounds the data a machine can train on: f16 or bf16 halves it. Values are rounded
/// once, when cached, and widened back to the training dtype when a batch is assembled; the
/// served model, often stored in f16 itself, computes those features at that precision anyway.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum CacheDtype {
    #[default]
    F32,
    F16,
    Bf16,
}

impl CacheDtype {
    pub fn dtype(&self) -> candle_core::DType {
        match self {
            CacheDtype::F32 => candle_core::DType::F32,
            CacheDtype::F16 => candle_core::DType::F16,
            CacheDtype::Bf16 => candle_core::DType::BF16,
        }
    }

    fn is_f32(&self) -> bool {
        *self == CacheDtype::F32
    }
}

impl std::fmt::Display for CacheDtype {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            CacheDtype::F32 => "f32",
            CacheDtype::F16 => "f16",
            CacheDtype::Bf16 => "bf16",
        })
    }
}

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Data(#[from] DataError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// Not a `#[source]`: the message already carries it, and `{err:#}` would print it twice.
    #[error("model: {0}")]
    Model(candle_core::Error),
    #[error(transparent)]
    Optim(#[from] OptimError),
    #[error("{path}: {cause}")]
    Tokenizer {
        path: PathBuf,
        cause: TokenizerError,
    },
    #[error("{}: {cause}", path.display())]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{}: {message}", path.display())]
    State { path: PathBuf, message: String },
    #[error("{0}")]
    Invalid(String),
}

impl From<candle_core::Error> for TrainError {
    fn from(err: candle_core::Error) -> Self {
        TrainError::Model(err)
    }
}

/// A model that cannot be built from its weights (a tensor missing or misshapen) is the fault of
/// the checkpoint they came from: the error names it, as `hamlet serve` does.
fn name_weights_source(err: TrainError, stage: Stage, dir: Option<&Path>) -> TrainError {
    match (err, dir) {
        (TrainError::Model(cause), Some(dir)) => TrainError::Checkpoint(CheckpointError::Invalid {
            path: dir.to_path_buf(),
            message: format!(
                "cannot build the {stage} stage's model from this checkpoint: {cause}"
            ),
        }),
        (err, _) => err,
    }
}

impl From<String> for TrainError {
    fn from(message: String) -> Self {
        TrainError::Invalid(message)
    }
}

/// `hamlet train <stage>`: trains and prints a summary line.
pub fn run(stage: Stage, args: TrainArgs) -> anyhow::Result<()> {
    let report = train(stage, &args)?;
    println!("{}", report.summary());
    Ok(())
}

/// The trainer behind [`run`], for callers that want the report.
pub fn train(stage: Stage, args: &TrainArgs) -> Result<TrainReport, TrainError> {
    if let Some(n) = args.threads {
        set_thread_count(n);
    }
    let out = &args.out;
    let OpenedRun {
        datasets,
        state,
        mut ckpt,
        resuming,
    } = open_run(stage, args)?;
    let run = state.run.clone();

    let tokenizer_file = args
        .init
        .clone()
        .filter(|_| !resuming)
        .unwrap_or_else(|| out.clone())
        .join("tokenizer.json");
    let (cfg, data, inputs) = prepare(
        stage,
        &ckpt,
        History {
            length: run.history_length,
            stride: run.history_stride,
            recent: run.history_recent.clone(),
        },
        datasets,
        Feeding {
            seed: run.seed,
            state_dropout: run.state_dropout,
            state_mask_token: run.state_mask_token,
            hold_dims: run.hold_dims.clone(),
            trim_end: run.trim_end.clone(),
            lead_weight: run.lead_weight,
            gripper_offsets: run.gripper_offsets,
            memory_probe: run.memory_probe,
            cache_dtype: run.cache_dtype,
        },
        &tokenizer_file,
    )?;

    check_freeze_prefixes(&run.freeze, &ckpt)?;
    // With --ema-decay the checkpoint holds the average (on --resume: the saved one), and the
    // stepped weights of a resumed run come from training_weights.safetensors.
    let ema_start = (run.ema_decay > 0.0).then(|| ckpt.tensors.clone());
    let stepped = if resuming && run.ema_decay > 0.0 {
        let path = out.join(TRAINING_WEIGHTS_FILE);
        let stepped = ema::load_training_weights(&path).map_err(|e| TrainError::State {
            path: path.clone(),
            message: format!("cannot read the stepped weights a --ema-decay run resumes from: {e}"),
        })?;
        // Only tensors the checkpoint has: a stray name must not join the saved model.
        for (name, t) in &stepped {
            if let Some(slot) = ckpt.tensors.get_mut(name) {
                *slot = t.clone();
            }
        }
        Some((path, stepped))
    } else {
        None
    };
    let params = Params::new(&ckpt.tensors, |name| {
        is_trainable(stage, name) && !run.freeze.iter().any(|p| name.starts_with(p.as_str()))
    })?;
    let trainable = params.trainable();
    if let Some((path, stepped)) = &stepped {
        if let Some((name, _)) = trainable.iter().find(|(n, _)| !stepped.contains_key(n)) {
            return Err(TrainError::State {
                path: path.clone(),
                message: format!("missing tensor `{name}`: saved for other trainable parameters"),
            });
        }
    }
    let ema = match ema_start {
        Some(start) => Some(
            Ema::new(run.ema_decay, &trainable, &start).map_err(|message| TrainError::State {
                path: out.join(crate::model::checkpoint::WEIGHTS_FILE),
                message,
            })?,
        ),
        None => None,
    };
    let weights_from = if resuming {
        Some(out.as_path())
    } else {
        args.init.as_deref()
    };
    let mut model = StageModel::build(stage, &cfg, &params)
        .map_err(|e| name_weights_source(e, stage, weights_from))?;
    let inputs = attach_feature_store(args, inputs, &model, &ckpt, &cfg, &tokenizer_file, &data)?;
    let mut opt = AdamW::new(trainable.clone(), run.adamw)?;
    if resuming {
        opt.load(&out.join(OPTIMIZER_FILE))?;
        if opt.step_count() != state.step {
            return Err(TrainError::State {
                path: out.join(OPTIMIZER_FILE),
                message: format!(
                    "holds {} updates but {} says {} steps were done",
                    opt.step_count(),
                    TRAINER_STATE_FILE,
                    state.step
                ),
            });
        }
    }
    let schedule = LrSchedule::new(run.lr, run.warmup_ratio, run.total_steps);
    let pool = training_pool(stage, &data, &run.data_repeat)?;
    let mut batcher = Batcher {
        pool,
        batch: run.batch,
        seed: run.seed,
        epoch: None,
    };

    let end = args
        .stop_at
        .map_or(run.total_steps, |s| s.min(run.total_steps))
        .max(state.step);
    let progress = progress_bar(args.no_progress, run.total_steps, state.step, stage);
    tracing::info!(
        stage = stage.as_str(),
        trainable = opt.parameter_count(),
        frames = data.len(),
        "training from step {} to {} of {}",
        state.step,
        end,
        run.total_steps
    );
    if let (Stage::Scene, Some(targets)) = (stage, &inputs.scene) {
        // Saved with every checkpoint of the run, so its probes can be read (and continued) in
        // the units they were trained in. (The memory probe's target is not the scene probes':
        // the normalization stored for those stays as the init left it.)
        ckpt.stats.scene_target = Some(targets.normalization());
    }
    let mut trainer = Trainer {
        stage,
        out: out.clone(),
        ckpt,
        cfg,
        params,
        state,
        ema,
    };
    let started = Instant::now();
    let first_step = trainer.state.step;
    let mut phases = PhaseTimes::default();
    while trainer.state.step < end {
        let step = trainer.state.step;
        let frames = batcher.frames(step);
        let t0 = Instant::now();
        let step_loss = model.loss(&inputs, &data, &frames, step)?;
        let loss_value = step_loss.loss.to_scalar::<f32>()? as f64;
        if !loss_value.is_finite() {
            return Err(TrainError::Invalid(format!(
                "loss is {loss_value} at step {step}: lower --lr or check the data"
            )));
        }
        let t1 = Instant::now();
        let grads = step_loss.loss.backward()?;
        let t2 = Instant::now();
        let grad_norm = opt.grad_norm(&grads)?;
        let lr = schedule.at(step);
        opt.step(&grads, lr, clip_scale(grad_norm, run.max_grad_norm))?;
        if let Some(ema) = &mut trainer.ema {
            ema.update(&trainable, step)?;
        }
        phases.forward += (t1 - t0).as_secs_f64();
        phases.backward += (t2 - t1).as_secs_f64();
        phases.optimizer += t2.elapsed().as_secs_f64();
        trainer.state.log.push(StepLog {
            step,
            loss: loss_value,
            lr,
            grad_norm,
            metrics: step_loss
                .metrics
                .iter()
                .map(|(k, v)| (k.to_string(), *v))
                .collect(),
        });
        trainer.state.step += 1;
        progress.set_position(trainer.state.step);
        progress.set_message(format!("loss {loss_value:.4} lr {lr:.2e}"));
        let done = trainer.state.step;
        if done < end && args.checkpoint_every > 0 && done.is_multiple_of(args.checkpoint_every) {
            trainer.save(&opt, args.keep_checkpoints)?;
        }
    }
    trainer.save(&opt, args.keep_checkpoints)?;
    progress.finish_and_clear();

    let log = &trainer.state.log;
    let mean = |xs: &[StepLog]| {
        if xs.is_empty() {
            f64::NAN
        } else {
            xs.iter().map(|l| l.loss).sum::<f64>() / xs.len() as f64
        }
    };
    let report = TrainReport {
        stage,
        out: out.clone(),
        steps: trainer.state.step,
        steps_this_run: trainer.state.step - first_step,
        total_steps: run.total_steps,
        seconds: started.elapsed().as_secs_f64(),
        first_loss: mean(&log[..log.len().min(10)]),
        last_loss: mean(&log[log.len().saturating_sub(10)..]),
        trainable_parameters: opt.parameter_count(),
        cached_frames: model.cached_frames(),
        cache_seconds: model.cache_seconds(),
        stored_frames: inputs
            .feature_store
            .as_ref()
            .map_or(0, |s| s.loaded_frames()),
        phases,
        memory_mode: stage.memory_mode(),
    };
    tracing::debug!("{}", report.summary());
    Ok(report)
}

/// candle's matmuls read RAYON_NUM_THREADS on every call; its element-wise pool reads
/// CANDLE_NUM_THREADS once, at its first use — so both are set before any computation.
fn set_thread_count(n: usize) {
    let n = n.max(1).to_string();
    std::env::set_var("RAYON_NUM_THREADS", &n);
    std::env::set_var("CANDLE_NUM_THREADS", &n);
}

/// Where a run starts: its datasets, state and checkpoint, either saved in `--out`
/// (`--resume`) or new.
struct OpenedRun {
    datasets: Vec<LeRobotDataset>,
    state: TrainerState,
    ckpt: Checkpoint,
    resuming: bool,
}

/// Resumes the run saved in `--out` (checked against the arguments) or starts a new one; an
/// `--out` that holds a run is never overwritten without `--resume`.
fn open_run(stage: Stage, args: &TrainArgs) -> Result<OpenedRun, TrainError> {
    let out = &args.out;
    let saved = out.join(TRAINER_STATE_FILE);
    let resuming = args.resume && saved.exists();
    if args.resume && !resuming {
        tracing::info!(
            "--resume: no {} in {}; starting a new run",
            TRAINER_STATE_FILE,
            out.display()
        );
    }
    if !args.resume && saved.exists() {
        return Err(TrainError::State {
            path: saved,
            message: "the output directory already holds a training run: pass --resume to continue it or choose another --out".into(),
        });
    }
    // Opened after the checks above: reading the datasets is the slow part of starting.
    let datasets: Vec<LeRobotDataset> = args
        .data
        .iter()
        .map(LeRobotDataset::open)
        .collect::<Result<_, _>>()?;
    if !resuming {
        let (run, ckpt) = fresh_run(stage, args, &datasets)?;
        let state = TrainerState {
            run,
            step: 0,
            log: Vec::new(),
        };
        return Ok(OpenedRun {
            datasets,
            state,
            ckpt,
            resuming,
        });
    }
    let state = TrainerState::load(out)?;
    check_resume(stage, args, &state.run, &saved)?;
    // Other --data only warns (check_resume), but the saved counts must still fit it.
    for (flag, counts) in [
        ("--data-repeat", state.run.data_repeat.len()),
        ("--trim-end", state.run.trim_end.len()),
    ] {
        if counts != 0 && counts != args.data.len() {
            return Err(TrainError::State {
                path: saved.clone(),
                message: format!(
                    "the run was started with {flag} for {counts} --data directories and is \
                     resumed with {}: resume with the run's datasets",
                    args.data.len()
                ),
            });
        }
    }
    Ok(OpenedRun {
        datasets,
        state,
        ckpt: Checkpoint::load(out)?,
        resuming,
    })
}

/// A `--freeze` prefix that names no tensor is a typo, not a no-op.
fn check_freeze_prefixes(freeze: &[String], ckpt: &Checkpoint) -> Result<(), TrainError> {
    match freeze
        .iter()
        .find(|p| !ckpt.tensors.keys().any(|n| n.starts_with(p.as_str())))
    {
        Some(p) => Err(TrainError::Invalid(format!(
            "--freeze {p:?} matches no tensor of the checkpoint (names start with e.g. \
             `backbone.`, `backbone.eagle_model.vision_model.`, `action_head.`)"
        ))),
        None => Ok(()),
    }
}

/// What one pass of the run draws from: every frame (TCL: every anchor), each dataset's
/// repeated by its `--data-repeat` count.
fn training_pool(
    stage: Stage,
    data: &MultiDataset,
    repeat: &[u32],
) -> Result<Vec<FrameRef>, TrainError> {
    let pool = repeated_pool(
        match stage {
            Stage::Tcl => data.tcl_anchors(),
            _ => data.frames(),
        },
        repeat,
    );
    if pool.is_empty() {
        return Err(TrainError::Invalid(match stage {
            Stage::Tcl => format!(
                "no TCL anchors: every episode is shorter than {} frames + 1",
                data.config().negative_min_gap
            ),
            _ => "the datasets hold no frames".into(),
        }));
    }
    Ok(pool)
}

/// `--feature-cache DIR`: the on-disk store of the frozen backbone's outputs, for the stages that
/// cache them (another stage ignores the flag, with a warning).
fn attach_feature_store(
    args: &TrainArgs,
    mut inputs: StageInputs,
    model: &StageModel,
    ckpt: &Checkpoint,
    cfg: &PolicyConfig,
    tokenizer_file: &Path,
    data: &MultiDataset,
) -> Result<StageInputs, TrainError> {
    let Some(dir) = &args.feature_cache else {
        return Ok(inputs);
    };
    if !model.caches_backbone_features() {
        tracing::warn!(
            "--feature-cache: this stage does not cache frozen backbone outputs; ignored"
        );
        return Ok(inputs);
    }
    let identity = feature_store::BackboneIdentity {
        tensors: &ckpt.tensors,
        config: cfg,
        tokenizer_file,
        dtype: inputs.cache_dtype,
    };
    inputs.feature_store = Some(feature_store::FeatureStore::open(
        dir,
        &identity,
        data.datasets(),
    )?);
    Ok(inputs)
}

/// How a run feeds its losses, beside the model and the data: what `train` takes from its run
/// config and `evaluate` fixes.
struct Feeding {
    seed: u64,
    state_dropout: f64,
    state_mask_token: bool,
    hold_dims: Vec<usize>,
    /// Per dataset, frames left out at each episode's end (`--trim-end`; empty: none).
    trim_end: Vec<usize>,
    lead_weight: Option<LeadWeight>,
    gripper_offsets: f64,
    memory_probe: f64,
    cache_dtype: CacheDtype,
}

/// The window a history stage trains on: T and the steps between its frames (None: the
/// action horizon).
struct History {
    length: usize,
    stride: Option<usize>,
    recent: Vec<usize>,
}

/// The stage's model config, the sampled datasets and the inputs every loss reads.
fn prepare(
    stage: Stage,
    ckpt: &Checkpoint,
    history: History,
    datasets: Vec<LeRobotDataset>,
    feeding: Feeding,
    tokenizer_file: &Path,
) -> Result<(PolicyConfig, MultiDataset, StageInputs), TrainError> {
    let Feeding {
        seed,
        state_dropout,
        state_mask_token,
        hold_dims,
        trim_end,
        lead_weight,
        gripper_offsets,
        memory_probe,
        cache_dtype,
    } = feeding;
    let mut cfg = ckpt.config.clone();
    cfg.hamlet.history_length = history.length;
    cfg.hamlet.history_stride = history.stride;
    cfg.hamlet.history_recent = history.recent;
    cfg.memory_mode = stage.memory_mode();
    // History offsets the served calls cannot keep (a whole chunk per call with entries 4
    // steps apart) would serve another window than the trained one: serve the most actions
    // per call that divides every offset instead.
    if stage.uses_history() {
        let offsets = cfg.history_offsets();
        let served = cfg.action_head.served_actions_per_call();
        if offsets.iter().any(|o| !o.is_multiple_of(served)) {
            let k = (1..=cfg.action_head.action_horizon)
                .rev()
                .find(|k| offsets.iter().all(|o| o.is_multiple_of(*k)));
            cfg.action_head.actions_per_call = k;
        }
    }
    cfg.validate()
        .map_err(|m| TrainError::Invalid(format!("model config: {m}")))?;
    // Built once per run: every step's loss reads the same [k] weights.
    let position_weights = lead_weight
        .map(|lw| lw.position_weights(cfg.action_head.action_horizon))
        .transpose()
        .map_err(TrainError::Invalid)?
        .map(|w| candle_core::Tensor::new(w.as_slice(), &candle_core::Device::Cpu))
        .transpose()?;
    let mut sample_cfg = SampleConfig::from_policy(&cfg);
    if !stage.uses_history() {
        sample_cfg.history_offsets = vec![0];
    }
    if let Some(&dim) = hold_dims.iter().find(|&&d| d >= sample_cfg.action_dim) {
        return Err(TrainError::Invalid(format!(
            "--hold-dims {dim}: the model's actions have {} dimensions (0 … {})",
            sample_cfg.action_dim,
            sample_cfg.action_dim - 1
        )));
    }
    sample_cfg.pad_hold_dims = hold_dims;
    let scene = if stage == Stage::Scene {
        let mut targets = scene::SceneTargets::from_datasets(&datasets, gripper_offsets as f32)?;
        match &ckpt.stats.scene_target {
            Some(stored) if targets.adopt(stored) => {
                tracing::info!("scene targets: the normalization stored with the probes")
            }
            _ => tracing::info!("scene targets: normalized by the statistics of --data"),
        }
        Some(targets)
    } else if stage == Stage::Hamlet && memory_probe > 0.0 {
        // The memory probe is trained with the run and read by nothing else: its target is
        // normalized by the statistics of --data, recomputed alike on resume.
        Some(scene::SceneTargets::from_datasets(
            &datasets,
            gripper_offsets as f32,
        )?)
    } else {
        None
    };
    let data = MultiDataset::new(datasets, sample_cfg)?.with_trim_end(&trim_end)?;
    let mut tokens = HashMap::new();
    for text in data.instructions() {
        let ids = ckpt
            .tokenizer
            .encode(&text)
            .map_err(|cause| TrainError::Tokenizer {
                path: tokenizer_file.to_path_buf(),
                cause,
            })?;
        tokens.insert(text, ids);
    }
    let inputs = StageInputs {
        cfg: cfg.clone(),
        tokens,
        stats: ckpt.stats.clone(),
        seed,
        state_dropout,
        state_mask_token,
        position_weights,
        cache_dtype: cache_dtype.dtype(),
        scene,
        memory_probe,
        feature_store: None,
    };
    Ok((cfg, data, inputs))
}

/// The `--gripper-offsets` radius and `--memory-probe` weight a checkpoint directory was
/// trained with: its run's `trainer_state.json`, when it has one (a run's output directory),
/// else 0 and 0.
fn trained_scene_targets(checkpoint: &Path) -> (f64, f64) {
    TrainerState::load(checkpoint)
        .map_or((0.0, 0.0), |s| (s.run.gripper_offsets, s.run.memory_probe))
}

/// The stage's loss of a checkpoint on fixed batches, nothing trained: steps `0..batches` of a
/// run with `seed` (the same batches, noise, flow times and TCL triplets for any checkpoint,
/// so two checkpoints compare on equal terms).
#[derive(Debug, Clone)]
pub struct EvalReport {
    pub loss: f64,
    /// Means of the stage's metrics (TCL: `pos_sim`, `neg_sim`, `accuracy`).
    pub metrics: BTreeMap<String, f64>,
}

pub fn evaluate(
    stage: Stage,
    checkpoint: &Path,
    data: &[PathBuf],
    batches: u64,
    batch: usize,
    seed: u64,
) -> Result<EvalReport, TrainError> {
    let ckpt = Checkpoint::load(checkpoint)?;
    let datasets: Vec<LeRobotDataset> = data
        .iter()
        .map(LeRobotDataset::open)
        .collect::<Result<_, _>>()?;
    let history = History {
        length: ckpt.config.hamlet.history_length,
        stride: ckpt.config.hamlet.history_stride,
        recent: ckpt.config.hamlet.history_recent.clone(),
    };
    let (gripper_offsets, memory_probe) = trained_scene_targets(checkpoint);
    let (cfg, data, inputs) = prepare(
        stage,
        &ckpt,
        history,
        datasets,
        Feeding {
            seed,
            state_dropout: 0.0, // the loss as served: the state always given
            state_mask_token: false,
            hold_dims: Vec::new(), // the data's own padding
            trim_end: Vec::new(),  // and its whole episodes
            lead_weight: None,     // and every action of the chunk alike
            gripper_offsets,
            memory_probe,
            cache_dtype: CacheDtype::F32,
        },
        &checkpoint.join("tokenizer.json"),
    )?;
    let params = Params::new(&ckpt.tensors, |_| false)?;
    let mut model = StageModel::build(stage, &cfg, &params)?;
    let pool = if stage == Stage::Tcl {
        data.tcl_anchors()
    } else {
        data.frames()
    };
    if pool.is_empty() {
        return Err(TrainError::Invalid(
            "nothing to evaluate on: no frames (or TCL anchors)".into(),
        ));
    }
    let mut batcher = Batcher {
        pool,
        batch: batch.max(1),
        seed,
        epoch: None,
    };
    let (mut loss, mut metrics) = (0f64, BTreeMap::<String, f64>::new());
    let n = batches.max(1);
    for step in 0..n {
        let out = model.loss(&inputs, &data, &batcher.frames(step), step)?;
        loss += out.loss.to_scalar::<f32>()? as f64 / n as f64;
        for (k, v) in out.metrics {
            *metrics.entry(k.to_string()).or_default() += v / n as f64;
        }
    }
    Ok(EvalReport { loss, metrics })
}

/// Hyper-parameters and starting checkpoint of a new run.
fn fresh_run(
    stage: Stage,
    args: &TrainArgs,
    datasets: &[LeRobotDataset],
) -> Result<(RunConfig, Checkpoint), TrainError> {
    let seed = args.seed.unwrap_or(0);
    let instructions = instructions_of(datasets);
    let mut ckpt = match &args.init {
        Some(dir) => Checkpoint::load(dir)?,
        None if matches!(stage, Stage::Base | Stage::Scene) => {
            let mut cfg = load_config(&args.config)?;
            cfg.embodiment.instructions = instructions.clone();
            Checkpoint::random_init(&cfg, seed)?
        }
        None => {
            return Err(TrainError::Invalid(format!(
                "the {stage} stage starts from a trained checkpoint: pass --init DIR (a base{} checkpoint)",
                if stage == Stage::Hamlet { " or tcl" } else { "" }
            )))
        }
    };
    // The instructions the checkpoint was trained on, reported in its metadata.
    for text in &instructions {
        if !ckpt.config.embodiment.instructions.contains(text) {
            ckpt.config.embodiment.instructions.push(text.clone());
        }
    }
    if args.keep_stats && args.init.is_none() {
        return Err(TrainError::Invalid(
            "--keep-stats keeps the normalization of the --init checkpoint: pass --init DIR".into(),
        ));
    }
    if matches!(stage, Stage::Base | Stage::Scene) && !args.keep_stats {
        // Stage 0 defines the normalization every later stage inherits. The probes' target
        // normalization stays with the probes (fill_missing_tensors drops both together).
        let scene_target = ckpt.stats.scene_target.take();
        ckpt.stats = crate::data::compute_stats(datasets)?;
        ckpt.stats.scene_target = scene_target;
    }
    let gripper_offsets = args.gripper_offsets.unwrap_or(0.0);
    if !(gripper_offsets.is_finite() && gripper_offsets >= 0.0) {
        return Err(TrainError::Invalid(format!(
            "--gripper-offsets {gripper_offsets} is not a radius ≥ 0 (table units)"
        )));
    }
    let memory_probe = args.memory_probe.unwrap_or(0.0);
    if !(memory_probe.is_finite() && memory_probe >= 0.0) {
        return Err(TrainError::Invalid(format!(
            "--memory-probe {memory_probe} is not a loss weight ≥ 0"
        )));
    }
    if memory_probe > 0.0 && stage != Stage::Hamlet {
        return Err(TrainError::Invalid(format!(
            "--memory-probe reads the memory module's output; {stage} has none (use it with hamlet)"
        )));
    }
    let probed = stage == Stage::Scene || memory_probe > 0.0;
    if gripper_offsets > 0.0 && !probed {
        return Err(TrainError::Invalid(format!(
            "--gripper-offsets is a target of the scene stage or of hamlet's --memory-probe; \
             {stage} without them has no scene probe"
        )));
    }
    let scene_out = if probed {
        scene::target_width(datasets, gripper_offsets as f32)?
    } else {
        0
    };
    if args.instruction_conditioning {
        if matches!(stage, Stage::Scene | Stage::Tcl) {
            return Err(TrainError::Invalid(format!(
                "--instruction-conditioning is a path into the action head; {stage} trains none \
                 (use it with base, hamlet or multiframe)"
            )));
        }
        ckpt.config.action_head.instruction_conditioning = true;
    }
    let missing = MissingTensors {
        scene_out,
        memory_probe: memory_probe > 0.0,
        state_mask_token: args.state_mask_token,
    };
    fill_missing_tensors(&mut ckpt, stage, seed, missing)?;
    let history_length = match (stage.uses_history(), args.history) {
        (true, Some(t)) => t,
        _ => ckpt.config.hamlet.history_length,
    };
    let history_stride = match (stage.uses_history(), args.history_stride) {
        (true, Some(0)) => {
            return Err(TrainError::Invalid(
                "--history-stride 0: expected the steps between history frames, at least 1".into(),
            ))
        }
        (true, Some(k)) => Some(k),
        (false, Some(_)) => {
            return Err(TrainError::Invalid(format!(
                "--history-stride is for the stages that read a history (hamlet, multiframe); \
                 {stage} reads one frame"
            )))
        }
        (_, None) => ckpt.config.hamlet.history_stride,
    };
    let history_recent = match (stage.uses_history(), &args.history_recent) {
        (true, Some(recent)) => recent.clone(),
        (false, Some(_)) => {
            return Err(TrainError::Invalid(format!(
                "--history-recent is for the stages that read a history (hamlet, multiframe); \
                 {stage} reads one frame"
            )))
        }
        (_, None) => ckpt.config.hamlet.history_recent.clone(),
    };
    let run = RunConfig {
        stage,
        total_steps: args.steps.unwrap_or(2000),
        batch: args.batch.unwrap_or(16).max(1),
        lr: args.lr.unwrap_or(1e-4),
        seed,
        warmup_ratio: args.warmup_ratio.unwrap_or(0.05),
        max_grad_norm: args.max_grad_norm.unwrap_or(1.0),
        adamw: AdamWConfig {
            weight_decay: args.weight_decay.unwrap_or(1e-5),
            ..AdamWConfig::default()
        },
        history_length,
        history_stride,
        history_recent,
        data: args.data.clone(),
        data_repeat: checked_data_repeat(&args.data, &args.data_repeat)?,
        trim_end: checked_trim_end(&args.data, &args.trim_end)?,
        init: args.init.clone(),
        freeze: args.freeze.clone(),
        state_dropout: args.state_dropout.unwrap_or(0.0),
        state_mask_token: args.state_mask_token,
        instruction_conditioning: ckpt.config.action_head.instruction_conditioning,
        hold_dims: args.hold_dims.clone(),
        lead_weight: args.lead_weight,
        gripper_offsets,
        memory_probe,
        cache_dtype: args.cache_dtype.unwrap_or_default(),
        ema_decay: args.ema_decay.unwrap_or(0.0),
    };
    if !(0.0..1.0).contains(&run.ema_decay) {
        return Err(TrainError::Invalid(format!(
            "--ema-decay {} is not a decay in [0, 1) (0 turns the average off)",
            run.ema_decay
        )));
    }
    if run.lead_weight.is_some() && matches!(stage, Stage::Scene | Stage::Tcl) {
        return Err(TrainError::Invalid(format!(
            "--lead-weight weighs the flow-matching loss; {stage} trains no action head (use it \
             with base, hamlet or multiframe)"
        )));
    }
    if !run.hold_dims.is_empty() && matches!(stage, Stage::Scene | Stage::Tcl) {
        return Err(TrainError::Invalid(format!(
            "--hold-dims shapes the action targets; {stage} trains no action head (use it with \
             base, hamlet or multiframe)"
        )));
    }
    if !(0.0..1.0).contains(&run.state_dropout) {
        return Err(TrainError::Invalid(format!(
            "--state-dropout {} is not a probability in [0, 1)",
            run.state_dropout
        )));
    }
    if run.state_mask_token && run.state_dropout == 0.0 {
        return Err(TrainError::Invalid(
            "--state-mask-token is how --state-dropout hides a state: pass --state-dropout P \
             (P > 0) with it"
                .into(),
        ));
    }
    if run.state_mask_token && matches!(stage, Stage::Scene | Stage::Tcl) {
        return Err(TrainError::Invalid(format!(
            "--state-mask-token is a token of the action head; {stage} trains none (use it with \
             base, hamlet or multiframe)"
        )));
    }
    Ok((run, ckpt))
}

/// A per-directory list (`--data-repeat`, `--trim-end`) as stored: empty when it is empty or
/// every count is `plain` (the plain run, which then keeps the trainer_state.json of runs made
/// before the flag existed), else one count per `--data` directory, in its order.
fn per_directory<T: Copy + PartialEq>(
    flag: &str,
    data: &[PathBuf],
    counts: &[T],
    plain: T,
) -> Result<Vec<T>, TrainError> {
    if !counts.is_empty() && counts.len() != data.len() {
        return Err(TrainError::Invalid(format!(
            "{flag} has {} counts for {} --data directories: give one per directory, in the \
             same order",
            counts.len(),
            data.len()
        )));
    }
    Ok(if counts.iter().all(|&c| c == plain) {
        Vec::new()
    } else {
        counts.to_vec()
    })
}

/// `--trim-end` as stored (0 keeps a directory's episodes whole). Whether each episode keeps a
/// frame is checked when the data is opened.
fn checked_trim_end(data: &[PathBuf], trim: &[usize]) -> Result<Vec<usize>, TrainError> {
    per_directory("--trim-end", data, trim, 0)
}

/// `--data-repeat` as stored, each count ≥ 1.
fn checked_data_repeat(data: &[PathBuf], repeat: &[u32]) -> Result<Vec<u32>, TrainError> {
    let stored = per_directory("--data-repeat", data, repeat, 1)?;
    if let Some(i) = stored.iter().position(|&r| r == 0) {
        return Err(TrainError::Invalid(format!(
            "--data-repeat: count {} (for {}) is 0; a count is at least 1 (leave the directory \
             out of --data to skip it)",
            i + 1,
            data[i].display()
        )));
    }
    Ok(stored)
}

/// The frames of one pass with each dataset's frames `repeat[dataset]` times over (the batch
/// order shuffles them like any others). An empty `repeat` leaves the pool as it is.
fn repeated_pool(pool: Vec<FrameRef>, repeat: &[u32]) -> Vec<FrameRef> {
    if repeat.is_empty() {
        return pool;
    }
    pool.into_iter()
        .flat_map(|f| std::iter::repeat_n(f, repeat[f.dataset] as usize))
        .collect()
}

/// Every instruction of the datasets, in order of first appearance.
fn instructions_of(datasets: &[LeRobotDataset]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for t in datasets.iter().flat_map(|d| d.tasks().values()) {
        if !out.contains(t) {
            out.push(t.clone());
        }
    }
    out
}

fn load_config(spec: &str) -> Result<PolicyConfig, TrainError> {
    if spec == "tiny" {
        return Ok(PolicyConfig::tiny());
    }
    let path = PathBuf::from(spec);
    let text = std::fs::read_to_string(&path).map_err(|cause| TrainError::Io {
        path: path.clone(),
        cause,
    })?;
    serde_json::from_str(&text).map_err(|e| TrainError::State {
        path,
        message: format!("not a policy config (config.json): {e}"),
    })
}

/// What a run adds beside the stage's own modules, for [`fill_missing_tensors`].
struct MissingTensors {
    /// The scene target's width (the scene stage's probes, and with `memory_probe` the hamlet
    /// stage's `memory_probe.`, are made for it).
    scene_out: usize,
    memory_probe: bool,
    /// `--state-mask-token`: the action head's state mask token.
    state_mask_token: bool,
}

/// A stage may need tensors its init checkpoint lacks (a trimmed single-frame checkpoint without
/// the memory module, or without the TCL projector): they start from the model's own init.
fn fill_missing_tensors(
    ckpt: &mut Checkpoint,
    stage: Stage,
    seed: u64,
    missing: MissingTensors,
) -> Result<(), TrainError> {
    let MissingTensors {
        scene_out,
        memory_probe,
        state_mask_token,
    } = missing;
    let cfg = ckpt.config.clone();
    let d = cfg.feature_dim();
    if stage == Stage::Hamlet {
        // The memory probe is a training aid of one run: kept only where this run trains it
        // (a hamlet run without --memory-probe would hold it frozen and unread), and made
        // afresh where its width is not this run's target's.
        let fits = ckpt
            .tensors
            .get(&format!("{MEMORY_PROBE_PREFIX}bias"))
            .is_some_and(|t| t.dims() == [scene_out]);
        if !(memory_probe && fits) {
            ckpt.tensors
                .retain(|k, _| !k.starts_with(MEMORY_PROBE_PREFIX));
        }
    }
    if stage == Stage::Scene {
        // A probe of another width (data with another scene vector) starts afresh.
        let fits = ckpt
            .tensors
            .get(&format!("{}moments.bias", scene::PROBE_PREFIX))
            .is_some_and(|t| t.dims() == [scene_out]);
        if !fits {
            ckpt.tensors
                .retain(|k, _| !k.starts_with(scene::PROBE_PREFIX));
            ckpt.stats.scene_target = None;
        }
    }
    let needs = |prefix: &str| !ckpt.tensors.keys().any(|k| k.starts_with(prefix));
    let (memory, projector, probe) = (
        stage == Stage::Hamlet && needs("memory_transformer."),
        stage == Stage::Tcl && needs("action_head.moment_to_repr."),
        stage == Stage::Scene && needs(scene::PROBE_PREFIX),
    );
    let memory_probe = stage == Stage::Hamlet && memory_probe && needs(MEMORY_PROBE_PREFIX);
    let head_stage = matches!(stage, Stage::Base | Stage::Hamlet | Stage::Multiframe);
    let mask_token =
        state_mask_token && head_stage && needs(&format!("action_head.{STATE_MASK_TOKEN}"));
    let instruction_proj = cfg.action_head.instruction_conditioning
        && head_stage
        && needs(&format!("action_head.{INSTRUCTION_PROJ}."));
    if !memory && !projector && !probe && !memory_probe && !mask_token && !instruction_proj {
        return Ok(());
    }
    let made = init_tensors(seed, |vb| {
        if probe {
            scene::SceneProbe::new(
                cfg.hamlet.moment_tokens,
                d,
                scene_out,
                vb.pp(scene::PROBE_PREFIX.trim_end_matches('.')),
            )?;
        }
        if memory {
            MemoryModule::new(&cfg.hamlet.memory, d, vb.pp("memory_transformer"))?;
        }
        if projector {
            MomentProjector::new(d, vb.pp("action_head").pp("moment_to_repr"))?;
        }
        if mask_token {
            ActionHead::init_state_mask_token(&cfg.action_head, vb.pp("action_head"))?;
        }
        if instruction_proj {
            ActionHead::init_instruction_proj(d, &cfg.action_head, vb.pp("action_head"))?;
        }
        if memory_probe {
            MemoryProbe::new(
                cfg.hamlet.moment_tokens,
                d,
                scene_out,
                vb.pp(MEMORY_PROBE_PREFIX.trim_end_matches('.')),
            )?;
        }
        Ok(())
    })?;
    tracing::info!(
        "initialised {} tensors missing from the init checkpoint",
        made.len()
    );
    ckpt.tensors.extend(made);
    Ok(())
}

/// Step → batch: epoch e = step / batches-per-epoch is [`MultiDataset::epoch_batches`]'s order
/// for (seed, e); the last batch of an epoch may be shorter.
struct Batcher {
    pool: Vec<FrameRef>,
    batch: usize,
    seed: u64,
    epoch: Option<(u64, Vec<Vec<FrameRef>>)>,
}

impl Batcher {
    fn frames(&mut self, step: u64) -> Vec<FrameRef> {
        let per_epoch = self.pool.len().div_ceil(self.batch) as u64;
        let (epoch, index) = (step / per_epoch, (step % per_epoch) as usize);
        if self.epoch.as_ref().map(|(e, _)| *e) != Some(epoch) {
            let order = MultiDataset::shuffled(&self.pool, self.seed, epoch);
            self.epoch = Some((
                epoch,
                order.chunks(self.batch).map(<[FrameRef]>::to_vec).collect(),
            ));
        }
        self.epoch
            .as_ref()
            .and_then(|(_, b)| b.get(index).cloned())
            .unwrap_or_default()
    }
}

/// What a checkpoint writes.
struct Trainer {
    stage: Stage,
    out: PathBuf,
    /// The starting checkpoint; its tensors are replaced by the trained ones at each save.
    ckpt: Checkpoint,
    cfg: PolicyConfig,
    params: Params,
    state: TrainerState,
    /// `--ema-decay`'s average: what the checkpoints hold in place of the stepped weights.
    ema: Option<Ema>,
}

impl Trainer {
    /// Writes the checkpoint directory, the optimizer state and (last) the trainer state. Each
    /// file goes to a staging directory first and is then renamed into place, so a crash while
    /// writing never leaves a half-written file under its real name.
    /// With `keep`, the checkpoint (no optimizer state) is also written to
    /// [`kept_checkpoint_dir`].
    fn save(&mut self, opt: &AdamW, keep: bool) -> Result<(), TrainError> {
        let staging = self.out.join(".saving");
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |cause| TrainError::Io { path, cause }
        };
        std::fs::create_dir_all(&staging).map_err(io(&staging))?;
        let mut ckpt = self.ckpt.clone();
        ckpt.config = self.cfg.clone();
        ckpt.tensors = self.params.snapshot()?;
        let mut resume_only = vec![OPTIMIZER_FILE];
        if let Some(ema) = &self.ema {
            ckpt.tensors.extend(ema.weights()?);
            let path = staging.join(TRAINING_WEIGHTS_FILE);
            ema::save_training_weights(&self.params.trainable(), &path).map_err(|e| {
                TrainError::State {
                    path,
                    message: format!("cannot write the stepped weights: {e}"),
                }
            })?;
            resume_only.push(TRAINING_WEIGHTS_FILE);
        }
        ckpt.save(&staging)?;
        opt.save(&staging.join(OPTIMIZER_FILE))?;
        let state_json =
            serde_json::to_string_pretty(&self.state).map_err(|e| TrainError::State {
                path: staging.join(TRAINER_STATE_FILE),
                message: e.to_string(),
            })?;
        std::fs::write(staging.join(TRAINER_STATE_FILE), state_json + "\n")
            .map_err(io(&staging.join(TRAINER_STATE_FILE)))?;
        use crate::model::checkpoint::{CONFIG_FILE, STATS_FILE, TOKENIZER_FILE, WEIGHTS_FILE};
        let written = [CONFIG_FILE, WEIGHTS_FILE, TOKENIZER_FILE, STATS_FILE];
        for name in written
            .into_iter()
            .chain(resume_only)
            .chain([TRAINER_STATE_FILE])
        {
            let dst = self.out.join(name);
            std::fs::rename(staging.join(name), &dst).map_err(io(&dst))?;
        }
        std::fs::remove_dir(&staging).map_err(io(&staging))?;
        if keep {
            // A copy of the files just written (the optimizer state is for resuming only).
            let kept = kept_checkpoint_dir(&self.out, self.state.step);
            std::fs::create_dir_all(&kept).map_err(io(&kept))?;
            for name in [
                CONFIG_FILE,
                WEIGHTS_FILE,
                TOKENIZER_FILE,
                STATS_FILE,
                TRAINER_STATE_FILE,
            ] {
                let dst = kept.join(name);
                std::fs::copy(self.out.join(name), &dst).map_err(io(&dst))?;
            }
        }
        tracing::debug!(
            stage = self.stage.as_str(),
            step = self.state.step,
            "checkpoint written to {}",
            self.out.display()
        );
        Ok(())
    }
}

/// Where `--keep-checkpoints` keeps the checkpoint of `step`: `out/step-NNNNNN`.
pub fn kept_checkpoint_dir(out: &Path, step: u64) -> PathBuf {
    out.join(format!("step-{step:06}"))
}

fn progress_bar(hidden: bool, total: u64, position: u64, stage: Stage) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(
        Some(total),
        if hidden {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        },
    );
    if let Ok(style) = ProgressStyle::with_template(
        "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} {msg} ({per_sec}, ETA {eta_precise})",
    ) {
        bar.set_style(style);
    }
    bar.set_prefix(format!("train {stage}"));
    bar.set_position(position);
    bar.reset_eta();
    bar
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(dataset: usize, frame: usize) -> FrameRef {
        FrameRef {
            dataset,
            episode: 0,
            frame,
        }
    }

    /// `hamlet` prints errors with `{err:#}`, which appends every source: a tensor error is
    /// named once, by each layer that wraps it (train → checkpoint → optimizer → policy).
    #[test]
    fn tensor_errors_are_printed_once() {
        let tensor = || candle_core::Error::Msg("checkpoint is missing tensor `w`".into());
        let chain = |err: anyhow::Error| format!("{err:#}");
        let printed = [
            chain(TrainError::from(tensor()).into()),
            chain(TrainError::from(CheckpointError::from(tensor())).into()),
            chain(TrainError::from(OptimError::from(tensor())).into()),
            chain(crate::model::policy::PolicyError::from(tensor()).into()),
        ];
        for line in printed {
            assert_eq!(line.matches("missing tensor").count(), 1, "{line}");
        }
    }

    #[test]
    fn repeated_pool_holds_each_dataset_its_count_of_times() {
        let pool = vec![frame(0, 0), frame(0, 1), frame(1, 0), frame(2, 0)];
        let out = repeated_pool(pool.clone(), &[1, 3, 2]);
        let count = |f: FrameRef| out.iter().filter(|&&g| g == f).count();
        assert_eq!(out.len(), 2 + 3 + 2);
        assert_eq!(count(frame(0, 0)), 1);
        assert_eq!(count(frame(0, 1)), 1);
        assert_eq!(count(frame(1, 0)), 3);
        assert_eq!(count(frame(2, 0)), 2);
        assert_eq!(repeated_pool(pool.clone(), &[]), pool);
    }

    #[test]
    fn trim_end_is_checked_against_the_data() {
        let data: Vec<PathBuf> = vec!["a".into(), "b".into()];
        assert_eq!(checked_trim_end(&data, &[]).unwrap(), Vec::<usize>::new());
        // All zeros is the plain run, stored as such.
        assert_eq!(
            checked_trim_end(&data, &[0, 0]).unwrap(),
            Vec::<usize>::new()
        );
        assert_eq!(checked_trim_end(&data, &[0, 16]).unwrap(), vec![0, 16]);
        let err = checked_trim_end(&data, &[16]).unwrap_err().to_string();
        assert!(err.contains("1 counts for 2 --data directories"), "{err}");
    }

    #[test]
    fn data_repeat_is_checked_against_the_data() {
        let data: Vec<PathBuf> = vec!["a".into(), "b".into()];
        assert_eq!(checked_data_repeat(&data, &[]).unwrap(), Vec::<u32>::new());
        // All ones is the plain run, stored as such.
        assert_eq!(
            checked_data_repeat(&data, &[1, 1]).unwrap(),
            Vec::<u32>::new()
        );
        assert_eq!(checked_data_repeat(&data, &[1, 4]).unwrap(), vec![1, 4]);
        let err = checked_data_repeat(&data, &[2]).unwrap_err().to_string();
        assert!(err.contains("1 counts for 2 --data directories"), "{err}");
        let err = checked_data_repeat(&data, &[1, 0]).unwrap_err().to_string();
        assert!(err.contains("count 2 (for b) is 0"), "{err}");
    }
}
