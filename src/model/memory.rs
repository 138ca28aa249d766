//! HAMLET's memory module (`memory_transformer.*`): a small pre-norm Transformer over the moment
//! outputs of the last T steps, `[m'_{t-(T-1)k}; …; m'_t]` (T·n_m tokens, oldest first).
//!
//! It owns the attention mask (block-causal by default, token-causal for the ablation), the RoPE
//! positions (one position per timestep, shared by that step's n_m tokens) and the slice of the
//! output that conditions the action head (the last n_m rows, m̃_t). It holds no episode state:
//! the FIFO of past moment outputs lives in the session store and is passed in as `x`.

use candle_core::{Device, Module, Result, Tensor};
use candle_nn::VarBuilder;

use super::config::{MemoryConfig, MemoryMask};
use super::nn::{
    apply_rope, attention, causal_mask, merge_heads, rope_tables, split_heads, Linear, RmsEps,
    RmsNorm, SwiGlu, INIT_STD, MASKED,
};

/// Multi-head self-attention without biases; RoPE is applied to q and k with the caller's tables.
#[derive(Debug, Clone)]
struct Attention {
    q_proj: Linear,
    k_proj: Linear,
    v_proj: Linear,
    o_proj: Linear,
    heads: usize,
}

impl Attention {
    fn new(dim: usize, heads: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Attention {
            q_proj: Linear::with_std(dim, dim, false, INIT_STD, vb.pp("q_proj"))?,
            k_proj: Linear::with_std(dim, dim, false, INIT_STD, vb.pp("k_proj"))?,
            v_proj: Linear::with_std(dim, dim, false, INIT_STD, vb.pp("v_proj"))?,
            o_proj: Linear::with_std(dim, dim, false, INIT_STD, vb.pp("o_proj"))?,
            heads,
        })
    }

    fn forward(&self, x: &Tensor, mask: &Tensor, cos: &Tensor, sin: &Tensor) -> Result<Tensor> {
        let q = split_heads(&self.q_proj.forward(x)?, self.heads)?;
        let k = split_heads(&self.k_proj.forward(x)?, self.heads)?;
        let v = split_heads(&self.v_proj.forward(x)?, self.heads)?;
        let q = apply_rope(&q, cos, sin)?;
        let k = apply_rope(&k, cos, sin)?;
        let out = attention(&q, &k, &v, Some(mask))?;
        self.o_proj.forward(&merge_heads(&out)?)
    }
}

#[derive(Debug, Clone)]
struct Block {
    attn_norm: RmsNorm,
    attn: Attention,
    ffn_norm: RmsNorm,
    ffn: SwiGlu,
}

impl Block {
    fn new(cfg: &MemoryConfig, dim: usize, vb: VarBuilder) -> Result<Self> {
        let eps = RmsEps::Clamp(cfg.norm_eps);
        Ok(Block {
            attn_norm: RmsNorm::new(dim, eps, vb.pp("attn_norm"))?,
            attn: Attention::new(dim, cfg.num_heads, vb.pp("attn"))?,
            ffn_norm: RmsNorm::new(dim, eps, vb.pp("ffn_norm"))?,
            ffn: SwiGlu::with_std(dim, cfg.ffn_dim, INIT_STD, vb.pp("ffn"))?,
        })
    }

    fn forward(&self, x: &Tensor, mask: &Tensor, cos: &Tensor, sin: &Tensor) -> Result<Tensor> {
        let x = (x + self
            .attn
            .forward(&self.attn_norm.forward(x)?, mask, cos, sin)?)?;
        let f = self.ffn_norm.forward(&x)?;
        x + self.ffn.forward(&f)?
    }
}

/// The memory module. One instance serves every episode; the history is an argument.
#[derive(Debug, Clone)]
pub struct MemoryModule {
    blocks: Vec<Block>,
    final_norm: RmsNorm,
    dim: usize,
    head_dim: usize,
    rope_theta: f64,
    mask: MemoryMask,
}

impl MemoryModule {
    /// `vb` at `memory_transformer`; `dim` is the backbone feature width d.
    pub fn new(cfg: &MemoryConfig, dim: usize, vb: VarBuilder) -> Result<Self> {
        if cfg.num_heads == 0
            || !dim.is_multiple_of(cfg.num_heads)
            || !(dim / cfg.num_heads).is_multiple_of(2)
        {
            candle_core::bail!(
                "memory_transformer: feature width {dim} must split into hamlet.memory.num_heads {} heads of even width (RoPE)",
                cfg.num_heads
            );
        }
        let blocks = (0..cfg.num_layers)
            .map(|i| Block::new(cfg, dim, vb.pp(format!("blocks.{i}"))))
            .collect::<Result<Vec<_>>>()?;
        let final_norm = RmsNorm::new(dim, RmsEps::Clamp(cfg.norm_eps), vb.pp("final_norm"))?;
        Ok(MemoryModule {
            blocks,
            final_norm,
            dim,
            head_dim: dim / cfg.num_heads,
            rope_theta: cfg.rope_theta,
            mask: cfg.mask,
        })
    }

