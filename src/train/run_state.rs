//! What a run is fixed to and how far it got: `trainer_state.json` (the [`RunConfig`] and the
//! loss history), and the check that `--resume` flags agree with the saved run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::lead_weight::LeadWeight;
use super::optim::AdamWConfig;
use super::{CacheDtype, Stage, TrainArgs, TrainError};

/// `trainer_state.json` in the output directory.
pub const TRAINER_STATE_FILE: &str = "trainer_state.json";
/// `optimizer.safetensors` in the output directory.
pub const OPTIMIZER_FILE: &str = "optimizer.safetensors";
/// `training_weights.safetensors` in the output directory of a `--ema-decay` run: the weights the
/// optimizer steps (the checkpoint's `model.safetensors` holds their average).
pub const TRAINING_WEIGHTS_FILE: &str = "training_weights.safetensors";

/// Hyper-parameters a run is fixed to; stored in `trainer_state.json` and checked on resume.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    pub stage: Stage,
    pub total_steps: u64,
    pub batch: usize,
    pub lr: f64,
    pub seed: u64,
    pub warmup_ratio: f64,
    pub max_grad_norm: f64,
    pub adamw: AdamWConfig,
    pub history_length: usize,
    /// `--history-stride` as resolved (absent: the action horizon; runs saved before it existed
    /// had that).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub history_stride: Option<usize>,
    /// `--history-recent` as resolved (empty: none; runs saved before it existed had none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub history_recent: Vec<usize>,
    pub data: Vec<PathBuf>,
    /// `--data-repeat`, one count per `data` entry (empty: 1 each; runs saved before it existed
    /// had none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub data_repeat: Vec<u32>,
    /// `--trim-end`, frames left out per `data` entry (empty: none; runs saved before it
    /// existed had none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trim_end: Vec<usize>,
    pub init: Option<PathBuf>,
    /// Name prefixes frozen on top of the stage's own choice (`--freeze`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub freeze: Vec<String>,
    /// `--state-dropout` (0 when absent: runs saved before it existed had none).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub state_dropout: f64,
    /// `--state-mask-token` (false when absent: runs saved before it existed zeroed the state).
    #[serde(default, skip_serializing_if = "is_false")]
    pub state_mask_token: bool,
    /// The run's action head reads the instruction (`--instruction-conditioning`, or an init
    /// checkpoint that had it; false when absent: runs saved before it existed had none).
    #[serde(default, skip_serializing_if = "is_false")]
    pub instruction_conditioning: bool,
    /// `--hold-dims` (empty when absent: runs saved before it existed repeated every dimension).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub hold_dims: Vec<usize>,
    /// `--lead-weight` (absent: off; runs saved before it existed had none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lead_weight: Option<LeadWeight>,
    /// `--gripper-offsets` (0 when absent: runs saved before it existed had none).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub gripper_offsets: f64,
    /// `--memory-probe` (0 when absent: runs saved before it existed had none).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub memory_probe: f64,
    /// `--cache-dtype` (f32 when absent: runs saved before it existed cached in f32).
    #[serde(default, skip_serializing_if = "CacheDtype::is_f32")]
    pub cache_dtype: CacheDtype,
    /// `--ema-decay` (0 when absent: off; runs saved before it existed had none).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub ema_decay: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn is_false(v: &bool) -> bool {
    !*v
}

/// One step of the loss history.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepLog {
    pub step: u64,
    pub loss: f64,
    pub lr: f64,
    pub grad_norm: f64,
    /// Stage-specific numbers (TCL: `pos_sim`, `neg_sim`, `accuracy`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub metrics: BTreeMap<String, f64>,
}

/// `trainer_state.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainerState {
    pub run: RunConfig,
    /// Steps done (the next step to run).
    pub step: u64,
    pub log: Vec<StepLog>,
}

impl TrainerState {
    pub fn load(dir: &Path) -> Result<Self, TrainError> {
        let path = dir.join(TRAINER_STATE_FILE);
        let text = std::fs::read_to_string(&path).map_err(|cause| TrainError::Io {
            path: path.clone(),
            cause,
        })?;
        serde_json::from_str(&text).map_err(|e| TrainError::State {
            path,
            message: format!("not a trainer state: {e}"),
        })
    }
}

