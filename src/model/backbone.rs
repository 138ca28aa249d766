//! The vision-language backbone with HAMLET's moment tokens: camera views + instruction tokens
//! (+ n_m learned moment tokens) → one causal-LM feature sequence.
//!
//! Sequence layout, the contract every other part relies on:
//! `[view 0 patches (P), view 1 patches (P), …, text tokens (L), moment tokens (n_m)]`.
//! The moment tokens come last, so under the causal mask they see every image and text token
//! and nothing sees them: their output rows are m'_t, and the prefix rows are the same whether or
//! not moment tokens are appended. Weight names follow GR00T N1.5's Eagle backbone
//! (`backbone.eagle_model.{vision_model.vision_model, mlp1.0, language_model.model}`), plus
//! HAMLET's `backbone.moment_tokens`.

use candle_core::{bail, DType, Module, Result, Tensor};
use candle_nn::{Init, VarBuilder};

use super::config::PolicyConfig;
use super::language::LanguageModel;
use super::nn::Linear;
use super::vision::VisionModel;

/// Standard deviation of the moment tokens' init, 0.02·N(0, 1) as in the authors' code.
pub const MOMENT_TOKEN_INIT_STD: f64 = 0.02;

#[derive(Debug, Clone)]
pub struct Backbone {
    vision: VisionModel,
    /// Linear(r²·d_v → d) from the tower's (merged) token width to language width (`mlp1.0`).
    connector: Linear,
    language: LanguageModel,
    /// [n_m, d].
    moment_tokens: Tensor,
    image_size: usize,
}

impl Backbone {
    /// `vb` is at the checkpoint root; every name is looked up under `backbone.`.
    pub fn new(cfg: &PolicyConfig, vb: VarBuilder) -> Result<Self> {
        let bb = vb.pp("backbone");
        let eagle = bb.pp("eagle_model");
        let vision = VisionModel::new(&cfg.vision, eagle.pp("vision_model").pp("vision_model"))?;
        let connector = Linear::new(
            cfg.vision.merged_width(),
            cfg.language.hidden_size,
            true,
            eagle.pp("mlp1").pp("0"),
        )?;
        let language = LanguageModel::new(&cfg.language, eagle.pp("language_model").pp("model"))?;
        let moment_tokens = bb.get_with_hints(
            (cfg.hamlet.moment_tokens, cfg.language.hidden_size),
            "moment_tokens",
            Init::Randn {
                mean: 0.0,
                stdev: MOMENT_TOKEN_INIT_STD,
            },
        )?;
        Ok(Backbone {
            vision,
            connector,
            language,
            moment_tokens,
            image_size: cfg.vision.image_size,
        })
    }

    /// The learned moment tokens [n_m, d] (trainable in the TCL stage).
    pub fn moment_tokens(&self) -> &Tensor {
        &self.moment_tokens
    }

    pub fn num_moment_tokens(&self) -> usize {
        self.moment_tokens.dims().first().copied().unwrap_or(0)
    }

    /// Image tokens that `views` camera views contribute to the sequence (V·P).
    pub fn num_image_tokens(&self, views: usize) -> usize {
        views * self.vision.num_patches()
    }

    /// Element type the backbone computes in (that of its parameters).
    pub fn dtype(&self) -> DType {
        self.moment_tokens.dtype()
    }

    pub fn vision(&self) -> &VisionModel {
        &self.vision
    }

    pub fn language(&self) -> &LanguageModel {
        &self.language
    }

