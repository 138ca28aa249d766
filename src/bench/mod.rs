//! `hamlet bench`: measurements of the policy itself, in-process, without the server around it.
//!
//! - [`efficiency`]: the paper's efficiency table (Table 4) measured on this machine —
//!   single-frame, multi-frame and HAMLET at several history lengths, same weights and inputs,
//!   latency and peak memory per step with their ratios to single-frame.
//! - [`step`]: the time of one policy step at a few batch sizes.
//! - [`stats`]: median and percentiles.
//!
//! Both benchmarks drive [`Workload`]s: a policy plus one episode memory per batch slot, fed
//! deterministic synthetic observations, so every configuration sees exactly the same inputs.
//! Peak memory comes from the counting global allocator ([`crate::metrics::alloc`]), which only
//! the `hamlet` binary installs; elsewhere it is reported as unavailable, never as zero.

pub mod efficiency;
pub mod stats;
pub mod step;

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Subcommand;

use crate::metrics::alloc::PeakWindow;
use crate::model::checkpoint::Checkpoint;
use crate::model::policy::{noise_seed, Policy, Rgb8Image, StageTimes, StepInput};
use crate::session::EpisodeMemory;

pub use efficiency::EfficiencyArgs;
pub use step::StepArgs;

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// The paper's efficiency table (Table 4) measured here: latency and peak memory per step of
    /// single-frame, multi-frame and HAMLET at several history lengths, as ratios to single-frame.
    Efficiency(EfficiencyArgs),
    /// Time of one policy step at a few batch sizes (median, p90, per-episode time, steps/s).
    Step(StepArgs),
}

/// Runs a parsed `hamlet bench` command.
pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Efficiency(args) => efficiency::run(args),
        BenchCommand::Step(args) => step::run(args),
    }
}

/// Prints a report's Markdown and writes it and the JSON where `--markdown` / `--json` ask.
pub(crate) fn print_and_save<R: serde::Serialize>(
    markdown: &str,
    report: &R,
    markdown_path: Option<&Path>,
    json_path: Option<&Path>,
) -> anyhow::Result<()> {
    println!("{markdown}");
    if let Some(path) = markdown_path {
        std::fs::write(path, markdown)
            .with_context(|| format!("cannot write --markdown {}", path.display()))?;
    }
    if let Some(path) = json_path {
        let json = serde_json::to_string_pretty(report)?;
        std::fs::write(path, json + "\n")
            .with_context(|| format!("cannot write --json {}", path.display()))?;
    }
    Ok(())
}

/// The checkpoint to measure: a directory, or the built-in model when none is given.
///
/// Measured as the paper measures a policy step: one call per whole action chunk, so the history
/// holds T entries. A checkpoint's `actions_per_call` (the built-in model's 4) is cleared here:
/// it changes how often a call comes, not what one call costs, except that a strided history
/// also keeps the calls between its entries, which the paper's memory column does not count.
pub(crate) fn load_checkpoint(dir: Option<&Path>) -> anyhow::Result<(Checkpoint, String)> {
    let (mut ckpt, name) = match dir {
        Some(dir) => {
            let ckpt = Checkpoint::load(dir)
                .with_context(|| format!("cannot load checkpoint {}", dir.display()))?;
            (ckpt, dir.display().to_string())
        }
        None => (
            Checkpoint::builtin().context("cannot build the built-in model")?,
            "built-in".into(),
        ),
    };
    ckpt.config.action_head.actions_per_call = None;
    Ok((ckpt, name))
}

/// The same checkpoint with only `config.hamlet.history_length` changed. The weights do not
/// depend on T (the memory module has no length limit; RoPE positions are computed per call),
/// so this is how one checkpoint is measured at history 4 and 8. Tensors are shared, not copied.
pub fn with_history_length(ckpt: &Checkpoint, history_length: usize) -> anyhow::Result<Checkpoint> {
    let mut out = ckpt.clone();
    out.config.hamlet.history_length = history_length;
    out.config
        .validate()
        .map_err(|m| anyhow::anyhow!("history length {history_length}: {m}"))?;
    Ok(out)
}

