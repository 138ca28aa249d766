//! `hamlet bench efficiency`: the paper's efficiency table (Table 4) measured on this machine.
//!
//! One process, one checkpoint, one run: single-frame (history 1), multi-frame and HAMLET at
//! each requested history length, all fed the same synthetic observations. Per row: median and
//! p90 latency of a step, peak memory of a step above the level before it (parameters excluded),
//! each as a ratio to single-frame next to the paper's own ratio, and a per-stage breakdown.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use serde::Serialize;

use super::stats::{ratio, Summary};
use super::{
    human_bytes, load_checkpoint, progress_bar, round_robin, with_history_length, ByteUnit,
    MachineInfo, Sample, Workload,
};
use crate::model::config::MemoryMode;
use crate::model::policy::Policy;

#[derive(Debug, Clone, Args)]
pub struct EfficiencyArgs {
    /// Checkpoint directory; the built-in model when omitted.
    #[arg(long, env = "HAMLET_BENCH_CHECKPOINT")]
    pub checkpoint: Option<PathBuf>,
    /// Measured steps per configuration (the paper's protocol wants at least 100).
    #[arg(long, env = "HAMLET_BENCH_STEPS", default_value_t = 100)]
    pub steps: usize,
    /// Unmeasured steps per configuration first; raised to the longest history so that every
    /// measured step sees a full, rolling memory.
    #[arg(long, env = "HAMLET_BENCH_WARMUP", default_value_t = 10)]
    pub warmup: usize,
    /// Episodes stepped together in one batched call.
    #[arg(long, env = "HAMLET_BENCH_BATCH", default_value_t = 1)]
    pub batch: usize,
    /// History lengths T of the multi-frame and HAMLET rows.
    #[arg(long, env = "HAMLET_BENCH_HISTORIES", value_delimiter = ',', default_values_t = vec![4, 8])]
    pub histories: Vec<usize>,
    /// Steps of one configuration before the next takes its turn (round-robin).
    #[arg(long, env = "HAMLET_BENCH_ROUND_STEPS", default_value_t = 5)]
    pub round_steps: usize,
    /// Also write the report as JSON here.
    #[arg(long, env = "HAMLET_BENCH_EFFICIENCY_JSON")]
    pub json: Option<PathBuf>,
    /// Also write the Markdown tables here.
    #[arg(long, env = "HAMLET_BENCH_EFFICIENCY_MARKDOWN")]
    pub markdown: Option<PathBuf>,
}

impl Default for EfficiencyArgs {
    fn default() -> Self {
        EfficiencyArgs {
            checkpoint: None,
            steps: 100,
            warmup: 10,
            batch: 1,
            histories: vec![4, 8],
            round_steps: 5,
            json: None,
            markdown: None,
        }
    }
}

/// One row of the paper's Table 4 (GR00T N1.5 on an NVIDIA A100, RoboCasa): absolute numbers and
/// the ratios the paper prints. The ratios are checked against the absolute numbers in a test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperRow {
    pub memory_mode: MemoryMode,
    pub history_length: usize,
    pub latency_ms: f64,
    pub peak_mb: f64,
    pub latency_ratio: f64,
    pub memory_ratio: f64,
}

/// The paper's Table 4, transcribed from `hamlet-paper.tex` (`tab:efficiency`).
pub const PAPER_TABLE: [PaperRow; 5] = [
    PaperRow {
        memory_mode: MemoryMode::SingleFrame,
        history_length: 1,
        latency_ms: 80.5,
        peak_mb: 289.0,
        latency_ratio: 1.00,
        memory_ratio: 1.00,
    },
    PaperRow {
        memory_mode: MemoryMode::MultiFrame,
        history_length: 4,
        latency_ms: 108.5,
        peak_mb: 1051.0,
        latency_ratio: 1.35,
        memory_ratio: 3.64,
    },
    PaperRow {
        memory_mode: MemoryMode::Hamlet,
        history_length: 4,
        latency_ms: 82.4,
        peak_mb: 566.0,
        latency_ratio: 1.02,
        memory_ratio: 1.96,
    },
    PaperRow {
        memory_mode: MemoryMode::MultiFrame,
        history_length: 8,
        latency_ms: 193.0,
        peak_mb: 2023.0,
        latency_ratio: 2.40,
        memory_ratio: 7.00,
    },
    PaperRow {
        memory_mode: MemoryMode::Hamlet,
        history_length: 8,
        latency_ms: 85.8,
        peak_mb: 578.0,
        latency_ratio: 1.07,
        memory_ratio: 2.00,
    },
];

