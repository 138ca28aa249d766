//! The `hamlet` command line: `serve`, `model init|info|check-parity`, `train`, `bench`.
//!
//! Every flag has a `long` name and an environment variable, and every default works with no
//! flags at all. Errors reach the user through `anyhow` here, at the binary's edge only.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::{Args, Parser, Subcommand};

use crate::model::checkpoint::Checkpoint;
use crate::model::parity::{check_parity, read_reference, DEFAULT_TOLERANCE};
use crate::model::PolicyConfig;

#[derive(Debug, Parser)]
#[command(
    name = "hamlet",
    version,
    about = "History-aware VLA policy server (HAMLET, ICLR 2026)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Serve a policy over gRPC (the built-in default model unless --checkpoint is given).
    Serve(crate::service::server::ServeArgs),
    /// Make, inspect and verify checkpoints.
    #[command(subcommand)]
    Model(ModelCommand),
    /// Train a stage (scene, base, tcl, hamlet, multiframe) on LeRobot v2.1 datasets.
    Train {
        #[arg(value_enum)]
        stage: crate::train::Stage,
        #[command(flatten)]
        args: Box<crate::train::TrainArgs>,
    },
    /// Benchmarks: the paper's efficiency table, and the time of one policy step.
    #[command(subcommand)]
    Bench(crate::bench::BenchCommand),
}

#[derive(Debug, Subcommand)]
pub enum ModelCommand {
    /// Write a random-init checkpoint directory.
    Init(InitArgs),
    /// Print dimensions, memory mode and parameters per component of a checkpoint.
    Info(InfoArgs),
    /// Run named components on the inputs stored in a reference safetensors file and compare
    /// with the stored outputs; exits non-zero above the tolerance.
    CheckParity(ParityArgs),
    /// Copy a checkpoint with its weights stored in another dtype (f16/bf16 halve the file).
    Convert(ConvertArgs),
    /// Feed recorded episodes to a checkpoint as a client would (one call per chunk) and report
    /// how far its chunks are from the recorded actions, beside a mean-action baseline.
    Replay(ReplayArgs),
}

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// Checkpoint directory [default: the built-in model].
    #[arg(long, env = "HAMLET_CHECKPOINT", value_name = "DIR")]
    pub checkpoint: Option<PathBuf>,
    /// Override the checkpoint's memory mode: hamlet, single_frame or multi_frame.
    #[arg(long, env = "HAMLET_MEMORY_MODE")]
    pub memory_mode: Option<crate::model::config::MemoryMode>,
    /// LeRobot v2.1 dataset directories, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    pub data: Vec<PathBuf>,
    /// First episode replayed in each dataset.
    #[arg(long, default_value_t = 0)]
    pub first_episode: usize,
    /// Episodes replayed per dataset.
    #[arg(long, default_value_t = 5)]
    pub episodes: usize,
    /// Also write the report as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// Source checkpoint directory.
    pub dir: PathBuf,
    /// Output checkpoint directory.
    #[arg(long, env = "HAMLET_CONVERT_OUT")]
    pub out: PathBuf,
    /// Weight dtype: f32, f16 or bf16.
    #[arg(long, env = "HAMLET_CONVERT_DTYPE", default_value = "f16")]
    pub dtype: String,
}

#[derive(Debug, Args)]
pub struct InitArgs {
    /// Model configuration: `tiny` (hamlet-tiny) or a path to a config.json.
    #[arg(long, env = "HAMLET_INIT_CONFIG", default_value = "tiny")]
    pub config: String,
    /// Output checkpoint directory.
    #[arg(long, env = "HAMLET_INIT_OUT")]
    pub out: PathBuf,
    /// Seed of the random initialisation.
    #[arg(long, env = "HAMLET_INIT_SEED", default_value_t = 0)]
    pub seed: u64,
}

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// Checkpoint directory.
    pub dir: PathBuf,
    /// Print JSON instead of text.
    #[arg(long, env = "HAMLET_INFO_JSON")]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct ParityArgs {
    /// Checkpoint directory.
    pub dir: PathBuf,
    /// Reference safetensors file with component inputs and outputs.
    pub reference: PathBuf,
    /// Largest accepted relative error, max|ours − reference| / max|reference|.
    #[arg(long, env = "HAMLET_PARITY_TOLERANCE", default_value_t = DEFAULT_TOLERANCE)]
    pub tolerance: f64,
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Serve(args) => serve(args),
        Command::Model(ModelCommand::Init(args)) => model_init(args),
        Command::Model(ModelCommand::Info(args)) => model_info(args),
        Command::Model(ModelCommand::CheckParity(args)) => model_check_parity(args),
        Command::Model(ModelCommand::Convert(args)) => model_convert(args),
        Command::Model(ModelCommand::Replay(args)) => model_replay(args),
        Command::Train { stage, args } => crate::train::run(stage, *args),
        Command::Bench(cmd) => crate::bench::run(cmd),
    }
}

