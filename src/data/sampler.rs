//! What the training stages draw from one or several datasets: T-frame history samples with
//! their action chunks, TCL triplets, and a deterministic shuffle by seed.
//!
//! Multi-task training is several datasets (one per task, each frame carrying its instruction
//! through `task_index`) joined in one [`MultiDataset`]; the shuffle runs over every frame of
//! every dataset, so each task is drawn in proportion to its frames.
//!
//! - History: for target frame i, the frames i − (T−1)·s, …, i − s, i with stride s = k (one
//!   inference call executes k actions), clamped at 0 — the episode's first frame repeated, as
//!   the server seeds a new episode's memory by repeating its first moment output.
//! - Action target: actions i … i+k−1; past the episode's end the last action is repeated and
//!   the padded rows are flagged in [`Sample::action_is_pad`]. Repeating it holds the robot
//!   still where actions are poses; where some dimensions are rates (the simulator's recorder
//!   stops at the success step, whose last action still moves at full speed) the dimensions in
//!   [`SampleConfig::pad_hold_dims`] are 0 in those rows instead: the robot stays where the
//!   demonstration ended.
//! - Trimmed ends ([`MultiDataset::with_trim_end`], `train --trim-end`): a dataset's episodes
//!   read as if each ended that many frames earlier. The left-out frames are neither targets
//!   nor action rows (the last kept action repeats past the new end), but stay frames of the
//!   episode for everything keyed by it (the feature cache's chunks, normalization statistics).
//! - TCL: anchor = a frame, positive = the same frame augmented (each camera independently),
//!   hard negative = a frame of the same episode at |Δt| ≥ k, uniform among all valid ones.
//!   Frames with no valid negative (episodes shorter than k + 1) are not anchors.
//!
//! Values are raw (unnormalized) and images RGB8; normalization and tensors are the model's
//! preprocessing.

use image::RgbImage;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};

use crate::model::config::{CameraSpec, PolicyConfig};
use crate::model::preprocess::Stats;

use super::augment::{AugmentConfig, AugmentParams};
use super::lerobot::LeRobotDataset;
use super::stats::compute_stats;
use super::DataError;

/// One frame of one episode of one dataset of a [`MultiDataset`]; also the key a stage-2 cache
/// of backbone outputs is indexed by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FrameRef {
    pub dataset: usize,
    pub episode: usize,
    pub frame: usize,
}

/// What a sample looks like; [`SampleConfig::from_policy`] takes it from the model's config.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleConfig {
    /// Cameras in the order the model takes them; each dataset must have them at these sizes.
    pub cameras: Vec<CameraSpec>,
    pub state_dim: usize,
    pub action_dim: usize,
    /// Frames back of each frame of a sample, oldest first, the target frame (0) last:
    /// [`PolicyConfig::history_offsets`] (T frames the history spacing apart, the spacing
    /// being the action horizon k unless `hamlet.history_stride` says otherwise, plus any
    /// `hamlet.history_recent` frames).
    pub history_offsets: Vec<usize>,
    /// k: actions per target chunk.
    pub action_horizon: usize,
    /// Minimum |Δt| between a TCL anchor and its hard negative (DESIGN: the action horizon).
    pub negative_min_gap: usize,
    /// Action dimensions set to 0 in the rows past an episode's end instead of repeating its
    /// last action (`train --hold-dims`): for rate actions (a velocity), where repeating the
    /// last step keeps the robot moving past the pose the demonstration ended on.
    pub pad_hold_dims: Vec<usize>,
}

impl SampleConfig {
    pub fn from_policy(cfg: &PolicyConfig) -> Self {
        let k = cfg.action_head.action_horizon;
        SampleConfig {
            cameras: cfg.embodiment.cameras.clone(),
            state_dim: cfg.embodiment.state_dim,
            action_dim: cfg.embodiment.action_dim,
            history_offsets: cfg.hamlet.window_offsets(cfg.history_spacing()),
            action_horizon: k,
            negative_min_gap: k,
            pad_hold_dims: Vec::new(),
        }
    }
}

/// Frame indices `frame − offset` for each of `offsets` (frames back, oldest first), each
/// clamped at 0 (the episode start).
pub fn frames_back(frame: usize, offsets: &[usize]) -> Vec<usize> {
    offsets
        .iter()
        .map(|&back| frame.saturating_sub(back))
        .collect()
}

/// Rows of the action target for `frame` in an episode of `len` frames: `frame … frame+k−1`,
/// the last row repeated past the end; and which rows are such padding.
pub fn action_rows(frame: usize, horizon: usize, len: usize) -> (Vec<usize>, Vec<bool>) {
    let last = len.saturating_sub(1);
    (0..horizon)
        .map(|j| (frame + j).min(last))
        .zip((0..horizon).map(|j| frame + j > last))
        .unzip()
}

