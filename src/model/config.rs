//! `config.json` of a checkpoint directory: model dimensions, the HAMLET parts, the embodiment
//! (cameras, state and action layout) and the memory mode.
//!
//! Field names follow the role of each part in GR00T N1.5 so that a real checkpoint's
//! configuration maps onto this one field by field; `PolicyConfig::tiny()` is `hamlet-tiny`.

use serde::{Deserialize, Serialize};

/// How the policy uses the past. Parsed from and written as the strings of the gRPC contract.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MemoryMode {
    /// Moment tokens + memory module over the last T steps (the paper's method).
    Hamlet,
    /// The current frame only (history 1): the GR00T N1.5 row of the paper's tables.
    SingleFrame,
    /// The backbone sees the image tokens of T frames (stride = one inference call) at once.
    MultiFrame,
}

impl MemoryMode {
    pub fn as_str(&self) -> &'static str {
        match self {
            MemoryMode::Hamlet => "hamlet",
            MemoryMode::SingleFrame => "single_frame",
            MemoryMode::MultiFrame => "multi_frame",
        }
    }
}

impl std::str::FromStr for MemoryMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "hamlet" => Ok(MemoryMode::Hamlet),
            "single_frame" => Ok(MemoryMode::SingleFrame),
            "multi_frame" => Ok(MemoryMode::MultiFrame),
            other => Err(format!(
                "unknown memory mode {other:?}: expected \"hamlet\", \"single_frame\" or \"multi_frame\""
            )),
        }
    }
}

impl std::fmt::Display for MemoryMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Attention mask of the memory module.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MemoryMask {
    /// A token sees every token of its own timestep and of earlier ones (the authors' code).
    BlockCausal,
    /// Plain token-level causal mask (the paper's text; kept for the ablation).
    TokenCausal,
}

impl MemoryMask {
    pub fn as_str(&self) -> &'static str {
        match self {
            MemoryMask::BlockCausal => "block_causal",
            MemoryMask::TokenCausal => "token_causal",
        }
    }
}

/// SigLIP vision tower (post-LN ViT).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VisionConfig {
    /// Square input side in pixels; camera images are resized to this.
    pub image_size: usize,
    pub patch_size: usize,
    pub hidden_size: usize,
    pub num_layers: usize,
    pub num_heads: usize,
    pub intermediate_size: usize,
    pub layer_norm_eps: f64,
    /// r: after the tower, each r×r block of neighbouring patch tokens is concatenated into one
    /// token of width r²·d_v (Eagle's pixel shuffle), so a finer patch grid reaches the
    /// language model as no more tokens than a coarse one (patch 8, r = 2: a 64² view gives the
    /// tower 64 patches and the language model 16 tokens, as patch 16 does). Absent: 1.
    #[serde(default = "one_usize", skip_serializing_if = "is_one")]
    pub token_merge: usize,
    /// q: the patch embedding becomes a two-stage stem (DeiT III's hMLP stem): each q×q
    /// sub-patch → Linear(3q² → d_v) → GELU, then each patch's (p/q)² sub-patch features →
    /// Linear → d_v, so a patch is read by a small MLP instead of one linear map (the tower
    /// reads where a small object sits inside a patch through a non-linearity). q must divide
    /// `patch_size`. Absent: no stem, the plain `Conv2d(3, d_v, p, p)`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stem_patch: Option<usize>,
}

impl VisionConfig {
    /// Patch tokens inside the tower per view (`(image_size / patch_size)²`).
    pub fn patches_per_image(&self) -> usize {
        (self.image_size / self.patch_size).pow(2)
    }

    /// Tokens per view after the token merge: what the language model sees of one camera.
    pub fn tokens_per_image(&self) -> usize {
        self.patches_per_image() / self.token_merge.pow(2).max(1)
    }

    /// Width of a token after the merge (`token_merge² · hidden_size`), the connector's input.
    pub fn merged_width(&self) -> usize {
        self.token_merge.pow(2) * self.hidden_size
    }
}

