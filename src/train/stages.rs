//! The four training stages (DESIGN §2, "Training stages"): which tensors each one trains, how it
//! composes the model — exactly as [`crate::model::policy::Policy`] serves it — and its loss.
//!
//! | stage | trains | conditioning of the action head / loss |
//! |---|---|---|
//! | base | backbone (vision, connector, LM, moment tokens) + action head | backbone features of the frame, moment rows included (`single_frame`) / flow matching |
//! | tcl | moment tokens + `action_head.moment_to_repr` | — / InfoNCE over [z·z⁺, z·z⁻]/τ, label 0 |
//! | hamlet | memory module + action head | [prefix; last n_m rows of memory([m'_{t−(T−1)k}; …; m'_t])] / flow matching |
//! | multiframe | backbone except moment tokens + action head | backbone over the T frames' views, no moment tokens / flow matching |
//!
//! Randomness is a pure function of (seed, step): flow-matching noise and times here, TCL
//! negatives and augmentations in [`MultiDataset::tcl_batch`], batch order in the trainer.
//!
//! Padded action rows (past an episode's end, flagged in `Sample::action_is_pad`) are kept in the
//! loss as the data layer fills them: the episode's last action repeated (which holds the robot
//! still where actions are poses), with `--hold-dims` rate dimensions 0 instead (which holds it
//! still where they are velocities) — the same choice as GR00T, whose loss masks action
//! *dimensions* beyond the embodiment's width, never time steps.

use std::collections::{BTreeMap, HashMap};

use candle_core::{DType, Device, Tensor, D};
use image::RgbImage;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

use crate::data::{AugmentConfig, FrameRef, MultiDataset, Sample};
use crate::model::action_head::{ActionHead, MomentProjector};
use crate::model::backbone::Backbone;
use crate::model::config::PolicyConfig;
use crate::model::memory::MemoryModule;
use crate::model::preprocess::{rgb8_to_input, Stats};

use super::cache::FrameCache;
use super::feature_store::FeatureStore;
use super::params::Params;
use super::scene::{
    self, MemoryProbe, SceneProbe, SceneTargets, MEMORY_PROBE_PREFIX, PROBE_PREFIX,
};
use super::{Stage, TrainError};

/// TCL temperature τ.
pub const TCL_TEMPERATURE: f64 = 0.07;

/// Mixed into the seed of the flow-matching draws so they share no stream with the shuffle or
/// the TCL draws.
const FLOW_STREAM: u64 = 0xF10A_3A7C_4E55_0001;

/// The stream of the state-dropout draws: a separate one, so that runs without dropout keep
/// their noise and flow times bit for bit.
const STATE_DROPOUT_STREAM: u64 = 0x57A7_E0D2_0B0A_0002;

/// Whether `stage` trains the tensor `name` (DESIGN §2); everything else is frozen.
pub fn is_trainable(stage: Stage, name: &str) -> bool {
    let projector = name.starts_with("action_head.moment_to_repr.");
    let head = name.starts_with("action_head.") && !projector;
    let moments = name == "backbone.moment_tokens";
    let backbone = name.starts_with("backbone.");
    let memory = name.starts_with("memory_transformer.");
    let scene_probe = name.starts_with(PROBE_PREFIX);
    let memory_probe = name.starts_with(MEMORY_PROBE_PREFIX);
    match stage {
        Stage::Scene => backbone || scene_probe,
        Stage::Base => backbone || head,
        Stage::Tcl => moments || projector,
        Stage::Hamlet => memory || head || memory_probe,
        // No moment tokens in the multi-frame baseline's sequence: they would get no gradient.
        Stage::Multiframe => (backbone && !moments) || head,
    }
}

/// What every stage reads besides the model: the config, the tokenized instructions and the
/// normalization statistics.
pub struct StageInputs {
    pub cfg: PolicyConfig,
    /// Token ids of every instruction of the training data.
    pub tokens: HashMap<String, Vec<u32>>,
    pub stats: Stats,
    pub seed: u64,
    /// Probability of hiding a sample's state (`--state-dropout`).
    pub state_dropout: f64,
    /// How a hidden state is hidden: `true`, its state token is the learned mask token
    /// (`--state-mask-token`, GR00T N1.6); `false`, the normalized state becomes zeros.
    pub state_mask_token: bool,
    /// Per chunk position, the flow-matching loss's weight, [k] (`--lead-weight`; `None`: all 1).
    pub position_weights: Option<Tensor>,
    /// The dtype cached backbone outputs are kept in (`--cache-dtype`).
    pub cache_dtype: DType,
    /// The regression targets of the scene stage's probes, or of the hamlet stage's memory
    /// probe (`None` for every other stage and for hamlet without `--memory-probe`).
    pub scene: Option<SceneTargets>,
    /// `--memory-probe`: the memory probe's loss weight (0: off).
    pub memory_probe: f64,
    /// Where cached backbone outputs persist between runs (`--feature-cache`), if anywhere.
    pub feature_store: Option<FeatureStore>,
}