    /// Image tokens after the connector: images [B, V, H, W, 3] in 0..1 → [B, V·P, d].
    ///
    /// Pixels are normalised here as SigLIP expects, `(x − 0.5) / 0.5`, so callers pass the
    /// output of preprocessing unchanged.
    pub fn image_tokens(&self, images: &Tensor) -> Result<Tensor> {
        let (b, v, h, w, c) = match images.dims() {
            &[b, v, h, w, c] => (b, v, h, w, c),
            other => bail!("backbone images: expected [B, V, H, W, 3], found {other:?}"),
        };
        let s = self.image_size;
        if c != 3 || h != s || w != s {
            bail!(
                "backbone images: expected [B, V, {s}, {s}, 3] (vision.image_size {s}), found {:?}",
                images.dims()
            );
        }
        if !images.dtype().is_float() {
            bail!(
                "backbone images: expected float pixels in 0..1, found dtype {:?}",
                images.dtype()
            );
        }
        let dtype = self.moment_tokens.dtype();
        let pixels = images
            .to_dtype(dtype)?
            .reshape((b * v, h, w, c))?
            .permute((0, 3, 1, 2))?
            .contiguous()?
            .affine(2.0, -1.0)?;
        let feats = self.connector.forward(&self.vision.forward(&pixels)?)?;
        let (_, p, d) = feats.dims3()?;
        feats.reshape((b, v * p, d))
    }

    /// images [B, V, H, W, 3] (0..1, any V ≥ 1: the multi-frame baseline passes T·cameras views),
    /// tokens [B, L] (u32 or i64) → LM output [B, V·P + L (+ n_m), d].
    pub fn forward(
        &self,
        images: &Tensor,
        tokens: &Tensor,
        with_moment_tokens: bool,
    ) -> Result<Tensor> {
        let b = images.dims().first().copied().unwrap_or(0);
        let (tb, _) = tokens.dims2()?;
        if tb != b {
            bail!("backbone: images have batch {b} but tokens have batch {tb}");
        }
        let image = self.image_tokens(images)?;
        let text = self.language.embed(tokens)?.to_dtype(image.dtype())?;
        let mut parts = vec![image, text];
        if with_moment_tokens {
            let (n_m, d) = self.moment_tokens.dims2()?;
            parts.push(
                self.moment_tokens
                    .unsqueeze(0)?
                    .expand((b, n_m, d))?
                    .to_dtype(parts[0].dtype())?,
            );
        }
        let seq = Tensor::cat(&parts, 1)?;
        self.language.forward_embeds(&seq)
    }

    /// The instruction on its own, for an instruction-conditioned action head
    /// (`action_head.instruction_conditioning`): the mean of its token embeddings (the language
    /// model's input, before any image is mixed in), scaled to unit RMS so that its size does
    /// not depend on how far training has grown the embeddings. tokens [B, L] → [B, d].
    pub fn instruction_summary(&self, tokens: &Tensor) -> Result<Tensor> {
        let (_, l) = tokens.dims2()?;
        if l == 0 {
            bail!("instruction summary: the instruction has no tokens");
        }
        let mean = self.language.embed(tokens)?.mean(1)?;
        let rms = (mean.sqr()?.mean_keepdim(1)? + 1e-6)?.sqrt()?;
        mean.broadcast_div(&rms)
    }

