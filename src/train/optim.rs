//! The optimizer and learning-rate schedule of every training stage: AdamW as GR00T N1.5
//! fine-tunes (β = (0.95, 0.999), ε = 1e-8, weight decay 1e-5, lr 1e-4), a 5 % linear warm-up
//! then cosine decay to zero, and global-norm gradient clipping (the Hugging Face Trainer's
//! `max_grad_norm`, which GR00T's training script inherits).
//!
//! Written here rather than taken from `candle_nn::AdamW` because `--resume` must continue
//! bit-for-bit: the moments m, v and the step count are saved to and loaded from
//! `optimizer.safetensors`, which candle-nn's optimizer does not expose.

use std::collections::HashMap;
use std::path::Path;

use candle_core::backprop::GradStore;
use candle_core::{DType, Device, Tensor, Var};

#[derive(Debug, thiserror::Error)]
pub enum OptimError {
    #[error(transparent)]
    Tensor(#[from] candle_core::Error),
    #[error("{path}: {message}")]
    State { path: String, message: String },
}

/// AdamW hyper-parameters (the learning rate comes from the schedule at each step).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdamWConfig {
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    pub weight_decay: f64,
}

impl Default for AdamWConfig {
    /// GR00T N1.5's fine-tuning optimizer.
    fn default() -> Self {
        AdamWConfig {
            beta1: 0.95,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 1e-5,
        }
    }
}

/// One trainable tensor and its Adam moments.
struct Slot {
    name: String,
    var: Var,
    m: Tensor,
    v: Tensor,
    /// Biases and norm gains (rank ≤ 1) are not decayed, as the Hugging Face Trainer does:
    /// pulling a LayerNorm gain towards zero is not regularisation.
    decay: bool,
}

/// Decoupled-weight-decay Adam (Loshchilov & Hutter; PyTorch's `AdamW` update order):
/// θ ← θ·(1 − lr·λ); m ← β₁m + (1−β₁)g; v ← β₂v + (1−β₂)g²;
/// θ ← θ − lr · (m / (1−β₁ᵗ)) / (√(v / (1−β₂ᵗ)) + ε).
pub struct AdamW {
    cfg: AdamWConfig,
    slots: Vec<Slot>,
    step: u64,
}

impl AdamW {
    /// `vars` in a fixed order (by name): the order the gradient norm is summed in, so that
    /// clipping is reproducible.
    pub fn new(vars: Vec<(String, Var)>, cfg: AdamWConfig) -> Result<Self, OptimError> {
        let slots = vars
            .into_iter()
            .map(|(name, var)| {
                let t = var.as_tensor();
                let decay = t.rank() > 1;
                Ok(Slot {
                    m: t.zeros_like()?,
                    v: t.zeros_like()?,
                    name,
                    var,
                    decay,
                })
            })
            .collect::<Result<_, OptimError>>()?;
        Ok(AdamW {
            cfg,
            slots,
            step: 0,
        })
    }