/// One step's loss (a scalar on the autograd graph) and numbers worth logging beside it.
pub struct StepLoss {
    pub loss: Tensor,
    pub metrics: Vec<(&'static str, f64)>,
}

/// A frame's frozen backbone output in stage 2.
#[derive(Debug, Clone)]
pub struct FrameFeatures {
    /// [S − n_m, d]: image and text rows.
    pub prefix: Tensor,
    /// [n_m, d]: m'.
    pub moments: Tensor,
}

/// The model of one stage, built over [`Params::var_builder`].
pub enum StageModel {
    /// base (single frame) and multiframe (T frames' views in one sequence).
    Frames {
        backbone: Backbone,
        head: ActionHead,
        multi_frame: bool,
    },
    /// base with every `backbone.` tensor frozen (`--freeze backbone.`, GR00T's fine-tuning
    /// split): the backbone's per-frame outputs are computed once and cached, as in stage 2.
    CachedFrames {
        backbone: Backbone,
        head: ActionHead,
        features: FrameCache<FrameFeatures>,
    },
    /// Vision pretraining: the backbone and two linear probes regress the scene vector.
    Scene {
        backbone: Backbone,
        probe: SceneProbe,
    },
    Tcl {
        backbone: Backbone,
        projector: MomentProjector,
        images: FrameCache<Tensor>,
        augment: AugmentConfig,
    },
    Hamlet {
        backbone: Backbone,
        memory: MemoryModule,
        head: ActionHead,
        features: FrameCache<FrameFeatures>,
        /// `--memory-probe`'s read-out, where the run trains one.
        probe: Option<MemoryProbe>,
    },
}

impl StageModel {
    pub fn build(stage: Stage, cfg: &PolicyConfig, params: &Params) -> Result<Self, TrainError> {
        let vb = params.var_builder();
        let d = cfg.feature_dim();
        let backbone = Backbone::new(cfg, vb.clone())?;
        let backbone_frozen = !params
            .trainable_names()
            .iter()
            .any(|n| n.starts_with("backbone."));
        Ok(match stage {
            Stage::Scene => {
                let out = params
                    .tensor_shape(&format!("{PROBE_PREFIX}moments.bias"))
                    .and_then(|s| s.first().copied())
                    .ok_or_else(|| {
                        TrainError::Invalid("the scene stage's checkpoint has no probe".into())
                    })?;
                StageModel::Scene {
                    probe: SceneProbe::new(
                        backbone.num_moment_tokens(),
                        d,
                        out,
                        vb.pp(PROBE_PREFIX.trim_end_matches('.')),
                    )?,
                    backbone,
                }
            }
            Stage::Base if backbone_frozen => StageModel::CachedFrames {
                backbone,
                head: ActionHead::new(&cfg.action_head, d, vb.pp("action_head"))?,
                features: FrameCache::default(),
            },
            Stage::Base | Stage::Multiframe => StageModel::Frames {
                backbone,
                head: ActionHead::new(&cfg.action_head, d, vb.pp("action_head"))?,
                multi_frame: stage == Stage::Multiframe,
            },
            Stage::Tcl => StageModel::Tcl {
                backbone,
                projector: MomentProjector::new(d, vb.pp("action_head").pp("moment_to_repr"))?,
                images: FrameCache::default(),
                augment: AugmentConfig::default(),
            },
            Stage::Hamlet => StageModel::Hamlet {
                probe: params
                    .tensor_shape(&format!("{MEMORY_PROBE_PREFIX}bias"))
                    .and_then(|s| s.first().copied())
                    .map(|out| {
                        MemoryProbe::new(
                            backbone.num_moment_tokens(),
                            d,
                            out,
                            vb.pp(MEMORY_PROBE_PREFIX.trim_end_matches('.')),
                        )
                    })
                    .transpose()?,
                backbone,
                memory: MemoryModule::new(&cfg.hamlet.memory, d, vb.pp("memory_transformer"))?,
                head: ActionHead::new(&cfg.action_head, d, vb.pp("action_head"))?,
                features: FrameCache::default(),
            },
        })
    }

    /// Frames that went through the frozen backbone (or vision tower) into a cache so far.
    pub fn cached_frames(&self) -> usize {
        match self {
            StageModel::Frames { .. } | StageModel::Scene { .. } => 0,
            StageModel::CachedFrames { features, .. } => features.computed_frames(),
            StageModel::Tcl { images, .. } => images.computed_frames(),
            StageModel::Hamlet { features, .. } => features.computed_frames(),
        }
    }

    /// Whether the stage caches the frozen backbone's per-frame outputs (what
    /// `--feature-cache` stores).
    pub fn caches_backbone_features(&self) -> bool {
        matches!(
            self,
            StageModel::CachedFrames { .. } | StageModel::Hamlet { .. }
        )
    }

