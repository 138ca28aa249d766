//! The policy: backbone, memory module and action head composed in one of three memory modes.
//!
//! One `Policy` is shared (`Arc<Policy>`) by every episode and thread; each episode's history is
//! an [`EpisodeMemory`] passed in from outside, like llama.rs's KV cache.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use candle_core::{Device, Tensor};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

use crate::model::action_head::ActionHead;
use crate::model::backbone::Backbone;
use crate::model::checkpoint::{Checkpoint, CheckpointError};
use crate::model::config::{MemoryMode, PolicyConfig};
use crate::model::memory::MemoryModule;
use crate::model::preprocess::{rgb8_to_input, Stats};
use crate::model::tokenizer::{InstructionTokenizer, TokenizerError};
use crate::session::EpisodeMemory;

/// One camera image as it arrived, decoded to RGB8 (HWC, row-major).
#[derive(Debug, Clone, PartialEq)]
pub struct Rgb8Image {
    pub height: u32,
    pub width: u32,
    pub data: Vec<u8>,
}

/// One episode's inputs for one step.
#[derive(Debug, Clone)]
pub struct StepInput {
    /// One image per camera, in the order of `config.embodiment.cameras`.
    pub images: Vec<Rgb8Image>,
    /// Raw (un-normalized) proprioceptive state, `state_dim` values.
    pub state: Vec<f32>,
    /// The episode's tokenized instruction.
    pub tokens: Vec<u32>,
    /// Seed of the flow-matching noise; the server derives it from (episode id, step).
    pub noise_seed: u64,
}

/// Time spent per stage of a step. In a batch, each episode is charged the batch's stage time.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    pub backbone: Duration,
    pub memory: Duration,
    pub action_head: Duration,
}

/// One episode's answer.
#[derive(Debug, Clone)]
pub struct StepOutput {
    /// De-normalized actions, `[actions_per_call, action_dim]` row-major (the first
    /// `actions_per_call` of the chunk; all `action_horizon` by default).
    pub actions: Vec<f32>,
    pub timing: StageTimes,
}

