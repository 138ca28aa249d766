//! Offline open-loop replay: how far a checkpoint's action chunks are from the demonstrations.
//!
//! Each recorded episode is fed to the policy exactly as a client would serve it — one call
//! every `actions_per_call` frames (the whole chunk unless the checkpoint says less), through [`Policy::step`] with the episode's own history — and
//! each predicted chunk is compared with the next recorded actions. No simulator is involved,
//! so this is the cheap check to run before a closed-loop evaluation: a policy whose chunks are
//! no closer to the expert than the dataset's mean action has not learned to use its inputs.

use std::path::PathBuf;

use serde::Serialize;

use crate::data::LeRobotDataset;
use crate::model::config::MemoryMode;
use crate::model::policy::{noise_seed, Policy, Rgb8Image, StepInput};

/// Errors of one dimension, in normalized units ([-1, 1] under min-max statistics).
#[derive(Debug, Clone, Default, Serialize)]
pub struct ChunkError {
    /// Mean |predicted − recorded| over every compared action of every chunk.
    pub mean_abs: f64,
    /// The same, for the first action of each chunk only (the one executed soonest).
    pub first_action_mean_abs: f64,
    /// Mean |dataset mean − recorded|: what a policy that ignores its inputs would score.
    pub mean_action_baseline: f64,
    /// Per action dimension, `mean_abs`.
    pub per_dim: Vec<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct DatasetReplay {
    pub dataset: PathBuf,
    pub episodes: usize,
    pub calls: usize,
    pub error: ChunkError,
}

#[derive(Debug, Clone, Serialize)]
pub struct ReplayReport {
    pub memory_mode: String,
    pub datasets: Vec<DatasetReplay>,
}

/// Which episodes of each dataset to replay.
#[derive(Debug, Clone, Copy)]
pub struct EpisodeRange {
    pub first: usize,
    pub count: usize,
}

#[derive(Default)]
struct Accumulator {
    abs: f64,
    first_abs: f64,
    baseline_abs: f64,
    per_dim: Vec<f64>,
    per_dim_n: Vec<usize>,
    n: usize,
    first_n: usize,
}

impl Accumulator {
    fn new(dims: usize) -> Self {
        Accumulator {
            per_dim: vec![0.0; dims],
            per_dim_n: vec![0; dims],
            ..Default::default()
        }
    }

    fn add(&mut self, row: usize, predicted: &[f32], recorded: &[f32], mean: &[f32]) {
        for (d, ((p, r), m)) in predicted.iter().zip(recorded).zip(mean).enumerate() {
            let e = (p - r).abs() as f64;
            self.abs += e;
            self.baseline_abs += (m - r).abs() as f64;
            self.per_dim[d] += e;
            self.per_dim_n[d] += 1;
            self.n += 1;
            if row == 0 {
                self.first_abs += e;
                self.first_n += 1;
            }
        }
    }