    /// Seconds spent filling the cache (included in the run's time).
    pub fn cache_seconds(&self) -> f64 {
        match self {
            StageModel::Frames { .. } | StageModel::Scene { .. } => 0.0,
            StageModel::CachedFrames { features, .. } => features.compute_seconds(),
            StageModel::Tcl { images, .. } => images.compute_seconds(),
            StageModel::Hamlet { features, .. } => features.compute_seconds(),
        }
    }

    /// The loss of step `step` on `frames` (target frames, or TCL anchors).
    pub fn loss(
        &mut self,
        inputs: &StageInputs,
        data: &MultiDataset,
        frames: &[FrameRef],
        step: u64,
    ) -> Result<StepLoss, TrainError> {
        if frames.is_empty() {
            return Err(TrainError::Invalid(format!(
                "step {step} has an empty batch"
            )));
        }
        match self {
            StageModel::Frames {
                backbone,
                head,
                multi_frame,
            } => {
                let batch = data.batch(frames)?;
                let flow = FlowTargets::new(inputs, &batch.samples, step)?;
                let size = inputs.cfg.vision.image_size;
                let loss = weighted_groups(inputs, &batch.samples, |idx| {
                    let images = images_tensor(
                        idx.iter().map(|&i| {
                            let s = &batch.samples[i];
                            // base: the target frame's views; multiframe: T frames' views, oldest first.
                            if *multi_frame {
                                s.images.iter().flatten().collect::<Vec<_>>()
                            } else {
                                s.images.iter().last().into_iter().flatten().collect()
                            }
                        }),
                        size,
                    )?;
                    let tokens = tokens_tensor(
                        inputs,
                        idx.iter().map(|&i| batch.samples[i].instruction.as_str()),
                    )?;
                    let conditioning = backbone.forward(&images, &tokens, !*multi_frame)?;
                    flow.loss(head, backbone, &conditioning, idx)
                })?;
                Ok(StepLoss {
                    loss,
                    metrics: Vec::new(),
                })
            }
            StageModel::CachedFrames {
                backbone,
                head,
                features,
            } => {
                let batch = data.batch_without_images(frames)?;
                let flow = FlowTargets::new(inputs, &batch.samples, step)?;
                let targets: Vec<FrameRef> = batch.samples.iter().map(|s| s.at).collect();
                let feats = cached_features(features, backbone, inputs, data, &targets)?;
                let loss = weighted_groups(inputs, &batch.samples, |idx| {
                    // The backbone's output as served single-frame: prefix rows, then m'.
                    let rows = idx
                        .iter()
                        .map(|&i| Tensor::cat(&[&feats[i].prefix, &feats[i].moments], 0))
                        .collect::<candle_core::Result<Vec<_>>>()?;
                    let conditioning = Tensor::stack(&rows, 0)?.to_dtype(backbone.dtype())?;
                    flow.loss(head, backbone, &conditioning, idx)
                })?;
                Ok(StepLoss {
                    loss,
                    metrics: Vec::new(),
                })
            }
            StageModel::Hamlet {
                backbone,
                memory,
                head,
                features,
                probe,
            } => hamlet_loss(
                backbone,
                memory,
                head,
                features,
                probe.as_ref(),
                inputs,
                data,
                frames,
                step,
            ),
            StageModel::Scene { backbone, probe } => {
                scene_loss(backbone, probe, inputs, data, frames)
            }
            StageModel::Tcl {
                backbone,
                projector,
                images,
                augment,
            } => tcl_loss(
                backbone, projector, images, augment, inputs, data, frames, step,
            ),
        }
    }
}

fn episode_len(data: &MultiDataset, f: FrameRef) -> usize {
    data.datasets()
        .get(f.dataset)
        .and_then(|d| d.episodes().get(f.episode))
        .map(|e| e.len())
        .unwrap_or(0)
}

/// Normalized states and action chunks of a batch, with the step's noise and flow times.
struct FlowTargets {
    states: Vec<Vec<f32>>,
    /// Per sample 1 where its state token is the mask token, else 0 (`None`: masking off).
    state_masked: Option<Vec<f32>>,
    actions: Vec<Vec<f32>>,
    noise: Vec<Vec<f32>>,
    t: Vec<f32>,
    horizon: usize,
    action_dim: usize,
    /// `StageInputs::position_weights` (a shared handle, not a copy).
    position_weights: Option<Tensor>,
    /// Per sample, its instruction's token ids (what an instruction-conditioned head reads).
    tokens: Vec<Vec<u32>>,
}

impl FlowTargets {
    fn new(inputs: &StageInputs, samples: &[Sample], step: u64) -> Result<Self, TrainError> {
        let k = inputs.cfg.action_head.action_horizon;
        let a = inputs.cfg.embodiment.action_dim;
        let mut rng = step_rng(inputs.seed ^ FLOW_STREAM, step);
        let mut dropout_rng = step_rng(inputs.seed ^ STATE_DROPOUT_STREAM, step);
        let mut out = FlowTargets {
            states: Vec::new(),
            state_masked: inputs.state_mask_token.then(Vec::new),
            actions: Vec::new(),
            noise: Vec::new(),
            t: Vec::new(),
            horizon: k,
            action_dim: a,
            position_weights: inputs.position_weights.clone(),
            tokens: Vec::new(),
        };
        for s in samples {
            out.tokens.push(token_ids(inputs, &s.instruction)?.to_vec());
            if s.actions.len() != k * a {
                return Err(TrainError::Invalid(format!(
                    "sample {:?} has {} action values; expected action_horizon {k} × action_dim {a}",
                    s.at,
                    s.actions.len()
                )));
            }
            let mut state = inputs.stats.normalize_state(&s.state);
            // The same draws either way, so the two ways hide the same samples.
            let hidden =
                inputs.state_dropout > 0.0 && dropout_rng.random::<f64>() < inputs.state_dropout;
            match out.state_masked.as_mut() {
                Some(masked) => masked.push(if hidden { 1.0 } else { 0.0 }),
                None if hidden => state.iter_mut().for_each(|v| *v = 0.0),
                None => {}
            }
            out.states.push(state);
            out.actions.push(
                s.actions
                    .chunks(a)
                    .flat_map(|row| inputs.stats.normalize_action(row))
                    .collect(),
            );
            out.t.push(flow_time(rng.random::<f64>()));
            out.noise.push(
                (0..k * a)
                    .map(|_| StandardNormal.sample(&mut rng))
                    .collect(),
            );
        }
        Ok(out)
    }