/// The machine the numbers came from, printed with every result.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MachineInfo {
    /// Logical CPUs this process may use (what `nproc` prints).
    pub cpus: usize,
    /// `model name` from /proc/cpuinfo, or "unknown".
    pub cpu_model: String,
    pub os: String,
    /// Threads candle's CPU kernels use (`RAYON_NUM_THREADS`, else every CPU).
    pub compute_threads: usize,
    /// /proc/loadavg's 1-minute load when the run started: other work on the machine shifts
    /// absolute times (the interleaving keeps the ratios fair, not the milliseconds).
    pub load_average: Option<f64>,
}

impl MachineInfo {
    pub fn detect() -> Self {
        let cpus = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1);
        let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|text| {
                text.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, v)| v.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".into());
        let load_average = std::fs::read_to_string("/proc/loadavg")
            .ok()
            .and_then(|t| t.split_whitespace().next().and_then(|v| v.parse().ok()));
        MachineInfo {
            cpus,
            cpu_model,
            os: format!("{} {}", std::env::consts::OS, std::env::consts::ARCH),
            compute_threads: candle_core::utils::get_num_threads(),
            load_average,
        }
    }

    pub fn describe(&self) -> String {
        let load = self
            .load_average
            .map(|l| format!(", load average {l:.2} at start"))
            .unwrap_or_default();
        format!(
            "{} CPU(s) (nproc), {}, {}, candle CPU backend with {} thread(s){load}",
            self.cpus, self.cpu_model, self.os, self.compute_threads
        )
    }
}

/// One measured step.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sample {
    /// Wall time of `Policy::step` for the whole batch.
    pub latency: Duration,
    /// Stage times of the batch (each episode is charged the batch's stage time).
    pub stages: StageTimes,
    /// Peak bytes allocated during the step above the level just before it; `None` without the
    /// counting allocator.
    pub peak_bytes: Option<usize>,
}

/// A policy with `batch` running episodes. Episode ids (and so the noise seeds) and the
/// observations depend only on (slot, step), so two workloads over different policies see the
/// same inputs step for step.
pub(crate) struct Workload {
    pub policy: Policy,
    memories: Vec<EpisodeMemory>,
    episode_ids: Vec<String>,
    tokens: Vec<u32>,
    next_step: u64,
}

impl Workload {
    pub fn new(policy: Policy, batch: usize) -> anyhow::Result<Self> {
        anyhow::ensure!(batch >= 1, "batch size must be at least 1");
        // One instruction for every slot: equal token counts run as one batched forward pass.
        let instruction = policy
            .config()
            .embodiment
            .instructions
            .first()
            .cloned()
            .unwrap_or_else(|| "pick up the cube".into());
        let tokens = policy
            .tokenize(&instruction)
            .with_context(|| format!("cannot tokenize {instruction:?}"))?;
        let memories = (0..batch).map(|_| policy.new_memory()).collect();
        let episode_ids = (0..batch).map(|b| format!("bench-episode-{b}")).collect();
        Ok(Workload {
            policy,
            memories,
            episode_ids,
            tokens,
            next_step: 0,
        })
    }

    /// Steps every episode once. Inputs are built before the timer and the peak window open, as
    /// the server decodes a request before the step; outputs are dropped after both close.
    pub fn step(&mut self) -> anyhow::Result<Sample> {
        let step = self.next_step;
        let inputs: Vec<StepInput> = (0..self.memories.len())
            .map(|slot| StepInput {
                images: synthetic_images(&self.policy, slot, step),
                state: synthetic_state(self.policy.config().embodiment.state_dim, slot, step),
                tokens: self.tokens.clone(),
                noise_seed: noise_seed(&self.episode_ids[slot], step),
            })
            .collect();
        let window = PeakWindow::start();
        let started = Instant::now();
        let outputs = self.policy.step(&inputs, &mut self.memories)?;
        let latency = started.elapsed();
        let peak_bytes = window.peak_above_baseline();
        self.next_step += 1;
        let stages = outputs.first().map(|o| o.timing).unwrap_or_default();
        drop(outputs);
        Ok(Sample {
            latency,
            stages,
            peak_bytes,
        })
    }

