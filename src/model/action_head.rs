//! GR00T N1.5's flow-matching action head (`action_head.*`) and HAMLET's TCL projector
//! (`action_head.moment_to_repr.*`).
//!
//! The head owns everything between the backbone features and an action chunk: the VL path
//! (`vlln` + self-attention blocks, run once per step), the per-embodiment state/action encoders
//! and action decoder, the DiT that predicts a flow-matching velocity for
//! `[state (1); future tokens; actions (k)]` while cross-attending to the VL tokens in even blocks,
//! and the Euler integration from noise to actions. Weight names and semantics follow GR00T N1.5
//! (diffusers' `Attention`/`FeedForward`/`Timesteps` conventions) so a real checkpoint loads by
//! configuration alone.
//!
//! Choices where GR00T leaves a gap (see also the notes on each item):
//! - the VL self-attention blocks use `dit_heads` heads of width `vl_dim / dit_heads` (N1.5: 32 × 64
//!   over 2048, the same head count as its DiT), because `ActionHeadConfig` has no field of its own;
//! - `input_embedding_dim` must equal the DiT inner width `dit_heads · dit_head_dim`: GR00T feeds
//!   the encoders' tokens to the DiT unprojected, so any other value cannot run there either;
//! - padded state/action dims are zero in both training and sampling (noise included), so the
//!   model never sees noise in dims that carry no action.

use candle_core::{DType, Device, Module, Result, Tensor, D};
use candle_nn::{Init, VarBuilder};

use super::config::ActionHeadConfig;
use super::kernels::{add_trailing, expand_leading, repeat_rows};
use super::nn::{
    attention, fan_in_init, gelu_tanh, merge_heads, split_heads, LayerNorm, Linear, INIT_STD,
};

/// diffusers' LayerNorm default inside the transformer blocks (`norm_eps`).
const BLOCK_NORM_EPS: f64 = 1e-5;
/// The DiT's `norm_out` before `proj_out_2`.
const OUT_NORM_EPS: f64 = 1e-6;
/// `vlln` is `nn.LayerNorm(backbone_embedding_dim)` with PyTorch's default eps.
const VLLN_EPS: f64 = 1e-5;
/// `max_period` of both sinusoidal encodings.
const MAX_PERIOD: f64 = 10_000.0;
/// `F.normalize`'s floor on the norm, as in the authors' TCL head.
const L2_EPS: f64 = 1e-8;

/// GR00T's `CategorySpecificLinear`: one `[in, out]` matrix and bias per embodiment, `x @ W[e] + b[e]`.
#[derive(Debug, Clone)]
struct CategoryLinear {
    w: Tensor,
    b: Tensor,
    name: String,
}

impl CategoryLinear {
    fn new(embodiments: usize, in_dim: usize, out_dim: usize, vb: VarBuilder) -> Result<Self> {
        let w = vb.get_with_hints((embodiments, in_dim, out_dim), "W", fan_in_init(in_dim))?;
        let b = vb.get_with_hints((embodiments, out_dim), "b", Init::Const(0.0))?;
        Ok(CategoryLinear {
            w,
            b,
            name: vb.prefix(),
        })
    }

    /// x [B, n, in] → [B, n, out] with embodiment `e`'s table.
    fn forward(&self, x: &Tensor, e: usize) -> Result<Tensor> {
        let (embodiments, in_dim, out_dim) = self.w.dims3()?;
        if e >= embodiments {
            candle_core::bail!(
                "{}: embodiment {e} out of range, the table has {embodiments}",
                self.name
            );
        }
        let (b, n, width) = x.dims3()?;
        if width != in_dim {
            candle_core::bail!(
                "{}: expected input width {in_dim}, found {width}",
                self.name
            );
        }
        let y = x
            .reshape((b * n, in_dim))?
            .matmul(&self.w.get(e)?)?
            .reshape((b, n, out_dim))?;
        add_trailing(&y, &self.b.get(e)?)
    }
}

/// GR00T's `CategorySpecificMLP`: layer1 → ReLU → layer2, per embodiment.
#[derive(Debug, Clone)]
struct CategoryMlp {
    layer1: CategoryLinear,
    layer2: CategoryLinear,
}

impl CategoryMlp {
    fn new(
        embodiments: usize,
        in_dim: usize,
        hidden: usize,
        out_dim: usize,
        vb: VarBuilder,
    ) -> Result<Self> {
        Ok(CategoryMlp {
            layer1: CategoryLinear::new(embodiments, in_dim, hidden, vb.pp("layer1"))?,
            layer2: CategoryLinear::new(embodiments, hidden, out_dim, vb.pp("layer2"))?,
        })
    }

    fn forward(&self, x: &Tensor, e: usize) -> Result<Tensor> {
        self.layer2.forward(&self.layer1.forward(x, e)?.relu()?, e)
    }
}

/// Reads a [B] tensor of timestep values to the host in f64; sinusoids are built there so that
/// the arguments (up to ~1000 rad) keep full precision, and no gradient flows through t anyway.
fn host_values(t: &Tensor, what: &str) -> Result<Vec<f64>> {
    t.to_dtype(DType::F64)?.to_vec1::<f64>().map_err(|e| {
        candle_core::Error::Msg(format!(
            "{what}: expected a [B] tensor, got {:?} ({e})",
            t.dims()
        ))
    })
}

/// diffusers' `Timesteps(channels, flip_sin_to_cos=True, downscale_freq_shift=1)`:
/// f_i = exp(−ln(10⁴)·i/(half − 1)), features `[cos(t·f), sin(t·f)]`, zero-padded if `channels` is odd.
fn timestep_features(t: &[f64], channels: usize, dtype: DType, device: &Device) -> Result<Tensor> {
    let half = channels / 2;
    let denom = (half as f64 - 1.0).max(1.0);
    let freqs: Vec<f64> = (0..half)
        .map(|i| (-MAX_PERIOD.ln() * i as f64 / denom).exp())
        .collect();
    let mut v = Vec::with_capacity(t.len() * channels);
    for &ti in t {
        v.extend(freqs.iter().map(|f| (ti * f).cos() as f32));
        v.extend(freqs.iter().map(|f| (ti * f).sin() as f32));
        if channels % 2 == 1 {
            v.push(0.0);
        }
    }
    Tensor::from_vec(v, (t.len(), channels), device)?.to_dtype(dtype)
}

/// GR00T's action-encoder `SinusoidalPositionalEncoding(w)`: f_i = exp(−ln(10⁴)·i/half), `[sin, cos]`.
fn action_time_features(t: &[f64], width: usize, dtype: DType, device: &Device) -> Result<Tensor> {
    let half = width / 2;
    let freqs: Vec<f64> = (0..half)
        .map(|i| (-MAX_PERIOD.ln() * i as f64 / half as f64).exp())
        .collect();
    let mut v = Vec::with_capacity(t.len() * 2 * half);
    for &ti in t {
        v.extend(freqs.iter().map(|f| (ti * f).sin() as f32));
        v.extend(freqs.iter().map(|f| (ti * f).cos() as f32));
    }
    Tensor::from_vec(v, (t.len(), 2 * half), device)?.to_dtype(dtype)
}

/// GR00T's `MultiEmbodimentActionEncoder`: `W3(swish(W2(W1(a) ‖ sinusoid(bucket))))`.
#[derive(Debug, Clone)]
struct ActionEncoder {
    w1: CategoryLinear,
    w2: CategoryLinear,
    w3: CategoryLinear,
    width: usize,
}

impl ActionEncoder {
    fn new(embodiments: usize, action_dim: usize, width: usize, vb: VarBuilder) -> Result<Self> {
        Ok(ActionEncoder {
            w1: CategoryLinear::new(embodiments, action_dim, width, vb.pp("W1"))?,
            w2: CategoryLinear::new(embodiments, 2 * width, width, vb.pp("W2"))?,
            w3: CategoryLinear::new(embodiments, width, width, vb.pp("W3"))?,
            width,
        })
    }