/// On resume, flags given explicitly must agree with the saved run.
pub(super) fn check_resume(
    stage: Stage,
    args: &TrainArgs,
    run: &RunConfig,
    path: &Path,
) -> Result<(), TrainError> {
    let mut conflicts = Vec::new();
    if stage != run.stage {
        conflicts.push(format!("stage {stage} (saved: {})", run.stage));
    }
    let mut check = |name: &str, given: Option<String>, saved: String| {
        if let Some(g) = given {
            if g != saved {
                conflicts.push(format!("--{name} {g} (saved: {saved})"));
            }
        }
    };
    check(
        "steps",
        args.steps.map(|v| v.to_string()),
        run.total_steps.to_string(),
    );
    check(
        "batch",
        args.batch.map(|v| v.max(1).to_string()),
        run.batch.to_string(),
    );
    check("lr", args.lr.map(|v| v.to_string()), run.lr.to_string());
    check(
        "seed",
        args.seed.map(|v| v.to_string()),
        run.seed.to_string(),
    );
    check(
        "weight-decay",
        args.weight_decay.map(|v| v.to_string()),
        run.adamw.weight_decay.to_string(),
    );
    check(
        "warmup-ratio",
        args.warmup_ratio.map(|v| v.to_string()),
        run.warmup_ratio.to_string(),
    );
    check(
        "max-grad-norm",
        args.max_grad_norm.map(|v| v.to_string()),
        run.max_grad_norm.to_string(),
    );
    check(
        "freeze",
        (!args.freeze.is_empty()).then(|| args.freeze.join(",")),
        run.freeze.join(","),
    );
    check(
        "state-dropout",
        args.state_dropout.map(|v| v.to_string()),
        run.state_dropout.to_string(),
    );
    let show_dims = |d: &[usize]| {
        if d.is_empty() {
            "none".to_string()
        } else {
            d.iter().map(usize::to_string).collect::<Vec<_>>().join(",")
        }
    };
    check(
        "hold-dims",
        (!args.hold_dims.is_empty()).then(|| show_dims(&args.hold_dims)),
        show_dims(&run.hold_dims),
    );
    check(
        "lead-weight",
        args.lead_weight.map(|lw| lw.to_string()),
        run.lead_weight
            .map_or("off".to_string(), |lw| lw.to_string()),
    );
    check(
        "gripper-offsets",
        args.gripper_offsets.map(|v| v.to_string()),
        run.gripper_offsets.to_string(),
    );
    check(
        "memory-probe",
        args.memory_probe.map(|v| v.to_string()),
        run.memory_probe.to_string(),
    );
    check(
        "ema-decay",
        args.ema_decay.map(|v| v.to_string()),
        run.ema_decay.to_string(),
    );
    check(
        "cache-dtype",
        args.cache_dtype.map(|v| v.to_string()),
        run.cache_dtype.to_string(),
    );
    // A flag: given, it must match; absent, the saved run's choice goes on.
    let show_mask = |m: bool| {
        if m {
            "the mask token"
        } else {
            "the state zeroed"
        }
        .to_string()
    };
    check(
        "state-mask-token",
        args.state_mask_token.then(|| show_mask(true)),
        show_mask(run.state_mask_token),
    );
    let show_on = |on: bool| if on { "on" } else { "off" }.to_string();
    check(
        "instruction-conditioning",
        args.instruction_conditioning.then(|| show_on(true)),
        show_on(run.instruction_conditioning),
    );
    check(
        "data-repeat",
        (!args.data_repeat.is_empty()).then(|| show_counts(&args.data_repeat, 1, "1 each")),
        show_counts(&run.data_repeat, 1, "1 each"),
    );
    check(
        "trim-end",
        (!args.trim_end.is_empty()).then(|| show_counts(&args.trim_end, 0, "none")),
        show_counts(&run.trim_end, 0, "none"),
    );
    if stage.uses_history() {
        check(
            "history",
            args.history.map(|v| v.to_string()),
            run.history_length.to_string(),
        );
        let show_stride =
            |s: Option<usize>| s.map_or("the action horizon".into(), |k| k.to_string());
        check(
            "history-stride",
            args.history_stride.map(|k| show_stride(Some(k))),
            show_stride(run.history_stride),
        );
        let show_recent = |r: &[usize]| {
            if r.is_empty() {
                "none".to_string()
            } else {
                r.iter().map(usize::to_string).collect::<Vec<_>>().join(",")
            }
        };
        check(
            "history-recent",
            args.history_recent.as_deref().map(show_recent),
            show_recent(&run.history_recent),
        );
    }
    if args.data != run.data {
        tracing::warn!(
            "resuming with --data {:?} where the run was started with {:?}: batches will differ",
            args.data,
            run.data
        );
    }
    if conflicts.is_empty() {
        Ok(())
    } else {
        Err(TrainError::State {
            path: path.to_path_buf(),
            message: format!(
                "cannot resume with different settings: {}",
                conflicts.join(", ")
            ),
        })
    }
}

/// A per-directory list (`--data-repeat`, `--trim-end`) as `check_resume` compares it: all
/// `plain` (or empty) is the plain run, shown as `label`.
fn show_counts<T: ToString + PartialEq>(counts: &[T], plain: T, label: &str) -> String {
    if counts.iter().all(|c| *c == plain) {
        label.to_string()
    } else {
        counts
            .iter()
            .map(T::to_string)
            .collect::<Vec<_>>()
            .join(",")
    }
}
