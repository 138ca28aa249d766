//! Two places where candle's CPU autograd is slow at hamlet-tiny's sizes, and the replacements.
//!
//! Measured with `perf` on a frozen-backbone base step (batch 16, one thread): ~25 % of the
//! step was tanh-GELU (libm `tanhf`/`expm1f` per element in the forward, and a backward built
//! from `powf`, `tanh`, `sqr` and seven more elementwise passes), and ~23 % was the gradient of
//! broadcasts over *leading* dimensions (a bias added to [B, T, C], an AdaLN shift added to every
//! token): candle reduces those with a per-element div/mod loop, because its fast reduction path
//! only covers trailing dimensions.
//!
//! - [`gelu_tanh`]: one pass forward, one pass backward (`tanh(u) = 1 − 2/(e^{2u} + 1)`, the
//!   same function to ~1e-7), f32 only; other dtypes use candle's `gelu`.
//! - [`expand_leading`] / [`repeat_rows`]: a broadcast written as a product with a ones column,
//!   `1ₙ · p`, whose gradient is the matmul `1ₙᵀ · g` — a gemm instead of the slow reduction.
//!   The forward values are bit-identical to a broadcast (each element is `1 · p`). When no
//!   gradient can flow (`!p.track_op()`: serving, frozen tensors) they are plain broadcasts,
//!   which avoid the gemm calls' overhead (measured: batch-1 serving with two threads was 10 %
//!   slower with the product).

use candle_core::backend::BackendStorage;
use candle_core::{CpuStorage, CustomOp1, CustomOp2, DType, Layout, Result, Shape, Tensor};

const SQRT_2_OVER_PI: f32 = 0.797_884_6;
const GELU_CUBIC: f32 = 0.044_715;

/// `tanh` through one `exp`: glibc's `tanhf` goes through `expm1f` and is several times slower.
#[inline(always)]
fn fast_tanh(u: f32) -> f32 {
    // e^{2u} overflows to +inf for u > ~44: 2/inf = 0 gives tanh = 1 as it should.
    1.0 - 2.0 / ((2.0 * u).exp() + 1.0)
}

#[inline(always)]
fn gelu_value(x: f32) -> f32 {
    let u = SQRT_2_OVER_PI * x * (1.0 + GELU_CUBIC * x * x);
    0.5 * x * (1.0 + fast_tanh(u))
}

/// d gelu / dx = 0.5·(1 + tanh u) + 0.5·x·(1 − tanh² u)·du/dx, du/dx = √(2/π)·(1 + 3·0.044715·x²).
#[inline(always)]
fn gelu_derivative(x: f32) -> f32 {
    let u = SQRT_2_OVER_PI * x * (1.0 + GELU_CUBIC * x * x);
    let t = fast_tanh(u);
    let du = SQRT_2_OVER_PI * (1.0 + 3.0 * GELU_CUBIC * x * x);
    0.5 * (1.0 + t) + 0.5 * x * (1.0 - t * t) * du
}

fn contiguous_f32<'a>(storage: &'a CpuStorage, layout: &Layout, op: &str) -> Result<&'a [f32]> {
    let CpuStorage::F32(values) = storage else {
        candle_core::bail!("{op}: expected f32 storage, got {:?}", storage.dtype())
    };
    match layout.contiguous_offsets() {
        Some((start, end)) => Ok(&values[start..end]),
        None => candle_core::bail!("{op}: expected a contiguous tensor"),
    }
}

struct GeluTanh;

impl CustomOp1 for GeluTanh {
    fn name(&self) -> &'static str {
        "gelu-tanh"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> Result<(CpuStorage, Shape)> {
        let x = contiguous_f32(storage, layout, self.name())?;
        let y: Vec<f32> = x.iter().map(|&v| gelu_value(v)).collect();
        Ok((CpuStorage::F32(y), layout.shape().clone()))
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad_res: &Tensor) -> Result<Option<Tensor>> {
        let grad = arg
            .contiguous()?
            .apply_op2_no_bwd(&grad_res.contiguous()?, &GeluTanhGrad)?;
        Ok(Some(grad))
    }
}

/// `(x, g) ↦ g · gelu'(x)`, the backward of [`GeluTanh`] in one pass.
struct GeluTanhGrad;

impl CustomOp2 for GeluTanhGrad {
    fn name(&self) -> &'static str {
        "gelu-tanh-grad"
    }

    fn cpu_fwd(
        &self,
        x_storage: &CpuStorage,
        x_layout: &Layout,
        g_storage: &CpuStorage,
        g_layout: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let x = contiguous_f32(x_storage, x_layout, self.name())?;
        let g = contiguous_f32(g_storage, g_layout, self.name())?;
        if x.len() != g.len() {
            candle_core::bail!(
                "{}: input has {} elements, gradient {}",
                self.name(),
                x.len(),
                g.len()
            )
        }
        let out: Vec<f32> = x
            .iter()
            .zip(g)
            .map(|(&v, &gv)| gv * gelu_derivative(v))
            .collect();
        Ok((CpuStorage::F32(out), x_layout.shape().clone()))
    }
}

/// GELU with the tanh approximation (PyTorch's `approximate="tanh"`), differentiable.
pub fn gelu_tanh(x: &Tensor) -> Result<Tensor> {
    if x.dtype() != DType::F32 || !x.device().is_cpu() {
        return x.gelu();
    }
    x.contiguous()?.apply_op1(GeluTanh)
}

