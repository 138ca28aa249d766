//! `hamlet bench step`: the time of one policy step at a few batch sizes — the number to quote
//! when someone asks "how fast is the model": median and p90 per call, per-episode time
//! (median / batch), and throughput.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use serde::Serialize;

use super::stats::Summary;
use super::{load_checkpoint, progress_bar, round_robin, ByteUnit, MachineInfo, Sample, Workload};
use crate::model::config::MemoryMode;
use crate::model::policy::Policy;

#[derive(Debug, Clone, Args)]
pub struct StepArgs {
    /// Checkpoint directory; the built-in model when omitted.
    #[arg(long, env = "HAMLET_BENCH_CHECKPOINT")]
    pub checkpoint: Option<PathBuf>,
    /// Batch sizes to measure (episodes stepped together in one call).
    #[arg(long, env = "HAMLET_BENCH_STEP_BATCHES", value_delimiter = ',', default_values_t = vec![1, 8])]
    pub batch: Vec<usize>,
    /// Measured steps per batch size.
    #[arg(long, env = "HAMLET_BENCH_STEPS", default_value_t = 100)]
    pub steps: usize,
    /// Unmeasured steps per batch size first (raised to the history length).
    #[arg(long, env = "HAMLET_BENCH_WARMUP", default_value_t = 10)]
    pub warmup: usize,
    /// Memory mode to serve the checkpoint in.
    #[arg(long, env = "HAMLET_BENCH_STEP_MODE", default_value = "hamlet")]
    pub mode: MemoryMode,
    /// Steps of one batch size before the next takes its turn (round-robin).
    #[arg(long, env = "HAMLET_BENCH_ROUND_STEPS", default_value_t = 5)]
    pub round_steps: usize,
    /// Also write the report as JSON here.
    #[arg(long, env = "HAMLET_BENCH_STEP_JSON")]
    pub json: Option<PathBuf>,
    /// Also write the Markdown table here.
    #[arg(long, env = "HAMLET_BENCH_STEP_MARKDOWN")]
    pub markdown: Option<PathBuf>,
}

