//! Small layers shared by every part of the model.
//!
//! They are written with primitive tensor ops so that the same code path trains with candle's
//! autograd and serves, except for the two spots where candle's CPU autograd was measured slow
//! (tanh-GELU, and broadcasts of parameters over leading dimensions): those go through
//! [`super::kernels`], which keeps the forward values and gives a fast backward.

use candle_core::{DType, Device, Module, Result, Tensor, D};
use candle_nn::{Init, VarBuilder};

use super::kernels::{add_trailing, mul_trailing};

/// Standard deviation of the memory module's Linear init, N(0, 0.02), as the HAMLET authors
/// initialise it (and of embeddings: positions, future tokens).
pub const INIT_STD: f64 = 0.02;

/// The init of a freshly created Linear weight with `fan_in` inputs: N(0, 1/fan_in) (LeCun).
///
/// Why not GR00T's N(0, 0.02) everywhere: at GR00T's widths (1024–2048) 0.02·√fan_in ≈ 0.7–0.9
/// keeps activations at scale, but at hamlet-tiny's widths (32–512) it shrinks them ×0.1–0.5
/// per layer. The action path (action encoder: 3 layers, DiT, output projection, decoder: 2
/// layers) then starts ~10⁻⁴ of its input scale and trains very slowly: a base run from
/// N(0, 0.02) needed ~2000 steps to reach the loss of ignoring the observation. Scaling by the
/// fan-in keeps every layer's output at its input's scale whatever the width.
pub fn fan_in_init(fan_in: usize) -> Init {
    Init::Randn {
        mean: 0.0,
        stdev: 1.0 / (fan_in.max(1) as f64).sqrt(),
    }
}

/// `y = x Wᵀ + b` with `W` [out, in] (PyTorch layout). When the builder creates the weights,
/// `W` starts at [`fan_in_init`] (or an explicit N(0, std)) and the bias at zero.
#[derive(Debug, Clone)]
pub struct Linear {
    weight: Tensor,
    bias: Option<Tensor>,
}

impl Linear {
    pub fn new(in_dim: usize, out_dim: usize, bias: bool, vb: VarBuilder) -> Result<Self> {
        Self::with_init(in_dim, out_dim, bias, fan_in_init(in_dim), vb)
    }

    /// A Linear whose fresh weight is drawn from N(0, std²).
    pub fn with_std(
        in_dim: usize,
        out_dim: usize,
        bias: bool,
        std: f64,
        vb: VarBuilder,
    ) -> Result<Self> {
        let init = Init::Randn {
            mean: 0.0,
            stdev: std,
        };
        Self::with_init(in_dim, out_dim, bias, init, vb)
    }

    fn with_init(
        in_dim: usize,
        out_dim: usize,
        bias: bool,
        init: Init,
        vb: VarBuilder,
    ) -> Result<Self> {
        let weight = vb.get_with_hints((out_dim, in_dim), "weight", init)?;
        let bias = if bias {
            Some(vb.get_with_hints(out_dim, "bias", Init::Const(0.0))?)
        } else {
            None
        };
        Ok(Linear { weight, bias })
    }

    /// A Linear whose weight and bias start at zero (AdaLN-style gates).
    pub fn zeros(in_dim: usize, out_dim: usize, bias: bool, vb: VarBuilder) -> Result<Self> {
        let weight = vb.get_with_hints((out_dim, in_dim), "weight", Init::Const(0.0))?;
        let bias = if bias {
            Some(vb.get_with_hints(out_dim, "bias", Init::Const(0.0))?)
        } else {
            None
        };
        Ok(Linear { weight, bias })
    }

    pub fn from_tensors(weight: Tensor, bias: Option<Tensor>) -> Self {
        Linear { weight, bias }
    }

    pub fn weight(&self) -> &Tensor {
        &self.weight
    }
}

impl Module for Linear {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let w = self.weight.t()?;
        let y = match x.dims() {
            [b1, b2, m, k] => {
                x.reshape((b1 * b2 * m, *k))?
                    .matmul(&w)?
                    .reshape((*b1, *b2, *m, ()))?
            }
            [b, m, k] => x.reshape((b * m, *k))?.matmul(&w)?.reshape((*b, *m, ()))?,
            _ => x.matmul(&w)?,
        };
        match &self.bias {
            Some(b) => add_trailing(&y, b),
            None => Ok(y),
        }
    }
}