/// `p` repeated `n` times along a new leading dimension: [dims…] → [n, dims…], as `1ₙ · p` so
/// that its gradient is a matmul (see the module docs).
pub fn expand_leading(p: &Tensor, n: usize) -> Result<Tensor> {
    let mut dims = vec![n];
    dims.extend_from_slice(p.dims());
    if !p.track_op() {
        // No gradient will flow (serving, frozen tensors): a plain broadcast, no gemm call.
        return p.unsqueeze(0)?.broadcast_as(dims)?.contiguous();
    }
    let ones = Tensor::ones((n, 1), p.dtype(), p.device())?;
    ones.matmul(&p.reshape((1, p.elem_count()))?)?.reshape(dims)
}

/// Each row of `p` [B, C] repeated `n` times: [B, n, C] (a per-sample vector added to every
/// token), as the batched product `1ₙ · p_b`.
pub fn repeat_rows(p: &Tensor, n: usize) -> Result<Tensor> {
    let (b, c) = p.dims2()?;
    if !p.track_op() {
        return p.unsqueeze(1)?.broadcast_as((b, n, c))?.contiguous();
    }
    let ones = Tensor::ones((b, n, 1), p.dtype(), p.device())?;
    ones.matmul(&p.reshape((b, 1, c))?)
}

/// `x + b` with `b` [C] broadcast over all of `x`'s leading dimensions.
pub fn add_trailing(x: &Tensor, b: &Tensor) -> Result<Tensor> {
    if !b.track_op() {
        return x.broadcast_add(b);
    }
    let rows = x.elem_count() / b.elem_count().max(1);
    x + expand_leading(b, rows)?.reshape(x.shape())?
}

/// `x · w` with `w` [C] broadcast over all of `x`'s leading dimensions.
pub fn mul_trailing(x: &Tensor, w: &Tensor) -> Result<Tensor> {
    if !w.track_op() {
        return x.broadcast_mul(w);
    }
    let rows = x.elem_count() / w.elem_count().max(1);
    x * expand_leading(w, rows)?.reshape(x.shape())?
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    fn sample(n: usize) -> Vec<f32> {
        (0..n)
            .map(|i| (i as f32 - n as f32 / 2.0) * 0.037)
            .collect()
    }

    #[test]
    fn gelu_matches_the_tanh_formula_in_value_and_gradient() -> Result<()> {
        // Reference: the formula in f64 and its derivative by central differences in f64.
        let xs = sample(400);
        let f = |x: f64| {
            0.5 * x
                * (1.0 + ((2.0 / std::f64::consts::PI).sqrt() * (x + 0.044715 * x.powi(3))).tanh())
        };
        let x = Var::from_vec(xs.clone(), 400, &Device::Cpu)?;
        let y = gelu_tanh(x.as_tensor())?;
        let grads = y.sum_all()?.backward()?;
        let dy = grads
            .get(x.as_tensor())
            .expect("gradient")
            .to_vec1::<f32>()?;
        for ((&xi, yi), di) in xs.iter().zip(y.to_vec1::<f32>()?).zip(dy) {
            let x64 = xi as f64;
            assert!(
                (yi as f64 - f(x64)).abs() < 1e-6,
                "gelu({xi}) = {yi}, expected {}",
                f(x64)
            );
            let h = 1e-5;
            let numeric = (f(x64 + h) - f(x64 - h)) / (2.0 * h);
            assert!(
                (di as f64 - numeric).abs() < 1e-5,
                "gelu'({xi}) = {di}, expected {numeric}"
            );
        }
        Ok(())
    }

    #[test]
    fn gelu_saturates_without_nan() -> Result<()> {
        let x = Tensor::new(&[-100f32, -30.0, 30.0, 100.0], &Device::Cpu)?;
        assert_eq!(
            gelu_tanh(&x)?.to_vec1::<f32>()?,
            vec![0.0, 0.0, 30.0, 100.0]
        );
        Ok(())
    }

    #[test]
    fn ones_product_broadcasts_equal_candle_broadcasts_in_value_and_gradient() -> Result<()> {
        let dev = Device::Cpu;
        let x = Tensor::from_vec(sample(2 * 3 * 5), (2, 3, 5), &dev)?;
        let b = Var::from_vec(sample(5), 5, &dev)?;
        let s = Var::from_vec(sample(10), (2, 5), &dev)?;
        let ours = (mul_trailing(&add_trailing(&x, b.as_tensor())?, b.as_tensor())?
            + repeat_rows(s.as_tensor(), 3)?)?;
        let candle = (x
            .broadcast_add(b.as_tensor())?
            .broadcast_mul(b.as_tensor())?
            + s.as_tensor().unsqueeze(1)?.broadcast_as((2, 3, 5))?)?;
        assert_eq!(ours.to_vec3::<f32>()?, candle.to_vec3::<f32>()?);
        let weights = Tensor::from_vec(sample(30), (2, 3, 5), &dev)?;
        let g_ours = (&ours * &weights)?.sum_all()?.backward()?;
        let g_candle = (&candle * &weights)?.sum_all()?.backward()?;
        for var in [b.as_tensor(), s.as_tensor()] {
            let a = g_ours
                .get(var)
                .expect("grad")
                .flatten_all()?
                .to_vec1::<f32>()?;
            let c = g_candle
                .get(var)
                .expect("grad")
                .flatten_all()?
                .to_vec1::<f32>()?;
            for (u, v) in a.iter().zip(&c) {
                assert!((u - v).abs() < 1e-5, "{a:?} vs {c:?}");
            }
        }
        Ok(())
    }
}