    /// Updates taken so far.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    pub fn config(&self) -> &AdamWConfig {
        &self.cfg
    }

    /// Number of trainable values.
    pub fn parameter_count(&self) -> usize {
        self.slots
            .iter()
            .map(|s| s.var.as_tensor().elem_count())
            .sum()
    }

    /// L2 norm of all gradients together (parameters without a gradient count as zero).
    pub fn grad_norm(&self, grads: &GradStore) -> Result<f64, OptimError> {
        let mut sum = 0f64;
        for slot in &self.slots {
            if let Some(g) = grads.get(slot.var.as_tensor()) {
                sum += g
                    .to_dtype(DType::F32)?
                    .sqr()?
                    .sum_all()?
                    .to_scalar::<f32>()? as f64;
            }
        }
        Ok(sum.sqrt())
    }

    /// One update at learning rate `lr`, gradients scaled by `grad_scale` first (clipping).
    /// A parameter without a gradient (not reached by this step's loss) is left untouched,
    /// weight decay included, as PyTorch skips parameters whose `.grad` is `None`.
    pub fn step(&mut self, grads: &GradStore, lr: f64, grad_scale: f64) -> Result<(), OptimError> {
        self.step += 1;
        let AdamWConfig {
            beta1,
            beta2,
            eps,
            weight_decay,
        } = self.cfg;
        let t = self.step as i32;
        let bc1 = 1.0 - beta1.powi(t);
        let bc2 = 1.0 - beta2.powi(t);
        for slot in &mut self.slots {
            let Some(g) = grads.get(slot.var.as_tensor()) else {
                continue;
            };
            let g = g.detach();
            let g = if grad_scale != 1.0 {
                (g * grad_scale)?
            } else {
                g
            };
            let m = ((&slot.m * beta1)? + (&g * (1.0 - beta1))?)?;
            let v = ((&slot.v * beta2)? + (g.sqr()? * (1.0 - beta2))?)?;
            let theta = slot.var.as_tensor().detach();
            let theta = if slot.decay && weight_decay != 0.0 {
                (theta * (1.0 - lr * weight_decay))?
            } else {
                theta
            };
            let denom = ((&v * (1.0 / bc2))?.sqrt()? + eps)?;
            let update = ((&m / denom)? * (lr / bc1))?;
            slot.var.set(&(theta - update)?)?;
            slot.m = m;
            slot.v = v;
        }
        Ok(())
    }

    /// Writes `m.<name>`, `v.<name>` and the step count (`step`, i64 [1]) to a safetensors file.
    pub fn save(&self, path: &Path) -> Result<(), OptimError> {
        let mut tensors: HashMap<String, Tensor> = HashMap::with_capacity(2 * self.slots.len() + 1);
        for slot in &self.slots {
            tensors.insert(format!("m.{}", slot.name), slot.m.clone());
            tensors.insert(format!("v.{}", slot.name), slot.v.clone());
        }
        tensors.insert(
            STEP_KEY.into(),
            Tensor::new(&[self.step as i64], &Device::Cpu)?,
        );
        candle_core::safetensors::save(&tensors, path).map_err(|e| OptimError::State {
            path: path.display().to_string(),
            message: format!("cannot write the optimizer state: {e}"),
        })
    }

    /// Restores a state written by [`AdamW::save`] for the same parameters; a missing or
    /// mis-shaped moment is an error naming the parameter.
    pub fn load(&mut self, path: &Path) -> Result<(), OptimError> {
        let bad = |message: String| OptimError::State {
            path: path.display().to_string(),
            message,
        };
        let tensors = candle_core::safetensors::load(path, &Device::Cpu).map_err(|e| {
            bad(format!(
                "cannot read the optimizer state (safetensors): {e}"
            ))
        })?;
        let step = tensors
            .get(STEP_KEY)
            .ok_or_else(|| bad(format!("missing tensor `{STEP_KEY}` (the update count)")))?
            .to_dtype(DType::I64)?
            .to_vec1::<i64>()?;
        let step = match step.as_slice() {
            [s] if *s >= 0 => *s as u64,
            other => {
                return Err(bad(format!(
                    "tensor `{STEP_KEY}` holds {other:?}; expected one non-negative count"
                )))
            }
        };
        for slot in &mut self.slots {
            let shape = slot.var.as_tensor().dims().to_vec();
            for (key, dst) in [
                (format!("m.{}", slot.name), &mut slot.m),
                (format!("v.{}", slot.name), &mut slot.v),
            ] {
                let t = tensors.get(&key).ok_or_else(|| {
                    bad(format!("missing tensor `{key}`: the state was saved for other trainable parameters"))
                })?;
                if t.dims() != shape.as_slice() {
                    return Err(bad(format!(
                        "tensor `{key}` has shape {:?}; the parameter has {:?}",
                        t.dims(),
                        shape
                    )));
                }
                *dst = t.to_dtype(DType::F32)?;
            }
        }
        self.step = step;
        Ok(())
    }
}

const STEP_KEY: &str = "step";