    fn forward(&self, actions: &Tensor, buckets: &[f64], e: usize) -> Result<Tensor> {
        let (b, k, _) = actions.dims3()?;
        let a = self.w1.forward(actions, e)?;
        let tau = repeat_rows(
            &action_time_features(buckets, self.width, a.dtype(), a.device())?,
            k,
        )?;
        debug_assert_eq!(tau.dims(), &[b, k, self.width]);
        let x = Tensor::cat(&[&a, &tau], D::Minus1)?;
        self.w3.forward(&self.w2.forward(&x, e)?.silu()?, e)
    }
}

/// diffusers' `Attention` as GR00T configures it: biased `to_q/to_k/to_v`, biased `to_out.0`,
/// scale 1/√head_dim, no mask. `to_k`/`to_v` read `context_dim` (the VL width when cross-attending).
#[derive(Debug, Clone)]
struct Attention {
    to_q: Linear,
    to_k: Linear,
    to_v: Linear,
    to_out: Linear,
    heads: usize,
}

impl Attention {
    fn new(
        dim: usize,
        context_dim: usize,
        heads: usize,
        head_dim: usize,
        vb: VarBuilder,
    ) -> Result<Self> {
        let inner = heads * head_dim;
        Ok(Attention {
            to_q: Linear::new(dim, inner, true, vb.pp("to_q"))?,
            to_k: Linear::new(context_dim, inner, true, vb.pp("to_k"))?,
            to_v: Linear::new(context_dim, inner, true, vb.pp("to_v"))?,
            to_out: Linear::new(inner, dim, true, vb.pp("to_out.0"))?,
            heads,
        })
    }

    fn forward(&self, x: &Tensor, context: Option<&Tensor>) -> Result<Tensor> {
        let context = context.unwrap_or(x);
        let q = split_heads(&self.to_q.forward(x)?, self.heads)?;
        let k = split_heads(&self.to_k.forward(context)?, self.heads)?;
        let v = split_heads(&self.to_v.forward(context)?, self.heads)?;
        self.to_out
            .forward(&merge_heads(&attention(&q, &k, &v, None)?)?)
    }
}

/// diffusers' `FeedForward(dim, activation_fn="gelu-approximate")`: `net.2(gelu_tanh(net.0.proj(x)))`, width 4·dim.
#[derive(Debug, Clone)]
struct FeedForward {
    proj: Linear,
    out: Linear,
}

impl FeedForward {
    fn new(dim: usize, vb: VarBuilder) -> Result<Self> {
        Ok(FeedForward {
            proj: Linear::new(dim, 4 * dim, true, vb.pp("net.0.proj"))?,
            out: Linear::new(4 * dim, dim, true, vb.pp("net.2"))?,
        })
    }
}

impl Module for FeedForward {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.out.forward(&gelu_tanh(&self.proj.forward(x)?)?)
    }
}

/// A block of GR00T's `SelfAttentionTransformer` (diffusers `BasicTransformerBlock`,
/// `norm_type="layer_norm"`, affine norms, no positional embedding as in N1.5's config).
#[derive(Debug, Clone)]
struct VlBlock {
    norm1: LayerNorm,
    attn1: Attention,
    norm3: LayerNorm,
    ff: FeedForward,
}

impl VlBlock {
    fn new(dim: usize, heads: usize, vb: VarBuilder) -> Result<Self> {
        Ok(VlBlock {
            norm1: LayerNorm::new(dim, BLOCK_NORM_EPS, true, vb.pp("norm1"))?,
            attn1: Attention::new(dim, dim, heads, dim / heads, vb.pp("attn1"))?,
            norm3: LayerNorm::new(dim, BLOCK_NORM_EPS, true, vb.pp("norm3"))?,
            ff: FeedForward::new(dim, vb.pp("ff"))?,
        })
    }
}

impl Module for VlBlock {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let x = (x + self.attn1.forward(&self.norm1.forward(x)?, None)?)?;
        &x + self.ff.forward(&self.norm3.forward(&x)?)?
    }
}

/// A DiT block: AdaLayerNorm (`norm1.linear` on silu(temb) → scale, shift, in that order) on a
/// non-affine LayerNorm, attention (cross to the VL tokens or self), non-affine `norm3`, FFN.
#[derive(Debug, Clone)]
struct DitBlock {
    norm1_linear: Linear,
    norm: LayerNorm,
    attn1: Attention,
    norm3: LayerNorm,
    ff: FeedForward,
    cross: bool,
}

impl DitBlock {
    fn new(
        dim: usize,
        heads: usize,
        head_dim: usize,
        cross_dim: Option<usize>,
        vb: VarBuilder,
    ) -> Result<Self> {
        Ok(DitBlock {
            norm1_linear: Linear::new(dim, 2 * dim, true, vb.pp("norm1.linear"))?,
            norm: LayerNorm::new(dim, BLOCK_NORM_EPS, false, vb.pp("norm1.norm"))?,
            attn1: Attention::new(
                dim,
                cross_dim.unwrap_or(dim),
                heads,
                head_dim,
                vb.pp("attn1"),
            )?,
            norm3: LayerNorm::new(dim, BLOCK_NORM_EPS, false, vb.pp("norm3"))?,
            ff: FeedForward::new(dim, vb.pp("ff"))?,
            cross: cross_dim.is_some(),
        })
    }

    /// `silu_temb` is silu(temb) [B, dim], shared by every block.
    fn forward(&self, x: &Tensor, vl: &Tensor, silu_temb: &Tensor) -> Result<Tensor> {
        let dim = x.dim(D::Minus1)?;
        let mod_ = self.norm1_linear.forward(silu_temb)?;
        let tokens = x.dim(1)?;
        let scale = repeat_rows(&(mod_.narrow(1, 0, dim)? + 1.0)?, tokens)?;
        let shift = repeat_rows(&mod_.narrow(1, dim, dim)?, tokens)?;
        let h = ((self.norm.forward(x)? * scale)? + shift)?;
        let attn = self
            .attn1
            .forward(&h, if self.cross { Some(vl) } else { None })?;
        let x = (x + attn)?;
        &x + self.ff.forward(&self.norm3.forward(&x)?)?
    }
}

/// Zero-pads the last dimension of `x` up to `width`; a wider `x` is an error naming `what`.
fn pad_last(x: &Tensor, width: usize, what: &str) -> Result<Tensor> {
    let have = x.dim(D::Minus1)?;
    if have > width {
        candle_core::bail!("{what}: width {have} exceeds the head's maximum {width}");
    }
    if have == width {
        return Ok(x.clone());
    }
    let mut dims = x.dims().to_vec();
    if let Some(last) = dims.last_mut() {
        *last = width - have;
    }
    let zeros = Tensor::zeros(dims, x.dtype(), x.device())?;
    Tensor::cat(&[x, &zeros], D::Minus1)
}

/// GR00T N1.5's flow-matching action head. Stateless: one instance serves every episode.
#[derive(Debug, Clone)]
pub struct ActionHead {
    cfg: ActionHeadConfig,
    vl_dim: usize,
    vlln: LayerNorm,
    vl_blocks: Vec<VlBlock>,
    time_linear_1: Linear,
    time_linear_2: Linear,
    dit_blocks: Vec<DitBlock>,
    norm_out: LayerNorm,
    proj_out_1: Linear,
    proj_out_2: Linear,
    state_encoder: CategoryMlp,
    action_encoder: ActionEncoder,
    action_decoder: CategoryMlp,
    future_tokens: Tensor,
    position_embedding: Tensor,
    /// GR00T N1.6's state-dropout `mask_token` [input_embedding_dim]: the state token of a
    /// training sample whose state is hidden (`hamlet train --state-mask-token`). Only
    /// checkpoints trained that way have it; serving always has the state and never reads it.
    state_mask_token: Option<Tensor>,
    /// `instruction_conditioning`: Linear(vl_dim → DiT width) from the instruction summary
    /// ([`crate::model::backbone::Backbone::instruction_summary`]) to an addition to the
    /// timestep embedding. `None`: the head reads the instruction only through the VL tokens.
    instruction_proj: Option<Linear>,
}

