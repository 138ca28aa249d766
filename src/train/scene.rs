//! `hamlet train scene`: vision pretraining on the simulator's privileged scene state.
//!
//! GR00T N1.5 fine-tunes its action head on top of a VLM pretrained on web data; hamlet-tiny has
//! no such weights, and a backbone trained end to end from random init by the flow-matching loss
//! alone loses the scene from its features (docs/results, session 2), while a frozen random one
//! keeps it only weakly readable (session 3). This stage stands in for the missing pretraining:
//! the whole backbone (vision tower, connector, LM, moment tokens) learns to make the scene
//! *linearly* readable from its output, by regressing, for every frame, the recorded
//! `observation.environment_state` (object positions and pad centres) and `observation.state`
//! (the gripper) through two linear probes:
//!
//! - `scene_probe.moments`: from the n_m moment outputs m'_t, concatenated — what the HAMLET
//!   memory module reads, so its history is a history of the scene;
//! - `scene_probe.images`: from the mean of the image-token outputs — what the action head's
//!   cross-attention sees before it has learned where to look (and what the multi-frame
//!   baseline's sequence is made of).
//!
//! The loss is the mean squared error of both in normalized units (per dimension, mean and std of
//! the training frames). The probes are saved in the checkpoint (unused when serving; every
//! later stage carries them frozen). The simulator's scene vector is never a policy input.

use candle_core::{Device, Tensor, D};
use candle_nn::{Module, VarBuilder};

use crate::data::lerobot::{ENV_STATE, STATE};
use crate::data::{FrameRef, LeRobotDataset, MultiDataset};
use crate::model::backbone::Backbone;
use crate::model::nn::Linear;
use crate::model::preprocess::SceneTargetStats;

use super::TrainError;

/// Tensor-name prefix of the probes.
pub const PROBE_PREFIX: &str = "scene_probe.";

/// Targets below this spread are held constant by the data: not scaled up into noise.
const MIN_STD: f32 = 1e-3;

/// The gripper-relative part of the scene target (`hamlet train scene --gripper-offsets R`):
/// for every object and site of the scene vector (a pair of names `P.x`, `P.y`), its offset from
/// the gripper (the state's `x`, `y`), clipped to ±`radius`.
///
/// Why: the absolute targets are read from the table camera, where a cube is five pixels wide,
/// and the offset a grasp needs (within 0.025) is then the difference of two such readings.
/// The wrist camera shows that offset directly and large, but only near the object; clipping
/// keeps the far field, where the wrist camera sees nothing, from dominating the loss.
#[derive(Debug, Clone, PartialEq)]
pub struct GripperOffsets {
    pub radius: f32,
    /// Environment-state indices of each object's or site's `x` and `y`.
    pub pairs: Vec<(usize, usize)>,
    /// State indices of the gripper's `x` and `y`.
    pub gripper: (usize, usize),
}

impl GripperOffsets {
    /// The pairs named in the first dataset's `meta/info.json` (every dataset of a scene run has
    /// one environment-state width; the names are the recorder's, `object0.x` …).
    pub fn from_names(datasets: &[LeRobotDataset], radius: f32) -> Result<Self, TrainError> {
        let d = datasets
            .first()
            .ok_or_else(|| TrainError::Invalid("no datasets".into()))?;
        let names = |key: &str| -> Vec<String> {
            d.features()
                .get(key)
                .and_then(|f| f.names.as_array().cloned())
                .unwrap_or_default()
                .into_iter()
                .map(|v| v.as_str().unwrap_or_default().to_string())
                .collect()
        };
        let env = names(ENV_STATE);
        let pairs: Vec<(usize, usize)> = env
            .iter()
            .enumerate()
            .filter_map(|(i, n)| {
                let prefix = n.strip_suffix(".x")?;
                let j = env.iter().position(|m| *m == format!("{prefix}.y"))?;
                Some((i, j))
            })
            .collect();
        if pairs.is_empty() {
            return Err(TrainError::Invalid(format!(
                "{}: --gripper-offsets needs `{ENV_STATE}` names of the form `P.x`, `P.y` \
                 (found {env:?})",
                d.root().display()
            )));
        }
        let state = names(STATE);
        let at = |n: &str| state.iter().position(|m| m == n);
        let gripper = at("x").zip(at("y")).ok_or_else(|| {
            TrainError::Invalid(format!(
                "{}: --gripper-offsets needs `{STATE}` names `x` and `y` (found {state:?})",
                d.root().display()
            ))
        })?;
        Ok(GripperOffsets {
            radius,
            pairs,
            gripper,
        })
    }