    /// Bytes of the first episode's stored history (what the peak leaves out, because it exists
    /// before the step).
    pub fn history_bytes(&self) -> usize {
        self.memories.first().map(|m| m.bytes()).unwrap_or(0)
    }
}

/// A moving pattern per camera, different at every step and slot, so the multi-frame window
/// and the HAMLET memory hold distinct frames (nothing a cache could exploit).
fn synthetic_images(policy: &Policy, slot: usize, step: u64) -> Vec<Rgb8Image> {
    policy
        .config()
        .embodiment
        .cameras
        .iter()
        .enumerate()
        .map(|(cam, spec)| {
            let n = spec.height as usize * spec.width as usize * 3;
            let shift = (step as usize * 13 + slot * 31 + cam * 101) % 251;
            Rgb8Image {
                height: spec.height,
                width: spec.width,
                data: (0..n).map(|i| ((i * 7 + shift) % 251) as u8).collect(),
            }
        })
        .collect()
}

fn synthetic_state(dim: usize, slot: usize, step: u64) -> Vec<f32> {
    (0..dim)
        .map(|i| ((step as f32 * 0.05 + slot as f32 * 0.3 + i as f32) * 0.7).sin() * 0.5)
        .collect()
}

/// Runs `steps_each` steps of every workload, `round` steps of one before moving to the next and
/// around again, so that machine noise (other processes, frequency changes, a build next door)
/// lands on every configuration alike instead of on whichever ran last.
pub(crate) fn round_robin(
    workloads: &mut [Workload],
    labels: &[String],
    steps_each: usize,
    round: usize,
    progress: &indicatif::ProgressBar,
    mut record: impl FnMut(usize, Sample),
) -> anyhow::Result<()> {
    let round = round.max(1);
    let mut done = vec![0usize; workloads.len()];
    while done.iter().any(|&d| d < steps_each) {
        for (i, workload) in workloads.iter_mut().enumerate() {
            let k = round.min(steps_each - done[i]);
            if k == 0 {
                continue;
            }
            progress.set_message(labels.get(i).cloned().unwrap_or_default());
            for _ in 0..k {
                let sample = workload.step().with_context(|| {
                    format!(
                        "step of {}",
                        labels.get(i).map(String::as_str).unwrap_or("?")
                    )
                })?;
                record(i, sample);
                progress.inc(1);
            }
            done[i] += k;
        }
    }
    Ok(())
}

/// A progress bar on stderr (hidden when stderr is not a terminal). No steady tick: a ticking
/// thread would allocate inside the peak-memory windows.
pub(crate) fn progress_bar(total: u64) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(total);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{msg:>16} [{bar:40}] {pos}/{len} steps {elapsed_precise} (eta {eta})",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

/// The unit of a peak-memory column: KiB while every value is small (hamlet-tiny's steps peak
/// at a few MiB, where MiB with two decimals hides the differences), MiB for real model sizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ByteUnit {
    KiB,
    MiB,
}

impl ByteUnit {
    /// The unit for a column whose largest value is `largest` bytes.
    pub fn for_largest(largest: f64) -> Self {
        if largest < 100.0 * 1024.0 * 1024.0 {
            ByteUnit::KiB
        } else {
            ByteUnit::MiB
        }
    }