/// Checkpoint name (under `action_head.`) of [`ActionHead`]'s state mask token.
pub const STATE_MASK_TOKEN: &str = "state_mask_token";

/// Checkpoint prefix (under `action_head.`) of [`ActionHead`]'s instruction projection.
pub const INSTRUCTION_PROJ: &str = "instruction_proj";

impl ActionHead {
    /// `vb` at `action_head`; `vl_dim` is the width of the conditioning tokens (backbone d).
    pub fn new(cfg: &ActionHeadConfig, vl_dim: usize, vb: VarBuilder) -> Result<Self> {
        let inner = cfg.dit_inner_dim();
        if cfg.input_embedding_dim != inner {
            candle_core::bail!(
                "action_head: input_embedding_dim {} must equal dit_heads·dit_head_dim = {inner} (GR00T feeds the tokens to the DiT unprojected)",
                cfg.input_embedding_dim
            );
        }
        if cfg.dit_heads == 0 || !vl_dim.is_multiple_of(cfg.dit_heads) {
            candle_core::bail!(
                "action_head: VL width {vl_dim} must split into action_head.dit_heads {} heads for the VL self-attention",
                cfg.dit_heads
            );
        }
        if cfg.timestep_channels < 2 {
            candle_core::bail!(
                "action_head.timestep_channels {} must be at least 2",
                cfg.timestep_channels
            );
        }
        if !cfg.input_embedding_dim.is_multiple_of(2) {
            candle_core::bail!(
                "action_head.input_embedding_dim {} must be even (action-time sinusoid)",
                cfg.input_embedding_dim
            );
        }
        if cfg.action_horizon > cfg.max_seq_len {
            candle_core::bail!(
                "action_head.action_horizon {} exceeds action_head.max_seq_len {}",
                cfg.action_horizon,
                cfg.max_seq_len
            );
        }
        let e = cfg.num_embodiments;
        let emb = cfg.input_embedding_dim;
        let vl_blocks = (0..cfg.vl_self_attention_layers)
            .map(|i| {
                VlBlock::new(
                    vl_dim,
                    cfg.dit_heads,
                    vb.pp(format!("vl_self_attention.transformer_blocks.{i}")),
                )
            })
            .collect::<Result<Vec<_>>>()?;
        let dit = vb.pp("model");
        let dit_blocks = (0..cfg.dit_layers)
            .map(|i| {
                // Even blocks cross-attend to the VL tokens, odd ones self-attend (interleave_self_attention).
                let cross = if i % 2 == 0 { Some(vl_dim) } else { None };
                DitBlock::new(
                    inner,
                    cfg.dit_heads,
                    cfg.dit_head_dim,
                    cross,
                    dit.pp(format!("transformer_blocks.{i}")),
                )
            })
            .collect::<Result<Vec<_>>>()?;
        let te = dit.pp("timestep_encoder.timestep_embedder");
        let embed_init = Init::Randn {
            mean: 0.0,
            stdev: INIT_STD,
        };
        Ok(ActionHead {
            cfg: cfg.clone(),
            vl_dim,
            vlln: LayerNorm::new(vl_dim, VLLN_EPS, true, vb.pp("vlln"))?,
            vl_blocks,
            time_linear_1: Linear::new(cfg.timestep_channels, inner, true, te.pp("linear_1"))?,
            time_linear_2: Linear::new(inner, inner, true, te.pp("linear_2"))?,
            dit_blocks,
            norm_out: LayerNorm::new(inner, OUT_NORM_EPS, false, dit.pp("norm_out"))?,
            proj_out_1: Linear::new(inner, 2 * inner, true, dit.pp("proj_out_1"))?,
            proj_out_2: Linear::new(inner, cfg.dit_output_dim, true, dit.pp("proj_out_2"))?,
            state_encoder: CategoryMlp::new(
                e,
                cfg.max_state_dim,
                cfg.hidden_size,
                emb,
                vb.pp("state_encoder"),
            )?,
            action_encoder: ActionEncoder::new(
                e,
                cfg.max_action_dim,
                emb,
                vb.pp("action_encoder"),
            )?,
            action_decoder: CategoryMlp::new(
                e,
                cfg.dit_output_dim,
                cfg.hidden_size,
                cfg.max_action_dim,
                vb.pp("action_decoder"),
            )?,
            future_tokens: vb.get_with_hints(
                (cfg.future_tokens, emb),
                "future_tokens.weight",
                embed_init,
            )?,
            position_embedding: vb.get_with_hints(
                (cfg.max_seq_len, emb),
                "position_embedding.weight",
                embed_init,
            )?,
            state_mask_token: if vb.contains_tensor(STATE_MASK_TOKEN) {
                Some(vb.get(emb, STATE_MASK_TOKEN)?)
            } else {
                None
            },
            instruction_proj: if cfg.instruction_conditioning {
                Some(Self::init_instruction_proj(vl_dim, cfg, vb.clone())?)
            } else {
                None
            },
        })
    }

    /// The instruction projection through `vb` at `action_head`; made fresh it starts at zero,
    /// so switching the conditioning on for a trained head leaves its actions as they were
    /// until training moves it.
    pub fn init_instruction_proj(
        vl_dim: usize,
        cfg: &ActionHeadConfig,
        vb: VarBuilder,
    ) -> Result<Linear> {
        Linear::zeros(vl_dim, cfg.dit_inner_dim(), true, vb.pp(INSTRUCTION_PROJ))
    }

    /// Whether the head takes an instruction summary (`instruction_conditioning`); callers
    /// pass one to [`Self::sample`] and the losses exactly when it does.
    pub fn reads_instruction(&self) -> bool {
        self.instruction_proj.is_some()
    }

    /// Creates the state mask token (GR00T's init: N(0, 0.02²)) through `vb` at `action_head`,
    /// for a run that starts masking from a checkpoint without one.
    pub fn init_state_mask_token(cfg: &ActionHeadConfig, vb: VarBuilder) -> Result<Tensor> {
        vb.get_with_hints(
            cfg.input_embedding_dim,
            STATE_MASK_TOKEN,
            Init::Randn {
                mean: 0.0,
                stdev: 0.02,
            },
        )
    }

    pub fn config(&self) -> &ActionHeadConfig {
        &self.cfg
    }

    /// `vlln` + VL self-attention over the conditioning tokens [B, L, vl_dim]. It does not depend
    /// on the flow time, so it runs once per step and is reused by every Euler step.
    pub fn encode_vl(&self, vl: &Tensor) -> Result<Tensor> {
        let (_, _, width) = vl.dims3().map_err(|e| {
            candle_core::Error::Msg(format!(
                "action head VL features: expected [B, L, d], got {:?} ({e})",
                vl.dims()
            ))
        })?;
        if width != self.vl_dim {
            candle_core::bail!(
                "action head VL features: expected width {}, found {width}",
                self.vl_dim
            );
        }
        let mut h = self.vlln.forward(vl)?;
        for block in &self.vl_blocks {
            h = block.forward(&h)?;
        }
        Ok(h)
    }