    /// Flow-matching loss of the samples `idx` under `conditioning` [len(idx), L, d]; the
    /// backbone gives an instruction-conditioned head its instruction summaries.
    fn loss(
        &self,
        head: &ActionHead,
        backbone: &Backbone,
        conditioning: &Tensor,
        idx: &[usize],
    ) -> Result<Tensor, TrainError> {
        let g = idx.len();
        let (k, a) = (self.horizon, self.action_dim);
        let gather = |rows: &Vec<Vec<f32>>| -> Vec<f32> {
            idx.iter().flat_map(|&i| rows[i].iter().copied()).collect()
        };
        let dev = Device::Cpu;
        let state = Tensor::from_vec(gather(&self.states), (g, self.states[idx[0]].len()), &dev)?;
        let actions = Tensor::from_vec(gather(&self.actions), (g, k, a), &dev)?;
        let noise = Tensor::from_vec(gather(&self.noise), (g, k, a), &dev)?;
        let t = Tensor::from_vec(
            idx.iter().map(|&i| self.t[i]).collect::<Vec<f32>>(),
            g,
            &dev,
        )?;
        let masked = self
            .state_masked
            .as_ref()
            .map(|m| Tensor::from_vec(idx.iter().map(|&i| m[i]).collect::<Vec<f32>>(), g, &dev))
            .transpose()?;
        let instruction = if head.reads_instruction() {
            // `idx` is one group of equal token counts (`weighted_groups`).
            let ids = ids_tensor(idx.iter().map(|&i| self.tokens[i].as_slice()))?;
            Some(backbone.instruction_summary(&ids)?)
        } else {
            None
        };
        Ok(head.masked_flow_matching_loss(
            conditioning,
            &state,
            masked.as_ref(),
            &actions,
            &noise,
            &t,
            self.position_weights.as_ref(),
            instruction.as_ref(),
        )?)
    }
}

/// GR00T's flow time from a uniform draw: t = (0.999 − β)/0.999 with β ~ Beta(1.5, 1), drawn by
/// inverting its CDF β^1.5 (β = u^(1/1.5)). Clamped at 0: for β > 0.999 the formula dips to
/// −0.001, which GR00T's truncating `long()` maps to bucket 0 anyway.
pub fn flow_time(u: f64) -> f32 {
    let beta = u.clamp(0.0, 1.0).powf(1.0 / 1.5);
    ((0.999 - beta) / 0.999).max(0.0) as f32
}

/// An RNG fixed by `(seed, step)`.
pub fn step_rng(seed: u64, step: u64) -> StdRng {
    StdRng::seed_from_u64(seed ^ step.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// The backbone takes no padding, so a batch runs in groups of equal instruction length (as
/// [`crate::model::policy::Policy::step`] serves); the batch loss is the size-weighted mean of the
/// groups' losses, i.e. the mean over all samples.
fn weighted_groups(
    inputs: &StageInputs,
    samples: &[Sample],
    mut group_loss: impl FnMut(&[usize]) -> Result<Tensor, TrainError>,
) -> Result<Tensor, TrainError> {
    let groups = group_by_length(inputs, samples.iter().map(|s| s.instruction.as_str()))?;
    let n = samples.len() as f64;
    let mut total: Option<Tensor> = None;
    for idx in groups.values() {
        let part = (group_loss(idx)? * (idx.len() as f64 / n))?;
        total = Some(match total {
            None => part,
            Some(t) => (t + part)?,
        });
    }
    total.ok_or_else(|| TrainError::Invalid("empty batch".into()))
}

fn group_by_length<'a>(
    inputs: &StageInputs,
    instructions: impl Iterator<Item = &'a str>,
) -> Result<BTreeMap<usize, Vec<usize>>, TrainError> {
    let mut groups: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for (i, text) in instructions.enumerate() {
        groups
            .entry(token_ids(inputs, text)?.len())
            .or_default()
            .push(i);
    }
    Ok(groups)
}

fn token_ids<'a>(inputs: &'a StageInputs, text: &str) -> Result<&'a [u32], TrainError> {
    inputs.tokens.get(text).map(Vec::as_slice).ok_or_else(|| {
        TrainError::Invalid(format!(
            "instruction {text:?} was not tokenized at start-up"
        ))
    })
}

