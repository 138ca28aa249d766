//! Parity checks: run named components of a checkpoint on inputs stored in a reference
//! safetensors file and compare with the outputs stored beside them.
//!
//! This is how `cargo test` checks the model against the NumPy golden fixtures, and how a user
//! verifies a checkpoint converted from PyTorch (`hamlet model check-parity`). Tensor names:
//!
//! | component | inputs | output |
//! |---|---|---|
//! | `memory` | `memory.input` [B, T·n_m, d] | `memory.output` [B, T·n_m, d] (final norm included) |
//! | `action_head` | `action_head.input.vl` [B, L, d], `action_head.input.state` [B, S] (normalized), `action_head.input.noise` [B, k, A] | `action_head.output` [B, k, A] (after the Euler steps) |
//! | `backbone` | `backbone.input.images` [B, V, H, W, 3] (0..1), `backbone.input.tokens` [B, L] (int64) | `backbone.output` [B, L', d] (moment rows included) |
//!
//! The relative error is `max |ours − reference| / max |reference|`: a scale-aware error that
//! stays meaningful where single reference elements are near zero.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Tensor};

use crate::model::action_head::ActionHead;
use crate::model::backbone::Backbone;
use crate::model::checkpoint::Checkpoint;
use crate::model::memory::MemoryModule;

/// Default tolerance on the relative error.
pub const DEFAULT_TOLERANCE: f64 = 1e-4;

#[derive(Debug, thiserror::Error)]
pub enum ParityError {
    #[error("cannot read reference file {path}: {message}")]
    Read { path: String, message: String },
    #[error("reference file holds no component inputs: expected `memory.input`, `action_head.input.vl` or `backbone.input.images` (see the README for the names)")]
    Empty,
    #[error("reference component `{component}` is incomplete: missing tensor `{tensor}`")]
    Missing {
        component: &'static str,
        tensor: String,
    },
    #[error("component `{component}`: {message}")]
    Run {
        component: &'static str,
        message: String,
    },
}

/// One component's comparison.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ComponentReport {
    pub component: &'static str,
    pub shape: Vec<usize>,
    pub max_abs_error: f64,
    pub max_rel_error: f64,
    pub tolerance: f64,
    pub passed: bool,
}

/// Reads a reference file (any float dtype is converted to f32; token ids stay integers).
pub fn read_reference(path: &Path) -> Result<HashMap<String, Tensor>, ParityError> {
    candle_core::safetensors::load(path, &candle_core::Device::Cpu).map_err(|e| ParityError::Read {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Runs every component whose inputs are present in `reference`.
pub fn check_parity(
    checkpoint: &Checkpoint,
    reference: &HashMap<String, Tensor>,
    tolerance: f64,
) -> Result<Vec<ComponentReport>, ParityError> {
    let cfg = &checkpoint.config;
    let d = cfg.feature_dim();
    let vb = checkpoint.var_builder();
    let mut reports = Vec::new();

    let get = |component: &'static str, name: &str| -> Result<Tensor, ParityError> {
        reference
            .get(name)
            .cloned()
            .ok_or_else(|| ParityError::Missing {
                component,
                tensor: name.to_string(),
            })
    };
    let run = |component: &'static str| {
        move |e: candle_core::Error| ParityError::Run {
            component,
            message: e.to_string(),
        }
    };

    if reference.contains_key("memory.input") {
        let c = "memory";
        let input = f32(get(c, "memory.input")?).map_err(run(c))?;
        let expected = get(c, "memory.output")?;
        let module = MemoryModule::new(&cfg.hamlet.memory, d, vb.pp("memory_transformer"))
            .map_err(run(c))?;
        let out = module
            .forward(&input, cfg.hamlet.moment_tokens)
            .map_err(run(c))?;
        reports.push(compare(c, &out, &expected, tolerance).map_err(run(c))?);
    }
    if reference.contains_key("action_head.input.vl") {
        let c = "action_head";
        let vl = f32(get(c, "action_head.input.vl")?).map_err(run(c))?;
        let state = f32(get(c, "action_head.input.state")?).map_err(run(c))?;
        let noise = f32(get(c, "action_head.input.noise")?).map_err(run(c))?;
        let expected = get(c, "action_head.output")?;
        let head = ActionHead::new(&cfg.action_head, d, vb.pp("action_head")).map_err(run(c))?;
        // An instruction-conditioned head's fixture holds the instruction's token ids; the
        // summary comes from the backbone's embeddings, as served.
        let instruction = if head.reads_instruction() {
            let tokens = get(c, "action_head.input.tokens")?
                .to_dtype(DType::U32)
                .map_err(run(c))?;
            let backbone = Backbone::new(cfg, vb.clone()).map_err(run(c))?;
            Some(backbone.instruction_summary(&tokens).map_err(run(c))?)
        } else {
            None
        };
        let out = head
            .sample(&vl, &state, &noise, instruction.as_ref())
            .map_err(run(c))?;
        reports.push(compare(c, &out, &expected, tolerance).map_err(run(c))?);
    }
    if reference.contains_key("backbone.input.images") {
        let c = "backbone";
        let images = f32(get(c, "backbone.input.images")?).map_err(run(c))?;
        let tokens = get(c, "backbone.input.tokens")?
            .to_dtype(DType::U32)
            .map_err(run(c))?;
        let expected = get(c, "backbone.output")?;
        let backbone = Backbone::new(cfg, vb.clone()).map_err(run(c))?;
        let out = backbone.forward(&images, &tokens, true).map_err(run(c))?;
        reports.push(compare(c, &out, &expected, tolerance).map_err(run(c))?);
    }
    if reports.is_empty() {
        return Err(ParityError::Empty);
    }
    Ok(reports)
}

fn f32(t: Tensor) -> candle_core::Result<Tensor> {
    t.to_dtype(DType::F32)
}

fn compare(
    component: &'static str,
    ours: &Tensor,
    reference: &Tensor,
    tolerance: f64,
) -> candle_core::Result<ComponentReport> {
    let reference = reference.to_dtype(DType::F32)?;
    if ours.dims() != reference.dims() {
        candle_core::bail!(
            "output shape {:?} differs from the reference's {:?}",
            ours.dims(),
            reference.dims()
        );
    }
    let ours: Vec<f32> = ours.flatten_all()?.to_vec1()?;
    let theirs: Vec<f32> = reference.flatten_all()?.to_vec1()?;
    let mut max_abs = 0f64;
    let mut scale = 0f64;
    for (a, b) in ours.iter().zip(&theirs) {
        let diff = (*a as f64 - *b as f64).abs();
        // A NaN anywhere must fail the check, so it propagates as an infinite error.
        max_abs = if diff.is_nan() {
            f64::INFINITY
        } else {
            max_abs.max(diff)
        };
        scale = scale.max((*b as f64).abs());
    }
    let max_rel = max_abs / scale.max(f64::MIN_POSITIVE);
    Ok(ComponentReport {
        component,
        shape: reference.dims().to_vec(),
        max_abs_error: max_abs,
        max_rel_error: max_rel,
        tolerance,
        passed: max_rel <= tolerance,
    })
}