    pub fn mask(&self) -> MemoryMask {
        self.mask
    }

    /// x [B, T·n_m, d] (oldest step first) → [B, T·n_m, d] after `final_norm`; T = len / n_m.
    pub fn forward(&self, x: &Tensor, moment_tokens: usize) -> Result<Tensor> {
        let (_, seq, dim) = x.dims3().map_err(|e| {
            candle_core::Error::Msg(format!(
                "memory_transformer input: expected [B, T·n_m, d], got {:?} ({e})",
                x.dims()
            ))
        })?;
        if dim != self.dim {
            candle_core::bail!(
                "memory_transformer input: expected feature width {}, found {dim}",
                self.dim
            );
        }
        if moment_tokens == 0 || seq == 0 || seq % moment_tokens != 0 {
            candle_core::bail!(
                "memory_transformer input: sequence length {seq} is not a positive multiple of moment_tokens {moment_tokens}"
            );
        }
        let steps = seq / moment_tokens;
        let device = x.device();
        let positions = Self::timestep_positions(steps, moment_tokens);
        let (cos, sin) = rope_tables(&positions, self.head_dim, self.rope_theta, device)?;
        let (cos, sin) = (cos.to_dtype(x.dtype())?, sin.to_dtype(x.dtype())?);
        let mask =
            Self::attention_mask(steps, moment_tokens, self.mask, device)?.to_dtype(x.dtype())?;
        let mut h = x.clone();
        for block in &self.blocks {
            h = block.forward(&h, &mask, &cos, &sin)?;
        }
        self.final_norm.forward(&h)
    }

    /// `forward` followed by [`Self::current_step`]: the m̃_t that conditions the action head.
    pub fn forward_current(&self, x: &Tensor, moment_tokens: usize) -> Result<Tensor> {
        Self::current_step(&self.forward(x, moment_tokens)?, moment_tokens)
    }

    /// The last n_m rows of a memory output [B, T·n_m, d] → [B, n_m, d] (the current step).
    pub fn current_step(output: &Tensor, moment_tokens: usize) -> Result<Tensor> {
        let seq = output.dim(1)?;
        if moment_tokens == 0 || moment_tokens > seq {
            candle_core::bail!(
                "memory output: cannot take the last {moment_tokens} rows of a sequence of {seq}"
            );
        }
        output.narrow(1, seq - moment_tokens, moment_tokens)
    }

    /// RoPE position of each token: its timestep index, `[0,…,0, 1,…,1, …]` (n_m copies each),
    /// so that tokens of one step are position-equivalent and only the step offset matters.
    pub fn timestep_positions(steps: usize, moment_tokens: usize) -> Vec<u32> {
        (0..steps as u32)
            .flat_map(|t| std::iter::repeat_n(t, moment_tokens))
            .collect()
    }