/// Token ids of equal-length instructions → [n, L] u32.
fn tokens_tensor<'a>(
    inputs: &StageInputs,
    texts: impl Iterator<Item = &'a str>,
) -> Result<Tensor, TrainError> {
    let ids = texts
        .map(|text| token_ids(inputs, text))
        .collect::<Result<Vec<_>, _>>()?;
    ids_tensor(ids.into_iter())
}

/// Equal-length token id rows → [n, L] u32.
fn ids_tensor<'a>(rows: impl Iterator<Item = &'a [u32]>) -> Result<Tensor, TrainError> {
    let mut flat = Vec::new();
    let mut n = 0;
    let mut len = None;
    for ids in rows {
        if *len.get_or_insert(ids.len()) != ids.len() {
            return Err(TrainError::Invalid(
                "instructions of one group differ in token count".into(),
            ));
        }
        flat.extend_from_slice(ids);
        n += 1;
    }
    Ok(Tensor::from_vec(flat, (n, len.unwrap_or(0)), &Device::Cpu)?)
}

/// Per sample, its views (all the same count) → [n, V, S, S, 3] in 0..1, with the serving
/// preprocessing ([`rgb8_to_input`]).
fn images_tensor<'a, I>(samples: impl Iterator<Item = I>, size: usize) -> Result<Tensor, TrainError>
where
    I: IntoIterator<Item = &'a RgbImage>,
{
    let mut values = Vec::new();
    let (mut n, mut views) = (0, None);
    for sample in samples {
        let mut v = 0;
        for img in sample {
            values.extend(
                rgb8_to_input(img.as_raw(), img.height(), img.width(), size)
                    .map_err(|e| TrainError::Invalid(e.to_string()))?,
            );
            v += 1;
        }
        if *views.get_or_insert(v) != v {
            return Err(TrainError::Invalid(
                "samples of one batch have different numbers of views".into(),
            ));
        }
        n += 1;
    }
    Ok(Tensor::from_vec(
        values,
        (n, views.unwrap_or(0), size, size, 3),
        &Device::Cpu,
    )?)
}

/// The frozen backbone's outputs of `frames`, from the cache or computed into it.
fn cached_features(
    cache: &mut FrameCache<FrameFeatures>,
    backbone: &Backbone,
    inputs: &StageInputs,
    data: &MultiDataset,
    frames: &[FrameRef],
) -> Result<Vec<FrameFeatures>, TrainError> {
    cache.get_or_compute(
        frames,
        |f| episode_len(data, f),
        |chunk| match &inputs.feature_store {
            None => backbone_features(backbone, inputs, data, chunk),
            Some(store) => {
                if let Some(stored) = store.load(chunk)? {
                    return Ok(stored);
                }
                let computed = backbone_features(backbone, inputs, data, chunk)?;
                store.save(chunk, &computed)?;
                Ok(computed)
            }
        },
    )
}