fn serve(args: crate::service::server::ServeArgs) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")?;
    runtime.block_on(crate::service::server::serve(args))
}

fn model_init(args: InitArgs) -> anyhow::Result<()> {
    let config = if args.config == "tiny" {
        PolicyConfig::tiny()
    } else {
        let path = PathBuf::from(&args.config);
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "--config {:?} is neither `tiny` nor a readable config.json",
                args.config
            )
        })?;
        serde_json::from_str(&text)
            .with_context(|| format!("{} is not a valid policy config", path.display()))?
    };
    let ckpt = Checkpoint::random_init(&config, args.seed)?;
    ckpt.save(&args.out)?;
    println!(
        "wrote {} ({}, {} parameters, seed {}) to {}",
        config.model_name,
        config.memory_mode,
        ckpt.parameter_count(),
        args.seed,
        args.out.display()
    );
    Ok(())
}

/// Parameter counts grouped by the component that owns each tensor.
pub fn parameters_per_component(ckpt: &Checkpoint) -> BTreeMap<String, usize> {
    const GROUPS: &[(&str, &str)] = &[
        ("backbone.eagle_model.vision_model.", "vision"),
        ("backbone.eagle_model.mlp1.", "connector"),
        ("backbone.eagle_model.language_model.", "language_model"),
        ("backbone.moment_tokens", "moment_tokens"),
        ("memory_transformer.", "memory_module"),
        ("action_head.vlln", "action_head.vl_attention"),
        ("action_head.vl_self_attention.", "action_head.vl_attention"),
        ("action_head.state_encoder.", "action_head.state_encoder"),
        ("action_head.action_encoder.", "action_head.action_encoder"),
        ("action_head.model.", "action_head.dit"),
        ("action_head.action_decoder.", "action_head.action_decoder"),
        ("action_head.future_tokens", "action_head.tokens"),
        ("action_head.position_embedding", "action_head.tokens"),
        ("action_head.moment_to_repr.", "tcl_projector"),
        (
            "action_head.instruction_proj.",
            "action_head.instruction_proj",
        ),
    ];
    let mut counts = BTreeMap::new();
    for (name, t) in &ckpt.tensors {
        let group = GROUPS
            .iter()
            .find(|(prefix, _)| name.starts_with(prefix))
            .map(|(_, g)| *g)
            .unwrap_or("other");
        *counts.entry(group.to_string()).or_insert(0) += t.elem_count();
    }
    counts
}

