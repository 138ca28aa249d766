//! The SigLIP vision tower (a post-LN ViT without a class token), under the weight names of
//! `backbone.eagle_model.vision_model.vision_model.*` in a GR00T N1.5 checkpoint.
//!
//! Dataflow: patchify (a stride-p convolution, written as unfold + matmul so autograd sees only
//! primitive ops; with `stem_patch` q, a stride-q convolution, GELU, then a stride-p/q
//! convolution over its feature map) → + learned position embedding → pre-norm encoder layers
//! (`x += attn(layer_norm1(x))`, `x += mlp(layer_norm2(x))`, MLP with tanh-GELU as SigLIP's
//! `gelu_pytorch_tanh`) → `post_layernorm` → (with `token_merge` r > 1) each r×r block of
//! neighbouring tokens concatenated into one. Patches and merged tokens are numbered row-major.

use candle_core::{bail, Module, Result, Tensor};
use candle_nn::{Init, VarBuilder};

use super::config::VisionConfig;
use super::kernels::add_trailing;
use super::nn::{attention, fan_in_init, gelu_tanh, merge_heads, split_heads, LayerNorm, Linear};

/// Patch embedding: a `Conv2d(3, d_v, kernel = stride = p)` plus a learned position per patch;
/// with a stem, `Conv2d(3, d_v, q, q)` → GELU → `Conv2d(d_v, d_v, p/q, p/q)`.
#[derive(Debug, Clone)]
struct Embeddings {
    /// The stem's first convolution, when `stem_patch` is set.
    stem: Option<Stem>,
    /// `[d_v, c_in·k·k]`: the conv kernel `[d_v, c_in, k, k]` flattened in (channel, row,
    /// column) order, the same order in which [`patchify`] lays out a patch. Without a stem
    /// c_in = 3 and k = p; with one c_in = d_v and k = p/q, over the stem's feature map.
    patch_weight: Tensor,
    patch_bias: Tensor,
    position: Tensor,
    patch_size: usize,
    image_size: usize,
}

/// The hMLP stem's first stage: every q×q sub-patch through `Conv2d(3, d_v, q, q)` and GELU.
#[derive(Debug, Clone)]
struct Stem {
    /// `[d_v, 3·q·q]`, flattened like [`Embeddings::patch_weight`].
    weight: Tensor,
    bias: Tensor,
    size: usize,
}

/// `[N, C, H, W]` → `[N, (H/k)·(W/k), C·k·k]`: the k×k blocks row-major, each laid out in
/// (channel, row, column) order, as a `Conv2d` kernel `[out, C, k, k]` flattens.
fn patchify(x: &Tensor, k: usize) -> Result<Tensor> {
    let (n, c, h, w) = x.dims4()?;
    let (gh, gw) = (h / k, w / k);
    x.reshape((n, c, gh, k, gw, k))?
        .permute((0, 2, 4, 1, 3, 5))?
        .contiguous()?
        .reshape((n, gh * gw, c * k * k))
}

impl Embeddings {
    fn new(cfg: &VisionConfig, vb: VarBuilder) -> Result<Self> {
        let (d, p) = (cfg.hidden_size, cfg.patch_size);
        let (stem, c_in, k) = match cfg.stem_patch {
            Some(q) => {
                let sv = vb.pp("patch_stem");
                let weight = sv.get_with_hints((d, 3, q, q), "weight", fan_in_init(3 * q * q))?;
                let stem = Stem {
                    weight: weight.reshape((d, 3 * q * q))?,
                    bias: sv.get_with_hints(d, "bias", Init::Const(0.0))?,
                    size: q,
                };
                (Some(stem), d, p / q)
            }
            None => (None, 3, p),
        };
        let pe = vb.pp("patch_embedding");
        let weight = pe.get_with_hints((d, c_in, k, k), "weight", fan_in_init(c_in * k * k))?;
        let patch_bias = pe.get_with_hints(d, "bias", Init::Const(0.0))?;
        // SigLIP's own init, N(0, 1/d): at the scale of the patch embeddings (fan-in init), so
        // a fresh model can tell patches apart by position from the first step. At 0.02 the
        // position signal is ~3 % of a token and where an object is must be learned from scratch.
        let position = vb.pp("position_embedding").get_with_hints(
            (cfg.patches_per_image(), d),
            "weight",
            Init::Randn {
                mean: 0.0,
                stdev: 1.0 / (d as f64).sqrt(),
            },
        )?;
        Ok(Embeddings {
            stem,
            patch_weight: weight.reshape((d, c_in * k * k))?,
            patch_bias,
            position,
            patch_size: p,
            image_size: cfg.image_size,
        })
    }