/// Frozen backbone outputs of a chunk of frames (the cache fill of base-with-frozen-backbone and stage 2).
fn backbone_features(
    backbone: &Backbone,
    inputs: &StageInputs,
    data: &MultiDataset,
    chunk: &[FrameRef],
) -> Result<Vec<FrameFeatures>, TrainError> {
    let size = inputs.cfg.vision.image_size;
    let instructions: Vec<String> = chunk
        .iter()
        .map(|f| instruction(data, *f))
        .collect::<Result<_, _>>()?;
    let mut out: Vec<Option<FrameFeatures>> = vec![None; chunk.len()];
    for idx in group_by_length(inputs, instructions.iter().map(String::as_str))?.values() {
        let images: Vec<Vec<RgbImage>> = idx
            .iter()
            .map(|&i| data.images(chunk[i]))
            .collect::<Result<_, _>>()?;
        let images = images_tensor(images.iter(), size)?;
        let tokens = tokens_tensor(inputs, idx.iter().map(|&i| instructions[i].as_str()))?;
        let feats = backbone.forward(&images, &tokens, true)?;
        let (prefix, moments) = backbone.split_moments(&feats)?;
        // Rounded once, here: each frame's rows are then views of one chunk-sized tensor.
        let prefix = prefix.to_dtype(inputs.cache_dtype)?;
        let moments = moments.to_dtype(inputs.cache_dtype)?;
        for (b, &i) in idx.iter().enumerate() {
            out[i] = Some(FrameFeatures {
                prefix: prefix.get(b)?,
                moments: moments.get(b)?,
            });
        }
    }
    out.into_iter()
        .map(|f| {
            f.ok_or_else(|| TrainError::Invalid("a frame of the chunk was not computed".into()))
        })
        .collect()
}

fn instruction(data: &MultiDataset, f: FrameRef) -> Result<String, TrainError> {
    let d = data
        .datasets()
        .get(f.dataset)
        .ok_or_else(|| TrainError::Invalid(format!("no dataset {}", f.dataset)))?;
    if f.episode >= d.episodes().len() || f.frame >= d.episodes()[f.episode].len() {
        return Err(TrainError::Invalid(format!(
            "{}: no frame {} of episode {}",
            d.root().display(),
            f.frame,
            f.episode
        )));
    }
    Ok(d.instruction(f.episode, f.frame).to_string())
}

/// Stage 2: the cached per-frame features of each sample's window through the memory module,
/// the current step's mixed moments beside the target frame's prefix into the action head;
/// plus `--memory-probe`'s read-out of the scene from those moments, where the run trains one.
#[allow(clippy::too_many_arguments)]
fn hamlet_loss(
    backbone: &Backbone,
    memory: &MemoryModule,
    head: &ActionHead,
    features: &mut FrameCache<FrameFeatures>,
    probe: Option<&MemoryProbe>,
    inputs: &StageInputs,
    data: &MultiDataset,
    frames: &[FrameRef],
    step: u64,
) -> Result<StepLoss, TrainError> {
    // With a weight, the probe and its targets come together (fill_missing_tensors
    // makes the one where prepare makes the other). Without one, a probe the
    // checkpoint carries is not read (a kept step-NNNNNN copy of a probed run
    // evaluated without its trainer_state.json).
    let probed = match (probe, inputs.scene.as_ref()) {
        _ if inputs.memory_probe == 0.0 => None,
        (Some(p), Some(t)) => Some((p, t)),
        _ => {
            return Err(TrainError::Invalid(
                "--memory-probe needs both the memory_probe tensors and the scene \
                 targets"
                    .into(),
            ))
        }
    };
    let (mut probe_sse, mut flow_sum) = (0.0, 0.0);
    let batch = data.batch_without_images(frames)?;
    let flow = FlowTargets::new(inputs, &batch.samples, step)?;
    let needed: Vec<FrameRef> = batch
        .samples
        .iter()
        .flat_map(|s| s.frames.iter().copied())
        .collect();
    let feats = cached_features(features, backbone, inputs, data, &needed)?;
    let by_frame: HashMap<FrameRef, FrameFeatures> = needed.into_iter().zip(feats).collect();
    let n_m = inputs.cfg.hamlet.moment_tokens;
    let loss = weighted_groups(inputs, &batch.samples, |idx| {
        let mut prefixes = Vec::with_capacity(idx.len());
        let mut windows = Vec::with_capacity(idx.len());
        for &i in idx {
            let s = &batch.samples[i];
            let rows: Vec<&FrameFeatures> = s.frames.iter().map(|f| &by_frame[f]).collect();
            let target = rows
                .last()
                .ok_or_else(|| TrainError::Invalid("a sample without frames".into()))?;
            prefixes.push(target.prefix.clone());
            windows.push(Tensor::cat(
                &rows.iter().map(|r| &r.moments).collect::<Vec<_>>(),
                0,
            )?);
        }
        // Widened back from --cache-dtype to the dtype the trained part runs in.
        let compute = backbone.dtype();
        let windows = Tensor::stack(&windows, 0)?.to_dtype(compute)?;
        let mixed = memory.forward(&windows, n_m)?;
        let current = MemoryModule::current_step(&mixed, n_m)?;
        let prefixes = Tensor::stack(&prefixes, 0)?.to_dtype(compute)?;
        let conditioning = Tensor::cat(&[&prefixes, &current], 1)?;
        let flow_loss = flow.loss(head, backbone, &conditioning, idx)?;
        let Some((probe, targets)) = probed else {
            return Ok(flow_loss);
        };
        let at: Vec<FrameRef> = idx.iter().map(|&i| batch.samples[i].at).collect();
        let (err, sse) = probe.errors(&current, targets, data, &at)?;
        probe_sse += sse;
        flow_sum += flow_loss.to_scalar::<f32>()? as f64 * idx.len() as f64;
        Ok((flow_loss + (err.mean_all()? * inputs.memory_probe)?)?)
    })?;
    let metrics = match probed {
        Some((_, targets)) => {
            let values = (batch.samples.len() * targets.dim()) as f64;
            vec![
                // The flow-matching part alone, comparable with unprobed runs' loss.
                ("flow_loss", flow_sum / batch.samples.len() as f64),
                ("memory_probe_rmse", (probe_sse / values).sqrt()),
            ]
        }
        None => Vec::new(),
    };
    Ok(StepLoss { loss, metrics })
}

