//! The policy in candle: GR00T N1.5's structure (SigLIP vision, Qwen3 language model, flow-matching
//! DiT action head) with HAMLET's moment tokens and memory module, under GR00T's weight names.
//!
//! - [`config`], the model configuration (`config.json`).
//! - [`nn`]: small shared layers (RMSNorm, RoPE, attention helpers); [`kernels`]: the two ops
//!   whose candle autograd was too slow on CPU (tanh-GELU, leading-dimension broadcasts).
//! - [`vision`], [`language`], [`backbone`]: images + instruction + moment tokens → features.
//! - [`memory`]: the memory module over the last T steps' moment outputs.
//! - [`action_head`]: flow-matching DiT that turns features and state into an action chunk.
//! - [`policy`]: composes them in the three memory modes; [`policy::Policy::step`].
//! - [`checkpoint`], [`tokenizer`], [`preprocess`]: files in and out, and the data around the model.
//! - [`parity`]: runs named components on stored inputs and compares with stored outputs.

pub mod action_head;
pub mod backbone;
pub mod checkpoint;
pub mod config;
pub mod kernels;
pub mod language;
pub mod memory;
pub mod nn;
pub mod parity;
pub mod policy;
pub mod preprocess;
pub mod tokenizer;
pub mod vision;

pub use config::{MemoryMode, PolicyConfig};