    /// 2 values per pair; a slot the task does not use (x = y = 0) gives zeros.
    fn push(&self, env: &[f32], state: &[f32], out: &mut Vec<f32>) {
        let (gx, gy) = (state[self.gripper.0], state[self.gripper.1]);
        for &(i, j) in &self.pairs {
            if env[i] == 0.0 && env[j] == 0.0 {
                out.extend([0.0, 0.0]);
            } else {
                let clip = |v: f32| v.clamp(-self.radius, self.radius);
                out.extend([clip(env[i] - gx), clip(env[j] - gy)]);
            }
        }
    }
}

/// Per-dimension normalization of the regression target
/// `[environment_state ‖ state ‖ gripper offsets]`.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneTargets {
    pub env_state_dim: usize,
    pub state_dim: usize,
    pub offsets: Option<GripperOffsets>,
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
}

impl SceneTargets {
    /// Statistics over every frame of `datasets`, which must all carry an environment state of
    /// one width. `offset_radius` > 0 adds the gripper offsets ([`GripperOffsets`]).
    pub fn from_datasets(
        datasets: &[LeRobotDataset],
        offset_radius: f32,
    ) -> Result<Self, TrainError> {
        let env_state_dim = scene_dim(datasets)?;
        let state_dim = datasets.first().map_or(0, |d| d.state_dim());
        let offsets = (offset_radius > 0.0)
            .then(|| GripperOffsets::from_names(datasets, offset_radius))
            .transpose()?;
        let mut targets = SceneTargets {
            env_state_dim,
            state_dim,
            offsets,
            mean: Vec::new(),
            std: Vec::new(),
        };
        let dim = targets.dim();
        let (mut sum, mut sq, mut n) = (vec![0f64; dim], vec![0f64; dim], 0f64);
        let mut row = Vec::with_capacity(dim);
        for d in datasets {
            for e in d.episodes() {
                for f in 0..e.len() {
                    targets.raw_row(
                        e.env_state(f).ok_or_else(|| no_scene(d))?,
                        e.state(f),
                        &mut row,
                    );
                    for (j, &v) in row.iter().enumerate() {
                        sum[j] += v as f64;
                        sq[j] += (v as f64) * (v as f64);
                    }
                    n += 1.0;
                }
            }
        }
        if n == 0.0 {
            return Err(TrainError::Invalid(
                "scene pretraining: the datasets hold no frames".into(),
            ));
        }
        targets.mean = sum.iter().map(|s| (s / n) as f32).collect();
        targets.std = sq
            .iter()
            .zip(&targets.mean)
            .map(|(q, &m)| ((q / n - (m as f64).powi(2)).max(0.0).sqrt() as f32).max(MIN_STD))
            .collect();
        Ok(targets)
    }

    pub fn dim(&self) -> usize {
        self.env_state_dim + self.state_dim + self.offsets.as_ref().map_or(0, |o| 2 * o.pairs.len())
    }

    /// The `--gripper-offsets` clip radius, 0 without offsets.
    fn offset_radius(&self) -> f32 {
        self.offsets.as_ref().map_or(0.0, |o| o.radius)
    }

    /// What the checkpoint stores (`stats.json`, `scene_probe.target`) beside the probes.
    pub fn normalization(&self) -> SceneTargetStats {
        SceneTargetStats {
            mean: self.mean.clone(),
            std: self.std.clone(),
            gripper_offsets: self.offset_radius(),
        }
    }