/// Qwen3-style causal language model; only the first `num_layers` layers are kept.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LanguageConfig {
    pub vocab_size: usize,
    pub hidden_size: usize,
    pub num_layers: usize,
    pub num_heads: usize,
    pub num_kv_heads: usize,
    pub head_dim: usize,
    pub intermediate_size: usize,
    pub rms_norm_eps: f64,
    pub rope_theta: f64,
}

/// The memory module over T·n_m moment outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MemoryConfig {
    pub num_layers: usize,
    pub num_heads: usize,
    pub ffn_dim: usize,
    pub mask: MemoryMask,
    pub rope_theta: f64,
    /// RMSNorm clamps mean(x²) at this value: `x * rsqrt(max(mean(x²), eps)) * w`.
    pub norm_eps: f64,
}

/// HAMLET's additions to the backbone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HamletConfig {
    /// n_m: learned moment tokens appended after the prompt.
    pub moment_tokens: usize,
    /// T: steps of history the memory module sees (current step included).
    pub history_length: usize,
    /// Environment steps between two history entries. Absent: the action horizon k (the
    /// paper's spacing, one entry per executed chunk). A shorter spacing (served with an
    /// `actions_per_call` that divides it) puts the recent past in the window, at the cost of
    /// reaching back only `(T − 1) · spacing` steps; see [`PolicyConfig::history_spacing`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub history_stride: Option<usize>,
    /// Extra history entries this many steps back (each strictly between 0 and the spacing), added
    /// between the newest spaced entry and the current step: a mixed window such as
    /// −48, −32, −16, −4, 0 keeps the paper's reach and also holds the last few steps, which
    /// the spaced entries skip. Absent: none (the paper's window). See
    /// [`PolicyConfig::history_offsets`].
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub history_recent: Vec<usize>,
    pub memory: MemoryConfig,
}

impl HamletConfig {
    /// Steps back of each entry of the history window with the spaced entries `spacing`
    /// apart, whatever the memory mode: see [`PolicyConfig::history_offsets`].
    pub fn window_offsets(&self, spacing: usize) -> Vec<usize> {
        let mut recent = self.history_recent.clone();
        recent.sort_unstable_by(|a, b| b.cmp(a));
        (1..self.history_length)
            .rev()
            .map(|j| j * spacing)
            .chain(recent)
            .chain([0])
            .collect()
    }
}

/// GR00T N1.5's flow-matching action head.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActionHeadConfig {
    /// k: actions per chunk.
    pub action_horizon: usize,
    /// State vectors are zero-padded to this width before the state encoder.
    pub max_state_dim: usize,
    /// Actions live in this width inside the head; the first `action_dim` are returned.
    pub max_action_dim: usize,
    /// Per-embodiment tables (`W` [embodiment, in, out]); index 0 is the served embodiment.
    pub num_embodiments: usize,
    /// Width of state/action/future tokens (GR00T's `input_embedding_dim`).
    pub input_embedding_dim: usize,
    /// Hidden width of the state encoder, action encoder and decoder (GR00T's `hidden_size`).
    pub hidden_size: usize,
    /// Learned future tokens between the state token and the action tokens.
    pub future_tokens: usize,
    /// Self-attention blocks over the VL tokens after `vlln`.
    pub vl_self_attention_layers: usize,
    pub dit_layers: usize,
    pub dit_heads: usize,
    pub dit_head_dim: usize,
    /// Width of the DiT output (GR00T's `output_dim`), decoded to actions.
    pub dit_output_dim: usize,
    /// Channels of the sinusoidal timestep features fed to the timestep embedder.
    pub timestep_channels: usize,
    /// Length of the learned position embedding on action tokens.
    pub max_seq_len: usize,
    pub num_inference_steps: usize,
    /// Flow-matching time is discretised into this many buckets.
    pub num_timestep_buckets: usize,
    /// Standard deviation of the start noise when serving (1 = the trained distribution; less
    /// samples nearer its centre). A serving setting the checkpoint recommends; `hamlet serve
    /// --noise-scale` overrides it. Absent in older configs: 1.
    #[serde(default = "one")]
    pub inference_noise_scale: f32,
    /// Actions returned per call when serving: a divisor of the history spacing (with a
    /// history; the spacing is `action_horizon` unless `hamlet.history_stride` says otherwise),
    /// the first actions of each chunk. The history then reads every
    /// `spacing / actions_per_call`-th call, so it stays at the training offsets. A
    /// serving setting the checkpoint recommends; `hamlet serve --actions-per-call` overrides
    /// it. Absent: the whole chunk.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actions_per_call: Option<usize>,
    /// Instruction conditioning (ours; GR00T reads the instruction only through the VL tokens):
    /// the RMS-normalized mean of the instruction's token embeddings goes through
    /// `action_head.instruction_proj` (Linear(language width → DiT width)) and is added to the
    /// timestep embedding, so it modulates every DiT block (AdaLN) and the output. Why: in the
    /// backbone's causal sequence the instruction reaches the moment tokens ~1 % apart between
    /// Pick-and-Place Twice and Thrice (`instruction_features.py`), and no model trained without
    /// this path told those two tasks apart. Absent in older configs: false.
    #[serde(default, skip_serializing_if = "is_false")]
    pub instruction_conditioning: bool,
}