/// How many frames of an episode of `len` frames are valid hard negatives for `anchor`.
fn negative_count(anchor: usize, len: usize, gap: usize) -> usize {
    let before = (anchor + 1).saturating_sub(gap); // frames 0 ..= anchor − gap
    let after = len.saturating_sub(anchor + gap); // frames anchor + gap .. len
    before + after
}

/// A T-frame training sample.
#[derive(Debug, Clone)]
pub struct Sample {
    /// The target frame.
    pub at: FrameRef,
    pub instruction: String,
    /// The T history frames, oldest first, the target last.
    pub frames: Vec<FrameRef>,
    /// `[T][camera]` in [`SampleConfig::cameras`] order; empty from
    /// [`MultiDataset::sample_without_images`].
    pub images: Vec<Vec<RgbImage>>,
    /// `observation.state` of the target frame.
    pub state: Vec<f32>,
    /// `[k, action_dim]` row-major.
    pub actions: Vec<f32>,
    /// Per action row: true where it repeats the episode's last action.
    pub action_is_pad: Vec<bool>,
}

/// Samples of one step, in draw order.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    pub samples: Vec<Sample>,
}

impl Batch {
    pub fn len(&self) -> usize {
        self.samples.len()
    }
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }
    pub fn instructions(&self) -> Vec<&str> {
        self.samples
            .iter()
            .map(|s| s.instruction.as_str())
            .collect()
    }
    /// `[B, state_dim]` row-major.
    pub fn states(&self) -> Vec<f32> {
        self.samples
            .iter()
            .flat_map(|s| s.state.iter().copied())
            .collect()
    }
    /// `[B, k, action_dim]` row-major.
    pub fn actions(&self) -> Vec<f32> {
        self.samples
            .iter()
            .flat_map(|s| s.actions.iter().copied())
            .collect()
    }
    /// `[B, k]` row-major.
    pub fn action_is_pad(&self) -> Vec<bool> {
        self.samples
            .iter()
            .flat_map(|s| s.action_is_pad.iter().copied())
            .collect()
    }
}

/// One TCL triplet. Images per camera in [`SampleConfig::cameras`] order.
#[derive(Debug, Clone)]
pub struct TclTriplet {
    pub anchor: FrameRef,
    pub negative: FrameRef,
    /// The anchor's instruction (the negative is of the same episode, so the same task).
    pub instruction: String,
    pub anchor_images: Vec<RgbImage>,
    /// The anchor's images, each augmented with the draw beside it in `positive_augment`.
    pub positive_images: Vec<RgbImage>,
    pub positive_augment: Vec<AugmentParams>,
    pub negative_images: Vec<RgbImage>,
}

/// Several datasets sampled as one.
#[derive(Debug, Clone)]
pub struct MultiDataset {
    datasets: Vec<LeRobotDataset>,
    cfg: SampleConfig,
    /// Per dataset, per config camera: its position in the dataset's cameras.
    camera_index: Vec<Vec<usize>>,
    /// Per dataset, frames left out at the end of each of its episodes.
    trim_end: Vec<usize>,
}

impl MultiDataset {
    /// Checks every dataset against `cfg`: cameras present at the configured sizes, state and
    /// action widths.
    pub fn new(datasets: Vec<LeRobotDataset>, cfg: SampleConfig) -> Result<Self, DataError> {
        if datasets.is_empty() {
            return Err(DataError::Incompatible {
                path: "<no dataset>".into(),
                problem: "training needs at least one dataset".into(),
            });
        }
        if cfg.history_offsets.last() != Some(&0) || cfg.action_horizon == 0 {
            return Err(DataError::Incompatible {
                path: datasets[0].root().into(),
                problem: format!(
                    "history offsets {:?} must end at the target frame (0) and action_horizon {} \
                     must be at least 1",
                    cfg.history_offsets, cfg.action_horizon
                ),
            });
        }
        let mut camera_index = Vec::new();
        for d in &datasets {
            let bad = |problem: String| DataError::Incompatible {
                path: d.root().into(),
                problem,
            };
            if d.state_dim() != cfg.state_dim {
                return Err(bad(format!(
                    "observation.state has {} dimensions, the model expects {}",
                    d.state_dim(),
                    cfg.state_dim
                )));
            }
            if d.action_dim() != cfg.action_dim {
                return Err(bad(format!(
                    "action has {} dimensions, the model expects {}",
                    d.action_dim(),
                    cfg.action_dim
                )));
            }
            let mut idx = Vec::new();
            for spec in &cfg.cameras {
                let have: Vec<&str> = d.cameras().iter().map(|c| c.name.as_str()).collect();
                let i = d.camera_index(&spec.name).ok_or_else(|| {
                    bad(format!(
                        "no camera {:?} (the model expects it; the dataset has {have:?})",
                        spec.name
                    ))
                })?;
                let c = &d.cameras()[i];
                if (c.height, c.width) != (spec.height, spec.width) {
                    return Err(bad(format!(
                        "camera {:?} is {}×{}, the model expects {}×{} (height×width)",
                        spec.name, c.height, c.width, spec.height, spec.width
                    )));
                }
                idx.push(i);
            }
            camera_index.push(idx);
        }
        Ok(MultiDataset {
            trim_end: vec![0; datasets.len()],
            datasets,
            cfg,
            camera_index,
        })
    }