    /// Predicted velocity [B, k, max_action_dim] for x_t [B, k, max_action_dim] at flow-time
    /// buckets `t_bucket` [B] (values in 0..num_timestep_buckets), given `encode_vl`'s output and
    /// the normalized, zero-padded state [B, max_state_dim].
    pub fn velocity(
        &self,
        vl_encoded: &Tensor,
        state: &Tensor,
        x_t: &Tensor,
        t_bucket: &Tensor,
        embodiment: usize,
    ) -> Result<Tensor> {
        let buckets = host_values(t_bucket, "t_bucket")?;
        // The tests' window on one Euler step; an instruction-conditioned head refuses it here.
        let cond = self.conditioning(None, x_t.dim(0)?)?;
        self.velocity_at(
            vl_encoded,
            state,
            None,
            x_t,
            &buckets,
            embodiment,
            cond.as_ref(),
        )
    }

    /// The instruction's addition to the timestep embedding, [B, DiT width], checked against
    /// what the head reads: a summary [B, vl_dim] exactly when `instruction_conditioning`.
    fn conditioning(&self, instruction: Option<&Tensor>, b: usize) -> Result<Option<Tensor>> {
        match (&self.instruction_proj, instruction) {
            (None, None) => Ok(None),
            (Some(proj), Some(summary)) => {
                if summary.dims() != [b, self.vl_dim] {
                    candle_core::bail!(
                        "instruction summary: expected [{b}, {}], found {:?}",
                        self.vl_dim,
                        summary.dims()
                    );
                }
                Ok(Some(proj.forward(summary)?))
            }
            (Some(_), None) => candle_core::bail!(
                "this action head is instruction-conditioned (action_head.instruction_conditioning): \
                 it needs the instruction summary"
            ),
            (None, Some(_)) => candle_core::bail!(
                "an instruction summary was given to an action head without \
                 action_head.instruction_conditioning"
            ),
        }
    }

    /// `state_masked` [B] (1: the sample's state is hidden, its state token is the mask token;
    /// 0: the state's own token); `None`: every state is given. `instruction` [B, DiT width]:
    /// [`Self::conditioning`]'s output, added to the timestep embedding.
    #[allow(clippy::too_many_arguments)]
    fn velocity_at(
        &self,
        vl: &Tensor,
        state: &Tensor,
        state_masked: Option<&Tensor>,
        x_t: &Tensor,
        buckets: &[f64],
        e: usize,
        instruction: Option<&Tensor>,
    ) -> Result<Tensor> {
        let cfg = &self.cfg;
        let (b, k, a) = x_t.dims3().map_err(|err| {
            candle_core::Error::Msg(format!(
                "x_t: expected [B, k, {}], got {:?} ({err})",
                cfg.max_action_dim,
                x_t.dims()
            ))
        })?;
        if a != cfg.max_action_dim || k > cfg.max_seq_len || k == 0 {
            candle_core::bail!(
                "x_t: expected [B, k ≤ {}, {}], found {:?}",
                cfg.max_seq_len,
                cfg.max_action_dim,
                x_t.dims()
            );
        }
        if state.dims() != [b, cfg.max_state_dim] {
            candle_core::bail!(
                "state: expected [{b}, {}], found {:?}",
                cfg.max_state_dim,
                state.dims()
            );
        }
        if buckets.len() != b {
            candle_core::bail!("t_bucket: expected {b} values, found {}", buckets.len());
        }
        if vl.dim(0)? != b {
            candle_core::bail!("VL features: expected batch {b}, found {:?}", vl.dims());
        }
        let mut state_tok = self.state_encoder.forward(&state.unsqueeze(1)?, e)?;
        if let Some(masked) = state_masked {
            let token = self.state_mask_token.as_ref().ok_or_else(|| {
                candle_core::Error::Msg(format!(
                    "state masking needs the tensor `action_head.{STATE_MASK_TOKEN}`, which this \
                     checkpoint lacks"
                ))
            })?;
            if masked.dims() != [b] {
                candle_core::bail!(
                    "state mask: expected [{b}] (one 0/1 per sample), found {:?}",
                    masked.dims()
                );
            }
            let m = masked.to_dtype(state_tok.dtype())?.reshape((b, 1, 1))?;
            let token = token.to_dtype(state_tok.dtype())?.reshape((1, 1, ()))?;
            state_tok = (state_tok.broadcast_mul(&(1.0 - &m)?)? + token.broadcast_mul(&m)?)?;
        }
        let action_tok = self.action_encoder.forward(x_t, buckets, e)?;
        let action_tok = add_trailing(&action_tok, &self.position_embedding.narrow(0, 0, k)?)?;
        let f = self.future_tokens.dim(0)?;
        let future = expand_leading(&self.future_tokens, b)?;
        let tokens = Tensor::cat(&[&state_tok, &future, &action_tok], 1)?;
        let out = self.dit(&tokens, vl, buckets, instruction)?;
        let action_out = out.narrow(1, 1 + f, k)?;
        self.action_decoder.forward(&action_out.contiguous()?, e)
    }

    /// The DiT over the state/future/action tokens, conditioned on the VL tokens and the time
    /// (and the instruction, added to the time's embedding, where the head reads one).
    fn dit(
        &self,
        tokens: &Tensor,
        vl: &Tensor,
        buckets: &[f64],
        instruction: Option<&Tensor>,
    ) -> Result<Tensor> {
        let feats = timestep_features(
            buckets,
            self.cfg.timestep_channels,
            tokens.dtype(),
            tokens.device(),
        )?;
        let mut temb = self
            .time_linear_2
            .forward(&self.time_linear_1.forward(&feats)?.silu()?)?;
        if let Some(add) = instruction {
            temb = (&temb + add.to_dtype(temb.dtype())?)?;
        }
        let silu_temb = temb.silu()?;
        let mut h = tokens.clone();
        for block in &self.dit_blocks {
            h = block.forward(&h, vl, &silu_temb)?;
        }
        let inner = self.cfg.dit_inner_dim();
        let mod_ = self.proj_out_1.forward(&silu_temb)?;
        // Unlike AdaLayerNorm, the output modulation is (shift, scale).
        let tokens = h.dim(1)?;
        let shift = repeat_rows(&mod_.narrow(1, 0, inner)?, tokens)?;
        let scale = repeat_rows(&(mod_.narrow(1, inner, inner)? + 1.0)?, tokens)?;
        let h = ((self.norm_out.forward(&h)? * scale)? + shift)?;
        self.proj_out_2.forward(&h)
    }

    /// Integrates from `noise` [B, k, A] to actions [B, k, A] with `num_inference_steps` Euler
    /// steps at t = i/N (bucket ⌊buckets·t⌋), embodiment 0. `state` [B, S]: S ≤ max_state_dim and
    /// A ≤ max_action_dim are zero-padded inside; the first A dims are returned.
    /// `instruction`: the instruction summary [B, vl_dim], given exactly when the head
    /// [`Self::reads_instruction`].
    pub fn sample(
        &self,
        vl: &Tensor,
        state: &Tensor,
        noise: &Tensor,
        instruction: Option<&Tensor>,
    ) -> Result<Tensor> {
        let a = noise.dim(D::Minus1)?;
        let state = pad_last(state, self.cfg.max_state_dim, "state")?;
        let mut x = pad_last(noise, self.cfg.max_action_dim, "noise")?;
        let vl = self.encode_vl(vl)?;
        let b = x.dim(0)?;
        let cond = self.conditioning(instruction, b)?;
        let n = self.cfg.num_inference_steps;
        let dt = 1.0 / n as f64;
        for i in 0..n {
            let bucket = Self::inference_bucket(i, n, self.cfg.num_timestep_buckets);
            let v = self.velocity_at(&vl, &state, None, &x, &vec![bucket; b], 0, cond.as_ref())?;
            x = (x + (v * dt)?)?;
        }
        x.narrow(D::Minus1, 0, a)
    }