/// SwiGLU feed-forward without biases, `down(silu(gate(x)) * up(x))`: Qwen3's MLP and the
/// memory module's FFN (weights `gate_proj`, `up_proj`, `down_proj`).
#[derive(Debug, Clone)]
pub struct SwiGlu {
    gate_proj: Linear,
    up_proj: Linear,
    down_proj: Linear,
}

impl SwiGlu {
    pub fn new(dim: usize, ffn_dim: usize, vb: VarBuilder) -> Result<Self> {
        Ok(SwiGlu {
            gate_proj: Linear::new(dim, ffn_dim, false, vb.pp("gate_proj"))?,
            up_proj: Linear::new(dim, ffn_dim, false, vb.pp("up_proj"))?,
            down_proj: Linear::new(ffn_dim, dim, false, vb.pp("down_proj"))?,
        })
    }

    /// Fresh weights drawn from N(0, std²) (the memory module's init).
    pub fn with_std(dim: usize, ffn_dim: usize, std: f64, vb: VarBuilder) -> Result<Self> {
        Ok(SwiGlu {
            gate_proj: Linear::with_std(dim, ffn_dim, false, std, vb.pp("gate_proj"))?,
            up_proj: Linear::with_std(dim, ffn_dim, false, std, vb.pp("up_proj"))?,
            down_proj: Linear::with_std(ffn_dim, dim, false, std, vb.pp("down_proj"))?,
        })
    }
}

impl Module for SwiGlu {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let gate = self.gate_proj.forward(x)?.silu()?;
        self.down_proj.forward(&(gate * self.up_proj.forward(x)?)?)
    }
}

/// How an RMSNorm keeps the denominator away from zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RmsEps {
    /// `x * rsqrt(mean(x²) + eps)` (Qwen3, LLaMA).
    Add(f64),
    /// `x * rsqrt(max(mean(x²), eps))` (HAMLET's memory module).
    Clamp(f64),
}

/// RMSNorm over the last dimension with a learned scale (initialised to 1).
#[derive(Debug, Clone)]
pub struct RmsNorm {
    weight: Tensor,
    eps: RmsEps,
}

impl RmsNorm {
    pub fn new(dim: usize, eps: RmsEps, vb: VarBuilder) -> Result<Self> {
        let weight = vb.get_with_hints(dim, "weight", Init::Const(1.0))?;
        Ok(RmsNorm { weight, eps })
    }
}

impl Module for RmsNorm {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mean_sq = x.sqr()?.mean_keepdim(D::Minus1)?;
        let denom = match self.eps {
            RmsEps::Add(eps) => (mean_sq + eps)?,
            RmsEps::Clamp(eps) => mean_sq.maximum(eps)?,
        };
        mul_trailing(&x.broadcast_div(&denom.sqrt()?)?, &self.weight)
    }
}

/// LayerNorm over the last dimension; `affine = false` is PyTorch's `elementwise_affine=False`.
#[derive(Debug, Clone)]
pub struct LayerNorm {
    weight: Option<Tensor>,
    bias: Option<Tensor>,
    eps: f64,
}

impl LayerNorm {
    pub fn new(dim: usize, eps: f64, affine: bool, vb: VarBuilder) -> Result<Self> {
        if !affine {
            return Ok(LayerNorm {
                weight: None,
                bias: None,
                eps,
            });
        }
        let weight = vb.get_with_hints(dim, "weight", Init::Const(1.0))?;
        let bias = vb.get_with_hints(dim, "bias", Init::Const(0.0))?;
        Ok(LayerNorm {
            weight: Some(weight),
            bias: Some(bias),
            eps,
        })
    }
}

impl Module for LayerNorm {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mean = x.mean_keepdim(D::Minus1)?;
        let centered = x.broadcast_sub(&mean)?;
        let var = centered.sqr()?.mean_keepdim(D::Minus1)?;
        let mut y = centered.broadcast_div(&(var + self.eps)?.sqrt()?)?;
        if let Some(w) = &self.weight {
            y = mul_trailing(&y, w)?;
        }
        if let Some(b) = &self.bias {
            y = add_trailing(&y, b)?;
        }
        Ok(y)
    }
}