/// Linear warm-up over the first `warmup` steps, then cosine decay to zero at `total`
/// (Hugging Face's `get_cosine_schedule_with_warmup`, which GR00T uses with warm-up ratio 0.05).
///
/// Step `s` (0-based) trains at `lr · (s + 1) / warmup` during warm-up — one step later than
/// Hugging Face's schedule, whose first update has learning rate 0 and is wasted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LrSchedule {
    pub base: f64,
    pub warmup: u64,
    pub total: u64,
}

impl LrSchedule {
    /// `warmup_fraction` of `total`, rounded up (at least one step when the fraction is > 0).
    pub fn new(base: f64, warmup_fraction: f64, total: u64) -> Self {
        let warmup = (warmup_fraction.max(0.0) * total as f64).ceil() as u64;
        LrSchedule {
            base,
            warmup: warmup.min(total),
            total,
        }
    }

    pub fn at(&self, step: u64) -> f64 {
        if step < self.warmup {
            return self.base * (step + 1) as f64 / self.warmup as f64;
        }
        let span = self.total.saturating_sub(self.warmup).max(1) as f64;
        let progress = ((step - self.warmup) as f64 / span).min(1.0);
        self.base * 0.5 * (1.0 + (std::f64::consts::PI * progress).cos())
    }
}