    /// Reads every episode of dataset `d` as if it ended `trim[d]` frames earlier (empty:
    /// none). Every episode must keep at least one frame.
    pub fn with_trim_end(mut self, trim: &[usize]) -> Result<Self, DataError> {
        if trim.is_empty() {
            return Ok(self);
        }
        if trim.len() != self.datasets.len() {
            return Err(DataError::Incompatible {
                path: self.datasets[0].root().into(),
                problem: format!(
                    "{} frame counts to trim for {} datasets: give one per dataset",
                    trim.len(),
                    self.datasets.len()
                ),
            });
        }
        for (d, &n) in self.datasets.iter().zip(trim) {
            if let Some((e, ep)) = d
                .episodes()
                .iter()
                .enumerate()
                .find(|(_, ep)| ep.len() <= n)
            {
                return Err(DataError::Incompatible {
                    path: ep.file.clone(),
                    problem: format!(
                        "episode {e} has {} frames; trimming {n} from its end would leave none \
                         (a trim must be shorter than every episode of the dataset)",
                        ep.len()
                    ),
                });
            }
        }
        self.trim_end = trim.to_vec();
        Ok(self)
    }

    pub fn datasets(&self) -> &[LeRobotDataset] {
        &self.datasets
    }
    pub fn config(&self) -> &SampleConfig {
        &self.cfg
    }

    /// Normalization statistics over every frame of every dataset.
    pub fn stats(&self) -> Result<Stats, DataError> {
        compute_stats(&self.datasets)
    }

    /// Every instruction, in order of first appearance (dataset, then task_index).
    pub fn instructions(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for t in self.datasets.iter().flat_map(|d| d.tasks().values()) {
            if !out.contains(t) {
                out.push(t.clone());
            }
        }
        out
    }