    /// `[N, 3, H, W]` → what the patch convolution reads, `[N, patches, c_in·k·k]`: the pixels
    /// of each patch, or with a stem the GELU'd stem features of each patch's sub-patches.
    fn patch_inputs(&self, pixels: &Tensor) -> Result<Tensor> {
        let Some(stem) = &self.stem else {
            return patchify(pixels, self.patch_size);
        };
        let (n, _, h, w) = pixels.dims4()?;
        let q = stem.size;
        let features = gelu_tanh(
            &Linear::from_tensors(stem.weight.clone(), Some(stem.bias.clone()))
                .forward(&patchify(pixels, q)?)?,
        )?;
        // [N, (H/q)·(W/q), d] → the feature map [N, d, H/q, W/q] that the second convolution
        // strides over.
        let d = features.dim(2)?;
        let map = features
            .transpose(1, 2)?
            .contiguous()?
            .reshape((n, d, h / q, w / q))?;
        patchify(&map, self.patch_size / q)
    }

    fn forward(&self, pixels: &Tensor) -> Result<Tensor> {
        let (_, c, h, w) = pixels.dims4()?;
        if c != 3 || h != self.image_size || w != self.image_size {
            bail!(
                "vision input: expected pixels [N, 3, {s}, {s}] (vision.image_size {s}), found {:?}",
                pixels.dims(),
                s = self.image_size
            );
        }
        let patches = self.patch_inputs(pixels)?;
        let x = Linear::from_tensors(self.patch_weight.clone(), Some(self.patch_bias.clone()))
            .forward(&patches)?;
        add_trailing(&x, &self.position)
    }
}

#[derive(Debug, Clone)]
struct SelfAttention {
    q_proj: Linear,
    k_proj: Linear,
    v_proj: Linear,
    out_proj: Linear,
    heads: usize,
}

impl SelfAttention {
    fn new(cfg: &VisionConfig, vb: VarBuilder) -> Result<Self> {
        let d = cfg.hidden_size;
        Ok(SelfAttention {
            q_proj: Linear::new(d, d, true, vb.pp("q_proj"))?,
            k_proj: Linear::new(d, d, true, vb.pp("k_proj"))?,
            v_proj: Linear::new(d, d, true, vb.pp("v_proj"))?,
            out_proj: Linear::new(d, d, true, vb.pp("out_proj"))?,
            heads: cfg.num_heads,
        })
    }
}

impl Module for SelfAttention {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let q = split_heads(&self.q_proj.forward(x)?, self.heads)?;
        let k = split_heads(&self.k_proj.forward(x)?, self.heads)?;
        let v = split_heads(&self.v_proj.forward(x)?, self.heads)?;
        // Every patch sees every patch: no mask.
        self.out_proj
            .forward(&merge_heads(&attention(&q, &k, &v, None)?)?)
    }
}

#[derive(Debug, Clone)]
struct Mlp {
    fc1: Linear,
    fc2: Linear,
}

impl Module for Mlp {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.fc2.forward(&gelu_tanh(&self.fc1.forward(x)?)?)
    }
}