    /// The unit for a column of peak-memory medians (rows without a measurement are skipped).
    pub fn for_peaks(medians: impl IntoIterator<Item = Option<f64>>) -> Self {
        Self::for_largest(medians.into_iter().flatten().fold(0.0, f64::max))
    }

    pub fn name(self) -> &'static str {
        match self {
            ByteUnit::KiB => "KiB",
            ByteUnit::MiB => "MiB",
        }
    }

    /// The value in this unit, one decimal, without the unit's name.
    pub fn format(self, bytes: f64) -> String {
        match self {
            ByteUnit::KiB => format!("{:.1}", bytes / 1024.0),
            ByteUnit::MiB => format!("{:.1}", bytes / (1024.0 * 1024.0)),
        }
    }
}

/// A size for prose: KiB below 1 MiB, MiB with two decimals above.
pub fn human_bytes(bytes: f64) -> String {
    if bytes < 1024.0 * 1024.0 {
        format!("{:.1} KiB", bytes / 1024.0)
    } else {
        format!("{:.2} MiB", bytes / (1024.0 * 1024.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::config::MemoryMode;
    use crate::model::PolicyConfig;

    #[test]
    fn history_override_changes_only_the_history_length() {
        let base = Checkpoint::random_init(&PolicyConfig::tiny(), 1).unwrap();
        let eight = with_history_length(&base, 8).unwrap();
        assert_eq!(eight.config.hamlet.history_length, 8);
        let mut back = eight.config.clone();
        back.hamlet.history_length = base.config.hamlet.history_length;
        assert_eq!(back, base.config);
        assert_eq!(eight.tensors.len(), base.tensors.len());
        for (name, t) in &base.tensors {
            let u = &eight.tensors[name];
            let a: Vec<f32> = t.flatten_all().unwrap().to_vec1().unwrap();
            let b: Vec<f32> = u.flatten_all().unwrap().to_vec1().unwrap();
            assert_eq!(a, b, "{name}");
        }
        for mode in [MemoryMode::Hamlet, MemoryMode::MultiFrame] {
            let p = Policy::from_checkpoint(&eight, Some(mode)).unwrap();
            assert_eq!(p.history_length(), 8);
            assert_eq!(p.new_memory().capacity(), 8);
        }
        assert!(with_history_length(&base, 0).is_err());
    }

    #[test]
    fn byte_units_follow_the_largest_value() {
        assert_eq!(ByteUnit::for_largest(6.0 * 1048576.0), ByteUnit::KiB);
        assert_eq!(ByteUnit::for_largest(2023.0 * 1048576.0), ByteUnit::MiB);
        assert_eq!(ByteUnit::KiB.format(1536.0), "1.5");
        assert_eq!(ByteUnit::MiB.format(3.0 * 1048576.0), "3.0");
        assert_eq!(human_bytes(2048.0), "2.0 KiB");
        assert_eq!(human_bytes(1.5 * 1048576.0), "1.50 MiB");
    }

    #[test]
    fn workloads_over_different_policies_see_the_same_inputs() {
        let ckpt = Checkpoint::random_init(&PolicyConfig::tiny(), 1).unwrap();
        let a = Policy::from_checkpoint(&ckpt, Some(MemoryMode::SingleFrame)).unwrap();
        let b = Policy::from_checkpoint(&ckpt, Some(MemoryMode::Hamlet)).unwrap();
        assert_eq!(synthetic_images(&a, 1, 5), synthetic_images(&b, 1, 5));
        assert_ne!(synthetic_images(&a, 1, 5), synthetic_images(&a, 1, 6));
        assert_ne!(synthetic_images(&a, 0, 5), synthetic_images(&a, 1, 5));
        let mut w = Workload::new(b, 2).unwrap();
        let s = w.step().unwrap();
        assert!(s.stages.backbone > Duration::ZERO);
        assert_eq!(
            w.memories.iter().map(|m| m.filled()).collect::<Vec<_>>(),
            vec![1, 1]
        );
    }
}