/// The paper's row for a configuration, if the paper measured it.
pub fn paper_row(mode: MemoryMode, history_length: usize) -> Option<PaperRow> {
    PAPER_TABLE
        .iter()
        .copied()
        .find(|r| r.memory_mode == mode && r.history_length == history_length)
}

/// Display name of a memory mode, as the paper's table names its rows.
pub fn method_name(mode: MemoryMode) -> &'static str {
    match mode {
        MemoryMode::SingleFrame => "single-frame",
        MemoryMode::MultiFrame => "multi-frame",
        MemoryMode::Hamlet => "HAMLET",
    }
}

/// The configurations in the paper's order: single-frame, then per history multi-frame and HAMLET.
pub fn row_specs(histories: &[usize]) -> anyhow::Result<Vec<(MemoryMode, usize)>> {
    let mut specs = vec![(MemoryMode::SingleFrame, 1)];
    let mut seen = Vec::new();
    for &h in histories {
        anyhow::ensure!(
            h >= 1,
            "--histories: every history length must be at least 1, got {h}"
        );
        if seen.contains(&h) {
            continue;
        }
        seen.push(h);
        specs.push((MemoryMode::MultiFrame, h));
        specs.push((MemoryMode::Hamlet, h));
    }
    Ok(specs)
}

/// The whole result of one run (what `--json` writes).
#[derive(Debug, Clone, Serialize)]
pub struct EfficiencyReport {
    pub model_name: String,
    pub checkpoint: String,
    pub machine: MachineInfo,
    pub batch: usize,
    pub steps: usize,
    pub warmup: usize,
    pub round_steps: usize,
    /// The checkpoint's own `hamlet.history_length`; other history rows use a clone with only
    /// this field changed.
    pub checkpoint_history_length: usize,
    /// Parameters of the single-frame policy (backbone + action head).
    pub parameter_bytes: usize,
    /// HAMLET's memory-module parameters, which the paper counts in HAMLET's peak memory.
    pub memory_module_parameter_bytes: usize,
    /// False when the counting allocator is not this process's global allocator.
    pub peak_memory_available: bool,
    pub rows: Vec<EfficiencyRow>,
}

#[derive(Debug, Clone, Serialize)]
pub struct EfficiencyRow {
    pub method: String,
    pub memory_mode: MemoryMode,
    pub history_length: usize,
    /// Wall time of one step (the whole batch), milliseconds.
    pub latency_ms: Summary,
    pub latency_ratio: Option<f64>,
    /// Peak bytes above the level before the step; `None` without the counting allocator.
    pub peak_bytes: Option<Summary>,
    pub memory_ratio: Option<f64>,
    /// Median peak plus the memory module's parameters (HAMLET rows; the paper's convention).
    pub peak_with_memory_module_bytes: Option<f64>,
    pub memory_ratio_with_memory_module: Option<f64>,
    pub backbone_ms: Summary,
    pub memory_ms: Summary,
    pub action_head_ms: Summary,
    /// The rest of the step: input preprocessing (resize, normalize, noise), stacking, output
    /// conversion.
    pub other_ms: Summary,
    /// Bytes of one episode's stored history (before the step, so not in the peak).
    pub history_bytes: usize,
    pub paper: Option<PaperRow>,
}

pub fn run(args: EfficiencyArgs) -> anyhow::Result<()> {
    let report = measure(&args)?;
    super::print_and_save(
        &render_markdown(&report),
        &report,
        args.markdown.as_deref(),
        args.json.as_deref(),
    )
}