fn one() -> f32 {
    1.0
}

fn one_usize() -> usize {
    1
}

fn is_one(v: &usize) -> bool {
    *v == 1
}

fn is_false(v: &bool) -> bool {
    !*v
}

/// Checks `hamlet.history_recent` against the history spacing: each offset strictly between
/// 0 and the spacing (nearer than the newest spaced entry, and not the current step), no
/// offset twice.
pub fn check_history_recent(recent: &[usize], spacing: usize) -> Result<(), String> {
    if let Some(o) = recent.iter().find(|&&o| o == 0 || o >= spacing) {
        return Err(format!(
            "hamlet.history_recent: {o} steps back is not between 1 and {} (recent entries \
             lie between the current step and the newest entry {spacing} steps back)",
            spacing - 1
        ));
    }
    if let Some((i, o)) = recent
        .iter()
        .enumerate()
        .find(|(i, o)| recent[..*i].contains(o))
    {
        return Err(format!(
            "hamlet.history_recent: {o} steps back is given twice (entry {i}); expected distinct offsets"
        ));
    }
    Ok(())
}

/// Whether `scale` can be a start-noise scale (`inference_noise_scale`, `--noise-scale`).
pub fn is_valid_noise_scale(scale: f32) -> bool {
    scale.is_finite() && scale >= 0.0
}

/// Checks an actions-per-call setting against the chunk length `horizon` and the history's
/// offsets in steps back, oldest first ([`PolicyConfig::history_offsets`]; `spacing` is the
/// distance between its spaced entries): every offset must be a whole number of calls back,
/// so that serving reads the frames the model was trained on. The message names what was
/// wrong and what was expected.
pub fn check_actions_per_call(
    k: usize,
    horizon: usize,
    offsets: &[usize],
    spacing: usize,
) -> Result<(), String> {
    if k == 0 || k > horizon {
        return Err(format!(
            "actions per call must be between 1 and the chunk length {horizon}, got {k}"
        ));
    }
    if offsets.contains(&spacing) && !spacing.is_multiple_of(k) {
        return Err(format!(
            "actions per call must divide the history spacing {spacing} (the history is trained \
             {spacing} steps apart, so it reads every ({spacing} / actions per call)-th call), got {k}"
        ));
    }
    if let Some(o) = offsets.iter().find(|&&o| !o.is_multiple_of(k)) {
        return Err(format!(
            "actions per call must divide every history offset; the entry {o} steps back \
             (hamlet.history_recent) is not a whole number of calls of {k} actions"
        ));
    }
    Ok(())
}

impl ActionHeadConfig {
    pub fn dit_inner_dim(&self) -> usize {
        self.dit_heads * self.dit_head_dim
    }

    /// Actions returned per call: `actions_per_call`, or the whole chunk.
    pub fn served_actions_per_call(&self) -> usize {
        self.actions_per_call.unwrap_or(self.action_horizon)
    }
}

/// One camera the policy expects, as in the gRPC `CameraSpec`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CameraSpec {
    pub name: String,
    pub height: u32,
    pub width: u32,
}