/// Vision pretraining: the backbone's outputs regress the scene vector through the two probes.
fn scene_loss(
    backbone: &Backbone,
    probe: &SceneProbe,
    inputs: &StageInputs,
    data: &MultiDataset,
    frames: &[FrameRef],
) -> Result<StepLoss, TrainError> {
    let targets = inputs.scene.as_ref().ok_or_else(|| {
        TrainError::Invalid("the scene stage was started without its targets".into())
    })?;
    let batch = data.batch(frames)?;
    let size = inputs.cfg.vision.image_size;
    let views = inputs.cfg.embodiment.cameras.len();
    let (mut moments_sse, mut images_sse) = (0.0, 0.0);
    let loss = weighted_groups(inputs, &batch.samples, |idx| {
        let images = images_tensor(
            idx.iter()
                .map(|&i| batch.samples[i].images.iter().last().into_iter().flatten()),
            size,
        )?;
        let tokens = tokens_tensor(
            inputs,
            idx.iter().map(|&i| batch.samples[i].instruction.as_str()),
        )?;
        let feats = backbone.forward(&images, &tokens, true)?;
        let at: Vec<FrameRef> = idx.iter().map(|&i| batch.samples[i].at).collect();
        let g = scene::group_loss(probe, backbone, &feats, views, targets, data, &at)?;
        moments_sse += g.moments_sse;
        images_sse += g.images_sse;
        Ok(g.loss)
    })?;
    let values = (batch.samples.len() * targets.dim()) as f64;
    Ok(StepLoss {
        loss,
        metrics: vec![
            ("moments_rmse", (moments_sse / values).sqrt()),
            ("images_rmse", (images_sse / values).sqrt()),
        ],
    })
}

