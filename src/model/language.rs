//! The Qwen3-style causal language model of the backbone, under the weight names of
//! `backbone.eagle_model.language_model.model.*` in a GR00T N1.5 checkpoint.
//!
//! Unlike candle's `qwen3`, which starts from token ids, the entry point here is
//! [`LanguageModel::forward_embeds`]: the backbone builds the sequence itself (image tokens after
//! the connector, text embeddings, moment tokens last) and runs it with a causal mask. Only the
//! first `num_layers` decoder layers are kept (GR00T N1.5 keeps 12 of 28) and the features are
//! the final `norm` of the last kept layer. No KV cache: the server runs one forward per step.

use candle_core::{bail, DType, Module, Result, Tensor};
use candle_nn::{Init, VarBuilder};

use super::config::LanguageConfig;
use super::nn::{
    apply_rope, attention, causal_mask, merge_heads, repeat_kv, rope_tables, split_heads, Linear,
    RmsEps, RmsNorm, SwiGlu, INIT_STD,
};

/// Grouped-query attention with Qwen3's per-head RMSNorm on queries and keys before RoPE.
#[derive(Debug, Clone)]
struct Attention {
    q_proj: Linear,
    k_proj: Linear,
    v_proj: Linear,
    o_proj: Linear,
    q_norm: RmsNorm,
    k_norm: RmsNorm,
    heads: usize,
    kv_heads: usize,
}

impl Attention {
    fn new(cfg: &LanguageConfig, vb: VarBuilder) -> Result<Self> {
        let (d, hd) = (cfg.hidden_size, cfg.head_dim);
        let eps = RmsEps::Add(cfg.rms_norm_eps);
        Ok(Attention {
            q_proj: Linear::new(d, cfg.num_heads * hd, false, vb.pp("q_proj"))?,
            k_proj: Linear::new(d, cfg.num_kv_heads * hd, false, vb.pp("k_proj"))?,
            v_proj: Linear::new(d, cfg.num_kv_heads * hd, false, vb.pp("v_proj"))?,
            o_proj: Linear::new(cfg.num_heads * hd, d, false, vb.pp("o_proj"))?,
            q_norm: RmsNorm::new(hd, eps, vb.pp("q_norm"))?,
            k_norm: RmsNorm::new(hd, eps, vb.pp("k_norm"))?,
            heads: cfg.num_heads,
            kv_heads: cfg.num_kv_heads,
        })
    }

    fn forward(&self, x: &Tensor, cos: &Tensor, sin: &Tensor, mask: &Tensor) -> Result<Tensor> {
        // The norms act on the last dimension, so they can run on [B, H, S, hd] directly.
        let q = self
            .q_norm
            .forward(&split_heads(&self.q_proj.forward(x)?, self.heads)?)?;
        let k = self
            .k_norm
            .forward(&split_heads(&self.k_proj.forward(x)?, self.kv_heads)?)?;
        let v = split_heads(&self.v_proj.forward(x)?, self.kv_heads)?;
        let q = apply_rope(&q, cos, sin)?;
        let k = apply_rope(&k, cos, sin)?;
        let n_rep = self.heads / self.kv_heads;
        let out = attention(
            &q,
            &repeat_kv(&k, n_rep)?,
            &repeat_kv(&v, n_rep)?,
            Some(mask),
        )?;
        self.o_proj.forward(&merge_heads(&out)?)
    }
}

#[derive(Debug, Clone)]
struct DecoderLayer {
    input_layernorm: RmsNorm,
    self_attn: Attention,
    post_attention_layernorm: RmsNorm,
    mlp: SwiGlu,
}

impl DecoderLayer {
    fn new(cfg: &LanguageConfig, vb: VarBuilder) -> Result<Self> {
        let eps = RmsEps::Add(cfg.rms_norm_eps);
        Ok(DecoderLayer {
            input_layernorm: RmsNorm::new(cfg.hidden_size, eps, vb.pp("input_layernorm"))?,
            self_attn: Attention::new(cfg, vb.pp("self_attn"))?,
            post_attention_layernorm: RmsNorm::new(
                cfg.hidden_size,
                eps,
                vb.pp("post_attention_layernorm"),
            )?,
            mlp: SwiGlu::new(cfg.hidden_size, cfg.intermediate_size, vb.pp("mlp"))?,
        })
    }

    fn forward(&self, x: &Tensor, cos: &Tensor, sin: &Tensor, mask: &Tensor) -> Result<Tensor> {
        let x = (x + self
            .self_attn
            .forward(&self.input_layernorm.forward(x)?, cos, sin, mask)?)?;
        &x + self
            .mlp
            .forward(&self.post_attention_layernorm.forward(&x)?)?
    }
}

/// The kept decoder layers of a Qwen3 model plus its token embedding and final norm
/// (`lm_head` is tied to `embed_tokens` in Qwen3 and unused here, so it is not loaded).
#[derive(Debug, Clone)]
pub struct LanguageModel {
    embed_tokens: Tensor,
    layers: Vec<DecoderLayer>,
    norm: RmsNorm,
    cfg: LanguageConfig,
}