    /// Bucket of Euler step `i` of `n`: ⌊buckets · i/n⌋, computed as GR00T does in f64.
    pub fn inference_bucket(i: usize, n: usize, buckets: usize) -> f64 {
        (i as f64 / n as f64 * buckets as f64).floor()
    }

    /// Flow-matching loss for training (embodiment 0): x_t = (1−t)·noise + t·action, target
    /// v = action − noise, bucket ⌊buckets·t⌋, MSE over the real action dims.
    /// `actions` and `noise` [B, k, A] (A ≤ max_action_dim, zero-padded inside), `state` [B, S],
    /// `t` [B] in [0, 1). The caller samples t = (0.999 − Beta(1.5, 1))/0.999.
    pub fn flow_matching_loss(
        &self,
        vl: &Tensor,
        state: &Tensor,
        actions: &Tensor,
        noise: &Tensor,
        t: &Tensor,
    ) -> Result<Tensor> {
        self.weighted_flow_matching_loss(vl, state, actions, noise, t, None)
    }

    /// [`Self::masked_flow_matching_loss`] with every state given.
    pub fn weighted_flow_matching_loss(
        &self,
        vl: &Tensor,
        state: &Tensor,
        actions: &Tensor,
        noise: &Tensor,
        t: &Tensor,
        position_weights: Option<&Tensor>,
    ) -> Result<Tensor> {
        self.masked_flow_matching_loss(vl, state, None, actions, noise, t, position_weights, None)
    }

    /// [`Self::flow_matching_loss`] with the squared error of chunk position i scaled by
    /// `position_weights[i]` ([k]; `None`: all 1; with weights of mean 1 the loss stays on the
    /// plain loss's scale, `hamlet train --lead-weight`), and with the state token of the samples
    /// that `state_masked` [B] marks 1 replaced by the mask token (GR00T N1.6's state dropout);
    /// `instruction` as in [`Self::sample`].
    #[allow(clippy::too_many_arguments)]
    pub fn masked_flow_matching_loss(
        &self,
        vl: &Tensor,
        state: &Tensor,
        state_masked: Option<&Tensor>,
        actions: &Tensor,
        noise: &Tensor,
        t: &Tensor,
        position_weights: Option<&Tensor>,
        instruction: Option<&Tensor>,
    ) -> Result<Tensor> {
        if actions.dims() != noise.dims() {
            candle_core::bail!(
                "noise: expected the shape of actions {:?}, found {:?}",
                actions.dims(),
                noise.dims()
            );
        }
        let (b, _, a) = actions.dims3()?;
        if t.dims() != [b] {
            candle_core::bail!("t: expected [{b}], found {:?}", t.dims());
        }
        // GR00T discretises in f32: (t * buckets).long().
        let nb = self.cfg.num_timestep_buckets as f32;
        let buckets: Vec<f64> = t
            .to_dtype(DType::F32)?
            .to_vec1::<f32>()?
            .iter()
            .map(|&ti| (ti * nb).floor() as f64)
            .collect();
        let state = pad_last(state, self.cfg.max_state_dim, "state")?;
        let actions_p = pad_last(actions, self.cfg.max_action_dim, "actions")?;
        let noise_p = pad_last(noise, self.cfg.max_action_dim, "noise")?;
        let tt = t.to_dtype(actions.dtype())?.reshape((b, 1, 1))?;
        let x_t = (noise_p.broadcast_mul(&(1.0 - &tt)?)? + actions_p.broadcast_mul(&tt)?)?;
        let target = (actions - noise)?;
        let vl = self.encode_vl(vl)?;
        let cond = self.conditioning(instruction, b)?;
        let pred = self
            .velocity_at(&vl, &state, state_masked, &x_t, &buckets, 0, cond.as_ref())?
            .narrow(D::Minus1, 0, a)?;
        let sq = (pred - target)?.sqr()?;
        match position_weights {
            None => sq.mean_all(),
            Some(w) => {
                let k = sq.dim(1)?;
                if w.dims() != [k] {
                    candle_core::bail!(
                        "position weights: expected [{k}] (one per chunk position), found {:?}",
                        w.dims()
                    );
                }
                let w = w.to_dtype(sq.dtype())?.reshape((1, k, 1))?;
                sq.broadcast_mul(&w)?.mean_all()
            }
        }
    }
}

/// HAMLET's TCL projector g at `action_head.moment_to_repr` (`0` = Linear(d, d), SiLU,
/// `2` = Linear(d, d)): z = L2normalize(g(mean of the n_m moment outputs)).
///
/// Separate from [`ActionHead`] because only stage-1 training uses it; serving checkpoints
/// may lack its tensors.
#[derive(Debug, Clone)]
pub struct MomentProjector {
    l0: Linear,
    l2: Linear,
}

impl MomentProjector {
    /// `vb` at `action_head.moment_to_repr`.
    pub fn new(dim: usize, vb: VarBuilder) -> Result<Self> {
        Ok(MomentProjector {
            l0: Linear::new(dim, dim, true, vb.pp("0"))?,
            l2: Linear::new(dim, dim, true, vb.pp("2"))?,
        })
    }