/// The robot the checkpoint was trained for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EmbodimentConfig {
    /// Cameras in the order their image tokens enter the backbone.
    pub cameras: Vec<CameraSpec>,
    pub state_dim: usize,
    pub action_dim: usize,
    pub state_names: Vec<String>,
    pub action_names: Vec<String>,
    /// Instructions the model was trained on (reported in metadata; not a whitelist).
    #[serde(default)]
    pub instructions: Vec<String>,
}

/// The instructions of the tabletop simulator's tasks (`clients/python/hamlet_sim`), which the
/// built-in model's closed word-level vocabulary is built from.
pub const SIM_INSTRUCTIONS: [&str; 4] = [
    "pick up the cube and place it on the other side, twice, then return",
    "pick up the cube and place it on the other side, three times, then return",
    "cover the cube with the nearest cup, then stack the other cup on top",
    "swap the two cubes using the auxiliary site",
];

/// The whole `config.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyConfig {
    pub model_name: String,
    pub memory_mode: MemoryMode,
    pub vision: VisionConfig,
    pub language: LanguageConfig,
    pub hamlet: HamletConfig,
    pub action_head: ActionHeadConfig,
    pub embodiment: EmbodimentConfig,
}

impl PolicyConfig {
    /// `hamlet-tiny`: GR00T N1.5's structure at dimensions that train on a 2-core CPU, for the
    /// tabletop simulator's embodiment (cameras `table` and `wrist`, 64×64 RGB).
    pub fn tiny() -> Self {
        let d = 128;
        PolicyConfig {
            model_name: "hamlet-tiny".into(),
            memory_mode: MemoryMode::Hamlet,
            vision: VisionConfig {
                image_size: 64,
                patch_size: 16,
                hidden_size: 64,
                num_layers: 2,
                num_heads: 4,
                intermediate_size: 256,
                layer_norm_eps: 1e-6,
                token_merge: 1,
                stem_patch: None,
            },
            language: LanguageConfig {
                vocab_size: 64,
                hidden_size: d,
                num_layers: 2,
                num_heads: 4,
                num_kv_heads: 2,
                head_dim: 32,
                intermediate_size: 384,
                rms_norm_eps: 1e-6,
                rope_theta: 1_000_000.0,
            },
            hamlet: HamletConfig {
                moment_tokens: 4,
                history_length: 4,
                history_stride: None,
                history_recent: Vec::new(),
                memory: MemoryConfig {
                    num_layers: 2,
                    num_heads: 4,
                    ffn_dim: 4 * d,
                    mask: MemoryMask::BlockCausal,
                    rope_theta: 10_000.0,
                    norm_eps: 1e-5,
                },
            },
            action_head: ActionHeadConfig {
                action_horizon: 16,
                max_state_dim: 8,
                max_action_dim: 8,
                num_embodiments: 1,
                input_embedding_dim: 128,
                hidden_size: 128,
                future_tokens: 8,
                vl_self_attention_layers: 1,
                dit_layers: 4,
                dit_heads: 4,
                dit_head_dim: 32,
                dit_output_dim: 128,
                timestep_channels: 256,
                max_seq_len: 64,
                num_inference_steps: 4,
                num_timestep_buckets: 1000,
                inference_noise_scale: 1.0,
                actions_per_call: None,
                instruction_conditioning: false,
            },
            embodiment: EmbodimentConfig {
                cameras: vec![
                    CameraSpec {
                        name: "table".into(),
                        height: 64,
                        width: 64,
                    },
                    CameraSpec {
                        name: "wrist".into(),
                        height: 64,
                        width: 64,
                    },
                ],
                state_dim: 4,
                action_dim: 4,
                state_names: ["x", "y", "z", "gripper"].map(String::from).to_vec(),
                action_names: ["dx", "dy", "dz", "gripper"].map(String::from).to_vec(),
                instructions: SIM_INSTRUCTIONS.map(String::from).to_vec(),
            },
        }
    }