#[derive(Debug, Clone)]
struct EncoderLayer {
    layer_norm1: LayerNorm,
    self_attn: SelfAttention,
    layer_norm2: LayerNorm,
    mlp: Mlp,
}

impl EncoderLayer {
    fn new(cfg: &VisionConfig, vb: VarBuilder) -> Result<Self> {
        let (d, eps) = (cfg.hidden_size, cfg.layer_norm_eps);
        Ok(EncoderLayer {
            layer_norm1: LayerNorm::new(d, eps, true, vb.pp("layer_norm1"))?,
            self_attn: SelfAttention::new(cfg, vb.pp("self_attn"))?,
            layer_norm2: LayerNorm::new(d, eps, true, vb.pp("layer_norm2"))?,
            mlp: Mlp {
                fc1: Linear::new(d, cfg.intermediate_size, true, vb.pp("mlp").pp("fc1"))?,
                fc2: Linear::new(cfg.intermediate_size, d, true, vb.pp("mlp").pp("fc2"))?,
            },
        })
    }
}

impl Module for EncoderLayer {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let x = (x + self.self_attn.forward(&self.layer_norm1.forward(x)?)?)?;
        &x + self.mlp.forward(&self.layer_norm2.forward(&x)?)?
    }
}

/// SigLIP's vision transformer; `forward` returns every patch token after `post_layernorm`
/// (GR00T feeds all of them, not a pooled vector, to the connector).
#[derive(Debug, Clone)]
pub struct VisionModel {
    embeddings: Embeddings,
    layers: Vec<EncoderLayer>,
    post_layernorm: LayerNorm,
    cfg: VisionConfig,
}

impl VisionModel {
    /// `vb` is at `backbone.eagle_model.vision_model.vision_model`.
    pub fn new(cfg: &VisionConfig, vb: VarBuilder) -> Result<Self> {
        if cfg.patch_size == 0 || !cfg.image_size.is_multiple_of(cfg.patch_size) {
            bail!(
                "vision.image_size {} must be a positive multiple of vision.patch_size {}",
                cfg.image_size,
                cfg.patch_size
            );
        }
        let side = cfg.image_size / cfg.patch_size;
        if cfg.token_merge == 0 || !side.is_multiple_of(cfg.token_merge) {
            bail!(
                "vision.token_merge {} must divide the patch grid's side {side}",
                cfg.token_merge
            );
        }
        if let Some(q) = cfg.stem_patch {
            if q == 0 || !cfg.patch_size.is_multiple_of(q) {
                bail!(
                    "vision.stem_patch {q} must be a positive divisor of vision.patch_size {}",
                    cfg.patch_size
                );
            }
        }
        if cfg.num_heads == 0 || !cfg.hidden_size.is_multiple_of(cfg.num_heads) {
            bail!(
                "vision.hidden_size {} must be divisible by vision.num_heads {}",
                cfg.hidden_size,
                cfg.num_heads
            );
        }
        let embeddings = Embeddings::new(cfg, vb.pp("embeddings"))?;
        let enc = vb.pp("encoder").pp("layers");
        let layers = (0..cfg.num_layers)
            .map(|i| EncoderLayer::new(cfg, enc.pp(i)))
            .collect::<Result<Vec<_>>>()?;
        let post_layernorm = LayerNorm::new(
            cfg.hidden_size,
            cfg.layer_norm_eps,
            true,
            vb.pp("post_layernorm"),
        )?;
        Ok(VisionModel {
            embeddings,
            layers,
            post_layernorm,
            cfg: cfg.clone(),
        })
    }

    /// Image tokens per view that leave the tower (after the token merge).
    pub fn num_patches(&self) -> usize {
        self.cfg.tokens_per_image()
    }