    /// moment_outputs [B, n_m, d] → unit vectors [B, d].
    pub fn forward(&self, moment_outputs: &Tensor) -> Result<Tensor> {
        let pooled = moment_outputs.mean(1)?;
        let z = self.l2.forward(&self.l0.forward(&pooled)?.silu()?)?;
        let norm = z.sqr()?.sum_keepdim(D::Minus1)?.sqrt()?.maximum(L2_EPS)?;
        z.broadcast_div(&norm)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::config::PolicyConfig;
    use crate::model::nn::max_abs_diff;
    use candle_nn::VarMap;

    /// A smaller head than tiny so the tests run fast, same structure.
    fn small_cfg() -> ActionHeadConfig {
        let mut cfg = PolicyConfig::tiny().action_head;
        cfg.input_embedding_dim = 32;
        cfg.hidden_size = 24;
        cfg.dit_heads = 2;
        cfg.dit_head_dim = 16;
        cfg.dit_output_dim = 20;
        cfg.timestep_channels = 16;
        cfg.future_tokens = 3;
        cfg.action_horizon = 5;
        cfg.max_seq_len = 8;
        cfg.num_embodiments = 2;
        cfg
    }

    const VL: usize = 24;

    fn head(cfg: &ActionHeadConfig) -> Result<(ActionHead, VarMap)> {
        head_with_weight_scale(cfg, 5.0)
    }

    /// A head with every matrix scaled by `weight_scale` and everything perturbed.
    fn head_with_weight_scale(
        cfg: &ActionHeadConfig,
        weight_scale: f64,
    ) -> Result<(ActionHead, VarMap)> {
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let h = ActionHead::new(cfg, VL, vb.pp("action_head"))?;
        // Zero-initialised biases and unit norms would hide a missing term: perturb everything.
        for (name, var) in varmap
            .data()
            .lock()
            .map_err(|e| candle_core::Error::Msg(e.to_string()))?
            .iter()
        {
            let t = var.as_tensor();
            let noise = Tensor::randn(0f32, 0.05, t.dims(), t.device())?;
            let scale = if name.contains(".W") || name.ends_with(".weight") && t.rank() == 2 {
                weight_scale
            } else {
                1.0
            };
            var.set(&((t * scale)? + noise)?)?;
        }
        Ok((h, varmap))
    }

    #[test]
    fn weight_names_and_shapes_follow_gr00t() -> Result<()> {
        let cfg = small_cfg();
        let (_, varmap) = head(&cfg)?;
        let data = varmap
            .data()
            .lock()
            .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        let p = "action_head.";
        for (name, shape) in [
            ("vlln.weight", vec![VL]),
            (
                "vl_self_attention.transformer_blocks.0.norm1.bias",
                vec![VL],
            ),
            (
                "vl_self_attention.transformer_blocks.0.attn1.to_out.0.weight",
                vec![VL, VL],
            ),
            (
                "vl_self_attention.transformer_blocks.0.ff.net.0.proj.weight",
                vec![4 * VL, VL],
            ),
            (
                "model.timestep_encoder.timestep_embedder.linear_1.weight",
                vec![32, 16],
            ),
            (
                "model.timestep_encoder.timestep_embedder.linear_2.bias",
                vec![32],
            ),
            (
                "model.transformer_blocks.0.norm1.linear.weight",
                vec![64, 32],
            ),
            ("model.transformer_blocks.0.attn1.to_k.weight", vec![32, VL]),
            ("model.transformer_blocks.1.attn1.to_k.weight", vec![32, 32]),
            ("model.transformer_blocks.2.attn1.to_v.weight", vec![32, VL]),
            ("model.transformer_blocks.3.ff.net.2.weight", vec![32, 128]),
            ("model.proj_out_1.weight", vec![64, 32]),
            ("model.proj_out_2.weight", vec![20, 32]),
            ("state_encoder.layer1.W", vec![2, 8, 24]),
            ("state_encoder.layer2.b", vec![2, 32]),
            ("action_encoder.W1.W", vec![2, 8, 32]),
            ("action_encoder.W2.W", vec![2, 64, 32]),
            ("action_encoder.W3.b", vec![2, 32]),
            ("action_decoder.layer1.W", vec![2, 20, 24]),
            ("action_decoder.layer2.W", vec![2, 24, 8]),
            ("future_tokens.weight", vec![3, 32]),
            ("position_embedding.weight", vec![8, 32]),
        ] {
            let v = data
                .get(&format!("{p}{name}"))
                .unwrap_or_else(|| panic!("missing {p}{name}"));
            assert_eq!(v.dims(), shape.as_slice(), "{name}");
        }
        assert!(data
            .keys()
            .all(|k| !k.contains("norm3") || k.starts_with("action_head.vl_self_attention")));
        Ok(())
    }

    fn inputs(b: usize) -> Result<(Tensor, Tensor, Tensor)> {
        let dev = Device::Cpu;
        Ok((
            Tensor::randn(0f32, 1.0, (b, 6, VL), &dev)?,
            Tensor::randn(0f32, 1.0, (b, 4), &dev)?,
            Tensor::randn(0f32, 1.0, (b, 5, 4), &dev)?,
        ))
    }

    fn var(varmap: &VarMap, name: &str) -> Result<candle_core::Var> {
        varmap
            .data()
            .lock()
            .map_err(|e| candle_core::Error::Msg(e.to_string()))?
            .get(name)
            .cloned()
            .ok_or_else(|| candle_core::Error::Msg(format!("no variable {name}")))
    }

    /// The plain head of `head_with_weight_scale(.., 1.0)` and, over the same variables, the
    /// same head with the instruction projection added (fresh, so zero).
    fn plain_and_conditioned() -> Result<(ActionHead, ActionHead, VarMap)> {
        let (plain, varmap) = head_with_weight_scale(&small_cfg(), 1.0)?;
        let mut cfg = small_cfg();
        cfg.instruction_conditioning = true;
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let conditioned = ActionHead::new(&cfg, VL, vb.pp("action_head"))?;
        Ok((plain, conditioned, varmap))
    }

    #[test]
    fn the_instruction_reaches_the_actions_through_its_projection_only_once_trained() -> Result<()>
    {
        let (plain, conditioned, varmap) = plain_and_conditioned()?;
        assert!(conditioned.reads_instruction() && !plain.reads_instruction());
        let dev = Device::Cpu;
        let (vl, state, noise) = inputs(2)?;
        let summary = Tensor::randn(0f32, 1.0, (2, VL), &dev)?;
        let before = plain.sample(&vl, &state, &noise, None)?;
        // A fresh projection is zero: the actions are the plain head's, bit for bit.
        let fresh = conditioned.sample(&vl, &state, &noise, Some(&summary))?;
        assert_eq!(max_abs_diff(&before, &fresh)?, 0.0);
        let w = var(&varmap, "action_head.instruction_proj.weight")?;
        w.set(&Tensor::randn(0f32, 0.5, w.dims(), &dev)?)?;
        let told = conditioned.sample(&vl, &state, &noise, Some(&summary))?;
        let told_otherwise = conditioned.sample(&vl, &state, &noise, Some(&summary.neg()?))?;
        assert!(
            max_abs_diff(&before, &told)? > 1e-3,
            "the instruction does not reach the actions"
        );
        assert!(
            max_abs_diff(&told, &told_otherwise)? > 1e-3,
            "two instructions act alike"
        );
        // Each row reads its own instruction.
        let row1 = conditioned.sample(
            &vl.narrow(0, 1, 1)?,
            &state.narrow(0, 1, 1)?,
            &noise.narrow(0, 1, 1)?,
            Some(&summary.narrow(0, 1, 1)?),
        )?;
        assert!(max_abs_diff(&row1, &told.narrow(0, 1, 1)?)? < 1e-4);
        // What each head needs is checked, with a message naming it.
        let err = |r: Result<Tensor>| r.unwrap_err().to_string();
        let missing = err(conditioned.sample(&vl, &state, &noise, None));
        assert!(
            missing.contains("needs the instruction summary"),
            "{missing}"
        );
        let wide = Tensor::zeros((2, VL + 1), DType::F32, &dev)?;
        let shape = err(conditioned.sample(&vl, &state, &noise, Some(&wide)));
        assert!(
            shape.contains("instruction summary: expected [2, 24]"),
            "{shape}"
        );
        let extra = err(plain.sample(&vl, &state, &noise, Some(&summary)));
        assert!(
            extra.contains("without action_head.instruction_conditioning"),
            "{extra}"
        );
        Ok(())
    }

    #[test]
    fn a_zero_instruction_projection_gets_a_gradient() -> Result<()> {
        let (_, conditioned, varmap) = plain_and_conditioned()?;
        let dev = Device::Cpu;
        let (vl, state, actions) = inputs(2)?;
        let noise = Tensor::randn(0f32, 1.0, actions.dims(), &dev)?;
        let t = Tensor::new(&[0.3f32, 0.9], &dev)?;
        let summary = Tensor::randn(0f32, 1.0, (2, VL), &dev)?;
        let loss = conditioned.masked_flow_matching_loss(
            &vl,
            &state,
            None,
            &actions,
            &noise,
            &t,
            None,
            Some(&summary),
        )?;
        let grads = loss.backward()?;
        let w = var(&varmap, "action_head.instruction_proj.weight")?;
        let g = grads
            .get(w.as_tensor())
            .expect("a gradient for the projection");
        assert!(g.abs()?.sum_all()?.to_scalar::<f32>()? > 0.0);
        Ok(())
    }

    #[test]
    fn sample_shapes_and_sensitivity_to_state_and_vl() -> Result<()> {
        let (h, _) = head(&small_cfg())?;
        let (vl, state, noise) = inputs(2)?;
        let out = h.sample(&vl, &state, &noise, None)?;
        assert_eq!(out.dims(), &[2, 5, 4]);
        let other_state = h.sample(&vl, &(&state + 1.0)?, &noise, None)?;
        assert!(
            max_abs_diff(&out, &other_state)? > 1e-4,
            "state does not reach the actions"
        );
        let other_vl = h.sample(&(&vl * -1.0)?, &state, &noise, None)?;
        assert!(
            max_abs_diff(&out, &other_vl)? > 1e-4,
            "VL features do not reach the actions"
        );
        Ok(())
    }

    #[test]
    fn batch_rows_are_sampled_independently() -> Result<()> {
        // Unscaled weights: with `head`'s 5x matrices the actions reach the thousands, where
        // near one-hot attention turns the f32 rounding differences between batch shapes into
        // jumps of up to 8 % (seen in 1 of 300 runs), which would hide nothing but flake.
        let (h, _) = head_with_weight_scale(&small_cfg(), 1.0)?;
        let (vl, state, noise) = inputs(3)?;
        let all = h.sample(&vl, &state, &noise, None)?;
        for row in 0..3 {
            let alone = h.sample(
                &vl.narrow(0, row, 1)?,
                &state.narrow(0, row, 1)?,
                &noise.narrow(0, row, 1)?,
                None,
            )?;
            let scale = all.abs()?.max_all()?.to_scalar::<f32>()?.max(1.0);
            let diff = max_abs_diff(&alone, &all.narrow(0, row, 1)?)?;
            assert!(
                diff < 1e-5 * scale,
                "row {row} alone vs in a batch: {diff} (scale {scale})"
            );
        }
        Ok(())
    }

    #[test]
    fn sample_equals_the_manual_euler_loop() -> Result<()> {
        let cfg = small_cfg();
        let (h, _) = head(&cfg)?;
        let (vl, state, noise) = inputs(2)?;
        let dev = Device::Cpu;
        let enc = h.encode_vl(&vl)?;
        let state_p = pad_last(&state, cfg.max_state_dim, "state")?;
        let mut x = pad_last(&noise, cfg.max_action_dim, "noise")?;
        let n = cfg.num_inference_steps;
        assert_eq!(
            (0..n)
                .map(|i| ActionHead::inference_bucket(i, n, 1000))
                .collect::<Vec<_>>(),
            vec![0.0, 250.0, 500.0, 750.0]
        );
        for i in 0..n {
            let t = Tensor::new(&[ActionHead::inference_bucket(i, n, 1000) as f32; 2], &dev)?;
            let v = h.velocity(&enc, &state_p, &x, &t, 0)?;
            assert_eq!(v.dims(), &[2, 5, cfg.max_action_dim]);
            x = (x + (v * (1.0 / n as f64))?)?;
        }
        let manual = x.narrow(2, 0, 4)?;
        assert!(max_abs_diff(&manual, &h.sample(&vl, &state, &noise, None)?)? < 1e-6);
        Ok(())
    }

    #[test]
    fn embodiment_tables_are_indexed() -> Result<()> {
        let cfg = small_cfg();
        let (h, _) = head(&cfg)?;
        let dev = Device::Cpu;
        let x = Tensor::randn(0f32, 1.0, (2, 3, 8), &dev)?;
        let lin = &h.action_encoder.w1;
        for e in 0..2 {
            let expected = x
                .reshape((6, 8))?
                .matmul(&lin.w.get(e)?)?
                .broadcast_add(&lin.b.get(e)?)?
                .reshape((2, 3, 32))?;
            assert!(max_abs_diff(&lin.forward(&x, e)?, &expected)? < 1e-6);
        }
        assert!(max_abs_diff(&lin.forward(&x, 0)?, &lin.forward(&x, 1)?)? > 1e-3);
        let err = lin.forward(&x, 2).unwrap_err().to_string();
        assert!(
            err.contains("action_head.action_encoder.W1") && err.contains("embodiment 2"),
            "{err}"
        );
        // The whole velocity differs between embodiments.
        let (vl, state, _) = inputs(2)?;
        let enc = h.encode_vl(&vl)?;
        let s = pad_last(&state, 8, "state")?;
        let xt = Tensor::randn(0f32, 1.0, (2, 5, 8), &dev)?;
        let t = Tensor::new(&[10f32, 900.0], &dev)?;
        assert!(
            max_abs_diff(
                &h.velocity(&enc, &s, &xt, &t, 0)?,
                &h.velocity(&enc, &s, &xt, &t, 1)?
            )? > 1e-4
        );
        Ok(())
    }

    #[test]
    fn timestep_sinusoids_follow_diffusers_and_gr00t() -> Result<()> {
        let dev = Device::Cpu;
        let f = timestep_features(&[0.0, 2.0], 8, DType::F32, &dev)?.to_vec2::<f32>()?;
        assert_eq!(&f[0][..4], &[1.0; 4]);
        assert_eq!(&f[0][4..], &[0.0; 4]);
        // downscale_freq_shift = 1: the last frequency is exactly 1/max_period.
        assert!((f[1][3] - (2.0f64 * 1e-4).cos() as f32).abs() < 1e-7);
        assert!((f[1][4] - 2f32.sin()).abs() < 1e-7);
        let a = action_time_features(&[3.0], 4, DType::F32, &dev)?.to_vec2::<f32>()?;
        assert!(
            (a[0][0] - 3f32.sin()).abs() < 1e-7
                && (a[0][1] - (3.0f64 * 0.01).sin() as f32).abs() < 1e-7
        );
        assert!((a[0][2] - 3f32.cos()).abs() < 1e-7);
        Ok(())
    }

    #[test]
    fn flow_matching_loss_is_finite_and_trains() -> Result<()> {
        let cfg = small_cfg();
        let (h, varmap) = head(&cfg)?;
        let (vl, state, actions) = inputs(2)?;
        let noise = Tensor::randn(0f32, 1.0, actions.dims(), &Device::Cpu)?;
        let t = Tensor::new(&[0.3f32, 0.9], &Device::Cpu)?;
        let loss = h.flow_matching_loss(&vl, &state, &actions, &noise, &t)?;
        assert_eq!(loss.dims(), &[] as &[usize]);
        let l0 = loss.to_scalar::<f32>()?;
        assert!(l0.is_finite() && l0 > 0.0);
        let grads = loss.backward()?;
        let vars = varmap.all_vars();
        let with_grad = vars
            .iter()
            .filter(|v| grads.get(v.as_tensor()).is_some())
            .count();
        assert_eq!(
            with_grad,
            vars.len(),
            "every parameter of the head gets a gradient"
        );
        Ok(())
    }

    #[test]
    fn a_masked_sample_s_state_token_is_the_mask_token() -> Result<()> {
        let cfg = small_cfg();
        // Unit weights: the default test head's ×5 saturates often enough that a state's move
        // can vanish from the loss.
        let (plain, varmap) = head_with_weight_scale(&cfg, 1.0)?;
        let (vl, state, actions) = inputs(2)?;
        let dev = Device::Cpu;
        let noise = Tensor::randn(0f32, 1.0, actions.dims(), &dev)?;
        let t = Tensor::new(&[0.3f32, 0.9], &dev)?;
        let flags = |m: [f32; 2]| Tensor::new(&m, &dev);
        let err = plain
            .masked_flow_matching_loss(
                &vl,
                &state,
                Some(&flags([1.0, 0.0])?),
                &actions,
                &noise,
                &t,
                None,
                None,
            )
            .unwrap_err()
            .to_string();
        assert!(err.contains("action_head.state_mask_token"), "{err}");
        // Made through the same VarMap, the token is there when the head is built again.
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &dev);
        ActionHead::init_state_mask_token(&cfg, vb.pp("action_head"))?;
        let h = ActionHead::new(&cfg, VL, vb.pp("action_head"))?;
        let loss = |state: &Tensor, m: Option<[f32; 2]>| -> Result<f32> {
            let m = m.map(flags).transpose()?;
            h.masked_flow_matching_loss(&vl, state, m.as_ref(), &actions, &noise, &t, None, None)?
                .to_scalar::<f32>()
        };
        // Nothing masked: the plain loss, bit for bit.
        let given = h
            .weighted_flow_matching_loss(&vl, &state, &actions, &noise, &t, None)?
            .to_scalar::<f32>()?;
        assert_eq!(loss(&state, Some([0.0, 0.0]))?.to_bits(), given.to_bits());
        // Sample 0 masked: its state no longer matters, sample 1's still does.
        let moved0 = Tensor::cat(
            &[&(state.narrow(0, 0, 1)? + 3.0)?, &state.narrow(0, 1, 1)?],
            0,
        )?;
        let moved1 = Tensor::cat(
            &[&state.narrow(0, 0, 1)?, &(state.narrow(0, 1, 1)? + 3.0)?],
            0,
        )?;
        // The masked row's state token is exactly the token (state_tok · 0 + token · 1), so a
        // moved masked state leaves the loss bit for bit; a change is judged against the loss's
        // own scale (f32 losses of ~1e2 carry ~1e-5 of rounding).
        let differs = |a: f32, b: f32| (a - b).abs() > 1e-4 * a.abs().max(b.abs());
        let masked = loss(&state, Some([1.0, 0.0]))?;
        assert!(differs(masked, given), "masking sample 0 changed nothing");
        assert_eq!(
            loss(&moved0, Some([1.0, 0.0]))?.to_bits(),
            masked.to_bits(),
            "a masked sample's state still reached the loss"
        );
        // Rows do not interact and the loss is their mean, so moving sample 1's state changes
        // the loss by the same amount whether sample 0 is masked or not.
        let rounding = 16.0 * f32::EPSILON * given.abs().max(masked.abs());
        let plain_change = loss(&moved1, None)? - given;
        let masked_change = loss(&moved1, Some([1.0, 0.0]))? - masked;
        assert!(
            plain_change.abs() > rounding,
            "sample 1's state does not reach the loss ({plain_change})"
        );
        assert!(
            (masked_change - plain_change).abs() <= rounding + 1e-3 * plain_change.abs(),
            "with sample 0 masked, moving sample 1's state changed the loss by {masked_change}, \
             unmasked by {plain_change}"
        );
        // The token gets a gradient from the masked samples only.
        let token = varmap
            .data()
            .lock()
            .map_err(|e| candle_core::Error::Msg(e.to_string()))?
            .get("action_head.state_mask_token")
            .cloned()
            .expect("the token var");
        let m = flags([1.0, 0.0])?;
        let grads = h
            .masked_flow_matching_loss(&vl, &state, Some(&m), &actions, &noise, &t, None, None)?
            .backward()?;
        let g = grads
            .get(token.as_tensor())
            .expect("a gradient for the token");
        assert!(g.abs()?.sum_all()?.to_scalar::<f32>()? > 0.0);
        let grads = h
            .masked_flow_matching_loss(
                &vl,
                &state,
                Some(&flags([0.0, 0.0])?),
                &actions,
                &noise,
                &t,
                None,
                None,
            )?
            .backward()?;
        let zero = grads
            .get(token.as_tensor())
            .map_or(Ok(0.0), |g| g.abs()?.sum_all()?.to_scalar::<f32>())?;
        assert_eq!(zero, 0.0, "an unmasked batch moved the token");
        Ok(())
    }