/// Builds every configuration over the same weights, runs them interleaved and summarizes.
pub fn measure(args: &EfficiencyArgs) -> anyhow::Result<EfficiencyReport> {
    anyhow::ensure!(args.steps >= 1, "--steps must be at least 1");
    if args.steps < 100 {
        tracing::warn!(steps = args.steps, "fewer than 100 measured steps: medians are noisy (the paper's protocol uses every step of an episode)");
    }
    let machine = MachineInfo::detect();
    let (ckpt, source) = load_checkpoint(args.checkpoint.as_deref())?;
    let specs = row_specs(&args.histories)?;

    let mut workloads = Vec::with_capacity(specs.len());
    let mut labels = Vec::with_capacity(specs.len());
    for &(mode, history) in &specs {
        let ckpt_h = if mode == MemoryMode::SingleFrame {
            ckpt.clone()
        } else {
            with_history_length(&ckpt, history)?
        };
        let policy = Policy::from_checkpoint(&ckpt_h, Some(mode))
            .with_context(|| format!("cannot build the {mode} policy at history {history}"))?;
        workloads.push(Workload::new(policy, args.batch)?);
        labels.push(format!("{} T={history}", method_name(mode)));
    }
    let single_params = workloads[0].policy.parameter_bytes();
    let memory_module_params = workloads
        .iter()
        .find(|w| w.policy.memory_mode() == MemoryMode::Hamlet)
        .map(|w| w.policy.parameter_bytes().saturating_sub(single_params))
        .unwrap_or(0);

    let max_history = specs.iter().map(|s| s.1).max().unwrap_or(1);
    let warmup = args.warmup.max(max_history);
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
    let mut rows = Vec::with_capacity(specs.len());
    for ((&(mode, history), workload), samples) in specs.iter().zip(&workloads).zip(&samples) {
        let ms = |f: &dyn Fn(&Sample) -> std::time::Duration| -> Summary {
            let v: Vec<f64> = samples.iter().map(|s| f(s).as_secs_f64() * 1e3).collect();
            Summary::of(&v).unwrap_or(Summary {
                median: 0.0,
                p90: 0.0,
                mean: 0.0,
                min: 0.0,
                max: 0.0,
                count: 0,
            })
        };
        let peaks: Option<Vec<f64>> = if peak_available {
            samples
                .iter()
                .map(|s| s.peak_bytes.map(|b| b as f64))
                .collect()
        } else {
            None
        };
        rows.push(EfficiencyRow {
            method: method_name(mode).into(),
            memory_mode: mode,
            history_length: history,
            latency_ms: ms(&|s| s.latency),
            latency_ratio: None,
            peak_bytes: peaks.as_deref().and_then(Summary::of),
            memory_ratio: None,
            peak_with_memory_module_bytes: None,
            memory_ratio_with_memory_module: None,
            backbone_ms: ms(&|s| s.stages.backbone),
            memory_ms: ms(&|s| s.stages.memory),
            action_head_ms: ms(&|s| s.stages.action_head),
            other_ms: ms(&|s| {
                s.latency
                    .saturating_sub(s.stages.backbone + s.stages.memory + s.stages.action_head)
            }),
            history_bytes: workload.history_bytes(),
            paper: paper_row(mode, history),
        });
    }
    fill_ratios(&mut rows, memory_module_params);

    Ok(EfficiencyReport {
        model_name: ckpt.config.model_name.clone(),
        checkpoint: source,
        machine,
        batch: args.batch,
        steps: args.steps,
        warmup,
        round_steps: args.round_steps.max(1),
        checkpoint_history_length: ckpt.config.hamlet.history_length,
        parameter_bytes: single_params,
        memory_module_parameter_bytes: memory_module_params,
        peak_memory_available: peak_available,
        rows,
    })
}

/// Ratios to the single-frame row (the first), on medians.
fn fill_ratios(rows: &mut [EfficiencyRow], memory_module_params: usize) {
    let Some(base) = rows
        .iter()
        .find(|r| r.memory_mode == MemoryMode::SingleFrame)
        .cloned()
    else {
        return;
    };
    let base_latency = Some(base.latency_ms.median);
    let base_peak = base.peak_bytes.map(|p| p.median);
    for row in rows.iter_mut() {
        row.latency_ratio = ratio(Some(row.latency_ms.median), base_latency);
        let peak = row.peak_bytes.map(|p| p.median);
        row.memory_ratio = ratio(peak, base_peak);
        if row.memory_mode == MemoryMode::Hamlet {
            row.peak_with_memory_module_bytes = peak.map(|p| p + memory_module_params as f64);
            row.memory_ratio_with_memory_module =
                ratio(row.peak_with_memory_module_bytes, base_peak);
        }
    }
}