    /// Takes the normalization a checkpoint's probes were trained against, when it is for
    /// this target (same width, same offset radius); returns whether it did. A probe carried
    /// into a run on other data then keeps reading in its own units, and an evaluation on
    /// held-out frames reports the error in the units the probe was trained in.
    pub fn adopt(&mut self, stored: &SceneTargetStats) -> bool {
        let fits = stored.mean.len() == self.dim()
            && stored.std.len() == self.dim()
            && stored.gripper_offsets == self.offset_radius();
        if fits {
            self.mean.clone_from(&stored.mean);
            self.std.clone_from(&stored.std);
        }
        fits
    }

    /// The unnormalized target of one frame, into `out` (cleared first).
    fn raw_row(&self, env: &[f32], state: &[f32], out: &mut Vec<f32>) {
        out.clear();
        out.extend_from_slice(env);
        out.extend_from_slice(state);
        if let Some(o) = &self.offsets {
            o.push(env, state, out);
        }
    }

    /// The normalized targets of `frames`, [frames, dim].
    fn batch(&self, data: &MultiDataset, frames: &[FrameRef]) -> Result<Tensor, TrainError> {
        let rows = frames
            .iter()
            .map(|&f| self.target(data, f))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Tensor::from_vec(
            rows.concat(),
            (frames.len(), self.dim()),
            &Device::Cpu,
        )?)
    }

    /// The normalized target of one frame.
    fn target(&self, data: &MultiDataset, f: FrameRef) -> Result<Vec<f32>, TrainError> {
        let d = data
            .datasets()
            .get(f.dataset)
            .ok_or_else(|| TrainError::Invalid(format!("no dataset {}", f.dataset)))?;
        let e = d
            .episodes()
            .get(f.episode)
            .filter(|e| f.frame < e.len())
            .ok_or_else(|| {
                TrainError::Invalid(format!(
                    "{}: no frame {} of episode {}",
                    d.root().display(),
                    f.frame,
                    f.episode
                ))
            })?;
        let env = e.env_state(f.frame).ok_or_else(|| no_scene(d))?;
        let mut row = Vec::with_capacity(self.dim());
        self.raw_row(env, e.state(f.frame), &mut row);
        Ok(row
            .iter()
            .zip(self.mean.iter().zip(&self.std))
            .map(|(&v, (&m, &s))| (v - m) / s)
            .collect())
    }
}

fn no_scene(d: &LeRobotDataset) -> TrainError {
    TrainError::Invalid(format!(
        "{}: no `observation.environment_state` feature; scene pretraining needs the simulator's \
         scene vector (record the data with `python -m hamlet_sim.record`)",
        d.root().display()
    ))
}

/// The environment-state width shared by all `datasets` (an error if one lacks it or differs).
pub fn scene_dim(datasets: &[LeRobotDataset]) -> Result<usize, TrainError> {
    let mut dim = None;
    for d in datasets {
        let n = d.env_state_dim();
        if n == 0 {
            return Err(no_scene(d));
        }
        if *dim.get_or_insert(n) != n {
            return Err(TrainError::Invalid(format!(
                "{}: observation.environment_state has {n} values, another dataset has {}; \
                 scene pretraining needs one width",
                d.root().display(),
                dim.unwrap_or(0)
            )));
        }
    }
    dim.ok_or_else(|| TrainError::Invalid("no datasets".into()))
}

/// The width of the scene target of `datasets` (what the probes are made for).
pub fn target_width(datasets: &[LeRobotDataset], offset_radius: f32) -> Result<usize, TrainError> {
    let base = scene_dim(datasets)? + datasets.first().map_or(0, |d| d.state_dim());
    Ok(if offset_radius > 0.0 {
        base + 2 * GripperOffsets::from_names(datasets, offset_radius)?
            .pairs
            .len()
    } else {
        base
    })
}

/// The two linear read-outs of the backbone's output.
pub struct SceneProbe {
    from_moments: Linear,
    from_images: Linear,
}

impl SceneProbe {
    /// `n_m` moment rows and image rows of width `d` → `out` target values.
    pub fn new(n_m: usize, d: usize, out: usize, vb: VarBuilder) -> candle_core::Result<Self> {
        Ok(SceneProbe {
            from_moments: Linear::new(n_m * d, out, true, vb.pp("moments"))?,
            from_images: Linear::new(d, out, true, vb.pp("images"))?,
        })
    }