    /// Entries of history the policy reads, the current step included: T plus the
    /// `hamlet.history_recent` entries in `hamlet` and `multi_frame`, 1 in `single_frame`.
    pub fn served_history_length(&self) -> usize {
        self.history_offsets().len()
    }

    /// Steps back of each history entry, oldest first, the current step (0) last: the T − 1
    /// spaced entries `(T − 1)·s … s` (s = [`PolicyConfig::history_spacing`]), then the
    /// `hamlet.history_recent` entries, nearest last; `[0]` in `single_frame`. Training
    /// samples these frames (clamped at the episode start) and serving reads the same calls.
    pub fn history_offsets(&self) -> Vec<usize> {
        match self.memory_mode {
            MemoryMode::SingleFrame => vec![0],
            _ => self.hamlet.window_offsets(self.history_spacing()),
        }
    }

    /// Environment steps between two history entries, in training and (through
    /// `actions_per_call`) when serving: `hamlet.history_stride`, else the action horizon.
    pub fn history_spacing(&self) -> usize {
        self.hamlet
            .history_stride
            .unwrap_or(self.action_head.action_horizon)
    }

    /// Backbone feature width d (the language model's hidden size).
    pub fn feature_dim(&self) -> usize {
        self.language.hidden_size
    }

    /// Checks relations between fields that serde cannot; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let v = &self.vision;
        let l = &self.language;
        let h = &self.hamlet;
        let a = &self.action_head;
        let e = &self.embodiment;
        let check = |ok: bool, msg: String| if ok { Ok(()) } else { Err(msg) };
        check(
            v.patch_size > 0 && v.image_size.is_multiple_of(v.patch_size),
            format!(
                "vision.image_size {} must be a multiple of vision.patch_size {}",
                v.image_size, v.patch_size
            ),
        )?;
        check(
            v.token_merge > 0
                && v.patch_size > 0
                && (v.image_size / v.patch_size).is_multiple_of(v.token_merge),
            format!(
                "vision.token_merge {} must divide the patch grid's side (image_size {} / patch_size {} = {})",
                v.token_merge,
                v.image_size,
                v.patch_size,
                v.image_size / v.patch_size.max(1)
            ),
        )?;
        if let Some(q) = v.stem_patch {
            check(
                q > 0 && v.patch_size.is_multiple_of(q),
                format!(
                    "vision.stem_patch {q} must be a positive divisor of vision.patch_size {}",
                    v.patch_size
                ),
            )?;
        }
        check(
            v.num_heads > 0 && v.hidden_size.is_multiple_of(v.num_heads),
            format!(
                "vision.hidden_size {} must be divisible by vision.num_heads {}",
                v.hidden_size, v.num_heads
            ),
        )?;
        check(
            l.num_kv_heads > 0 && l.num_heads.is_multiple_of(l.num_kv_heads),
            format!(
                "language.num_heads {} must be a multiple of language.num_kv_heads {}",
                l.num_heads, l.num_kv_heads
            ),
        )?;
        check(
            l.head_dim.is_multiple_of(2),
            format!("language.head_dim {} must be even (RoPE)", l.head_dim),
        )?;
        check(
            h.moment_tokens > 0,
            "hamlet.moment_tokens must be at least 1".into(),
        )?;
        check(
            h.history_length > 0,
            "hamlet.history_length must be at least 1".into(),
        )?;
        check(
            h.history_stride != Some(0),
            "hamlet.history_stride must be at least 1 (steps between history entries)".into(),
        )?;
        check_history_recent(&h.history_recent, self.history_spacing())?;
        check(h.memory.num_heads > 0 && l.hidden_size.is_multiple_of(h.memory.num_heads) && (l.hidden_size / h.memory.num_heads).is_multiple_of(2),
            format!("language.hidden_size {} must split into hamlet.memory.num_heads {} heads of even width", l.hidden_size, h.memory.num_heads))?;
        check(
            e.state_dim <= a.max_state_dim,
            format!(
                "embodiment.state_dim {} exceeds action_head.max_state_dim {}",
                e.state_dim, a.max_state_dim
            ),
        )?;
        check(
            e.action_dim <= a.max_action_dim,
            format!(
                "embodiment.action_dim {} exceeds action_head.max_action_dim {}",
                e.action_dim, a.max_action_dim
            ),
        )?;
        check(
            a.action_horizon <= a.max_seq_len,
            format!(
                "action_head.action_horizon {} exceeds action_head.max_seq_len {}",
                a.action_horizon, a.max_seq_len
            ),
        )?;
        check(
            !e.cameras.is_empty(),
            "embodiment.cameras must name at least one camera".into(),
        )?;
        check(
            e.state_names.len() == e.state_dim,
            format!(
                "embodiment.state_names has {} names for state_dim {}",
                e.state_names.len(),
                e.state_dim
            ),
        )?;
        check(
            e.action_names.len() == e.action_dim,
            format!(
                "embodiment.action_names has {} names for action_dim {}",
                e.action_names.len(),
                e.action_dim
            ),
        )?;
        check(
            a.num_inference_steps > 0,
            "action_head.num_inference_steps must be at least 1".into(),
        )?;
        check(
            is_valid_noise_scale(a.inference_noise_scale),
            format!(
                "action_head.inference_noise_scale {} must be a finite number >= 0",
                a.inference_noise_scale
            ),
        )?;
        // Checked also when absent (the whole chunk): a history spacing shorter than the chunk
        // needs a divisor of it served per call.
        check_actions_per_call(
            a.served_actions_per_call(),
            a.action_horizon,
            &self.history_offsets(),
            self.history_spacing(),
        )
        .map_err(|e| format!("action_head.actions_per_call: {e}"))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiny_is_valid_and_round_trips_through_json() {
        let cfg = PolicyConfig::tiny();
        cfg.validate().unwrap();
        let json = serde_json::to_string_pretty(&cfg).unwrap();
        let back: PolicyConfig = serde_json::from_str(&json).unwrap();
        assert_eq!(cfg, back);
        assert!(json.contains("\"memory_mode\": \"hamlet\""));
        assert!(json.contains("\"mask\": \"block_causal\""));
    }