/// cos and sin tables [S, head_dim] for rotate-half RoPE at the given positions.
///
/// Positions are explicit so the memory module can give all n_m tokens of a timestep the same
/// position (`[0,0,0,0,1,1,1,1,…]`) while the language model uses `0..S`.
pub fn rope_tables(
    positions: &[u32],
    head_dim: usize,
    theta: f64,
    device: &Device,
) -> Result<(Tensor, Tensor)> {
    let half = head_dim / 2;
    let inv_freq: Vec<f32> = (0..half)
        .map(|i| 1.0 / theta.powf(2.0 * i as f64 / head_dim as f64) as f32)
        .collect();
    let mut angles = Vec::with_capacity(positions.len() * head_dim);
    for &p in positions {
        // Both halves of a head share the frequencies: rotate-half pairs dimension i with i + hd/2.
        let row: Vec<f32> = inv_freq.iter().map(|f| p as f32 * f).collect();
        angles.extend_from_slice(&row);
        angles.extend_from_slice(&row);
    }
    let angles = Tensor::from_vec(angles, (positions.len(), head_dim), device)?;
    Ok((angles.cos()?, angles.sin()?))
}

/// Applies rotate-half RoPE (LLaMA's convention) to `x` [B, H, S, head_dim].
pub fn apply_rope(x: &Tensor, cos: &Tensor, sin: &Tensor) -> Result<Tensor> {
    let head_dim = x.dim(D::Minus1)?;
    let half = head_dim / 2;
    let x1 = x.narrow(D::Minus1, 0, half)?;
    let x2 = x.narrow(D::Minus1, half, half)?;
    let rotated = Tensor::cat(&[&x2.neg()?, &x1], D::Minus1)?;
    x.broadcast_mul(cos)?
        .broadcast_add(&rotated.broadcast_mul(sin)?)
}

/// Additive attention mask value for "may not attend": large and finite so a fully masked row
/// cannot produce NaN.
pub const MASKED: f32 = -1e9;

/// Softmax attention over [B, H, S, hd] queries and [B, H, S_kv, hd] keys/values with an
/// optional additive mask broadcastable to [B, H, S, S_kv].
pub fn attention(q: &Tensor, k: &Tensor, v: &Tensor, mask: Option<&Tensor>) -> Result<Tensor> {
    let head_dim = q.dim(D::Minus1)?;
    let scale = 1.0 / (head_dim as f64).sqrt();
    let mut scores = (q.contiguous()?.matmul(&k.t()?.contiguous()?)? * scale)?;
    if let Some(mask) = mask {
        scores = scores.broadcast_add(mask)?;
    }
    let probs = softmax_last_dim(&scores)?;
    probs.matmul(&v.contiguous()?)
}

/// Numerically stable softmax from primitive ops (differentiable).
pub fn softmax_last_dim(x: &Tensor) -> Result<Tensor> {
    let max = x.max_keepdim(D::Minus1)?;
    let e = x.broadcast_sub(&max)?.exp()?;
    e.broadcast_div(&e.sum_keepdim(D::Minus1)?)
}

/// [B, S, H·hd] → [B, H, S, hd].
pub fn split_heads(x: &Tensor, heads: usize) -> Result<Tensor> {
    let (b, s, w) = x.dims3()?;
    x.reshape((b, s, heads, w / heads))?.transpose(1, 2)
}

/// [B, H, S, hd] → [B, S, H·hd].
pub fn merge_heads(x: &Tensor) -> Result<Tensor> {
    let (b, h, s, hd) = x.dims4()?;
    x.transpose(1, 2)?.contiguous()?.reshape((b, s, h * hd))
}

/// Repeats each KV head `n_rep` times for grouped-query attention: [B, H_kv, S, hd] → [B, H_kv·n_rep, S, hd].
pub fn repeat_kv(x: &Tensor, n_rep: usize) -> Result<Tensor> {
    if n_rep == 1 {
        return Ok(x.clone());
    }
    let (b, h, s, hd) = x.dims4()?;
    x.unsqueeze(2)?
        .expand((b, h, n_rep, s, hd))?
        .reshape((b, h * n_rep, s, hd))
}