    #[test]
    fn position_weights_scale_each_chunk_position_s_error() -> Result<()> {
        let cfg = small_cfg();
        // Small weights keep the predicted velocities near the noise's scale.
        let (h, _) = head_with_weight_scale(&cfg, 0.05)?;
        let (vl, state, _) = inputs(2)?;
        let dev = Device::Cpu;
        // Chunk position 0 gets targets far larger than anything the head predicts, so its
        // squared error dominates; the other four are ordinary.
        let mut rows = vec![0.1f32; 2 * 5 * 4];
        for b in 0..2 {
            rows[b * 20..b * 20 + 4].iter_mut().for_each(|v| *v = 50.0);
        }
        let actions = Tensor::from_vec(rows, (2, 5, 4), &dev)?;
        let noise = Tensor::randn(0f32, 1.0, (2, 5, 4), &dev)?;
        let t = Tensor::new(&[0.3f32, 0.9], &dev)?;
        let loss = |w: Option<Vec<f32>>| -> Result<f32> {
            let w = w.map(|w| Tensor::new(w.as_slice(), &dev)).transpose()?;
            h.weighted_flow_matching_loss(&vl, &state, &actions, &noise, &t, w.as_ref())?
                .to_scalar::<f32>()
        };
        let plain = h
            .flow_matching_loss(&vl, &state, &actions, &noise, &t)?
            .to_scalar::<f32>()?;
        assert_eq!(loss(None)?, plain);
        assert!((loss(Some(vec![1.0; 5]))? - plain).abs() <= 1e-6 * plain);
        // Mean-1 weights moved onto the large-error position raise the loss; moved off, lower it.
        let lead = loss(Some(vec![3.0, 0.5, 0.5, 0.5, 0.5]))?;
        let tail = loss(Some(vec![0.2, 1.2, 1.2, 1.2, 1.2]))?;
        assert!(
            lead > 1.5 * plain && tail < 0.5 * plain,
            "{lead} {plain} {tail}"
        );
        // Linear in the weights: the lead-weighted and tail-weighted losses add up.
        let sum = loss(Some(vec![3.2, 1.7, 1.7, 1.7, 1.7]))?;
        assert!(
            (sum - (lead + tail)).abs() <= 1e-4 * sum,
            "{sum} against {lead} + {tail}"
        );
        let err = loss(Some(vec![1.0; 4])).unwrap_err().to_string();
        assert!(err.contains("expected [5]"), "{err}");
        Ok(())
    }