    #[test]
    fn memory_mode_parses_contract_strings() {
        for m in [
            MemoryMode::Hamlet,
            MemoryMode::SingleFrame,
            MemoryMode::MultiFrame,
        ] {
            assert_eq!(m.as_str().parse::<MemoryMode>().unwrap(), m);
        }
        let err = "hamletx".parse::<MemoryMode>().unwrap_err();
        assert!(err.contains("hamletx") && err.contains("single_frame"));
    }

    #[test]
    fn validate_names_the_field() {
        let mut cfg = PolicyConfig::tiny();
        cfg.embodiment.state_dim = 99;
        assert!(cfg.validate().unwrap_err().contains("embodiment.state_dim"));
        let mut cfg = PolicyConfig::tiny();
        cfg.action_head.inference_noise_scale = -1.0;
        assert!(cfg
            .validate()
            .unwrap_err()
            .contains("action_head.inference_noise_scale -1"));
    }

    #[test]
    fn a_config_without_inference_noise_scale_reads_as_one() {
        let mut json = serde_json::to_value(PolicyConfig::tiny()).unwrap();
        json["action_head"]
            .as_object_mut()
            .unwrap()
            .remove("inference_noise_scale");
        let cfg: PolicyConfig = serde_json::from_value(json).unwrap();
        assert_eq!(cfg.action_head.inference_noise_scale, 1.0);
    }

    #[test]
    fn actions_per_call_is_checked_against_the_chunk() {
        let mut cfg = PolicyConfig::tiny();
        assert_eq!(
            cfg.action_head.served_actions_per_call(),
            16,
            "absent: the whole chunk"
        );
        cfg.action_head.actions_per_call = Some(8);
        cfg.validate().unwrap();
        cfg.action_head.actions_per_call = Some(6);
        let err = cfg.validate().unwrap_err();
        assert!(
            err.contains("action_head.actions_per_call") && err.contains("divide"),
            "{err}"
        );
        cfg.memory_mode = MemoryMode::SingleFrame;
        cfg.validate().unwrap(); // no history: any length up to the chunk
        cfg.action_head.actions_per_call = Some(0);
        assert!(cfg
            .validate()
            .unwrap_err()
            .contains("between 1 and the chunk length 16"));
        // Written only when set, so older readers of a config see nothing new.
        cfg.action_head.actions_per_call = None;
        let json = serde_json::to_value(&cfg).unwrap();
        assert!(json["action_head"].get("actions_per_call").is_none());
    }