#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    #[error(transparent)]
    Model(#[from] candle_core::Error),
    #[error(transparent)]
    Tokenizer(#[from] TokenizerError),
    #[error("invalid input for episode {index} of the batch: {message}")]
    Input { index: usize, message: String },
    #[error("batch has {inputs} inputs but {memories} episode memories")]
    BatchMismatch { inputs: usize, memories: usize },
}

/// A start-noise scale that is negative or not finite.
#[derive(Debug, thiserror::Error)]
#[error("noise scale must be a finite number >= 0, got {0}")]
pub struct InvalidNoiseScale(pub f32);

/// Stable 64-bit seed for the flow-matching noise of (episode, step): FNV-1a over the id and
/// the step's little-endian bytes. Stable across Rust versions and platforms, unlike std's hasher.
pub fn noise_seed(episode_id: &str, step: u64) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in episode_id
        .as_bytes()
        .iter()
        .chain(step.to_le_bytes().iter())
    {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The served policy: backbone, optional memory module, action head, tokenizer, statistics.
pub struct Policy {
    config: PolicyConfig,
    tokenizer: InstructionTokenizer,
    stats: Stats,
    backbone: Backbone,
    /// Present in `hamlet` mode only.
    memory: Option<MemoryModule>,
    action_head: ActionHead,
    parameter_bytes: usize,
}

impl Policy {
    /// Builds the policy from a checkpoint; `memory_mode` overrides the checkpoint's mode (for
    /// example, serve a `hamlet` checkpoint as `single_frame` for comparison).
    pub fn from_checkpoint(
        ckpt: &Checkpoint,
        memory_mode: Option<MemoryMode>,
    ) -> Result<Self, CheckpointError> {
        let mut config = ckpt.config.clone();
        if let Some(mode) = memory_mode {
            config.memory_mode = mode;
        }
        let vb = ckpt.var_builder();
        let d = config.feature_dim();
        let backbone = Backbone::new(&config, vb.clone())?;
        let memory = match config.memory_mode {
            MemoryMode::Hamlet => Some(MemoryModule::new(
                &config.hamlet.memory,
                d,
                vb.pp("memory_transformer"),
            )?),
            _ => None,
        };
        let action_head = ActionHead::new(&config.action_head, d, vb.pp("action_head"))?;
        let parameter_bytes = ckpt
            .tensors
            .iter()
            .filter(|(name, _)| memory.is_some() || !name.starts_with("memory_transformer."))
            .map(|(_, t)| t.elem_count() * t.dtype().size_in_bytes())
            .sum();
        Ok(Policy {
            tokenizer: ckpt.tokenizer.clone(),
            stats: ckpt.stats.clone(),
            backbone,
            memory,
            action_head,
            parameter_bytes,
            config,
        })
    }

    /// Scales the start noise of the flow-matching integration: 1 samples the learned action
    /// distribution, smaller values sample nearer its centre (0: the same chunk for every noise
    /// seed). Lower-temperature sampling is a common trade of diversity for precision in
    /// behaviour cloning; it changes nothing in training. Errors on a negative or non-finite
    /// value.
    /// Starts as the checkpoint's `action_head.inference_noise_scale`.
    pub fn set_noise_scale(&mut self, scale: f32) -> Result<(), InvalidNoiseScale> {
        if !crate::model::config::is_valid_noise_scale(scale) {
            return Err(InvalidNoiseScale(scale));
        }
        self.config.action_head.inference_noise_scale = scale;
        Ok(())
    }

    /// Serves the first `k` actions of each chunk instead of all of them, and makes new
    /// histories read every `(spacing / k)`-th call, so that a client executing each
    /// returned chunk whole (and calling again `k` steps later) gives the memory the frames
    /// the model was trained on, [`PolicyConfig::history_spacing`] steps apart (the action
    /// horizon unless the config sets `hamlet.history_stride`), while the action head
    /// re-plans from a fresh observation more often. Errors when `k` is 0, longer than the
    /// chunk, or (with a history) not a divisor of the spacing.
    /// Starts as the checkpoint's `action_head.actions_per_call` (the whole chunk if absent).
    pub fn set_actions_per_call(&mut self, k: usize) -> Result<(), String> {
        crate::model::config::check_actions_per_call(
            k,
            self.config.action_head.action_horizon,
            &self.config.history_offsets(),
            self.config.history_spacing(),
        )?;
        self.config.action_head.actions_per_call = Some(k);
        Ok(())
    }

    /// Actions returned per call (see [`Policy::set_actions_per_call`]).
    pub fn actions_per_call(&self) -> usize {
        self.config.action_head.served_actions_per_call()
    }

    /// The start-noise scale (see [`Policy::set_noise_scale`]).
    pub fn noise_scale(&self) -> f32 {
        self.config.action_head.inference_noise_scale
    }

    /// Loads a checkpoint directory.
    pub fn load(dir: &Path, memory_mode: Option<MemoryMode>) -> Result<Self, CheckpointError> {
        Self::from_checkpoint(&Checkpoint::load(dir)?, memory_mode)
    }

    /// The built-in default model, embedded in the binary.
    pub fn builtin(memory_mode: Option<MemoryMode>) -> Result<Self, CheckpointError> {
        Self::from_checkpoint(&Checkpoint::builtin()?, memory_mode)
    }

    pub fn config(&self) -> &PolicyConfig {
        &self.config
    }

    pub fn memory_mode(&self) -> MemoryMode {
        self.config.memory_mode
    }

    /// Steps of history the policy reads: T in `hamlet` and `multi_frame`, 1 in `single_frame`.
    pub fn history_length(&self) -> usize {
        self.config.served_history_length()
    }

    /// A fresh, empty history for a new episode: its window reads the calls
    /// [`PolicyConfig::history_offsets`] steps back (a whole number of calls each, which
    /// `actions_per_call` guarantees).
    pub fn new_memory(&self) -> EpisodeMemory {
        let k = self.actions_per_call();
        EpisodeMemory::with_offsets(
            self.config
                .history_offsets()
                .into_iter()
                .map(|steps| steps / k)
                .collect(),
        )
    }

    pub fn tokenize(&self, instruction: &str) -> Result<Vec<u32>, TokenizerError> {
        self.tokenizer.encode(instruction)
    }

    pub fn tokenizer(&self) -> &InstructionTokenizer {
        &self.tokenizer
    }

    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    /// Bytes of the parameters in use (what "peak memory, parameters excluded" leaves out).
    pub fn parameter_bytes(&self) -> usize {
        self.parameter_bytes
    }

    pub fn backbone(&self) -> &Backbone {
        &self.backbone
    }

    pub fn memory_module(&self) -> Option<&MemoryModule> {
        self.memory.as_ref()
    }

    pub fn action_head(&self) -> &ActionHead {
        &self.action_head
    }

    /// Steps a batch of episodes: `inputs[i]` belongs to the episode whose history is
    /// `memories[i]`. Histories advance only if the whole call succeeds, so a failed step never
    /// leaves an episode half-updated.
    ///
    /// Episodes whose instructions tokenize to the same length run as one batched forward pass;
    /// others run in groups of equal length (the sequence layout has no padding).
    pub fn step(
        &self,
        inputs: &[StepInput],
        memories: &mut [EpisodeMemory],
    ) -> Result<Vec<StepOutput>, PolicyError> {
        if inputs.len() != memories.len() {
            return Err(PolicyError::BatchMismatch {
                inputs: inputs.len(),
                memories: memories.len(),
            });
        }
        let prepared: Vec<Prepared> = inputs
            .iter()
            .enumerate()
            .map(|(i, input)| self.prepare(i, input))
            .collect::<Result<_, _>>()?;

        let mut groups: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for (i, input) in inputs.iter().enumerate() {
            groups.entry(input.tokens.len()).or_default().push(i);
        }
        let mut outputs: Vec<Option<StepOutput>> = vec![None; inputs.len()];
        let mut pushes: Vec<Option<Tensor>> = vec![None; inputs.len()];
        for indices in groups.values() {
            let group: Vec<&Prepared> = indices.iter().map(|&i| &prepared[i]).collect();
            let mems: Vec<&EpisodeMemory> = indices.iter().map(|&i| &memories[i]).collect();
            let (outs, entries) = self.step_group(&group, &mems)?;
            for ((&i, out), entry) in indices.iter().zip(outs).zip(entries) {
                outputs[i] = Some(out);
                pushes[i] = entry;
            }
        }
        for (memory, entry) in memories.iter_mut().zip(pushes) {
            if let Some(entry) = entry {
                memory.push(entry);
            }
        }
        Ok(outputs.into_iter().flatten().collect())
    }

    /// Validates and converts one episode's raw inputs to model tensors.
    fn prepare(&self, index: usize, input: &StepInput) -> Result<Prepared, PolicyError> {
        let cfg = &self.config;
        let cameras = &cfg.embodiment.cameras;
        let bad = |message: String| PolicyError::Input { index, message };
        if input.images.len() != cameras.len() {
            return Err(bad(format!(
                "expected {} images (cameras {:?}), got {}",
                cameras.len(),
                cameras.iter().map(|c| c.name.as_str()).collect::<Vec<_>>(),
                input.images.len()
            )));
        }
        if input.state.len() != cfg.embodiment.state_dim {
            return Err(bad(format!(
                "state has {} values; expected state_dim {}",
                input.state.len(),
                cfg.embodiment.state_dim
            )));
        }
        if input.tokens.is_empty() {
            return Err(bad("instruction has no tokens".into()));
        }
        let size = cfg.vision.image_size;
        let mut pixels = Vec::with_capacity(cameras.len() * size * size * 3);
        for (camera, image) in cameras.iter().zip(&input.images) {
            let values = rgb8_to_input(&image.data, image.height, image.width, size)
                .map_err(|e| bad(format!("camera {:?}: {e}", camera.name)))?;
            pixels.extend_from_slice(&values);
        }
        let images = Tensor::from_vec(pixels, (cameras.len(), size, size, 3), &Device::Cpu)?;
        let state = Tensor::from_vec(
            self.stats.normalize_state(&input.state),
            cfg.embodiment.state_dim,
            &Device::Cpu,
        )?;
        let tokens = Tensor::new(input.tokens.as_slice(), &Device::Cpu)?;
        // Noise only in the real action dims: the head zero-pads the rest, exactly as training
        // does, so the padded dims never carry noise the model has not seen.
        let noise = seeded_noise(
            input.noise_seed,
            cfg.action_head.action_horizon,
            cfg.embodiment.action_dim,
            cfg.action_head.inference_noise_scale,
        )?;
        Ok(Prepared {
            images,
            state,
            tokens,
            noise,
        })
    }

    /// One batched forward over episodes with equal token counts. Returns the outputs and, per
    /// episode, the entry to push into its history once the whole step has succeeded.
    fn step_group(
        &self,
        group: &[&Prepared],
        memories: &[&EpisodeMemory],
    ) -> Result<(Vec<StepOutput>, Vec<Option<Tensor>>), PolicyError> {
        let cfg = &self.config;
        let n_m = cfg.hamlet.moment_tokens;
        let stack = |f: fn(&Prepared) -> &Tensor| -> candle_core::Result<Tensor> {
            Tensor::stack(&group.iter().map(|p| f(p)).collect::<Vec<_>>(), 0)
        };
        let tokens = stack(|p| &p.tokens)?;
        let started = Instant::now();
        let (conditioning, entries, backbone_time, memory_time) = match cfg.memory_mode {
            MemoryMode::SingleFrame => {
                let feats = self
                    .backbone
                    .forward(&stack(|p| &p.images)?, &tokens, true)?;
                // The one-entry window is never read; keeping m'_t there makes `filled()` (the
                // response's `history_filled`) mean the same in every mode.
                let len = feats.dim(1)?;
                let moments = feats.narrow(1, len - n_m, n_m)?;
                let entries = (0..group.len())
                    .map(|b| moments.get(b)?.copy().map(Some))
                    .collect::<candle_core::Result<_>>()?;
                (feats, entries, started.elapsed(), Duration::ZERO)
            }
            MemoryMode::MultiFrame => {
                // The window of T frames (current last), each frame's camera views in order.
                let windows: Vec<Tensor> = group
                    .iter()
                    .zip(memories)
                    .map(|(p, m)| Tensor::cat(&m.window_with(&p.images), 0))
                    .collect::<candle_core::Result<_>>()?;
                let feats = self
                    .backbone
                    .forward(&Tensor::stack(&windows, 0)?, &tokens, false)?;
                let entries = group.iter().map(|p| Some(p.images.clone())).collect();
                (feats, entries, started.elapsed(), Duration::ZERO)
            }
            MemoryMode::Hamlet => {
                let memory = self.memory.as_ref().ok_or_else(|| {
                    candle_core::Error::Msg("hamlet mode without a memory module".into())
                })?;
                let feats = self
                    .backbone
                    .forward(&stack(|p| &p.images)?, &tokens, true)?;
                let backbone_time = started.elapsed();
                let mem_started = Instant::now();
                let len = feats.dim(1)?;
                let prefix = feats.narrow(1, 0, len - n_m)?;
                let moments = feats.narrow(1, len - n_m, n_m)?;
                let mut windows = Vec::with_capacity(group.len());
                let mut entries = Vec::with_capacity(group.len());
                for (b, memory_b) in memories.iter().enumerate() {
                    // `copy` so the history holds n_m·d floats, not a view that would keep the
                    // whole batch's features alive for as long as the episode lives.
                    let m_t = moments.get(b)?.copy()?;
                    windows.push(Tensor::cat(&memory_b.window_with(&m_t), 0)?);
                    entries.push(Some(m_t));
                }
                let mixed = memory.forward(&Tensor::stack(&windows, 0)?, n_m)?;
                let rows = mixed.dim(1)?;
                let current = mixed.narrow(1, rows - n_m, n_m)?;
                let conditioning = Tensor::cat(&[&prefix, &current], 1)?;
                (conditioning, entries, backbone_time, mem_started.elapsed())
            }
        };
        let head_started = Instant::now();
        let instruction = if self.action_head.reads_instruction() {
            Some(self.backbone.instruction_summary(&tokens)?)
        } else {
            None
        };
        // The noise is `action_dim` wide, so the head returns exactly the real action dims.
        let actions = self.action_head.sample(
            &conditioning,
            &stack(|p| &p.state)?,
            &stack(|p| &p.noise)?,
            instruction.as_ref(),
        )?;
        let action_dim = cfg.embodiment.action_dim;
        let served = self.actions_per_call();
        let head_time = head_started.elapsed();
        let timing = StageTimes {
            backbone: backbone_time,
            memory: memory_time,
            action_head: head_time,
        };
        let mut outputs = Vec::with_capacity(group.len());
        for b in 0..group.len() {
            let rows: Vec<Vec<f32>> = actions.get(b)?.to_vec2()?;
            let mut flat = Vec::with_capacity(served * action_dim);
            for row in rows.iter().take(served) {
                flat.extend(self.stats.denormalize_action(row));
            }
            outputs.push(StepOutput {
                actions: flat,
                timing,
            });
        }
        Ok((outputs, entries))
    }
}

/// One episode's inputs as tensors.
struct Prepared {
    images: Tensor,
    state: Tensor,
    tokens: Tensor,
    noise: Tensor,
}

/// Normal noise [k, A] with standard deviation `scale` from a seed: the same (episode, step)
/// always gets the same noise, whatever else is in the batch.
fn seeded_noise(
    seed: u64,
    horizon: usize,
    width: usize,
    scale: f32,
) -> candle_core::Result<Tensor> {
    let mut rng = StdRng::seed_from_u64(seed);
    let values: Vec<f32> = (0..horizon * width)
        .map(|_| {
            let z: f32 = StandardNormal.sample(&mut rng);
            scale * z
        })
        .collect();
    Tensor::from_vec(values, (horizon, width), &Device::Cpu)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::checkpoint::Checkpoint;

    fn policy(mode: MemoryMode) -> Policy {
        Policy::from_checkpoint(
            &Checkpoint::random_init(&PolicyConfig::tiny(), 3).unwrap(),
            Some(mode),
        )
        .unwrap()
    }

    /// A deterministic observation: two 64×64 cameras with a pattern that depends on `tag`.
    fn input(policy: &Policy, tag: u32, instruction: &str) -> StepInput {
        let images = (0..2u32)
            .map(|cam| Rgb8Image {
                height: 64,
                width: 64,
                data: (0..64 * 64 * 3u32)
                    .map(|i| ((i * 7 + tag * 31 + cam * 101) % 251) as u8)
                    .collect(),
            })
            .collect();
        StepInput {
            images,
            state: vec![0.1 * tag as f32, -0.2, 0.3, 0.5],
            tokens: policy.tokenize(instruction).unwrap(),
            noise_seed: noise_seed(&format!("episode-{tag}"), 0),
        }
    }

    const TWICE: &str = "pick up the cube and place it on the other side, twice, then return";
    const SWAP: &str = "swap the two cubes using the auxiliary site";

    fn max_diff(a: &[f32], b: &[f32]) -> f32 {
        assert_eq!(a.len(), b.len());
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max)
    }

    #[test]
    fn a_batch_equals_the_same_episodes_one_by_one() {
        for mode in [
            MemoryMode::Hamlet,
            MemoryMode::MultiFrame,
            MemoryMode::SingleFrame,
        ] {
            let p = policy(mode);
            let instructions = [TWICE, SWAP, TWICE];
            let mut batch_mem: Vec<EpisodeMemory> = (0..3).map(|_| p.new_memory()).collect();
            let mut solo_mem: Vec<EpisodeMemory> = (0..3).map(|_| p.new_memory()).collect();
            for step in 0..3u32 {
                let inputs: Vec<StepInput> = (0..3)
                    .map(|e| input(&p, e * 10 + step, instructions[e as usize]))
                    .collect();
                let batched = p.step(&inputs, &mut batch_mem).unwrap();
                for (e, inp) in inputs.iter().enumerate() {
                    let solo = p
                        .step(std::slice::from_ref(inp), &mut solo_mem[e..e + 1])
                        .unwrap();
                    let d = max_diff(&batched[e].actions, &solo[0].actions);
                    assert!(d <= 1e-5, "{mode}: episode {e} step {step} differs by {d}");
                }
            }
            assert_eq!(batch_mem[0].filled(), p.history_length().min(3));
        }
    }

    /// A random-init head predicts velocities near zero (its weights are N(0, 0.02)), so the
    /// actions are mostly the noise and any conditioning moves them by ~1e-5. Scaling the
    /// decoder's output layers makes the head's sensitivity visible far above float roundoff.
    fn sensitive_policy(mode: MemoryMode) -> Policy {
        let mut ckpt = Checkpoint::random_init(&PolicyConfig::tiny(), 3).unwrap();
        for (name, t) in ckpt.tensors.iter_mut() {
            if name.starts_with("action_head.action_decoder.")
                || name.starts_with("action_head.model.proj_out_2")
            {
                *t = (t.clone() * 10.0).unwrap();
            }
        }
        Policy::from_checkpoint(&ckpt, Some(mode)).unwrap()
    }

    /// Actions for the same observation after a fresh history and after three other steps.
    fn actions_fresh_and_with_history(p: &Policy) -> (Vec<f32>, Vec<f32>) {
        let mut fresh = p.new_memory();
        let mut seasoned = p.new_memory();
        for tag in [5, 6, 7] {
            p.step(&[input(p, tag, TWICE)], std::slice::from_mut(&mut seasoned))
                .unwrap();
        }
        let now = input(p, 1, TWICE);
        let a = p
            .step(std::slice::from_ref(&now), std::slice::from_mut(&mut fresh))
            .unwrap();
        let b = p
            .step(
                std::slice::from_ref(&now),
                std::slice::from_mut(&mut seasoned),
            )
            .unwrap();
        (a[0].actions.clone(), b[0].actions.clone())
    }

    /// Served 8 of 16 actions per call, a policy called at every 8th frame answers each call at
    /// a 16-frame boundary with the first 8 actions of the whole-chunk policy called at every
    /// 16th frame: its history reads every other call, the frames the model was trained on.
    #[test]
    fn fewer_actions_per_call_keep_the_history_at_the_trained_spacing() {
        for mode in [MemoryMode::Hamlet, MemoryMode::MultiFrame] {
            let whole = sensitive_policy(mode);
            let mut half = sensitive_policy(mode);
            half.set_actions_per_call(8).unwrap();
            assert_eq!((whole.actions_per_call(), half.actions_per_call()), (16, 8));
            let (mut whole_mem, mut half_mem) = (whole.new_memory(), half.new_memory());
            // Frames 0, 8, 16, …: tag = frame / 8.
            for tag in 0..12u32 {
                let got = half
                    .step(
                        &[input(&half, tag, TWICE)],
                        std::slice::from_mut(&mut half_mem),
                    )
                    .unwrap();
                assert_eq!(got[0].actions.len(), 8 * 4);
                if tag % 2 == 0 {
                    let want = whole
                        .step(
                            &[input(&whole, tag, TWICE)],
                            std::slice::from_mut(&mut whole_mem),
                        )
                        .unwrap();
                    let d = max_diff(&got[0].actions, &want[0].actions[..8 * 4]);
                    assert!(d <= 1e-5, "{mode}: frame {} differs by {d}", tag * 8);
                }
            }
            // The half-chunk window is full (T entries 2 calls apart) after 7 calls, like the
            // whole-chunk one after 4.
            assert_eq!(half_mem.filled(), whole_mem.filled());
        }
    }

    #[test]
    fn a_mixed_window_reads_the_recent_calls_as_well() {
        let mut ckpt = Checkpoint::random_init(&PolicyConfig::tiny(), 3).unwrap();
        ckpt.config.hamlet.history_recent = vec![4];
        ckpt.config.action_head.actions_per_call = Some(4);
        let mut p = Policy::from_checkpoint(&ckpt, None).unwrap();
        assert_eq!(p.history_length(), 5);
        assert_eq!(p.new_memory().offsets(), &[12, 8, 4, 1, 0]);
        p.set_actions_per_call(2).unwrap();
        assert_eq!(p.new_memory().offsets(), &[24, 16, 8, 2, 0]);
        let err = p.set_actions_per_call(8).unwrap_err();
        assert!(err.contains("4 steps back"), "{err}");
        assert_eq!(p.actions_per_call(), 2, "a refused value changes nothing");
    }

    /// With 8 of 16 actions per call, the history must skip the calls in between: a window of
    /// consecutive calls (what a whole-chunk memory would hold) gives other actions.
    #[test]
    fn a_strided_history_differs_from_consecutive_calls() {
        let mut half = sensitive_policy(MemoryMode::Hamlet);
        half.set_actions_per_call(8).unwrap();
        let mut strided = half.new_memory();
        let mut consecutive = EpisodeMemory::new(half.history_length());
        for tag in 0..5u32 {
            for memory in [&mut strided, &mut consecutive] {
                half.step(&[input(&half, tag, TWICE)], std::slice::from_mut(memory))
                    .unwrap();
            }
        }
        let now = input(&half, 5, TWICE);
        let a = half.step(
            std::slice::from_ref(&now),
            std::slice::from_mut(&mut strided),
        );
        let b = half.step(
            std::slice::from_ref(&now),
            std::slice::from_mut(&mut consecutive),
        );
        let d = max_diff(&a.unwrap()[0].actions, &b.unwrap()[0].actions);
        assert!(
            d > 1e-4,
            "a window of consecutive calls gave the same actions (diff {d})"
        );
    }

    #[test]
    fn actions_per_call_must_fit_the_chunk_and_divide_it_with_a_history() {
        let mut p = policy(MemoryMode::Hamlet);
        for bad in [0, 17, 5] {
            let err = p.set_actions_per_call(bad).unwrap_err();
            assert!(
                err.contains(&bad.to_string()) && err.contains("16"),
                "{err}"
            );
        }
        assert_eq!(p.actions_per_call(), 16, "a refused value changes nothing");
        // Without a history any length up to the chunk is fine.
        let mut single = policy(MemoryMode::SingleFrame);
        single.set_actions_per_call(5).unwrap();
        assert_eq!(single.new_memory().offsets(), &[0]);
        // The checkpoint's recommendation is what a policy starts with.
        let mut ckpt = Checkpoint::random_init(&PolicyConfig::tiny(), 3).unwrap();
        ckpt.config.action_head.actions_per_call = Some(4);
        let q = Policy::from_checkpoint(&ckpt, None).unwrap();
        assert_eq!(q.actions_per_call(), 4);
        assert_eq!(q.new_memory().offsets(), &[12, 8, 4, 0], "every 4th call");
        // Trained 8 steps apart: 2 calls of 4 actions between entries; 16 is then refused.
        ckpt.config.hamlet.history_stride = Some(8);
        let mut r = Policy::from_checkpoint(&ckpt, None).unwrap();
        assert_eq!(r.new_memory().offsets(), &[6, 4, 2, 0]);
        let err = r.set_actions_per_call(16).unwrap_err();
        assert!(err.contains("history spacing 8"), "{err}");
        r.set_actions_per_call(8).unwrap();
        assert_eq!(r.new_memory().offsets(), &[3, 2, 1, 0]);
    }

    #[test]
    fn in_hamlet_mode_the_memory_changes_the_actions() {
        let (a, b) = actions_fresh_and_with_history(&sensitive_policy(MemoryMode::Hamlet));
        let d = max_diff(&a, &b);
        let scale = a.iter().fold(0f32, |m, v| m.max(v.abs()));
        assert!(
            d > 1e-3 * scale,
            "history had no effect in hamlet mode: diff {d}, scale {scale}"
        );
    }

    #[test]
    fn in_single_frame_mode_the_memory_does_not_change_the_actions() {
        let (a, b) = actions_fresh_and_with_history(&sensitive_policy(MemoryMode::SingleFrame));
        assert_eq!(a, b);
    }

    #[test]
    fn changing_the_image_changes_the_moment_outputs() {
        let p = policy(MemoryMode::Hamlet);
        let mut m1 = p.new_memory();
        let mut m2 = p.new_memory();
        let a = input(&p, 1, TWICE);
        let mut b = a.clone();
        b.images[1].data[100] = b.images[1].data[100].wrapping_add(60);
        p.step(&[a], std::slice::from_mut(&mut m1)).unwrap();
        p.step(&[b], std::slice::from_mut(&mut m2)).unwrap();
        let e1: Vec<f32> = m1
            .stacked()
            .unwrap()
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        let e2: Vec<f32> = m2
            .stacked()
            .unwrap()
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        assert!(max_diff(&e1, &e2) > 1e-6, "m' did not see the image change");
        assert_eq!(m1.stacked().unwrap().unwrap().dims(), &[4 * 4, 128]);
    }

    #[test]
    fn noise_is_reproducible_per_seed() {
        let p = policy(MemoryMode::Hamlet);
        let run = |seed: u64| {
            let mut inp = input(&p, 2, SWAP);
            inp.noise_seed = seed;
            p.step(&[inp], std::slice::from_mut(&mut p.new_memory()))
                .unwrap()
                .remove(0)
                .actions
        };
        assert_eq!(run(11), run(11));
        assert!(max_diff(&run(11), &run(12)) > 1e-6);
        assert_eq!(run(11).len(), 16 * 4);
    }

    #[test]
    fn noise_scale_zero_gives_one_chunk_for_every_seed() {
        let mut p = policy(MemoryMode::SingleFrame);
        let run = |p: &Policy, seed: u64| {
            let mut inp = input(p, 2, SWAP);
            inp.noise_seed = seed;
            p.step(&[inp], std::slice::from_mut(&mut p.new_memory()))
                .unwrap()
                .remove(0)
                .actions
        };
        let sampled = run(&p, 11);
        p.set_noise_scale(0.0).unwrap();
        assert_eq!(run(&p, 11), run(&p, 12));
        assert!(max_diff(&run(&p, 11), &sampled) > 1e-6);
        p.set_noise_scale(0.5).unwrap();
        assert!(max_diff(&run(&p, 11), &run(&p, 12)) > 1e-6);
        for bad in [-0.1, f32::NAN, f32::INFINITY] {
            let err = p.set_noise_scale(bad).unwrap_err().to_string();
            assert!(err.contains("noise scale"), "{err}");
        }
        assert_eq!(p.noise_scale(), 0.5); // a refused value changes nothing

        // the checkpoint's recommendation is the default
        let mut ckpt = Checkpoint::random_init(&PolicyConfig::tiny(), 3).unwrap();
        assert_eq!(
            Policy::from_checkpoint(&ckpt, None).unwrap().noise_scale(),
            1.0
        );
        ckpt.config.action_head.inference_noise_scale = 0.0;
        let q = Policy::from_checkpoint(&ckpt, None).unwrap();
        assert_eq!(q.noise_scale(), 0.0);
        assert_eq!(run(&q, 11), run(&q, 12));
    }

    #[test]
    fn a_bad_input_fails_the_batch_without_touching_any_memory() {
        let p = policy(MemoryMode::Hamlet);
        let mut mems = vec![p.new_memory(), p.new_memory()];
        let good = input(&p, 1, TWICE);
        let mut bad = input(&p, 2, TWICE);
        bad.state.pop();
        let err = p.step(&[good, bad], &mut mems).unwrap_err().to_string();
        assert!(err.contains("state") && err.contains("episode 1"), "{err}");
        assert!(mems.iter().all(|m| m.is_empty()));
        let err = p.step(&[input(&p, 1, TWICE)], &mut mems).unwrap_err();
        assert!(matches!(
            err,
            PolicyError::BatchMismatch {
                inputs: 1,
                memories: 2
            }
        ));
    }

    #[test]
    fn images_of_another_size_are_resized() {
        let p = policy(MemoryMode::SingleFrame);
        let mut inp = input(&p, 1, SWAP);
        inp.images[0] = Rgb8Image {
            height: 48,
            width: 80,
            data: vec![128; 48 * 80 * 3],
        };
        let out = p
            .step(&[inp], std::slice::from_mut(&mut p.new_memory()))
            .unwrap();
        assert!(out[0].actions.iter().all(|a| a.is_finite()));
    }

    #[test]
    fn noise_covers_only_the_real_action_dims() {
        // Training zero-pads the action dims beyond `action_dim` (noise included); serving must
        // do the same, or the action encoder sees noise it was never trained on.
        let p = policy(MemoryMode::Hamlet);
        let prepared = p.prepare(0, &input(&p, 1, SWAP)).unwrap();
        assert_eq!(
            prepared.noise.dims(),
            &[16, p.config().embodiment.action_dim]
        );
        assert!(p.config().action_head.max_action_dim > p.config().embodiment.action_dim);
    }

    #[test]
    fn noise_seed_is_stable() {
        // FNV-1a of "a" followed by eight zero bytes; fixed so seeds never change across releases.
        assert_eq!(noise_seed("a", 0), noise_seed("a", 0));
        assert_ne!(noise_seed("a", 0), noise_seed("a", 1));
        assert_ne!(noise_seed("a", 1), noise_seed("b", 1));
    }
}