    /// Splits a [`Backbone::forward`] output (with moment tokens) into the prefix
    /// [B, S − n_m, d] and the moment outputs m'_t [B, n_m, d].
    pub fn split_moments(&self, features: &Tensor) -> Result<(Tensor, Tensor)> {
        let (_, s, _) = features.dims3()?;
        let n_m = self.num_moment_tokens();
        if s < n_m {
            bail!("backbone features: {s} rows cannot hold {n_m} moment tokens");
        }
        Ok((
            features.narrow(1, 0, s - n_m)?,
            features.narrow(1, s - n_m, n_m)?,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::nn::max_abs_diff;
    use candle_core::{Device, IndexOp};
    use candle_nn::VarMap;

    fn tiny() -> Result<(Backbone, PolicyConfig, VarMap)> {
        let cfg = PolicyConfig::tiny();
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        Ok((Backbone::new(&cfg, vb)?, cfg, varmap))
    }

    fn images(b: usize, v: usize, seed_shift: f64) -> Result<Tensor> {
        (Tensor::rand(0f32, 1.0, (b, v, 64, 64, 3), &Device::Cpu)? * (1.0 - seed_shift))?
            + seed_shift / 2.0
    }

    #[test]
    fn the_instruction_summary_is_the_mean_embedding_at_unit_rms() -> Result<()> {
        let (bb, _, _) = tiny()?;
        let dev = Device::Cpu;
        let tokens = Tensor::new(&[[2u32, 3, 5], [2, 3, 6]], &dev)?;
        let summary = bb.instruction_summary(&tokens)?;
        assert_eq!(summary.dims(), &[2, bb.language().hidden_size()]);
        let rms: Vec<f32> = summary.sqr()?.mean(1)?.sqrt()?.to_vec1()?;
        // Unit RMS up to the 1e-6 floor, which against the tiny init's mean square (~1e-4: a
        // mean of three N(0, 0.02²) rows) takes off ~0.4 %.
        assert!(rms.iter().all(|r| (r - 1.0).abs() < 1e-2), "{rms:?}");
        // The mean: the order of the words does not matter, a different word does.
        let reordered = bb.instruction_summary(&Tensor::new(&[[5u32, 2, 3]], &dev)?)?;
        assert!(max_abs_diff(&reordered, &summary.i(0..1)?)? < 1e-5);
        assert!(max_abs_diff(&summary.i(0..1)?, &summary.i(1..2)?)? > 1e-2);
        let empty = Tensor::zeros((1, 0), DType::U32, &dev)?;
        let err = bb.instruction_summary(&empty).unwrap_err().to_string();
        assert!(err.contains("has no tokens"), "{err}");
        Ok(())
    }

    #[test]
    fn weight_names_follow_the_checkpoint_layout() -> Result<()> {
        let (_, cfg, varmap) = tiny()?;
        let data = varmap
            .data()
            .lock()
            .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        for name in [
            "backbone.moment_tokens",
            "backbone.eagle_model.mlp1.0.weight",
            "backbone.eagle_model.mlp1.0.bias",
            "backbone.eagle_model.vision_model.vision_model.embeddings.patch_embedding.weight",
            "backbone.eagle_model.vision_model.vision_model.embeddings.position_embedding.weight",
            "backbone.eagle_model.vision_model.vision_model.encoder.layers.1.self_attn.out_proj.bias",
            "backbone.eagle_model.vision_model.vision_model.post_layernorm.weight",
            "backbone.eagle_model.language_model.model.embed_tokens.weight",
            "backbone.eagle_model.language_model.model.layers.1.self_attn.k_norm.weight",
            "backbone.eagle_model.language_model.model.layers.0.mlp.gate_proj.weight",
            "backbone.eagle_model.language_model.model.norm.weight",
        ] {
            assert!(data.contains_key(name), "missing {name}");
        }
        let mt = &data["backbone.moment_tokens"];
        assert_eq!(
            mt.dims(),
            &[cfg.hamlet.moment_tokens, cfg.language.hidden_size]
        );
        // vision: 3 embedding tensors, 16 per layer, post-LN 2; connector 2;
        // LM: embed 1, 11 per layer, final norm 1; moment tokens 1.
        let expected =
            3 + 16 * cfg.vision.num_layers + 2 + 2 + 1 + 11 * cfg.language.num_layers + 1 + 1;
        assert_eq!(
            data.len(),
            expected,
            "{:?}",
            data.keys().collect::<Vec<_>>()
        );
        Ok(())
    }

    #[test]
    fn output_shape_counts_views_text_and_moments() -> Result<()> {
        let (bb, cfg, _) = tiny()?;
        let tokens = Tensor::new(&[[2u32, 3, 4], [5, 6, 7]], &Device::Cpu)?;
        let p = cfg.vision.tokens_per_image();
        let y = bb.forward(&images(2, 2, 0.0)?, &tokens, true)?;
        assert_eq!(y.dims(), &[2, 2 * p + 3 + 4, 128]);
        let y = bb.forward(&images(2, 8, 0.0)?, &tokens.to_dtype(DType::I64)?, false)?;
        assert_eq!(y.dims(), &[2, 8 * p + 3, 128]);
        assert_eq!(bb.num_image_tokens(2), 2 * p);
        Ok(())
    }

    #[test]
    fn moment_tokens_do_not_change_the_prefix() -> Result<()> {
        let (bb, _, _) = tiny()?;
        let (img, tokens) = (
            images(1, 2, 0.0)?,
            Tensor::new(&[[2u32, 3, 4]], &Device::Cpu)?,
        );
        let with = bb.forward(&img, &tokens, true)?;
        let without = bb.forward(&img, &tokens, false)?;
        let (prefix, moments) = bb.split_moments(&with)?;
        assert!(max_abs_diff(&prefix, &without)? < 1e-5);
        assert_eq!(moments.dims(), &[1, 4, 128]);
        Ok(())
    }

    #[test]
    fn changing_the_image_changes_the_moment_rows_but_a_later_token_not_the_image_rows(
    ) -> Result<()> {
        let (bb, _, _) = tiny()?;
        let tokens = Tensor::new(&[[2u32, 3, 4]], &Device::Cpu)?;
        let (a, b) = (images(1, 2, 0.0)?, images(1, 2, 0.5)?);
        let (_, ma) = bb.split_moments(&bb.forward(&a, &tokens, true)?)?;
        let (_, mb) = bb.split_moments(&bb.forward(&b, &tokens, true)?)?;
        assert!(max_abs_diff(&ma, &mb)? > 1e-4);

        let other = Tensor::new(&[[2u32, 3, 9]], &Device::Cpu)?;
        let ya = bb.forward(&a, &tokens, true)?;
        let yb = bb.forward(&a, &other, true)?;
        let n = bb.num_image_tokens(2) + 2;
        assert!(max_abs_diff(&ya.i((.., 0..n, ..))?, &yb.i((.., 0..n, ..))?)? < 1e-5);
        assert!(max_abs_diff(&ya.i((.., n.., ..))?, &yb.i((.., n.., ..))?)? > 1e-4);
        Ok(())
    }

    #[test]
    fn gradients_reach_moment_tokens_vision_and_embeddings() -> Result<()> {
        let (bb, _, varmap) = tiny()?;
        let tokens = Tensor::new(&[[2u32, 3, 4]], &Device::Cpu)?;
        let y = bb.forward(&images(1, 2, 0.0)?, &tokens, true)?;
        let (_, moments) = bb.split_moments(&y)?;
        let grads = moments.sqr()?.mean_all()?.backward()?;
        let data = varmap
            .data()
            .lock()
            .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        for name in [
            "backbone.moment_tokens",
            "backbone.eagle_model.vision_model.vision_model.embeddings.patch_embedding.weight",
            "backbone.eagle_model.language_model.model.embed_tokens.weight",
            "backbone.eagle_model.language_model.model.layers.0.self_attn.q_norm.weight",
        ] {
            let var = data
                .get(name)
                .ok_or_else(|| candle_core::Error::Msg(format!("no var {name}")))?;
            let g = grads
                .get(var.as_tensor())
                .ok_or_else(|| candle_core::Error::Msg(format!("no grad for {name}")))?;
            let norm = g.sqr()?.sum_all()?.to_scalar::<f32>()?;
            assert!(
                norm > 0.0 && norm.is_finite(),
                "{name}: gradient norm {norm}"
            );
        }
        Ok(())
    }

    /// Runs the independent NumPy reference (`tests/fixtures/reference/backbone.py`) on a small
    /// configuration with grouped-query attention and compares outputs. Skipped, with a note,
    /// where python3 with numpy and safetensors is not available; the golden-fixture parity test
    /// covers the same ground from committed files.
    #[test]
    fn matches_the_numpy_reference() -> Result<()> {
        check_against_the_numpy_reference(small_vision())
    }

    /// The hMLP stem (`vision.stem_patch`) with a token merge, as a finer tower would use them.
    #[test]
    fn a_tower_with_a_stem_matches_the_numpy_reference() -> Result<()> {
        let mut vision = small_vision();
        vision.patch_size = 4;
        vision.stem_patch = Some(2);
        vision.token_merge = 2;
        check_against_the_numpy_reference(vision)
    }

    fn small_vision() -> crate::model::config::VisionConfig {
        crate::model::config::VisionConfig {
            image_size: 16,
            patch_size: 4,
            hidden_size: 24,
            num_layers: 2,
            num_heads: 3,
            intermediate_size: 40,
            layer_norm_eps: 1e-6,
            token_merge: 1,
            stem_patch: None,
        }
    }

    fn check_against_the_numpy_reference(vision: crate::model::config::VisionConfig) -> Result<()> {
        let mut cfg = PolicyConfig::tiny();
        cfg.vision = vision;
        cfg.language.vocab_size = 12;
        cfg.language.hidden_size = 32;
        cfg.language.num_heads = 4;
        cfg.language.num_kv_heads = 2;
        cfg.language.head_dim = 6;
        cfg.language.intermediate_size = 44;
        cfg.hamlet.moment_tokens = 3;
        let err = |e: std::io::Error| candle_core::Error::Msg(e.to_string());
        let dir = tempfile::tempdir().map_err(err)?;
        let cfg_path = dir.path().join("config.json");
        let out_path = dir.path().join("out.safetensors");
        let json =
            serde_json::to_string(&cfg).map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        std::fs::write(&cfg_path, json).map_err(err)?;
        let reference = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/reference");
        let script = r#"
import json, sys
import numpy as np
from safetensors.numpy import save_file
sys.path.insert(0, sys.argv[1])
import backbone
cfg = json.load(open(sys.argv[2]))
rng = np.random.default_rng(7)
w = backbone.init_weights(cfg, rng)
s = cfg["vision"]["image_size"]
images = rng.uniform(0, 1, (2, 3, s, s, 3)).astype(np.float32)
tokens = rng.integers(0, cfg["language"]["vocab_size"], (2, 5)).astype(np.int64)
w["test.images"] = images
w["test.tokens"] = tokens
w["test.output"] = backbone.forward(w, cfg, images, tokens)
save_file({k: np.ascontiguousarray(v) for k, v in w.items()}, sys.argv[3])
"#;
        let status = std::process::Command::new("python3")
            .args(["-c", script, reference])
            .arg(&cfg_path)
            .arg(&out_path)
            .status();
        match status {
            Ok(s) if s.success() => {}
            // `tests/run-all.sh` sets HAMLET_REQUIRE_PYTHON=1: there a missing reference is a
            // failure, never a silent skip.
            other if std::env::var_os("HAMLET_REQUIRE_PYTHON").is_some() => {
                panic!("python3 with numpy and safetensors could not run the reference ({other:?}); HAMLET_REQUIRE_PYTHON is set")
            }
            other => {
                eprintln!("skipping: python3 with numpy and safetensors could not run the reference ({other:?})");
                return Ok(());
            }
        }
        let tensors = candle_core::safetensors::load(&out_path, &Device::Cpu)?;
        let get = |name: &str| {
            tensors
                .get(name)
                .cloned()
                .ok_or_else(|| candle_core::Error::Msg(format!("reference lacks {name}")))
        };
        let (images, tokens, expected) = (
            get("test.images")?,
            get("test.tokens")?,
            get("test.output")?,
        );
        let vb = VarBuilder::from_tensors(tensors.clone(), DType::F32, &Device::Cpu);
        let bb = Backbone::new(&cfg, vb)?;
        let ours = bb.forward(&images, &tokens, true)?;
        assert_eq!(ours.dims(), expected.dims());
        let diff = max_abs_diff(&ours, &expected)?;
        eprintln!("backbone vs NumPy reference: max abs diff {diff}");
        assert!(
            diff < 2e-4,
            "backbone differs from the NumPy reference by {diff}"
        );
        Ok(())
    }

    #[test]
    fn bad_inputs_name_the_expected_shape() -> Result<()> {
        let (bb, _, _) = tiny()?;
        let tokens = Tensor::new(&[[2u32]], &Device::Cpu)?;
        let wrong = Tensor::zeros((1, 2, 32, 32, 3), DType::F32, &Device::Cpu)?;
        let err = bb.forward(&wrong, &tokens, true).unwrap_err().to_string();
        assert!(err.contains("[B, V, 64, 64, 3]"), "{err}");
        let bytes = Tensor::zeros((1, 2, 64, 64, 3), DType::U8, &Device::Cpu)?;
        let err = bb.forward(&bytes, &tokens, true).unwrap_err().to_string();
        assert!(err.contains("float pixels"), "{err}");
        let err = bb
            .forward(&images(2, 1, 0.0)?, &tokens, true)
            .unwrap_err()
            .to_string();
        assert!(err.contains("batch"), "{err}");
        Ok(())
    }
}