    /// `pixels` [N, 3, H, W] normalised to [-1, 1] → [N, tokens per view, r²·d_v].
    pub fn forward(&self, pixels: &Tensor) -> Result<Tensor> {
        let mut x = self.embeddings.forward(pixels)?;
        for layer in &self.layers {
            x = layer.forward(&x)?;
        }
        self.merge_tokens(&self.post_layernorm.forward(&x)?)
    }

    /// `[N, g·g, d]` → `[N, (g/r)², r²·d]`: merged token (i, j) is the concatenation of patch
    /// tokens (r·i + a, r·j + b) for a, then b, in 0..r. A reshape, so a fine grid costs the
    /// language model, the memory and the feature cache no more tokens.
    fn merge_tokens(&self, x: &Tensor) -> Result<Tensor> {
        let r = self.cfg.token_merge;
        if r == 1 {
            return Ok(x.clone());
        }
        let (n, _, d) = x.dims3()?;
        let g = self.cfg.image_size / self.cfg.patch_size;
        x.reshape((n, g / r, r, g / r, r, d))?
            .permute((0, 1, 3, 2, 4, 5))?
            .contiguous()?
            .reshape((n, (g / r) * (g / r), r * r * d))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::config::PolicyConfig;
    use crate::model::nn::max_abs_diff;
    use candle_core::{DType, Device, IndexOp};
    use candle_nn::VarMap;

    fn tiny_vision() -> Result<(VisionModel, VisionConfig)> {
        let cfg = PolicyConfig::tiny().vision;
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        Ok((VisionModel::new(&cfg, vb)?, cfg))
    }

    #[test]
    fn output_is_one_token_per_patch() -> Result<()> {
        let (model, cfg) = tiny_vision()?;
        let s = cfg.image_size;
        let pixels = Tensor::randn(0f32, 0.5, (3, 3, s, s), &Device::Cpu)?;
        let y = model.forward(&pixels)?;
        assert_eq!(y.dims(), &[3, cfg.patches_per_image(), cfg.hidden_size]);
        Ok(())
    }

    #[test]
    fn patchify_matches_a_strided_convolution() -> Result<()> {
        let dev = Device::Cpu;
        let (model, cfg) = tiny_vision()?;
        let (p, s, d) = (cfg.patch_size, cfg.image_size, cfg.hidden_size);
        let pixels = Tensor::randn(0f32, 1.0, (2, 3, s, s), &dev)?;
        let ours = model
            .embeddings
            .forward(&pixels)?
            .broadcast_sub(&model.embeddings.position)?;
        let kernel = model.embeddings.patch_weight.reshape((d, 3, p, p))?;
        let conv = pixels
            .conv2d(&kernel, 0, p, 1, 1)?
            .broadcast_add(&model.embeddings.patch_bias.reshape((1, d, 1, 1))?)?
            .flatten_from(2)?
            .transpose(1, 2)?;
        let diff = max_abs_diff(&ours, &conv)?;
        assert!(diff < 1e-4, "patchify differs from conv2d by {diff}");
        Ok(())
    }

    #[test]
    fn a_stem_is_a_convolution_a_gelu_and_a_strided_convolution() -> Result<()> {
        let dev = Device::Cpu;
        let mut cfg = PolicyConfig::tiny().vision;
        cfg.patch_size = 8;
        cfg.stem_patch = Some(2);
        let varmap = VarMap::new();
        let model = VisionModel::new(&cfg, VarBuilder::from_varmap(&varmap, DType::F32, &dev))?;
        let (s, d, q) = (cfg.image_size, cfg.hidden_size, 2);
        let pixels = Tensor::randn(0f32, 1.0, (2, 3, s, s), &dev)?;
        let ours = model
            .embeddings
            .forward(&pixels)?
            .broadcast_sub(&model.embeddings.position)?;
        let stem = model.embeddings.stem.as_ref().expect("a stem");
        let first = pixels
            .conv2d(&stem.weight.reshape((d, 3, q, q))?, 0, q, 1, 1)?
            .broadcast_add(&stem.bias.reshape((1, d, 1, 1))?)?;
        let kernel = model.embeddings.patch_weight.reshape((d, d, 4, 4))?;
        let conv = gelu_tanh(&first)?
            .conv2d(&kernel, 0, 4, 1, 1)?
            .broadcast_add(&model.embeddings.patch_bias.reshape((1, d, 1, 1))?)?
            .flatten_from(2)?
            .transpose(1, 2)?;
        assert_eq!(ours.dims(), &[2, 64, d]);
        let diff = max_abs_diff(&ours, &conv)?;
        assert!(
            diff < 1e-4,
            "the stem differs from conv2d → GELU → conv2d by {diff}"
        );
        Ok(())
    }

    #[test]
    fn a_stem_that_does_not_divide_the_patch_is_refused() {
        let mut cfg = PolicyConfig::tiny().vision;
        cfg.stem_patch = Some(3);
        let varmap = VarMap::new();
        let err = VisionModel::new(
            &cfg,
            VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu),
        )
        .unwrap_err();
        assert!(err.to_string().contains("stem_patch 3"), "{err}");
    }