    /// Number of frames training draws from, over all datasets (trimmed ends left out).
    pub fn len(&self) -> usize {
        self.datasets
            .iter()
            .zip(&self.trim_end)
            .map(|(d, &n)| d.num_frames() - n * d.episodes().len())
            .sum()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every frame, in order: dataset, episode, frame.
    pub fn frames(&self) -> Vec<FrameRef> {
        let mut out = Vec::with_capacity(self.len());
        for (dataset, d) in self.datasets.iter().enumerate() {
            for (episode, ep) in d.episodes().iter().enumerate() {
                let kept = ep.len() - self.trim_end[dataset];
                out.extend((0..kept).map(|frame| FrameRef {
                    dataset,
                    episode,
                    frame,
                }));
            }
        }
        out
    }

    /// Frames that have at least one hard negative (|Δt| ≥ `negative_min_gap`).
    pub fn tcl_anchors(&self) -> Vec<FrameRef> {
        let gap = self.cfg.negative_min_gap.max(1);
        self.frames()
            .into_iter()
            .filter(|f| negative_count(f.frame, self.episode_len(*f), gap) > 0)
            .collect()
    }

    /// `frames` in an order fixed by `(seed, epoch)`: the same pair gives the same order on
    /// every run (with this crate's `rand` version), different epochs give different orders.
    pub fn shuffled(frames: &[FrameRef], seed: u64, epoch: u64) -> Vec<FrameRef> {
        let mut out = frames.to_vec();
        out.shuffle(&mut epoch_rng(seed, epoch));
        out
    }

    /// One epoch of [`Self::frames`] shuffled by `(seed, epoch)` and cut into batches of
    /// `batch_size`; the last batch is shorter when the frames do not divide evenly.
    pub fn epoch_batches(&self, seed: u64, epoch: u64, batch_size: usize) -> Vec<Vec<FrameRef>> {
        Self::shuffled(&self.frames(), seed, epoch)
            .chunks(batch_size.max(1))
            .map(<[FrameRef]>::to_vec)
            .collect()
    }

    /// The episode's length as training reads it: its kept frames.
    fn episode_len(&self, f: FrameRef) -> usize {
        self.datasets[f.dataset].episodes()[f.episode].len() - self.trim_end[f.dataset]
    }

    fn check(&self, f: FrameRef) -> Result<&LeRobotDataset, DataError> {
        let d = self
            .datasets
            .get(f.dataset)
            .ok_or_else(|| DataError::Incompatible {
                path: "<multi-dataset>".into(),
                problem: format!(
                    "dataset {} does not exist ({} datasets)",
                    f.dataset,
                    self.datasets.len()
                ),
            })?;
        let ep = d
            .episodes()
            .get(f.episode)
            .ok_or_else(|| DataError::Incompatible {
                path: d.root().into(),
                problem: format!(
                    "episode {} does not exist ({} episodes)",
                    f.episode,
                    d.episodes().len()
                ),
            })?;
        if f.frame >= ep.len() {
            return Err(DataError::Incompatible {
                path: ep.file.clone(),
                problem: format!("frame {} does not exist ({} frames)", f.frame, ep.len()),
            });
        }
        Ok(d)
    }

    /// The frame's images, one per configured camera.
    pub fn images(&self, f: FrameRef) -> Result<Vec<RgbImage>, DataError> {
        let d = self.check(f)?;
        self.camera_index[f.dataset]
            .iter()
            .map(|&c| d.image(f.episode, c, f.frame))
            .collect()
    }

    /// A T-frame sample without decoding images: for stage 2, whose frozen backbone's outputs
    /// are cached per [`FrameRef`] of [`Sample::frames`].
    pub fn sample_without_images(&self, at: FrameRef) -> Result<Sample, DataError> {
        let d = self.check(at)?;
        let ep = &d.episodes()[at.episode];
        if at.frame >= self.episode_len(at) {
            return Err(DataError::Incompatible {
                path: ep.file.clone(),
                problem: format!(
                    "frame {} is in the {} frames trimmed from the episode's end; no sample \
                     targets them",
                    at.frame, self.trim_end[at.dataset]
                ),
            });
        }
        let frames = frames_back(at.frame, &self.cfg.history_offsets)
            .into_iter()
            .map(|frame| FrameRef { frame, ..at })
            .collect();
        let (rows, action_is_pad) =
            action_rows(at.frame, self.cfg.action_horizon, self.episode_len(at));
        let mut actions: Vec<f32> = rows
            .iter()
            .flat_map(|&r| ep.action(r).iter().copied())
            .collect();
        let width = self.cfg.action_dim;
        for (row, _) in action_is_pad.iter().enumerate().filter(|(_, pad)| **pad) {
            for &dim in &self.cfg.pad_hold_dims {
                actions[row * width + dim] = 0.0;
            }
        }
        Ok(Sample {
            at,
            instruction: d.instruction(at.episode, at.frame).to_string(),
            frames,
            images: Vec::new(),
            state: ep.state(at.frame).to_vec(),
            actions,
            action_is_pad,
        })
    }

    /// A T-frame sample with its images decoded.
    pub fn sample(&self, at: FrameRef) -> Result<Sample, DataError> {
        let mut s = self.sample_without_images(at)?;
        s.images = s
            .frames
            .iter()
            .map(|&f| self.images(f))
            .collect::<Result<_, _>>()?;
        Ok(s)
    }

    pub fn batch(&self, frames: &[FrameRef]) -> Result<Batch, DataError> {
        Ok(Batch {
            samples: frames
                .iter()
                .map(|&f| self.sample(f))
                .collect::<Result<_, _>>()?,
        })
    }

    pub fn batch_without_images(&self, frames: &[FrameRef]) -> Result<Batch, DataError> {
        Ok(Batch {
            samples: frames
                .iter()
                .map(|&f| self.sample_without_images(f))
                .collect::<Result<_, _>>()?,
        })
    }

    /// A hard negative for `anchor`: uniform among the frames of its episode at
    /// |Δt| ≥ `negative_min_gap`; `None` when the episode has none.
    pub fn tcl_negative<R: Rng + ?Sized>(&self, anchor: FrameRef, rng: &mut R) -> Option<FrameRef> {
        let len = self.episode_len(anchor);
        let gap = self.cfg.negative_min_gap.max(1);
        let n = negative_count(anchor.frame, len, gap);
        if n == 0 {
            return None;
        }
        let before = (anchor.frame + 1).saturating_sub(gap);
        let pick = rng.random_range(0..n);
        let frame = if pick < before {
            pick
        } else {
            anchor.frame + gap + (pick - before)
        };
        Some(FrameRef { frame, ..anchor })
    }

    /// A TCL triplet for `anchor`; `rng` draws the negative and the augmentations.
    pub fn tcl_triplet<R: Rng + ?Sized>(
        &self,
        anchor: FrameRef,
        aug: &AugmentConfig,
        rng: &mut R,
    ) -> Result<TclTriplet, DataError> {
        let d = self.check(anchor)?;
        let negative = self.tcl_negative(anchor, rng).ok_or_else(|| DataError::Incompatible {
            path: d.episodes()[anchor.episode].file.clone(),
            problem: format!(
                "frame {} has no frame at |Δt| ≥ {} in its episode of {} frames (not a TCL anchor: see tcl_anchors)",
                anchor.frame,
                self.cfg.negative_min_gap,
                self.episode_len(anchor)
            ),
        })?;
        let anchor_images = self.images(anchor)?;
        let mut positive_images = Vec::with_capacity(anchor_images.len());
        let mut positive_augment = Vec::with_capacity(anchor_images.len());
        for img in &anchor_images {
            let p = AugmentParams::draw(aug, img.height() as usize, img.width() as usize, rng);
            positive_images.push(p.apply_rgb8(img));
            positive_augment.push(p);
        }
        Ok(TclTriplet {
            anchor,
            negative,
            instruction: d.instruction(anchor.episode, anchor.frame).to_string(),
            anchor_images,
            positive_images,
            positive_augment,
            negative_images: self.images(negative)?,
        })
    }

    /// Triplets for a batch of anchors, drawn from an RNG fixed by `(seed, step)`.
    pub fn tcl_batch(
        &self,
        anchors: &[FrameRef],
        aug: &AugmentConfig,
        seed: u64,
        step: u64,
    ) -> Result<Vec<TclTriplet>, DataError> {
        let mut rng = epoch_rng(seed ^ TCL_STREAM, step);
        anchors
            .iter()
            .map(|&a| self.tcl_triplet(a, aug, &mut rng))
            .collect()
    }
}

/// Mixed into the seed of TCL draws so they do not replay the shuffle's stream.
const TCL_STREAM: u64 = 0x7C1_5EED;

/// An RNG fixed by `(seed, epoch)`, the two mixed so nearby pairs give unrelated streams.
fn epoch_rng(seed: u64, epoch: u64) -> StdRng {
    StdRng::seed_from_u64(seed ^ epoch.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::lerobot::{synthetic_episode, writer::write_dataset};

    /// A dataset of one task with episodes of the given lengths; episode i carries tag
    /// `tag0 + i` in its state, action and pixel (0, 0).
    fn dataset(dir: &std::path::Path, task: &str, lens: &[usize], tag0: f32) -> LeRobotDataset {
        let eps: Vec<_> = lens
            .iter()
            .enumerate()
            .map(|(i, &n)| synthetic_episode(task, n, tag0 + i as f32))
            .collect();
        write_dataset(dir, 10.0, &eps).unwrap();
        LeRobotDataset::open(dir).unwrap()
    }

    fn tiny_cfg() -> SampleConfig {
        SampleConfig::from_policy(&PolicyConfig::tiny())
    }

    #[test]
    fn history_offsets_step_by_k_and_clamp_at_the_episode_start() {
        let offsets = tiny_cfg().history_offsets;
        assert_eq!(frames_back(48, &offsets), vec![0, 16, 32, 48]);
        assert_eq!(frames_back(100, &offsets), vec![52, 68, 84, 100]);
        assert_eq!(frames_back(40, &offsets), vec![0, 8, 24, 40]);
        assert_eq!(frames_back(20, &offsets), vec![0, 0, 4, 20]);
        assert_eq!(frames_back(0, &offsets), vec![0, 0, 0, 0]);
        assert_eq!(frames_back(7, &[0]), vec![7]);
    }

    #[test]
    fn the_sample_spacing_is_the_configs_history_stride_else_the_horizon() {
        assert_eq!(tiny_cfg().history_offsets, vec![48, 32, 16, 0]);
        let mut cfg = PolicyConfig::tiny();
        cfg.hamlet.history_stride = Some(4);
        let sc = SampleConfig::from_policy(&cfg);
        assert_eq!(
            (sc.history_offsets, sc.action_horizon),
            (vec![12, 8, 4, 0], 16)
        );
        assert_eq!(sc.negative_min_gap, 16, "TCL's gap stays the horizon");
    }

    #[test]
    fn recent_entries_are_sampled_between_the_spaced_ones_and_the_target() {
        let mut cfg = PolicyConfig::tiny();
        cfg.hamlet.history_recent = vec![4];
        let sc = SampleConfig::from_policy(&cfg);
        assert_eq!(sc.history_offsets, vec![48, 32, 16, 4, 0]);
        assert_eq!(
            frames_back(100, &sc.history_offsets),
            vec![52, 68, 84, 96, 100]
        );
        assert_eq!(frames_back(10, &sc.history_offsets), vec![0, 0, 0, 6, 10]);
    }

    #[test]
    fn action_chunks_repeat_the_last_action_past_the_end() {
        let (rows, pad) = action_rows(30, 16, 40);
        assert_eq!(
            rows,
            [30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 39, 39, 39, 39, 39, 39]
        );
        assert_eq!(pad.iter().filter(|p| **p).count(), 6);
        assert!(!pad[9] && pad[10]);
        let (rows, pad) = action_rows(0, 16, 40);
        assert_eq!(rows, (0..16).collect::<Vec<_>>());
        assert!(pad.iter().all(|p| !p));
    }

    #[test]
    fn hold_dims_are_zero_past_the_episode_end_and_the_rest_repeats() {
        let tmp = tempfile::tempdir().unwrap();
        let d = dataset(tmp.path(), "pick the cube", &[40], 1.0);
        let mut cfg = tiny_cfg();
        cfg.pad_hold_dims = vec![0];
        let m = MultiDataset::new(vec![d], cfg).unwrap();
        let s = m
            .sample_without_images(FrameRef {
                dataset: 0,
                episode: 0,
                frame: 35,
            })
            .unwrap();
        let rows: Vec<&[f32]> = s.actions.chunks(4).collect();
        // frames 35 … 39 are the episode's own actions, untouched
        for (j, row) in rows[..5].iter().enumerate() {
            assert_eq!(*row, [35.5 + j as f32, 1.0, 0.0, 0.0], "row {j}");
        }
        // past the end: the held dimension is 0, the others repeat frame 39's action
        for (j, row) in rows[5..].iter().enumerate() {
            assert_eq!(*row, [0.0, 1.0, 0.0, 0.0], "padded row {}", j + 5);
        }
        assert!(s.action_is_pad[5..].iter().all(|p| *p) && !s.action_is_pad[4]);
    }

    #[test]
    fn a_trimmed_end_is_neither_target_nor_action_row_and_only_that_dataset_is_trimmed() {
        let tmp = tempfile::tempdir().unwrap();
        let a = dataset(&tmp.path().join("a"), "pick the cube", &[40, 30], 1.0);
        let b = dataset(&tmp.path().join("b"), "stack the cups", &[20], 5.0);
        let m = MultiDataset::new(vec![a, b], tiny_cfg())
            .unwrap()
            .with_trim_end(&[16, 0])
            .unwrap();
        // 24 + 14 frames kept of dataset 0, all 20 of dataset 1
        assert_eq!(m.len(), 24 + 14 + 20);
        let frames = m.frames();
        assert_eq!(frames.len(), m.len());
        let last_of = |d: usize, e: usize| {
            frames
                .iter()
                .filter(|f| f.dataset == d && f.episode == e)
                .map(|f| f.frame)
                .max()
        };
        assert_eq!(
            (last_of(0, 0), last_of(0, 1), last_of(1, 0)),
            (Some(23), Some(13), Some(19))
        );
        // frame 20 of the 40-frame episode: rows 20 … 23 are its own, then frame 23's repeats,
        // exactly as for an episode recorded 24 frames long
        let at = FrameRef {
            dataset: 0,
            episode: 0,
            frame: 20,
        };
        let s = m.sample_without_images(at).unwrap();
        let firsts: Vec<f32> = s.actions.chunks(4).map(|r| r[0]).collect();
        assert_eq!(firsts[..4], [20.5, 21.5, 22.5, 23.5]);
        assert!(firsts[4..].iter().all(|&x| x == 23.5));
        assert_eq!(s.action_is_pad.iter().filter(|p| **p).count(), 12);
        // the history still reaches back as before
        assert_eq!(
            s.frames.iter().map(|f| f.frame).collect::<Vec<_>>(),
            vec![0, 0, 4, 20]
        );
        // a left-out frame is refused as a target, with the reason; its images stay readable
        // (the feature cache computes whole chunks of the recorded episode)
        let err = m
            .sample_without_images(FrameRef { frame: 30, ..at })
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("frame 30 is in the 16 frames trimmed"),
            "{err}"
        );
        assert!(m.images(FrameRef { frame: 39, ..at }).is_ok());
        // TCL anchors and negatives see the kept frames only
        assert!(m
            .tcl_anchors()
            .iter()
            .all(|f| f.dataset == 1 || f.frame < if f.episode == 0 { 24 } else { 14 }));
    }

    #[test]
    fn a_trim_must_leave_every_episode_a_frame_and_name_one_count_per_dataset() {
        let tmp = tempfile::tempdir().unwrap();
        let d = dataset(tmp.path(), "pick the cube", &[40, 16], 1.0);
        let err = MultiDataset::new(vec![d.clone()], tiny_cfg())
            .unwrap()
            .with_trim_end(&[16])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("episode 1 has 16 frames; trimming 16 from its end would leave none"),
            "{err}"
        );
        assert!(err.contains("episode_000001.parquet"), "{err}");
        let err = MultiDataset::new(vec![d.clone()], tiny_cfg())
            .unwrap()
            .with_trim_end(&[1, 2])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("2 frame counts to trim for 1 datasets"),
            "{err}"
        );
        // no trim, or 0, is the dataset as recorded
        let whole = MultiDataset::new(vec![d.clone()], tiny_cfg()).unwrap();
        let zero = MultiDataset::new(vec![d], tiny_cfg())
            .unwrap()
            .with_trim_end(&[0])
            .unwrap();
        assert_eq!(whole.frames(), zero.frames());
        assert_eq!(whole.len(), 56);
    }

    #[test]
    fn a_sample_carries_its_history_state_actions_and_images() {
        let tmp = tempfile::tempdir().unwrap();
        let d = dataset(tmp.path(), "pick the cube", &[30, 40], 0.0);
        let m = MultiDataset::new(vec![d], tiny_cfg()).unwrap();
        let at = FrameRef {
            dataset: 0,
            episode: 1,
            frame: 35,
        };
        let s = m.sample(at).unwrap();
        assert_eq!(
            s.frames.iter().map(|f| f.frame).collect::<Vec<_>>(),
            vec![0, 3, 19, 35]
        );
        assert!(s.frames.iter().all(|f| f.episode == 1 && f.dataset == 0));
        assert_eq!(s.state, vec![35.0, 1.0, 0.0, 0.0]);
        assert_eq!(s.actions.len(), 16 * 4);
        let firsts: Vec<f32> = s.actions.chunks(4).map(|a| a[0]).collect();
        assert_eq!(firsts[..5], [35.5, 36.5, 37.5, 38.5, 39.5]);
        assert!(firsts[5..].iter().all(|&a| a == 39.5));
        assert_eq!(s.action_is_pad.iter().filter(|p| **p).count(), 11);
        assert_eq!(s.instruction, "pick the cube");
        assert_eq!(s.images.len(), 4);
        for (t, frame) in [0, 3, 19, 35].into_iter().enumerate() {
            assert_eq!(s.images[t].len(), 2);
            for (c, img) in s.images[t].iter().enumerate() {
                assert_eq!(
                    img.get_pixel(0, 0).0,
                    [frame as u8, 1, c as u8],
                    "history {t}, camera {c}"
                );
            }
        }
        let b = m.batch(&[at, FrameRef { frame: 0, ..at }]).unwrap();
        assert_eq!(b.states().len(), 2 * 4);
        assert_eq!(b.actions().len(), 2 * 16 * 4);
        assert!(m
            .sample(FrameRef { frame: 40, ..at })
            .unwrap_err()
            .to_string()
            .contains("frame 40 does not exist"));
    }

    #[test]
    fn camera_order_follows_the_config() {
        let tmp = tempfile::tempdir().unwrap();
        let d = dataset(tmp.path(), "pick the cube", &[20], 0.0);
        let mut cfg = tiny_cfg();
        cfg.cameras.reverse();
        let m = MultiDataset::new(vec![d], cfg).unwrap();
        let imgs = m
            .images(FrameRef {
                dataset: 0,
                episode: 0,
                frame: 2,
            })
            .unwrap();
        assert_eq!(imgs[0].get_pixel(0, 0).0[2], 1); // wrist first
        assert_eq!(imgs[1].get_pixel(0, 0).0[2], 0);
    }

    #[test]
    fn hard_negatives_are_far_enough_and_uniform() {
        let tmp = tempfile::tempdir().unwrap();
        let d = dataset(tmp.path(), "pick the cube", &[40, 20], 0.0);
        let m = MultiDataset::new(vec![d], tiny_cfg()).unwrap();
        let mut rng = StdRng::seed_from_u64(11);
        // anchor 20 of 40 frames: valid negatives are 0..=4 and 36..=39
        let anchor = FrameRef {
            dataset: 0,
            episode: 0,
            frame: 20,
        };
        let mut counts = [0usize; 40];
        for _ in 0..9000 {
            let n = m.tcl_negative(anchor, &mut rng).unwrap();
            assert_eq!((n.dataset, n.episode), (0, 0));
            counts[n.frame] += 1;
        }
        for (f, &c) in counts.iter().enumerate() {
            if f <= 4 || f >= 36 {
                assert!(
                    (850..1150).contains(&c),
                    "frame {f} drawn {c} times of 9000, expected ~1000"
                );
            } else {
                assert_eq!(c, 0, "frame {f} is within 16 frames of the anchor");
            }
        }
        // every anchor's negatives keep |Δt| ≥ 16
        for a in m.tcl_anchors() {
            for _ in 0..20 {
                let n = m.tcl_negative(a, &mut rng).unwrap();
                assert!(n.frame.abs_diff(a.frame) >= 16 && n.episode == a.episode);
            }
        }
        // a 20-frame episode: frames 4..=15 have nothing 16 away
        let anchors = m.tcl_anchors();
        let short: Vec<usize> = anchors
            .iter()
            .filter(|a| a.episode == 1)
            .map(|a| a.frame)
            .collect();
        assert_eq!(short, vec![0, 1, 2, 3, 16, 17, 18, 19]);
        assert_eq!(anchors.iter().filter(|a| a.episode == 0).count(), 40);
        assert!(m
            .tcl_negative(
                FrameRef {
                    dataset: 0,
                    episode: 1,
                    frame: 10
                },
                &mut rng
            )
            .is_none());
    }

    #[test]
    fn tcl_triplets_pair_an_augmented_positive_with_a_distant_negative() {
        let tmp = tempfile::tempdir().unwrap();
        let d = dataset(tmp.path(), "pick the cube", &[40], 0.0);
        let m = MultiDataset::new(vec![d], tiny_cfg()).unwrap();
        let anchors = m.tcl_anchors();
        let aug = AugmentConfig {
            color_p: 1.0,
            ..AugmentConfig::default()
        };
        let a = m.tcl_batch(&anchors[..8], &aug, 42, 0).unwrap();
        let b = m.tcl_batch(&anchors[..8], &aug, 42, 0).unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert_eq!((x.anchor, x.negative), (y.anchor, y.negative));
            assert_eq!(x.positive_images, y.positive_images);
            assert!(x.negative.frame.abs_diff(x.anchor.frame) >= 16);
            assert_eq!(x.anchor_images.len(), 2);
            assert_eq!(
                x.negative_images[0].get_pixel(0, 0)[0] as usize,
                x.negative.frame
            );
            assert_eq!(x.positive_augment.len(), 2);
            assert!(x.positive_augment.iter().all(|p| p.color.is_some()));
            assert_ne!(x.positive_images[0], x.anchor_images[0]);
        }
    }

    #[test]
    fn shuffling_is_deterministic_by_seed_and_epoch() {
        let tmp = tempfile::tempdir().unwrap();
        let d = dataset(tmp.path(), "pick the cube", &[25, 30], 0.0);
        let m = MultiDataset::new(vec![d], tiny_cfg()).unwrap();
        let a = m.epoch_batches(5, 0, 8);
        assert_eq!(a, m.epoch_batches(5, 0, 8));
        assert_ne!(a, m.epoch_batches(5, 1, 8));
        assert_ne!(a, m.epoch_batches(6, 0, 8));
        assert_eq!(a.len(), 7);
        assert_eq!(a.last().unwrap().len(), 55 - 6 * 8);
        let mut all: Vec<FrameRef> = a.concat();
        assert_ne!(all, m.frames());
        all.sort();
        assert_eq!(all, m.frames());
    }

    #[test]
    fn several_datasets_keep_their_instructions() {
        let (t1, t2) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let a = dataset(t1.path(), "pick the cube twice", &[20, 20], 0.0);
        let b = dataset(t2.path(), "swap the two cubes", &[30], 10.0);
        let m = MultiDataset::new(vec![a, b], tiny_cfg()).unwrap();
        assert_eq!(m.len(), 70);
        assert_eq!(
            m.instructions(),
            vec!["pick the cube twice", "swap the two cubes"]
        );
        let frames = MultiDataset::shuffled(&m.frames(), 1, 0);
        let batch = m.batch_without_images(&frames[..20]).unwrap();
        for s in &batch.samples {
            let want = if s.at.dataset == 0 {
                "pick the cube twice"
            } else {
                "swap the two cubes"
            };
            assert_eq!(s.instruction, want);
            assert!(s.images.is_empty());
            let tag = if s.at.dataset == 0 {
                s.at.episode as f32
            } else {
                10.0
            };
            assert_eq!(s.state[1], tag);
        }
        assert!(
            batch.samples.iter().any(|s| s.at.dataset == 1)
                && batch.samples.iter().any(|s| s.at.dataset == 0)
        );
        let stats = m.stats().unwrap();
        // state[0] is the frame index: 0..20 twice and 0..30
        let want = (2.0 * 190.0 + 435.0) / 70.0;
        assert!((stats.state.mean[0] - want).abs() < 1e-4);
        assert_eq!((stats.state.min[1], stats.state.max[1]), (0.0, 10.0));
        assert_eq!(stats.action.max[0], 29.5);
    }

    #[test]
    fn incompatible_datasets_are_named() {
        let tmp = tempfile::tempdir().unwrap();
        let d = dataset(tmp.path(), "pick the cube", &[20], 0.0);
        let mut cfg = tiny_cfg();
        cfg.cameras[1].name = "side".into();
        let e = MultiDataset::new(vec![d.clone()], cfg)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&tmp.path().display().to_string()) && e.contains("\"side\""),
            "{e}"
        );
        let mut cfg = tiny_cfg();
        cfg.state_dim = 6;
        let e = MultiDataset::new(vec![d], cfg).unwrap_err().to_string();
        assert!(
            e.contains("observation.state has 4 dimensions, the model expects 6"),
            "{e}"
        );
    }
}