/// The factor that brings the gradient norm down to `max_norm` (1 when it is already below,
/// or when clipping is off with `max_norm ≤ 0`).
pub fn clip_scale(norm: f64, max_norm: f64) -> f64 {
    if max_norm > 0.0 && norm.is_finite() && norm > max_norm {
        max_norm / (norm + 1e-6)
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quadratic_grads(var: &Var, target: &Tensor) -> candle_core::Result<GradStore> {
        (var.as_tensor() - target)?.sqr()?.sum_all()?.backward()
    }

    #[test]
    fn first_step_matches_the_closed_form() -> candle_core::Result<()> {
        // After one step with bias correction, Adam moves each weight by lr·sign(g) (up to ε),
        // and AdamW first shrinks it by (1 − lr·λ).
        let var = Var::new(&[[1.0f32, -2.0], [0.5, 3.0]], &Device::Cpu)?;
        let target = Tensor::zeros((2, 2), DType::F32, &Device::Cpu)?;
        let cfg = AdamWConfig {
            weight_decay: 0.1,
            ..AdamWConfig::default()
        };
        let mut opt = AdamW::new(vec![("w".into(), var.clone())], cfg)
            .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        let grads = quadratic_grads(&var, &target)?;
        opt.step(&grads, 0.01, 1.0)
            .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        let got = var.as_tensor().flatten_all()?.to_vec1::<f32>()?;
        for (x0, x1) in [1.0f32, -2.0, 0.5, 3.0].iter().zip(got) {
            let want = x0 * (1.0 - 0.01 * 0.1) - 0.01 * x0.signum();
            assert!((x1 - want).abs() < 1e-6, "{x0} → {x1}, want {want}");
        }
        Ok(())
    }

    #[test]
    fn minimises_a_quadratic_and_skips_decay_on_vectors() -> candle_core::Result<()> {
        let w = Var::new(&[[3.0f32, -1.0]], &Device::Cpu)?;
        let b = Var::new(&[0.0f32, 0.0], &Device::Cpu)?;
        let target = Tensor::new(&[[1.0f32, 2.0]], &Device::Cpu)?;
        let cfg = AdamWConfig {
            weight_decay: 0.01,
            ..AdamWConfig::default()
        };
        let mut opt = AdamW::new(vec![("b".into(), b.clone()), ("w".into(), w.clone())], cfg)
            .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        for _ in 0..400 {
            let grads = quadratic_grads(&w, &target)?;
            opt.step(&grads, 0.05, 1.0)
                .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        }
        let got = w.as_tensor().flatten_all()?.to_vec1::<f32>()?;
        assert!(
            (got[0] - 1.0).abs() < 0.1 && (got[1] - 2.0).abs() < 0.1,
            "{got:?}"
        );
        // `b` never got a gradient: untouched, no decay.
        assert_eq!(b.as_tensor().to_vec1::<f32>()?, vec![0.0, 0.0]);
        assert_eq!(opt.step_count(), 400);
        Ok(())
    }

    #[test]
    fn saved_state_resumes_bit_exactly() -> candle_core::Result<()> {
        let err = |e: OptimError| candle_core::Error::Msg(e.to_string());
        let target = Tensor::new(&[[0.3f32, -0.7, 1.1]], &Device::Cpu)?;
        let run = |split: Option<&Path>| -> candle_core::Result<Vec<u32>> {
            let w = Var::new(&[[1.0f32, 2.0, 3.0]], &Device::Cpu)?;
            let mut opt =
                AdamW::new(vec![("w".into(), w.clone())], AdamWConfig::default()).map_err(err)?;
            for i in 0..10 {
                if i == 5 {
                    if let Some(path) = split {
                        opt.save(path).map_err(err)?;
                        let snapshot = w.as_tensor().copy()?;
                        let w2 = Var::from_tensor(&snapshot)?;
                        let mut fresh =
                            AdamW::new(vec![("w".into(), w2.clone())], AdamWConfig::default())
                                .map_err(err)?;
                        fresh.load(path).map_err(err)?;
                        assert_eq!(fresh.step_count(), 5);
                        for _ in 5..10 {
                            fresh
                                .step(&quadratic_grads(&w2, &target)?, 1e-2, 1.0)
                                .map_err(err)?;
                        }
                        return Ok(w2
                            .as_tensor()
                            .flatten_all()?
                            .to_vec1::<f32>()?
                            .into_iter()
                            .map(f32::to_bits)
                            .collect());
                    }
                }
                opt.step(&quadratic_grads(&w, &target)?, 1e-2, 1.0)
                    .map_err(err)?;
            }
            Ok(w.as_tensor()
                .flatten_all()?
                .to_vec1::<f32>()?
                .into_iter()
                .map(f32::to_bits)
                .collect())
        };
        let dir = tempfile::tempdir().map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        let path = dir.path().join("optimizer.safetensors");
        assert_eq!(run(None)?, run(Some(&path))?);
        // A state for other parameters is refused with the parameter's name.
        let other = Var::new(&[1.0f32], &Device::Cpu)?;
        let mut opt =
            AdamW::new(vec![("bias".into(), other)], AdamWConfig::default()).map_err(err)?;
        let msg = opt
            .load(&path)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            msg.contains("m.bias") && msg.contains("optimizer.safetensors"),
            "{msg}"
        );
        Ok(())
    }

    #[test]
    fn schedule_warms_up_then_decays_to_zero() {
        let s = LrSchedule::new(1e-4, 0.05, 100);
        assert_eq!(s.warmup, 5);
        assert!((s.at(0) - 2e-5).abs() < 1e-12);
        assert!((s.at(4) - 1e-4).abs() < 1e-12);
        assert!((s.at(5) - 1e-4).abs() < 1e-12);
        assert!((s.at(5 + 95 / 2) - 0.5e-4).abs() < 2e-6);
        assert!(s.at(99) < 1e-7 && s.at(99) > 0.0);
        assert!(s.at(100) == 0.0);
        let mut last = f64::INFINITY;
        for step in 5..100 {
            assert!(s.at(step) <= last);
            last = s.at(step);
        }
        assert_eq!(LrSchedule::new(1e-3, 0.0, 10).at(0), 1e-3);
    }

    #[test]
    fn clipping_scales_only_large_norms() {
        assert_eq!(clip_scale(0.5, 1.0), 1.0);
        assert!((clip_scale(4.0, 1.0) * 4.0 - 1.0).abs() < 1e-6);
        assert_eq!(clip_scale(4.0, 0.0), 1.0);
        assert_eq!(clip_scale(f64::NAN, 1.0), 1.0);
    }
}