impl Default for StepArgs {
    fn default() -> Self {
        StepArgs {
            checkpoint: None,
            batch: vec![1, 8],
            steps: 100,
            warmup: 10,
            mode: MemoryMode::Hamlet,
            round_steps: 5,
            json: None,
            markdown: None,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct StepReport {
    pub model_name: String,
    pub checkpoint: String,
    pub memory_mode: MemoryMode,
    pub history_length: usize,
    pub machine: MachineInfo,
    pub warmup: usize,
    pub rows: Vec<StepRow>,
}

#[derive(Debug, Clone, Serialize)]
pub struct StepRow {
    pub batch: usize,
    /// Wall time of one `Policy::step` call for the whole batch, milliseconds.
    pub latency_ms: Summary,
    /// median / batch: what one episode's step costs when stepped with others.
    pub per_episode_ms: f64,
    /// Calls per second (1000 / median).
    pub steps_per_s: f64,
    /// Episode-steps per second (batch · 1000 / median).
    pub episode_steps_per_s: f64,
    pub peak_bytes: Option<Summary>,
}

pub fn run(args: StepArgs) -> anyhow::Result<()> {
    let report = measure(&args)?;
    super::print_and_save(
        &render_markdown(&report),
        &report,
        args.markdown.as_deref(),
        args.json.as_deref(),
    )
}

pub fn measure(args: &StepArgs) -> anyhow::Result<StepReport> {
    anyhow::ensure!(args.steps >= 1, "--steps must be at least 1");
    anyhow::ensure!(
        !args.batch.is_empty() && args.batch.iter().all(|&b| b >= 1),
        "--batch: every batch size must be at least 1"
    );
    let machine = MachineInfo::detect();
    let (ckpt, source) = load_checkpoint(args.checkpoint.as_deref())?;
    let mut workloads = Vec::with_capacity(args.batch.len());
    for &b in &args.batch {
        let policy =
            Policy::from_checkpoint(&ckpt, Some(args.mode)).context("cannot build the policy")?;
        workloads.push(Workload::new(policy, b)?);
    }
    let history_length = workloads[0].policy.history_length();
    let labels: Vec<String> = args.batch.iter().map(|b| format!("batch {b}")).collect();
    let warmup = args.warmup.max(history_length);
    let progress = progress_bar(((warmup + args.steps) * workloads.len()) as u64);
    round_robin(
        &mut workloads,
        &labels,
        warmup,
        args.round_steps,
        &progress,
        |_, _| {},
    )?;
    let mut samples: Vec<Vec<Sample>> = vec![Vec::with_capacity(args.steps); workloads.len()];
    round_robin(
        &mut workloads,
        &labels,
        args.steps,
        args.round_steps,
        &progress,
        |i, s| samples[i].push(s),
    )?;
    progress.finish_and_clear();

    let peak_available = crate::metrics::alloc::is_installed();
    let rows = args
        .batch
        .iter()
        .zip(&samples)
        .map(|(&batch, samples)| {
            let ms: Vec<f64> = samples
                .iter()
                .map(|s| s.latency.as_secs_f64() * 1e3)
                .collect();
            let latency_ms = Summary::of(&ms).context("no samples")?;
            let peaks: Option<Vec<f64>> = if peak_available {
                samples
                    .iter()
                    .map(|s| s.peak_bytes.map(|b| b as f64))
                    .collect()
            } else {
                None
            };
            Ok(step_row(
                batch,
                latency_ms,
                peaks.as_deref().and_then(Summary::of),
            ))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(StepReport {
        model_name: ckpt.config.model_name.clone(),
        checkpoint: source,
        memory_mode: args.mode,
        history_length,
        machine,
        warmup,
        rows,
    })
}

fn step_row(batch: usize, latency_ms: Summary, peak_bytes: Option<Summary>) -> StepRow {
    let m = latency_ms.median;
    let per_s = if m > 0.0 { 1e3 / m } else { 0.0 };
    StepRow {
        batch,
        latency_ms,
        per_episode_ms: m / batch as f64,
        steps_per_s: per_s,
        episode_steps_per_s: per_s * batch as f64,
        peak_bytes,
    }
}

pub fn render_markdown(r: &StepReport) -> String {
    let mut s = String::new();
    let unit = ByteUnit::for_peaks(r.rows.iter().map(|row| row.peak_bytes.map(|p| p.median)));
    let _ = writeln!(
        s,
        "### Policy step: {} ({}), {} mode, history {}, on {}",
        r.model_name,
        r.checkpoint,
        r.memory_mode,
        r.history_length,
        r.machine.describe()
    );
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "| Batch | Step, median ms | p90 ms | Per episode ms (median / batch) | Steps/s | Episode-steps/s | Peak memory, median {} |",
        unit.name()
    );
    let _ = writeln!(s, "|---:|---:|---:|---:|---:|---:|---:|");
    for row in &r.rows {
        let peak = row
            .peak_bytes
            .map(|p| unit.format(p.median))
            .unwrap_or_else(|| "unavailable".into());
        let _ = writeln!(
            s,
            "| {} | {:.2} | {:.2} | {:.2} | {:.1} | {:.1} | {} |",
            row.batch,
            row.latency_ms.median,
            row.latency_ms.p90,
            row.per_episode_ms,
            row.steps_per_s,
            row.episode_steps_per_s,
            peak
        );
    }
    let _ = writeln!(s);
    let steps = r.rows.first().map(|row| row.latency_ms.count).unwrap_or(0);
    let _ = writeln!(
        s,
        "{steps} measured steps per batch size after {} warm-up steps (memory full and rolling), batch sizes interleaved round-robin; all episodes of a batch share one instruction, so each call is one batched forward pass.",
        r.warmup
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_episode_time_and_throughput_follow_the_median() {
        let lat = Summary {
            median: 40.0,
            p90: 50.0,
            mean: 41.0,
            min: 39.0,
            max: 60.0,
            count: 100,
        };
        let row = step_row(8, lat, None);
        assert_eq!(row.per_episode_ms, 5.0);
        assert_eq!(row.steps_per_s, 25.0);
        assert_eq!(row.episode_steps_per_s, 200.0);
        let report = StepReport {
            model_name: "hamlet-tiny".into(),
            checkpoint: "built-in".into(),
            memory_mode: MemoryMode::Hamlet,
            history_length: 4,
            machine: MachineInfo {
                cpus: 2,
                cpu_model: "Test CPU".into(),
                os: "linux".into(),
                compute_threads: 2,
                load_average: None,
            },
            warmup: 10,
            rows: vec![row],
        };
        let text = render_markdown(&report);
        assert!(
            text.contains("| 8 | 40.00 | 50.00 | 5.00 | 25.0 | 200.0 | unavailable |"),
            "{text}"
        );
    }

    #[test]
    fn a_short_run_measures_every_batch_size() {
        let args = StepArgs {
            batch: vec![1, 2],
            steps: 2,
            warmup: 0,
            ..Default::default()
        };
        let r = measure(&args).unwrap();
        assert_eq!(
            r.rows.iter().map(|row| row.batch).collect::<Vec<_>>(),
            vec![1, 2]
        );
        // Warm-up is raised to the model's history length, so every measured step has a full window.
        let history = crate::model::checkpoint::Checkpoint::builtin()
            .unwrap()
            .config
            .hamlet
            .history_length;
        assert_eq!(r.warmup, history);
        assert!(r.rows.iter().all(|row| row.latency_ms.count == 2));
    }
}