fn model_info(args: InfoArgs) -> anyhow::Result<()> {
    let ckpt = Checkpoint::load(&args.dir)?;
    let c = &ckpt.config;
    let params = parameters_per_component(&ckpt);
    let total: usize = params.values().sum();
    let mem = &c.hamlet.memory;
    if args.json {
        let mut parameters = serde_json::Map::new();
        for (k, v) in &params {
            parameters.insert(k.clone(), (*v).into());
        }
        parameters.insert("total".into(), total.into());
        let info = serde_json::json!({
            "model_name": c.model_name,
            "memory_mode": c.memory_mode.as_str(),
            "history_length": c.hamlet.history_length,
            "history_spacing": c.history_spacing(),
            "history_offsets": c.history_offsets(),
            "moment_tokens": c.hamlet.moment_tokens,
            "action_horizon": c.action_head.action_horizon,
            "inference_noise_scale": c.action_head.inference_noise_scale,
            "actions_per_call": c.action_head.served_actions_per_call(),
            "action_dim": c.embodiment.action_dim,
            "state_dim": c.embodiment.state_dim,
            "feature_dim": c.feature_dim(),
            "cameras": c.embodiment.cameras,
            "memory": {
                "dim": c.feature_dim(),
                "layers": mem.num_layers,
                "heads": mem.num_heads,
                "ffn_dim": mem.ffn_dim,
                "mask": mem.mask.as_str(),
            },
            "parameters": parameters,
        });
        println!("{}", serde_json::to_string_pretty(&info)?);
        return Ok(());
    }
    println!("model          {}", c.model_name);
    println!("memory mode    {}", c.memory_mode);
    // The recent entries in window order (oldest first), as the offsets the window reads.
    let mut recent = c.hamlet.history_recent.clone();
    recent.sort_unstable_by(|a, b| b.cmp(a));
    let recent = match recent.as_slice() {
        [] => String::new(),
        r => format!(
            " plus {} steps back",
            r.iter()
                .map(|o| format!("−{o}"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    println!(
        "history        T = {} steps {} apart{recent}, n_m = {} moment tokens",
        c.hamlet.history_length,
        c.history_spacing(),
        c.hamlet.moment_tokens
    );
    println!(
        "action chunk   k = {} × {} dims, served {} per call; state {} dims",
        c.action_head.action_horizon,
        c.embodiment.action_dim,
        c.action_head.served_actions_per_call(),
        c.embodiment.state_dim
    );
    let cams: Vec<String> = c
        .embodiment
        .cameras
        .iter()
        .map(|cam| format!("{} {}×{}", cam.name, cam.height, cam.width))
        .collect();
    println!("cameras        {}", cams.join(", "));
    println!(
        "vision         {}² px, patch {}{}, d {}, {} layers, {} tokens per view{}",
        c.vision.image_size,
        c.vision.patch_size,
        match c.vision.stem_patch {
            Some(q) => format!(" (an MLP stem on {q}-pixel sub-patches)"),
            None => String::new(),
        },
        c.vision.hidden_size,
        c.vision.num_layers,
        c.vision.tokens_per_image(),
        if c.vision.token_merge > 1 {
            format!(" ({0}×{0} merged)", c.vision.token_merge)
        } else {
            String::new()
        }
    );
    println!(
        "language       d {}, {} layers, {} heads",
        c.language.hidden_size, c.language.num_layers, c.language.num_heads
    );
    println!(
        "memory module  d {}, {} layers, {} heads, ffn {}, {} mask",
        c.feature_dim(),
        mem.num_layers,
        mem.num_heads,
        mem.ffn_dim,
        mem.mask.as_str()
    );
    println!(
        "action head    DiT {} blocks × {} heads, {} Euler steps, start noise × {}{}",
        c.action_head.dit_layers,
        c.action_head.dit_heads,
        c.action_head.num_inference_steps,
        c.action_head.inference_noise_scale,
        if c.action_head.instruction_conditioning {
            ", the instruction into the timestep embedding"
        } else {
            ""
        }
    );
    println!("parameters");
    for (k, v) in &params {
        println!("  {k:<28} {v:>10}");
    }
    println!("  {:<28} {total:>10}", "total");
    Ok(())
}

fn model_convert(args: ConvertArgs) -> anyhow::Result<()> {
    let dtype = match args.dtype.as_str() {
        "f32" => candle_core::DType::F32,
        "f16" => candle_core::DType::F16,
        "bf16" => candle_core::DType::BF16,
        other => bail!("--dtype {other:?}: expected f32, f16 or bf16"),
    };
    let ckpt = Checkpoint::load(&args.dir)?;
    ckpt.save_as(&args.out, dtype)?;
    println!(
        "wrote {} with {} weights to {}",
        ckpt.config.model_name,
        args.dtype,
        args.out.display()
    );
    Ok(())
}

fn model_replay(args: ReplayArgs) -> anyhow::Result<()> {
    use crate::train::replay::{load_and_replay, render, EpisodeRange};
    let report = load_and_replay(
        args.checkpoint.as_deref(),
        args.memory_mode,
        &args.data,
        EpisodeRange {
            first: args.first_episode,
            count: args.episodes,
        },
    )?;
    print!("{}", render(&report));
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

fn model_check_parity(args: ParityArgs) -> anyhow::Result<()> {
    let ckpt = Checkpoint::load(&args.dir)?;
    let reference = read_reference(&args.reference)?;
    let reports = check_parity(&ckpt, &reference, args.tolerance)?;
    println!(
        "{:<12} {:>14} {:>14} {:>10}  result",
        "component", "max abs err", "max rel err", "tolerance"
    );
    let mut failed = Vec::new();
    for r in &reports {
        println!(
            "{:<12} {:>14.3e} {:>14.3e} {:>10.1e}  {}",
            r.component,
            r.max_abs_error,
            r.max_rel_error,
            r.tolerance,
            if r.passed { "ok" } else { "FAIL" }
        );
        if !r.passed {
            failed.push(r.component);
        }
    }
    if !failed.is_empty() {
        bail!("parity check failed for {}", failed.join(", "));
    }
    Ok(())
}