    fn finish(&self) -> ChunkError {
        let div = |x: f64, n: usize| if n == 0 { 0.0 } else { x / n as f64 };
        ChunkError {
            mean_abs: div(self.abs, self.n),
            first_action_mean_abs: div(self.first_abs, self.first_n),
            mean_action_baseline: div(self.baseline_abs, self.n),
            per_dim: self
                .per_dim
                .iter()
                .zip(&self.per_dim_n)
                .map(|(&x, &n)| div(x, n))
                .collect(),
        }
    }
}

/// Replays `episodes` of every dataset through `policy`.
pub fn replay(
    policy: &Policy,
    datasets: &[(PathBuf, LeRobotDataset)],
    episodes: EpisodeRange,
) -> anyhow::Result<ReplayReport> {
    let cfg = policy.config();
    // One call per served chunk, as a client would call (the checkpoint's actions per call).
    let (k, a) = (policy.actions_per_call(), cfg.embodiment.action_dim);
    let stats = policy.stats();
    let mut out = Vec::new();
    for (path, ds) in datasets {
        if ds.action_dim() != a {
            anyhow::bail!(
                "{}: actions have {} dims; the checkpoint expects action_dim {a}",
                path.display(),
                ds.action_dim()
            );
        }
        let cameras: Vec<usize> = cfg
            .embodiment
            .cameras
            .iter()
            .map(|c| {
                ds.camera_index(&c.name).ok_or_else(|| {
                    anyhow::anyhow!(
                        "{}: no camera {:?} (the checkpoint's cameras: {:?})",
                        path.display(),
                        c.name,
                        cfg.embodiment
                            .cameras
                            .iter()
                            .map(|c| &c.name)
                            .collect::<Vec<_>>()
                    )
                })
            })
            .collect::<Result<_, _>>()?;
        let mean = normalized_mean_action(policy, ds);
        let mut acc = Accumulator::new(a);
        let (mut calls, mut replayed) = (0, 0);
        let last = (episodes.first + episodes.count).min(ds.episodes().len());
        for e in episodes.first..last {
            let episode = &ds.episodes()[e];
            let mut memory = policy.new_memory();
            let id = format!("replay-{}-{e}", path.display());
            for (call, frame) in (0..episode.len()).step_by(k).enumerate() {
                let images = cameras
                    .iter()
                    .map(|&c| {
                        let img = ds.image(e, c, frame)?;
                        Ok(Rgb8Image {
                            height: img.height(),
                            width: img.width(),
                            data: img.into_raw(),
                        })
                    })
                    .collect::<Result<Vec<_>, crate::data::DataError>>()?;
                let input = StepInput {
                    images,
                    state: episode.state(frame).to_vec(),
                    tokens: policy.tokenize(ds.instruction(e, frame))?,
                    noise_seed: noise_seed(&id, call as u64),
                };
                let answer = policy.step(&[input], std::slice::from_mut(&mut memory))?;
                for row in 0..k.min(episode.len() - frame) {
                    let predicted = stats.normalize_action(&answer[0].actions[row * a..][..a]);
                    let recorded = stats.normalize_action(episode.action(frame + row));
                    acc.add(row, &predicted, &recorded, &mean);
                }
                calls += 1;
            }
            replayed += 1;
        }
        out.push(DatasetReplay {
            dataset: path.clone(),
            episodes: replayed,
            calls,
            error: acc.finish(),
        });
    }
    Ok(ReplayReport {
        memory_mode: policy.memory_mode().as_str().to_string(),
        datasets: out,
    })
}

/// The dataset's mean action, normalized with the checkpoint's statistics.
fn normalized_mean_action(policy: &Policy, ds: &LeRobotDataset) -> Vec<f32> {
    let a = ds.action_dim();
    let mut sum = vec![0f64; a];
    let mut n = 0usize;
    for ep in ds.episodes() {
        for row in ep.actions().chunks(a) {
            for (s, &x) in sum
                .iter_mut()
                .zip(policy.stats().normalize_action(row).iter())
            {
                *s += x as f64;
            }
            n += 1;
        }
    }
    sum.iter().map(|s| (s / n.max(1) as f64) as f32).collect()
}

/// A table of the report, one line per dataset.
pub fn render(report: &ReplayReport) -> String {
    let mut s = format!(
        "open-loop replay, memory mode {} (normalized units; baseline = the dataset's mean action)\n\
         {:<28} {:>8} {:>6} {:>10} {:>10} {:>10}  per dim\n",
        report.memory_mode, "dataset", "episodes", "calls", "chunk |Δ|", "first |Δ|", "baseline"
    );
    for d in &report.datasets {
        let name = d
            .dataset
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| d.dataset.display().to_string());
        let dims: Vec<String> = d.error.per_dim.iter().map(|x| format!("{x:.3}")).collect();
        s += &format!(
            "{:<28} {:>8} {:>6} {:>10.4} {:>10.4} {:>10.4}  [{}]\n",
            name,
            d.episodes,
            d.calls,
            d.error.mean_abs,
            d.error.first_action_mean_abs,
            d.error.mean_action_baseline,
            dims.join(", ")
        );
    }
    s
}

/// Replays with the checkpoint's (or an overridden) memory mode.
pub fn load_and_replay(
    checkpoint: Option<&std::path::Path>,
    memory_mode: Option<MemoryMode>,
    data: &[PathBuf],
    episodes: EpisodeRange,
) -> anyhow::Result<ReplayReport> {
    let policy = match checkpoint {
        Some(dir) => Policy::load(dir, memory_mode)?,
        None => Policy::builtin(memory_mode)?,
    };
    let datasets = data
        .iter()
        .map(|p| Ok((p.clone(), LeRobotDataset::open(p)?)))
        .collect::<Result<Vec<_>, crate::data::DataError>>()?;
    replay(&policy, &datasets, episodes)
}