/// "1.35×", or "n/a".
pub fn fmt_ratio(r: Option<f64>) -> String {
    r.map(|r| format!("{r:.2}×"))
        .unwrap_or_else(|| "n/a".into())
}

/// The report as Markdown: the main table, the stage breakdown and the notes that say how the
/// numbers were taken.
pub fn render_markdown(r: &EfficiencyReport) -> String {
    let mut s = String::new();
    let unit = ByteUnit::for_peaks(r.rows.iter().map(|row| row.peak_bytes.map(|p| p.median)));
    let _ = writeln!(
        s,
        "### Efficiency: {} ({}), batch {}, on {}",
        r.model_name,
        r.checkpoint,
        r.batch,
        r.machine.describe()
    );
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "| Method | History | Latency, median ms (× single) | p90 ms | Peak memory, median {} (× single) | Paper latency × | Paper memory × |",
        unit.name()
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|");
    for row in &r.rows {
        let peak = match &row.peak_bytes {
            Some(p) => format!(
                "{} ({})",
                unit.format(p.median),
                fmt_ratio(row.memory_ratio)
            ),
            None => "unavailable".into(),
        };
        let (paper_lat, paper_mem) = match row.paper {
            Some(p) => (
                format!("{:.2}×", p.latency_ratio),
                format!("{:.2}×", p.memory_ratio),
            ),
            None => ("—".into(), "—".into()),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} ({}) | {:.2} | {} | {} | {} |",
            row.method,
            row.history_length,
            row.latency_ms.median,
            fmt_ratio(row.latency_ratio),
            row.latency_ms.p90,
            peak,
            paper_lat,
            paper_mem
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "Per-stage medians (ms):");
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "| Method | History | Backbone | Memory module | Action head | Other | Step |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|");
    for row in &r.rows {
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
            row.method,
            row.history_length,
            row.backbone_ms.median,
            row.memory_ms.median,
            row.action_head_ms.median,
            row.other_ms.median,
            row.latency_ms.median
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Other = the rest of the step (input preprocessing, stacking, output conversion). Each column is a median of its own, so a row need not add up exactly."
    );
    let _ = writeln!(s);
    let _ = writeln!(s, "How these numbers were taken:");
    let steps = r.rows.first().map(|row| row.latency_ms.count).unwrap_or(0);
    let _ = writeln!(
        s,
        "- Latency: wall time of one `Policy::step` call (batch {}), median and p90 over {} measured steps of one episode after {} warm-up steps, so the memory is full and rolling. The paper averages; medians resist outliers on a shared CPU.",
        r.batch, steps, r.warmup
    );
    let _ = writeln!(
        s,
        "- Interleaved: the configurations run round-robin, {} steps each per turn, repeated until every row has its steps, so machine noise hits all rows alike.",
        r.round_steps
    );
    if r.peak_memory_available {
        let _ = writeln!(
            s,
            "- Peak memory: the counting allocator's high-water mark during the step, above the level just before it. Parameters ({}) are excluded because they are allocated once, when the model is loaded, before any step; so is the episode's stored history, which exists before the step ({}).",
            human_bytes(r.parameter_bytes as f64),
            r.rows
                .iter()
                .filter(|row| row.memory_mode != MemoryMode::SingleFrame)
                .map(|row| format!("{} T={}: {}", row.method, row.history_length, human_bytes(row.history_bytes as f64)))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let hamlet: Vec<String> = r
            .rows
            .iter()
            .filter_map(|row| {
                Some(format!(
                    "T={}: {} {} ({})",
                    row.history_length,
                    unit.format(row.peak_with_memory_module_bytes?),
                    unit.name(),
                    fmt_ratio(row.memory_ratio_with_memory_module)
                ))
            })
            .collect();
        if !hamlet.is_empty() {
            let _ = writeln!(
                s,
                "- The paper also counts HAMLET's memory-module parameters ({}) in HAMLET's peak; counted that way, HAMLET's peak is {}.",
                human_bytes(r.memory_module_parameter_bytes as f64),
                hamlet.join(", ")
            );
        }
    } else {
        let _ = writeln!(
            s,
            "- Peak memory: unavailable — the counting allocator is not this process's global allocator (run the `hamlet` binary, which installs it)."
        );
    }
    let _ = writeln!(
        s,
        "- History: the checkpoint's config has `hamlet.history_length` = {}; each history-T row uses a clone of the checkpoint with only `config.hamlet.history_length` set to T (same tensors; the memory module has no length limit).",
        r.checkpoint_history_length
    );
    let _ = writeln!(
        s,
        "- Paper: GR00T N1.5 on an NVIDIA A100 (Table 4, RoboCasa): single-frame 80.5 ms / 289 MB; multi-frame 108.5 / 193.0 ms, 1051 / 2023 MB at T = 4 / 8; HAMLET 82.4 / 85.8 ms, 566 / 578 MB. Its printed ratios agree with these numbers to two decimals."
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round2(x: f64) -> f64 {
        (x * 100.0).round() / 100.0
    }

    #[test]
    fn the_papers_ratios_follow_from_its_absolute_numbers() {
        let base = paper_row(MemoryMode::SingleFrame, 1).unwrap();
        for row in PAPER_TABLE {
            assert_eq!(
                round2(row.latency_ms / base.latency_ms),
                row.latency_ratio,
                "{row:?}"
            );
            assert_eq!(
                round2(row.peak_mb / base.peak_mb),
                row.memory_ratio,
                "{row:?}"
            );
        }
        assert_eq!(
            paper_row(MemoryMode::Hamlet, 8).unwrap().latency_ratio,
            1.07
        );
        assert_eq!(
            paper_row(MemoryMode::MultiFrame, 4).unwrap().memory_ratio,
            3.64
        );
        assert!(paper_row(MemoryMode::Hamlet, 16).is_none());
    }

    #[test]
    fn rows_come_in_the_papers_order_without_duplicates() {
        let specs = row_specs(&[4, 8, 4]).unwrap();
        assert_eq!(
            specs,
            vec![
                (MemoryMode::SingleFrame, 1),
                (MemoryMode::MultiFrame, 4),
                (MemoryMode::Hamlet, 4),
                (MemoryMode::MultiFrame, 8),
                (MemoryMode::Hamlet, 8),
            ]
        );
        assert!(row_specs(&[0]).is_err());
    }

    fn summary(median: f64) -> Summary {
        Summary {
            median,
            p90: median * 1.1,
            mean: median,
            min: median,
            max: median,
            count: 100,
        }
    }

    fn row(mode: MemoryMode, t: usize, ms: f64, peak: Option<f64>) -> EfficiencyRow {
        EfficiencyRow {
            method: method_name(mode).into(),
            memory_mode: mode,
            history_length: t,
            latency_ms: summary(ms),
            latency_ratio: None,
            peak_bytes: peak.map(summary),
            memory_ratio: None,
            peak_with_memory_module_bytes: None,
            memory_ratio_with_memory_module: None,
            backbone_ms: summary(ms / 2.0),
            memory_ms: summary(0.0),
            action_head_ms: summary(ms / 2.0),
            other_ms: summary(0.0),
            history_bytes: 0,
            paper: paper_row(mode, t),
        }
    }

    fn report(peak: bool) -> EfficiencyReport {
        let p = |b: f64| if peak { Some(b) } else { None };
        let mut rows = vec![
            row(MemoryMode::SingleFrame, 1, 10.0, p(1048576.0)),
            row(MemoryMode::MultiFrame, 4, 25.0, p(4.0 * 1048576.0)),
            row(MemoryMode::Hamlet, 4, 11.0, p(1.5 * 1048576.0)),
            row(MemoryMode::Hamlet, 16, 12.0, p(2.0 * 1048576.0)),
        ];
        fill_ratios(&mut rows, 524288);
        EfficiencyReport {
            model_name: "hamlet-tiny".into(),
            checkpoint: "built-in".into(),
            machine: MachineInfo {
                cpus: 2,
                cpu_model: "Test CPU".into(),
                os: "linux x86_64".into(),
                compute_threads: 2,
                load_average: None,
            },
            batch: 1,
            steps: 100,
            warmup: 10,
            round_steps: 5,
            checkpoint_history_length: 4,
            parameter_bytes: 1 << 20,
            memory_module_parameter_bytes: 524288,
            peak_memory_available: peak,
            rows,
        }
    }

    #[test]
    fn ratios_are_to_single_frame_and_hamlet_can_count_its_memory_module() {
        let r = report(true);
        assert_eq!(r.rows[0].latency_ratio, Some(1.0));
        assert_eq!(r.rows[1].latency_ratio, Some(2.5));
        assert_eq!(r.rows[1].memory_ratio, Some(4.0));
        assert_eq!(r.rows[2].memory_ratio, Some(1.5));
        assert_eq!(r.rows[2].memory_ratio_with_memory_module, Some(2.0));
        assert_eq!(r.rows[1].peak_with_memory_module_bytes, None);
    }

    #[test]
    fn the_table_prints_ratios_beside_the_papers() {
        let text = render_markdown(&report(true));
        assert!(
            text.contains(
                "| single-frame | 1 | 10.00 (1.00×) | 11.00 | 1024.0 (1.00×) | 1.00× | 1.00× |"
            ),
            "{text}"
        );
        assert!(
            text.contains(
                "| multi-frame | 4 | 25.00 (2.50×) | 27.50 | 4096.0 (4.00×) | 1.35× | 3.64× |"
            ),
            "{text}"
        );
        assert!(
            text.contains(
                "| HAMLET | 4 | 11.00 (1.10×) | 12.10 | 1536.0 (1.50×) | 1.02× | 1.96× |"
            ),
            "{text}"
        );
        // A history the paper did not measure has no paper column.
        assert!(
            text.contains("| HAMLET | 16 | 12.00 (1.20×) | 13.20 | 2048.0 (2.00×) | — | — |"),
            "{text}"
        );
        assert!(
            text.contains("parameters") && text.contains("excluded because they are allocated"),
            "{text}"
        );
        assert!(text.contains("round-robin"), "{text}");
        assert!(text.contains("`config.hamlet.history_length`"), "{text}");
        assert!(text.contains("T=4: 2048.0 KiB (2.00×)"), "{text}");
    }

    #[test]
    fn without_the_allocator_peak_memory_is_unavailable_not_zero() {
        let r = report(false);
        assert!(r.rows.iter().all(|row| row.memory_ratio.is_none()));
        let text = render_markdown(&r);
        assert!(
            text.contains("| single-frame | 1 | 10.00 (1.00×) | 11.00 | unavailable |"),
            "{text}"
        );
        assert!(text.contains("Peak memory: unavailable"), "{text}");
    }

    #[test]
    fn a_short_run_fills_every_row() {
        // Small and fast: the structure of the report, not its timings.
        let args = EfficiencyArgs {
            steps: 2,
            warmup: 0,
            histories: vec![2],
            round_steps: 1,
            ..Default::default()
        };
        let r = measure(&args).unwrap();
        assert_eq!(r.warmup, 2, "warm-up is raised to the longest history");
        let got: Vec<(MemoryMode, usize)> = r
            .rows
            .iter()
            .map(|row| (row.memory_mode, row.history_length))
            .collect();
        assert_eq!(
            got,
            vec![
                (MemoryMode::SingleFrame, 1),
                (MemoryMode::MultiFrame, 2),
                (MemoryMode::Hamlet, 2)
            ]
        );
        assert!(r.rows.iter().all(|row| row.latency_ms.count == 2));
        assert_eq!(r.rows[0].latency_ratio, Some(1.0));
        assert!(r.memory_module_parameter_bytes > 0);
        // HAMLET T=2 stores 2·n_m·d floats; multi-frame T=2 stores 2 frames of 2 cameras.
        assert_eq!(r.rows[2].history_bytes, 2 * 4 * 128 * 4);
        assert_eq!(r.rows[1].history_bytes, 2 * 2 * 64 * 64 * 3 * 4);
    }
}