    #[test]
    fn a_history_stride_sets_the_spacing_and_what_a_call_may_serve() {
        let mut cfg = PolicyConfig::tiny();
        assert_eq!(cfg.history_spacing(), 16, "absent: the action horizon");
        let json = serde_json::to_value(&cfg).unwrap();
        assert!(
            json["hamlet"].get("history_stride").is_none(),
            "written only when set"
        );

        cfg.hamlet.history_stride = Some(4);
        assert_eq!(cfg.history_spacing(), 4);
        // Whole chunks would put the served entries 16 steps apart, not 4.
        let err = cfg.validate().unwrap_err();
        assert!(
            err.contains("actions_per_call")
                && err.contains("history spacing 4")
                && err.contains("16"),
            "{err}"
        );
        cfg.action_head.actions_per_call = Some(4);
        cfg.validate().unwrap();
        cfg.action_head.actions_per_call = Some(2);
        cfg.validate().unwrap();
        cfg.action_head.actions_per_call = Some(8);
        assert!(cfg.validate().unwrap_err().contains("history spacing 4"));
        // A spacing beyond the chunk is fine: the calls between entries are skipped.
        cfg.hamlet.history_stride = Some(32);
        cfg.validate().unwrap();
        cfg.hamlet.history_stride = Some(0);
        assert!(cfg
            .validate()
            .unwrap_err()
            .contains("hamlet.history_stride"));

        cfg.hamlet.history_stride = Some(4);
        cfg.action_head.actions_per_call = Some(4);
        let back: PolicyConfig =
            serde_json::from_str(&serde_json::to_string(&cfg).unwrap()).unwrap();
        assert_eq!(back.hamlet.history_stride, Some(4));
    }

    #[test]
    fn recent_history_entries_join_the_spaced_ones_and_set_what_a_call_may_serve() {
        let mut cfg = PolicyConfig::tiny();
        assert_eq!(
            cfg.history_offsets(),
            vec![48, 32, 16, 0],
            "the paper's window"
        );
        let json = serde_json::to_value(&cfg).unwrap();
        assert!(
            json["hamlet"].get("history_recent").is_none(),
            "written only when set"
        );

        cfg.hamlet.history_recent = vec![4, 8];
        assert_eq!(cfg.history_offsets(), vec![48, 32, 16, 8, 4, 0]);
        assert_eq!(cfg.served_history_length(), 6);
        // Whole chunks cannot come back 8 (or 4) steps later; the oldest such entry is named.
        let err = cfg.validate().unwrap_err();
        assert!(
            err.contains("actions_per_call") && err.contains("8 steps back"),
            "{err}"
        );
        cfg.action_head.actions_per_call = Some(4);
        cfg.validate().unwrap();
        cfg.action_head.actions_per_call = Some(8);
        assert!(cfg.validate().unwrap_err().contains("4 steps back"));

        cfg.action_head.actions_per_call = Some(4);
        for (bad, says) in [
            (vec![16], "16 steps back"),
            (vec![0], "0 steps back"),
            (vec![4, 4], "twice"),
        ] {
            cfg.hamlet.history_recent = bad;
            let err = cfg.validate().unwrap_err();
            assert!(
                err.contains("hamlet.history_recent") && err.contains(says),
                "{err}"
            );
        }

        cfg.hamlet.history_recent = vec![4];
        let back: PolicyConfig =
            serde_json::from_str(&serde_json::to_string(&cfg).unwrap()).unwrap();
        assert_eq!(back.hamlet.history_recent, vec![4]);
        cfg.memory_mode = MemoryMode::SingleFrame;
        assert_eq!(
            cfg.history_offsets(),
            vec![0],
            "a single frame reads no history"
        );
    }
}