/// Additive causal mask [S, S]: position i sees positions ≤ i.
pub fn causal_mask(s: usize, device: &Device) -> Result<Tensor> {
    let v: Vec<f32> = (0..s)
        .flat_map(|i| (0..s).map(move |j| if j <= i { 0.0 } else { MASKED }))
        .collect();
    Tensor::from_vec(v, (s, s), device)
}

pub fn silu(x: &Tensor) -> Result<Tensor> {
    x.silu()
}

/// GELU with the tanh approximation (PyTorch's `approximate="tanh"`, diffusers' "gelu-approximate").
pub fn gelu_tanh(x: &Tensor) -> Result<Tensor> {
    super::kernels::gelu_tanh(x)
}

/// Scalar f32 tensor helper for tests and fixtures.
pub fn to_f32(x: &Tensor) -> Result<Tensor> {
    x.to_dtype(DType::F32)
}

/// The largest element-wise |a − b|: how far apart two tensors of one shape are (the tests'
/// measure against references and between runs).
#[cfg(test)]
pub(crate) fn max_abs_diff(a: &Tensor, b: &Tensor) -> Result<f32> {
    (a - b)?.abs()?.flatten_all()?.max(0)?.to_scalar::<f32>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rms_norm_clamp_differs_from_add_only_near_zero() -> Result<()> {
        let dev = Device::Cpu;
        let clamp = RmsNorm {
            weight: Tensor::ones(2, DType::F32, &dev)?,
            eps: RmsEps::Clamp(1e-5),
        };
        let x = Tensor::new(&[[3.0f32, 4.0]], &dev)?;
        let y = clamp.forward(&x)?.to_vec2::<f32>()?;
        let rms = (12.5f32).sqrt();
        assert!((y[0][0] - 3.0 / rms).abs() < 1e-6 && (y[0][1] - 4.0 / rms).abs() < 1e-6);
        let tiny = Tensor::new(&[[1e-4f32, 0.0]], &dev)?;
        let y = clamp.forward(&tiny)?.to_vec2::<f32>()?;
        assert!((y[0][0] - 1e-4 / (1e-5f32).sqrt()).abs() < 1e-6);
        Ok(())
    }

    #[test]
    fn rope_at_position_zero_is_identity_and_rotates_pairs_half_apart() -> Result<()> {
        let dev = Device::Cpu;
        let x = Tensor::arange(0f32, 8.0, &dev)?.reshape((1, 1, 2, 4))?;
        let (cos, sin) = rope_tables(&[0, 1], 4, 10_000.0, &dev)?;
        let y = apply_rope(&x, &cos, &sin)?
            .squeeze(0)?
            .to_vec3::<f32>()?
            .remove(0);
        assert_eq!(y[0], vec![0.0, 1.0, 2.0, 3.0]);
        // position 1: pair (x0, x2) rotated by angle 1, pair (x1, x3) by 1e-2.
        let (c, s) = (1f32.cos(), 1f32.sin());
        assert!((y[1][0] - (4.0 * c - 6.0 * s)).abs() < 1e-5);
        assert!((y[1][2] - (6.0 * c + 4.0 * s)).abs() < 1e-5);
        Ok(())
    }

    #[test]
    fn masked_attention_ignores_masked_keys() -> Result<()> {
        let dev = Device::Cpu;
        let q = Tensor::ones((1, 1, 2, 2), DType::F32, &dev)?;
        let k = Tensor::new(&[[[[1f32, 0.0], [0.0, 1.0]]]], &dev)?;
        let v = Tensor::new(&[[[[1f32, 1.0], [5.0, 5.0]]]], &dev)?;
        let out = attention(&q, &k, &v, Some(&causal_mask(2, &dev)?))?
            .squeeze(0)?
            .to_vec3::<f32>()?;
        assert_eq!(out[0][0], vec![1.0, 1.0]);
        assert!((out[0][1][0] - 3.0).abs() < 1e-6);
        Ok(())
    }
}