impl LanguageModel {
    /// `vb` is at `backbone.eagle_model.language_model.model`.
    pub fn new(cfg: &LanguageConfig, vb: VarBuilder) -> Result<Self> {
        if cfg.num_kv_heads == 0 || !cfg.num_heads.is_multiple_of(cfg.num_kv_heads) {
            bail!(
                "language.num_heads {} must be a multiple of language.num_kv_heads {}",
                cfg.num_heads,
                cfg.num_kv_heads
            );
        }
        if !cfg.head_dim.is_multiple_of(2) {
            bail!("language.head_dim {} must be even (RoPE)", cfg.head_dim);
        }
        let embed_tokens = vb.pp("embed_tokens").get_with_hints(
            (cfg.vocab_size, cfg.hidden_size),
            "weight",
            Init::Randn {
                mean: 0.0,
                stdev: INIT_STD,
            },
        )?;
        let lvb = vb.pp("layers");
        let layers = (0..cfg.num_layers)
            .map(|i| DecoderLayer::new(cfg, lvb.pp(i)))
            .collect::<Result<Vec<_>>>()?;
        let norm = RmsNorm::new(
            cfg.hidden_size,
            RmsEps::Add(cfg.rms_norm_eps),
            vb.pp("norm"),
        )?;
        Ok(LanguageModel {
            embed_tokens,
            layers,
            norm,
            cfg: cfg.clone(),
        })
    }

    pub fn hidden_size(&self) -> usize {
        self.cfg.hidden_size
    }

    pub fn vocab_size(&self) -> usize {
        self.cfg.vocab_size
    }

    /// Token ids [B, L] (u32 or i64) → embeddings [B, L, d].
    ///
    /// Ids are checked against the vocabulary first: an out-of-range id is an error naming the
    /// id and `language.vocab_size`, never an out-of-bounds read.
    pub fn embed(&self, ids: &Tensor) -> Result<Tensor> {
        let (b, l) = ids.dims2()?;
        let flat = match ids.dtype() {
            DType::U32 | DType::I64 => ids.flatten_all()?,
            other => bail!("token ids: expected dtype u32 or i64, found {other:?}"),
        };
        if b * l > 0 {
            let wide = flat.to_dtype(DType::I64)?;
            let (lo, hi) = (
                wide.min(0)?.to_scalar::<i64>()?,
                wide.max(0)?.to_scalar::<i64>()?,
            );
            let vocab = self.cfg.vocab_size as i64;
            if lo < 0 || hi >= vocab {
                let bad = if lo < 0 { lo } else { hi };
                bail!("token id {bad} is outside the vocabulary 0..{vocab} (language.vocab_size)");
            }
        }
        self.embed_tokens
            .index_select(&flat, 0)?
            .reshape((b, l, self.cfg.hidden_size))
    }

    /// Embeddings [B, S, d] → hidden states [B, S, d] of the last kept layer after the final
    /// norm, with a causal mask and RoPE positions `0..S`.
    pub fn forward_embeds(&self, x: &Tensor) -> Result<Tensor> {
        let (_, s, d) = x.dims3()?;
        if d != self.cfg.hidden_size {
            bail!(
                "language model input: expected width {} (language.hidden_size), found {d}",
                self.cfg.hidden_size
            );
        }
        let device = x.device();
        let positions: Vec<u32> = (0..s as u32).collect();
        let (cos, sin) = rope_tables(&positions, self.cfg.head_dim, self.cfg.rope_theta, device)?;
        let (cos, sin) = (cos.to_dtype(x.dtype())?, sin.to_dtype(x.dtype())?);
        let mask = causal_mask(s, device)?.to_dtype(x.dtype())?;
        let mut h = x.clone();
        for layer in &self.layers {
            h = layer.forward(&h, &cos, &sin, &mask)?;
        }
        self.norm.forward(&h)
    }

    /// Convenience for tests and tools: ids [B, L] → hidden states [B, L, d].
    pub fn forward_ids(&self, ids: &Tensor) -> Result<Tensor> {
        self.forward_embeds(&self.embed(ids)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::config::PolicyConfig;
    use crate::model::nn::max_abs_diff;
    use candle_core::{Device, IndexOp};
    use candle_nn::VarMap;

    fn tiny_lm() -> Result<LanguageModel> {
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        LanguageModel::new(&PolicyConfig::tiny().language, vb)
    }

    #[test]
    fn shapes_for_ids_and_embeddings() -> Result<()> {
        let lm = tiny_lm()?;
        let ids = Tensor::new(&[[1u32, 2, 3, 4, 5], [6, 7, 8, 9, 10]], &Device::Cpu)?;
        assert_eq!(lm.embed(&ids)?.dims(), &[2, 5, 128]);
        assert_eq!(lm.forward_ids(&ids)?.dims(), &[2, 5, 128]);
        let ids64 = Tensor::new(&[[1i64, 2, 3]], &Device::Cpu)?;
        assert_eq!(lm.embed(&ids64)?.dims(), &[1, 3, 128]);
        Ok(())
    }

    #[test]
    fn later_tokens_do_not_change_earlier_outputs() -> Result<()> {
        let lm = tiny_lm()?;
        let a = Tensor::randn(0f32, 1.0, (1, 6, 128), &Device::Cpu)?;
        let tail = Tensor::randn(0f32, 1.0, (1, 2, 128), &Device::Cpu)?;
        let b = Tensor::cat(&[&a.i((.., 0..4, ..))?, &tail], 1)?;
        let (ya, yb) = (lm.forward_embeds(&a)?, lm.forward_embeds(&b)?);
        assert!(max_abs_diff(&ya.i((.., 0..4, ..))?, &yb.i((.., 0..4, ..))?)? < 1e-5);
        assert!(max_abs_diff(&ya.i((.., 4.., ..))?, &yb.i((.., 4.., ..))?)? > 1e-3);
        Ok(())
    }

    #[test]
    fn out_of_vocabulary_ids_are_errors() -> Result<()> {
        let lm = tiny_lm()?;
        let err = lm
            .embed(&Tensor::new(&[[3u32, 64]], &Device::Cpu)?)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("64") && err.contains("language.vocab_size"),
            "{err}"
        );
        let err = lm
            .embed(&Tensor::new(&[[-1i64]], &Device::Cpu)?)
            .unwrap_err()
            .to_string();
        assert!(err.contains("-1"), "{err}");
        Ok(())
    }
}
