//! An exponential moving average of the trainable weights (`hamlet train --ema-decay D`).
//!
//! Neighbouring checkpoints of one run have scored 10–30 points apart in closed loop
//! (docs/results, sessions 29–35): the weights at any single step carry the last batches'
//! noise. Diffusion Policy and most flow-matching policies are evaluated on an EMA of the
//! weights for that reason. With `--ema-decay`, what a checkpoint serves is the average; the
//! weights the optimizer steps live beside it in `training_weights.safetensors`, so that
//! `--resume` continues both.
//!
//! The decay warms up as TensorFlow's `ExponentialMovingAverage(num_updates=…)` does,
//! `min(D, (1 + n) / (10 + n))` after n earlier updates, so the starting weights (random, or a
//! checkpoint the run is about to move away from) are forgotten within the first few hundred
//! steps instead of weighing `D^n`.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use candle_core::{DType, Device, Tensor, Var};

/// The averaged copy of each trainable tensor, by checkpoint name.
pub struct Ema {
    decay: f64,
    shadow: BTreeMap<String, Tensor>,
}

impl Ema {
    /// Starts the average at `start` (the run's first weights, or on `--resume` the saved
    /// average), one entry per variable of `vars`; a name `start` lacks is an error.
    pub fn new(
        decay: f64,
        vars: &[(String, Var)],
        start: &HashMap<String, Tensor>,
    ) -> Result<Self, String> {
        let mut shadow = BTreeMap::new();
        for (name, var) in vars {
            let t = start
                .get(name)
                .ok_or_else(|| format!("no averaged tensor `{name}` to start from"))?;
            if t.dims() != var.as_tensor().dims() {
                return Err(format!(
                    "averaged tensor `{name}` has shape {:?}; the parameter has {:?}",
                    t.dims(),
                    var.as_tensor().dims()
                ));
            }
            let t = t
                .to_dtype(DType::F32)
                .and_then(|t| t.contiguous())
                .map_err(|e| e.to_string())?;
            shadow.insert(name.clone(), t.detach());
        }
        Ok(Ema { decay, shadow })
    }

    /// The decay applied by the update that follows `updates_before` earlier ones.
    pub fn decay_at(&self, updates_before: u64) -> f64 {
        let n = updates_before as f64;
        self.decay.min((1.0 + n) / (10.0 + n))
    }

    /// shadow ← d·shadow + (1 − d)·θ for every variable, d = [`Ema::decay_at`].
    pub fn update(
        &mut self,
        vars: &[(String, Var)],
        updates_before: u64,
    ) -> candle_core::Result<()> {
        let d = self.decay_at(updates_before);
        for (name, var) in vars {
            if let Some(s) = self.shadow.get_mut(name) {
                *s = ((&*s * d)? + (var.as_tensor().detach() * (1.0 - d))?)?;
            }
        }
        Ok(())
    }

    /// The averaged tensors (copies a later update does not reach).
    pub fn weights(&self) -> candle_core::Result<HashMap<String, Tensor>> {
        self.shadow
            .iter()
            .map(|(n, t)| Ok((n.clone(), t.copy()?)))
            .collect()
    }
}

/// Writes the optimizer's own weights (the variables, not the average) for `--resume`.
pub fn save_training_weights(vars: &[(String, Var)], path: &Path) -> candle_core::Result<()> {
    let tensors: HashMap<String, Tensor> = vars
        .iter()
        .map(|(n, v)| (n.clone(), v.as_tensor().detach()))
        .collect();
    candle_core::safetensors::save(&tensors, path)
}

/// Reads what [`save_training_weights`] wrote.
pub fn load_training_weights(path: &Path) -> candle_core::Result<HashMap<String, Tensor>> {
    candle_core::safetensors::load(path, &Device::Cpu)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scalar_var(x: f32) -> candle_core::Result<Var> {
        Var::from_tensor(&Tensor::new(&[x], &Device::Cpu)?)
    }

    #[test]
    fn decay_warms_up_then_holds() {
        let ema = Ema {
            decay: 0.99,
            shadow: BTreeMap::new(),
        };
        assert_eq!(ema.decay_at(0), 0.1);
        assert!((ema.decay_at(10) - 11.0 / 20.0).abs() < 1e-12);
        assert_eq!(ema.decay_at(100_000), 0.99);
    }

    /// Against the closed form, written out in f64: θ_k = k for k = 1…N, s_0 = θ_0 = 0.
    #[test]
    fn average_matches_the_recurrence_written_out() -> candle_core::Result<()> {
        let var = scalar_var(0.0)?;
        let vars = vec![("w".to_string(), var.clone())];
        let start: HashMap<String, Tensor> = [("w".to_string(), var.as_tensor().copy()?)]
            .into_iter()
            .collect();
        let mut ema = Ema::new(0.9, &vars, &start).unwrap();
        let mut expected = 0f64;
        for k in 1..=40u64 {
            var.set(&Tensor::new(&[k as f32], &Device::Cpu)?)?;
            ema.update(&vars, k - 1)?;
            let d = 0.9f64.min(k as f64 / (9.0 + k as f64));
            expected = d * expected + (1.0 - d) * k as f64;
        }
        let got = ema.weights()?["w"].to_vec1::<f32>()?[0] as f64;
        assert!((got - expected).abs() < 1e-4, "{got} vs {expected}");
        // The average lags the weights it follows: a rising sequence stays above it.
        assert!(got < 40.0 && got > 30.0, "{got}");
        Ok(())
    }

    #[test]
    fn a_start_without_a_variable_or_with_another_shape_is_refused() -> candle_core::Result<()> {
        let vars = vec![("w".to_string(), scalar_var(1.0)?)];
        let err = Ema::new(0.9, &vars, &HashMap::new()).err().unwrap();
        assert!(err.contains("`w`"), "{err}");
        let wrong: HashMap<String, Tensor> = [(
            "w".to_string(),
            Tensor::zeros((2, 2), DType::F32, &Device::Cpu)?,
        )]
        .into_iter()
        .collect();
        let err = Ema::new(0.9, &vars, &wrong).err().unwrap();
        assert!(err.contains("[2, 2]"), "{err}");
        Ok(())
    }
}
