//! A checkpoint's tensors split into what a stage trains and what it freezes.
//!
//! Trainable tensors become [`Var`]s, frozen ones stay plain tensors, and the model is built
//! over a VarBuilder that hands out exactly these tensors. Candle records the autograd graph only
//! for operations that touch a variable, so a frozen backbone costs a forward pass and nothing
//! else, and "frozen" is a property of the data, not a promise of the optimizer: a frozen tensor
//! is not a variable, the optimizer never holds it, and nothing writes to it.

use std::collections::{BTreeMap, HashMap};

use candle_core::{DType, Tensor, Var};
use candle_nn::VarBuilder;

/// Every tensor of the model under training, by checkpoint name.
pub struct Params {
    trainable: BTreeMap<String, Var>,
    frozen: HashMap<String, Tensor>,
}

impl Params {
    /// Copies `tensors`, making those whose name `trainable` accepts into variables.
    pub fn new(
        tensors: &HashMap<String, Tensor>,
        trainable: impl Fn(&str) -> bool,
    ) -> candle_core::Result<Self> {
        let mut t = BTreeMap::new();
        let mut frozen = HashMap::new();
        for (name, tensor) in tensors {
            if trainable(name) {
                // `Var::from_tensor` copies the storage: updates never reach the caller's map.
                t.insert(
                    name.clone(),
                    Var::from_tensor(&tensor.to_dtype(DType::F32)?.contiguous()?)?,
                );
            } else {
                frozen.insert(name.clone(), tensor.to_dtype(DType::F32)?.detach());
            }
        }
        Ok(Params {
            trainable: t,
            frozen,
        })
    }

    /// Trainable variables sorted by name.
    pub fn trainable(&self) -> Vec<(String, Var)> {
        self.trainable
            .iter()
            .map(|(n, v)| (n.clone(), v.clone()))
            .collect()
    }

    /// The shape of a stored tensor, trainable or frozen.
    pub fn tensor_shape(&self, name: &str) -> Option<Vec<usize>> {
        self.trainable
            .get(name)
            .map(|v| v.as_tensor().dims().to_vec())
            .or_else(|| self.frozen.get(name).map(|t| t.dims().to_vec()))
    }

    pub fn trainable_names(&self) -> Vec<String> {
        self.trainable.keys().cloned().collect()
    }

    pub fn frozen_names(&self) -> Vec<String> {
        let mut names: Vec<String> = self.frozen.keys().cloned().collect();
        names.sort();
        names
    }

    /// A VarBuilder over these tensors: a request must name a stored tensor of exactly the
    /// requested shape; variables come back as themselves, so gradients reach them.
    pub fn var_builder(&self) -> VarBuilder<'static> {
        let mut all: HashMap<String, Tensor> = self.frozen.clone();
        for (name, var) in &self.trainable {
            all.insert(name.clone(), var.as_tensor().clone());
        }
        crate::model::checkpoint::checked_var_builder(all)
    }

    /// Detached copies of every tensor, for a checkpoint: later updates do not reach them.
    pub fn snapshot(&self) -> candle_core::Result<HashMap<String, Tensor>> {
        let mut out = HashMap::with_capacity(self.frozen.len() + self.trainable.len());
        for (name, t) in &self.frozen {
            out.insert(name.clone(), t.clone());
        }
        for (name, var) in &self.trainable {
            out.insert(name.clone(), var.as_tensor().detach().copy()?);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn variables_reach_the_model_and_frozen_tensors_get_no_gradient() -> candle_core::Result<()> {
        let dev = Device::Cpu;
        let mut tensors = HashMap::new();
        tensors.insert("a.weight".to_string(), Tensor::new(&[[1.0f32, 2.0]], &dev)?);
        tensors.insert("b.weight".to_string(), Tensor::new(&[[3.0f32, 4.0]], &dev)?);
        let params = Params::new(&tensors, |n| n.starts_with("a."))?;
        assert_eq!(params.trainable_names(), vec!["a.weight"]);
        assert_eq!(params.frozen_names(), vec!["b.weight"]);
        let vb = params.var_builder();
        let a = vb.get((1, 2), "a.weight")?;
        let b = vb.get((1, 2), "b.weight")?;
        let grads = (a * &b)?.sum_all()?.backward()?;
        let (_, var) = &params.trainable()[0];
        assert!(grads.get(var.as_tensor()).is_some());
        // Frozen tensors are plain tensors: nothing the optimizer holds can write to them.
        assert!(!b.is_variable() && var.as_tensor().is_variable());
        // Snapshots are copies; the caller's tensors are never aliased.
        let snap = params.snapshot()?;
        var.set(&Tensor::new(&[[9.0f32, 9.0]], &dev)?)?;
        assert_eq!(snap["a.weight"].to_vec2::<f32>()?, vec![vec![1.0, 2.0]]);
        assert_eq!(tensors["a.weight"].to_vec2::<f32>()?, vec![vec![1.0, 2.0]]);
        let err = vb.get((2, 2), "a.weight").unwrap_err().to_string();
        assert!(err.contains("a.weight") && err.contains("[2, 2]"), "{err}");
        Ok(())
    }
}