/// Stage 1: anchor, augmented positive and hard negative through the frozen backbone with the
/// trainable moment tokens; InfoNCE with one negative, `softplus(s⁻ − s⁺)` = CE([s⁺, s⁻], 0).
#[allow(clippy::too_many_arguments)]
fn tcl_loss(
    backbone: &Backbone,
    projector: &MomentProjector,
    cache: &mut FrameCache<Tensor>,
    augment: &AugmentConfig,
    inputs: &StageInputs,
    data: &MultiDataset,
    anchors: &[FrameRef],
    step: u64,
) -> Result<StepLoss, TrainError> {
    let size = inputs.cfg.vision.image_size;
    let triplets = data.tcl_batch(anchors, augment, inputs.seed, step)?;
    let mut fill = |frames: &[FrameRef]| -> Result<Vec<Tensor>, TrainError> {
        cache.get_or_compute(
            frames,
            |f| episode_len(data, f),
            |chunk| {
                let images: Vec<Vec<RgbImage>> = chunk
                    .iter()
                    .map(|&f| data.images(f))
                    .collect::<Result<_, _>>()?;
                let tokens = backbone.image_tokens(&images_tensor(images.iter(), size)?)?;
                (0..chunk.len()).map(|b| Ok(tokens.get(b)?)).collect()
            },
        )
    };
    let anchor_tokens = fill(&triplets.iter().map(|t| t.anchor).collect::<Vec<_>>())?;
    let negative_tokens = fill(&triplets.iter().map(|t| t.negative).collect::<Vec<_>>())?;
    // Augmented positives are new images every step: through the (frozen) vision tower each time.
    let positive_tokens = backbone.image_tokens(&images_tensor(
        triplets.iter().map(|t| t.positive_images.iter()),
        size,
    )?)?;

    let n_m = inputs.cfg.hamlet.moment_tokens;
    let lm = backbone.language();
    let n = triplets.len() as f64;
    let groups = group_by_length(inputs, triplets.iter().map(|t| t.instruction.as_str()))?;
    let (mut total, mut pos_sum, mut neg_sum, mut correct) = (None::<Tensor>, 0f64, 0f64, 0usize);
    for idx in groups.values() {
        let g = idx.len();
        let pick =
            |all: &[Tensor]| -> Vec<Tensor> { idx.iter().map(|&i| all[i].clone()).collect() };
        let positives: Vec<Tensor> = idx
            .iter()
            .map(|&i| positive_tokens.get(i))
            .collect::<candle_core::Result<_>>()?;
        let images = Tensor::cat(
            &[
                Tensor::stack(&pick(&anchor_tokens), 0)?,
                Tensor::stack(&positives, 0)?,
                Tensor::stack(&pick(&negative_tokens), 0)?,
            ],
            0,
        )?;
        let texts: Vec<&str> = (0..3)
            .flat_map(|_| idx.iter().map(|&i| triplets[i].instruction.as_str()))
            .collect();
        let text = lm
            .embed(&tokens_tensor(inputs, texts.into_iter())?)?
            .to_dtype(images.dtype())?;
        let mt = backbone.moment_tokens();
        let (rows, d) = mt.dims2()?;
        let moments_in = mt.unsqueeze(0)?.expand((3 * g, rows, d))?;
        let out = lm.forward_embeds(&Tensor::cat(&[&images, &text, &moments_in], 1)?)?;
        let len = out.dim(1)?;
        let z = projector.forward(&out.narrow(1, len - n_m, n_m)?)?;
        let (za, zp, zn) = (
            z.narrow(0, 0, g)?,
            z.narrow(0, g, g)?,
            z.narrow(0, 2 * g, g)?,
        );
        let pos = (&za * &zp)?.sum(D::Minus1)?;
        let neg = (&za * &zn)?.sum(D::Minus1)?;
        let diff = ((&neg - &pos)? * (1.0 / TCL_TEMPERATURE))?;
        // softplus(x) = max(x, 0) + ln(1 + e^−|x|), stable for any x.
        let softplus = (diff.relu()? + ((diff.abs()?.neg()?.exp()? + 1.0)?.log()?))?;
        let part = (softplus.sum_all()? * (1.0 / n))?;
        total = Some(match total {
            None => part,
            Some(t) => (t + part)?,
        });
        let (p, q) = (pos.to_vec1::<f32>()?, neg.to_vec1::<f32>()?);
        pos_sum += p.iter().map(|&v| v as f64).sum::<f64>();
        neg_sum += q.iter().map(|&v| v as f64).sum::<f64>();
        correct += p.iter().zip(&q).filter(|(a, b)| a > b).count();
    }
    let loss = total.ok_or_else(|| TrainError::Invalid("empty TCL batch".into()))?;
    Ok(StepLoss {
        loss,
        metrics: vec![
            ("pos_sim", pos_sum / n),
            ("neg_sim", neg_sum / n),
            ("accuracy", correct as f64 / n),
        ],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flow_times_follow_the_shifted_beta() {
        assert_eq!(flow_time(0.0), 1.0);
        assert_eq!(flow_time(1.0), 0.0);
        // Beta(1.5, 1) has CDF x^1.5: P(β ≤ 0.5) = 0.354, so P(t ≥ (0.999 − 0.5)/0.999) is the same.
        let mut rng = step_rng(3, 0);
        let ts: Vec<f32> = (0..20000).map(|_| flow_time(rng.random::<f64>())).collect();
        let above = ts
            .iter()
            .filter(|&&t| t >= ((0.999 - 0.5) / 0.999) as f32)
            .count() as f64
            / ts.len() as f64;
        assert!((above - 0.5f64.powf(1.5)).abs() < 0.015, "{above}");
        assert!(ts.iter().all(|t| (0.0..=1.0).contains(t)));
        // Mean of β is 0.6, so mean t ≈ (0.999 − 0.6)/0.999.
        let mean = ts.iter().map(|&t| t as f64).sum::<f64>() / ts.len() as f64;
        assert!((mean - 0.3994).abs() < 0.01, "{mean}");
    }

    #[test]
    fn trainable_sets_follow_the_design() {
        let names = [
            "backbone.moment_tokens",
            "backbone.eagle_model.mlp1.0.weight",
            "backbone.eagle_model.language_model.model.norm.weight",
            "memory_transformer.blocks.0.attn.q_proj.weight",
            "action_head.vlln.weight",
            "action_head.moment_to_repr.0.weight",
            "scene_probe.moments.weight",
            "memory_probe.weight",
        ];
        let set = |stage| {
            names
                .iter()
                .map(|n| is_trainable(stage, n))
                .collect::<Vec<_>>()
        };
        assert_eq!(
            set(Stage::Scene),
            [true, true, true, false, false, false, true, false]
        );
        assert_eq!(
            set(Stage::Base),
            [true, true, true, false, true, false, false, false]
        );
        assert_eq!(
            set(Stage::Tcl),
            [true, false, false, false, false, true, false, false]
        );
        assert_eq!(
            set(Stage::Hamlet),
            [false, false, false, true, true, false, false, true]
        );
        assert_eq!(
            set(Stage::Multiframe),
            [false, true, true, false, true, false, false, false]
        );
    }
}