    /// Squared errors of both read-outs of `features` ([B, S, d], a single-frame backbone output
    /// with moment rows last) against `targets` [B, out]: (moments, images), each [B, out].
    fn errors(
        &self,
        backbone: &Backbone,
        features: &Tensor,
        image_rows: usize,
        targets: &Tensor,
    ) -> candle_core::Result<(Tensor, Tensor)> {
        let (_, moments) = backbone.split_moments(features)?;
        let pooled = features.narrow(1, 0, image_rows)?.mean(1)?;
        let m = self.from_moments.forward(&moments.flatten_from(1)?)?;
        let i = self.from_images.forward(&pooled)?;
        Ok(((m - targets)?.sqr()?, (i - targets)?.sqr()?))
    }
}

/// Tensor-name prefix of the hamlet stage's read-out of the memory (`--memory-probe`).
pub const MEMORY_PROBE_PREFIX: &str = "memory_probe.";

/// The linear read-out of the memory module's current-step output (its n_m rows, concatenated)
/// to the scene target: trained beside the flow-matching loss, so that what the memory passes
/// to the action head holds the scene, including what the current frame no longer shows.
pub struct MemoryProbe {
    from_memory: Linear,
}

impl MemoryProbe {
    pub fn new(n_m: usize, d: usize, out: usize, vb: VarBuilder) -> candle_core::Result<Self> {
        Ok(MemoryProbe {
            from_memory: Linear::new(n_m * d, out, true, vb)?,
        })
    }

    /// Per-sample mean squared error [B] of the read-out of `current` ([B, n_m, d]) against
    /// the normalized targets of `frames`, and its sum of squared errors for the metrics.
    pub fn errors(
        &self,
        current: &Tensor,
        targets: &SceneTargets,
        data: &MultiDataset,
        frames: &[FrameRef],
    ) -> Result<(Tensor, f64), TrainError> {
        let target = targets.batch(data, frames)?.to_dtype(current.dtype())?;
        let err = (self.from_memory.forward(&current.flatten_from(1)?)? - target)?.sqr()?;
        let sse = err
            .sum_all()?
            .to_dtype(candle_core::DType::F64)?
            .to_scalar::<f64>()?;
        Ok((err.mean(D::Minus1)?, sse))
    }
}

/// Mean squared error of one group of frames (equal instruction length), both probes summed,
/// with the per-probe sums of squared errors for the metrics.
pub struct GroupLoss {
    pub loss: Tensor,
    pub moments_sse: f64,
    pub images_sse: f64,
}

pub fn group_loss(
    probe: &SceneProbe,
    backbone: &Backbone,
    features: &Tensor,
    views: usize,
    targets: &SceneTargets,
    data: &MultiDataset,
    frames: &[FrameRef],
) -> Result<GroupLoss, TrainError> {
    let target = targets.batch(data, frames)?;
    let (em, ei) = probe.errors(
        backbone,
        features,
        backbone.num_image_tokens(views),
        &target,
    )?;
    let sse =
        |e: &Tensor| -> candle_core::Result<f64> { Ok(e.sum_all()?.to_scalar::<f32>()? as f64) };
    let (moments_sse, images_sse) = (sse(&em)?, sse(&ei)?);
    let loss = (em.mean(D::Minus1)? + ei.mean(D::Minus1)?)?.mean_all()?;
    Ok(GroupLoss {
        loss,
        moments_sse,
        images_sse,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_are_clipped_and_unused_slots_are_zero() {
        let o = GripperOffsets {
            radius: 0.1,
            pairs: vec![(0, 1), (2, 3), (4, 5)],
            gripper: (0, 1),
        };
        // A near object, a far one, and a slot the task leaves at (0, 0).
        let env = [0.53, 0.48, 0.9, 0.2, 0.0, 0.0];
        let state = [0.5, 0.5, 0.3, 1.0];
        let mut out = Vec::new();
        o.push(&env, &state, &mut out);
        let want = [0.03, -0.02, 0.1, -0.1, 0.0, 0.0];
        assert_eq!(out.len(), want.len());
        for (got, want) in out.iter().zip(want) {
            assert!((got - want).abs() < 1e-6, "{out:?}");
        }
    }
}