    /// Additive mask [S, S], S = steps·n_m: 0 where query i may attend to key j, `MASKED` elsewhere.
    pub fn attention_mask(
        steps: usize,
        moment_tokens: usize,
        kind: MemoryMask,
        device: &Device,
    ) -> Result<Tensor> {
        let s = steps * moment_tokens;
        match kind {
            MemoryMask::TokenCausal => causal_mask(s, device),
            MemoryMask::BlockCausal => {
                let m = moment_tokens.max(1);
                let v: Vec<f32> = (0..s)
                    .flat_map(|i| (0..s).map(move |j| if j / m <= i / m { 0.0 } else { MASKED }))
                    .collect();
                Tensor::from_vec(v, (s, s), device)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::config::PolicyConfig;
    use crate::model::nn::max_abs_diff;
    use candle_core::DType;
    use candle_nn::VarMap;

    fn module(mask: MemoryMask) -> Result<(MemoryModule, VarMap)> {
        let mut cfg = PolicyConfig::tiny().hamlet.memory;
        cfg.mask = mask;
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let m = MemoryModule::new(&cfg, 32, vb.pp("memory_transformer"))?;
        Ok((m, varmap))
    }

    #[test]
    fn mask_structure_for_both_kinds() -> Result<()> {
        let dev = Device::Cpu;
        let block =
            MemoryModule::attention_mask(3, 2, MemoryMask::BlockCausal, &dev)?.to_vec2::<f32>()?;
        let allowed: Vec<Vec<u8>> = block
            .iter()
            .map(|r| r.iter().map(|&v| (v == 0.0) as u8).collect())
            .collect();
        assert_eq!(
            allowed,
            vec![
                vec![1, 1, 0, 0, 0, 0],
                vec![1, 1, 0, 0, 0, 0],
                vec![1, 1, 1, 1, 0, 0],
                vec![1, 1, 1, 1, 0, 0],
                vec![1, 1, 1, 1, 1, 1],
                vec![1, 1, 1, 1, 1, 1],
            ]
        );
        assert!(block.iter().flatten().all(|&v| v == 0.0 || v == MASKED));
        let token =
            MemoryModule::attention_mask(3, 2, MemoryMask::TokenCausal, &dev)?.to_vec2::<f32>()?;
        for (i, row) in token.iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                assert_eq!(
                    v,
                    if j <= i { 0.0 } else { MASKED },
                    "token-causal mask at ({i}, {j})"
                );
            }
        }
        Ok(())
    }

    #[test]
    fn positions_are_timestep_indices() {
        assert_eq!(
            MemoryModule::timestep_positions(3, 4),
            vec![0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2]
        );
        assert_eq!(MemoryModule::timestep_positions(2, 1), vec![0, 1]);
    }

    #[test]
    fn weight_names_and_shapes() -> Result<()> {
        let (_, varmap) = module(MemoryMask::BlockCausal)?;
        let data = varmap
            .data()
            .lock()
            .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        let ffn = PolicyConfig::tiny().hamlet.memory.ffn_dim;
        let p = "memory_transformer.";
        for (name, shape) in [
            (format!("{p}blocks.0.attn_norm.weight"), vec![32]),
            (format!("{p}blocks.1.attn.q_proj.weight"), vec![32, 32]),
            (format!("{p}blocks.1.attn.o_proj.weight"), vec![32, 32]),
            (format!("{p}blocks.0.ffn_norm.weight"), vec![32]),
            (format!("{p}blocks.0.ffn.gate_proj.weight"), vec![ffn, 32]),
            (format!("{p}blocks.0.ffn.down_proj.weight"), vec![32, ffn]),
            (format!("{p}final_norm.weight"), vec![32]),
        ] {
            let v = data.get(&name).unwrap_or_else(|| panic!("missing {name}"));
            assert_eq!(v.dims(), shape.as_slice(), "{name}");
        }
        assert_eq!(data.len(), 2 * 9 + 1);
        Ok(())
    }

    #[test]
    fn block_causal_isolates_earlier_steps_and_mixes_within_a_step() -> Result<()> {
        let (m, _) = module(MemoryMask::BlockCausal)?;
        let (n_m, steps, d) = (2, 3, 32);
        let dev = Device::Cpu;
        let x = Tensor::randn(0f32, 1.0, (2, steps * n_m, d), &dev)?;
        // Perturb only the first token of the last step (step 2).
        let bump = Tensor::zeros((2, steps * n_m, d), DType::F32, &dev)?.slice_assign(
            &[0..2, 4..5, 0..d],
            &Tensor::ones((2, 1, d), DType::F32, &dev)?,
        )?;
        let y0 = m.forward(&x, n_m)?;
        let y1 = m.forward(&(&x + bump)?, n_m)?;
        let earlier = max_abs_diff(&y0.narrow(1, 0, 4)?, &y1.narrow(1, 0, 4)?)?;
        assert!(earlier < 1e-6, "earlier steps changed by {earlier}");
        let sibling = max_abs_diff(&y0.narrow(1, 5, 1)?, &y1.narrow(1, 5, 1)?)?;
        assert!(
            sibling > 1e-4,
            "the same step's other token did not change ({sibling})"
        );
        assert_eq!(MemoryModule::current_step(&y0, n_m)?.dims(), &[2, n_m, d]);
        Ok(())
    }

    #[test]
    fn token_causal_differs_and_hides_later_tokens_of_the_same_step() -> Result<()> {
        let (block, varmap) = module(MemoryMask::BlockCausal)?;
        let mut cfg = PolicyConfig::tiny().hamlet.memory;
        cfg.mask = MemoryMask::TokenCausal;
        let token = MemoryModule::new(
            &cfg,
            32,
            VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu).pp("memory_transformer"),
        )?;
        assert_eq!(token.mask(), MemoryMask::TokenCausal);
        let dev = Device::Cpu;
        let x = Tensor::randn(0f32, 1.0, (1, 6, 32), &dev)?;
        let diff = max_abs_diff(&block.forward(&x, 2)?, &token.forward(&x, 2)?)?;
        assert!(diff > 1e-4, "token-causal equals block-causal ({diff})");
        // Under token-causal, bumping token 5 leaves its step sibling (token 4) alone.
        let bump = Tensor::zeros((1, 6, 32), DType::F32, &dev)?.slice_assign(
            &[0..1, 5..6, 0..32],
            &Tensor::ones((1, 1, 32), DType::F32, &dev)?,
        )?;
        let y0 = token.forward(&x, 2)?;
        let y1 = token.forward(&(&x + bump)?, 2)?;
        assert!(max_abs_diff(&y0.narrow(1, 0, 5)?, &y1.narrow(1, 0, 5)?)? < 1e-6);
        Ok(())
    }

    #[test]
    fn rejects_bad_shapes_with_a_message() -> Result<()> {
        let (m, _) = module(MemoryMask::BlockCausal)?;
        let x = Tensor::zeros((1, 5, 32), DType::F32, &Device::Cpu)?;
        let err = m.forward(&x, 2).unwrap_err().to_string();
        assert!(err.contains("moment_tokens 2"), "{err}");
        let x = Tensor::zeros((1, 4, 16), DType::F32, &Device::Cpu)?;
        assert!(m
            .forward(&x, 2)
            .unwrap_err()
            .to_string()
            .contains("feature width 32"));
        Ok(())
    }
}