    #[test]
    fn moment_projector_outputs_unit_vectors() -> Result<()> {
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let g = MomentProjector::new(16, vb.pp("action_head.moment_to_repr"))?;
        let names: Vec<String> = varmap
            .data()
            .lock()
            .map_err(|e| candle_core::Error::Msg(e.to_string()))?
            .keys()
            .cloned()
            .collect();
        for n in ["0.weight", "0.bias", "2.weight", "2.bias"] {
            assert!(
                names.contains(&format!("action_head.moment_to_repr.{n}")),
                "missing {n}: {names:?}"
            );
        }
        let z = g.forward(&Tensor::randn(0f32, 1.0, (3, 4, 16), &Device::Cpu)?)?;
        assert_eq!(z.dims(), &[3, 16]);
        for n in z.sqr()?.sum(1)?.to_vec1::<f32>()? {
            assert!((n - 1.0).abs() < 1e-5);
        }
        Ok(())
    }

    #[test]
    fn tiny_config_builds_and_rejects_bad_inputs() -> Result<()> {
        let cfg = PolicyConfig::tiny();
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let h = ActionHead::new(&cfg.action_head, cfg.feature_dim(), vb.pp("action_head"))?;
        let dev = Device::Cpu;
        let vl = Tensor::randn(0f32, 1.0, (1, 10, 128), &dev)?;
        let out = h.sample(
            &vl,
            &Tensor::zeros((1, 4), DType::F32, &dev)?,
            &Tensor::randn(0f32, 1.0, (1, 16, 4), &dev)?,
            None,
        )?;
        assert_eq!(out.dims(), &[1, 16, 4]);
        let err = h.sample(
            &vl,
            &Tensor::zeros((1, 9), DType::F32, &dev)?,
            &Tensor::zeros((1, 16, 4), DType::F32, &dev)?,
            None,
        );
        assert!(err.unwrap_err().to_string().contains("state: width 9"));
        let mut bad = cfg.action_head.clone();
        bad.input_embedding_dim = 64;
        let err = ActionHead::new(
            &bad,
            128,
            VarBuilder::from_varmap(&VarMap::new(), DType::F32, &dev),
        )
        .unwrap_err();
        assert!(err.to_string().contains("input_embedding_dim 64"));
        Ok(())
    }
}