    #[test]
    fn token_merge_concatenates_each_block_of_neighbouring_patches() -> Result<()> {
        let mut cfg = PolicyConfig::tiny().vision;
        cfg.patch_size = 8;
        cfg.token_merge = 2;
        let varmap = VarMap::new();
        let model = VisionModel::new(
            &cfg,
            VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu),
        )?;
        let d = cfg.hidden_size;
        // 8×8 patch tokens whose every entry names its patch: value = 100·row + column.
        let grid: Vec<f32> = (0..64)
            .flat_map(|p| std::iter::repeat_n((100 * (p / 8) + p % 8) as f32, d))
            .collect();
        let merged = model.merge_tokens(&Tensor::from_vec(grid, (1, 64, d), &Device::Cpu)?)?;
        assert_eq!(merged.dims(), &[1, 16, 4 * d]);
        assert_eq!(model.num_patches(), 16);
        // Merged token (1, 2) holds patches (2, 4), (2, 5), (3, 4), (3, 5), in that order.
        let token = merged.i((0, 4 + 2))?.to_vec1::<f32>()?;
        let firsts: Vec<f32> = (0..4).map(|k| token[k * d]).collect();
        assert_eq!(firsts, vec![204.0, 205.0, 304.0, 305.0]);
        Ok(())
    }

    #[test]
    fn a_token_merge_that_does_not_divide_the_grid_is_refused() {
        let mut cfg = PolicyConfig::tiny().vision;
        cfg.token_merge = 3;
        let varmap = VarMap::new();
        let err = VisionModel::new(
            &cfg,
            VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu),
        )
        .unwrap_err();
        assert!(err.to_string().contains("token_merge 3"), "{err}");
    }

    #[test]
    fn wrong_image_size_names_the_expected_shape() -> Result<()> {
        let (model, _) = tiny_vision()?;
        let err = model
            .forward(&Tensor::zeros((1, 3, 32, 32), DType::F32, &Device::Cpu)?)
            .unwrap_err();
        assert!(err.to_string().contains("[N, 3, 64, 64]"), "{err}");
        Ok(())
    }

    #[test]
    fn views_are_independent() -> Result<()> {
        let (model, cfg) = tiny_vision()?;
        let s = cfg.image_size;
        let a = Tensor::randn(0f32, 0.5, (1, 3, s, s), &Device::Cpu)?;
        let b = Tensor::randn(0f32, 0.5, (1, 3, s, s), &Device::Cpu)?;
        let both = model.forward(&Tensor::cat(&[&a, &b], 0)?)?;
        let alone = model.forward(&a)?;
        let diff = (both.i(0..1)? - alone)?
            .abs()?
            .flatten_all()?
            .max(0)?
            .to_scalar::<f32>()?;
        assert!(diff < 1e-5);
        Ok(())
    }
}
