//! The flags of `hamlet train <stage>`.

use std::path::PathBuf;

use super::lead_weight::LeadWeight;
use super::CacheDtype;

/// Flags of `hamlet train <stage>`. Options left unset take their value from
/// `trainer_state.json` when resuming, and the documented default otherwise.
#[derive(Debug, Clone, clap::Args)]
pub struct TrainArgs {
    /// LeRobot v2.1 dataset directories, comma-separated (one task each, or more).
    #[arg(
        long,
        env = "HAMLET_TRAIN_DATA",
        value_delimiter = ',',
        required = true
    )]
    pub data: Vec<PathBuf>,
    /// Oversampling: how many times each --data directory's frames (TCL: anchors) enter one
    /// pass, comma-separated in --data's order, e.g. `1,1,3` to weight a third dataset (the
    /// newest DAgger round) three times [default: 1 each].
    #[arg(
        long,
        env = "HAMLET_TRAIN_DATA_REPEAT",
        value_delimiter = ',',
        value_name = "R,…"
    )]
    pub data_repeat: Vec<u32>,
    /// Frames left out at the end of every episode of each --data directory, comma-separated in
    /// --data's order, e.g. `0,16` [default: 0 each]: no sample targets them and the action
    /// chunks stop before them, as if the episodes had been recorded that much shorter (a set
    /// recorded with `hamlet_sim.record --settle 16` read as one without the settle steps).
    #[arg(
        long,
        env = "HAMLET_TRAIN_TRIM_END",
        value_delimiter = ',',
        value_name = "N,…"
    )]
    pub trim_end: Vec<usize>,
    /// Output checkpoint directory; also holds trainer_state.json and optimizer.safetensors.
    #[arg(long, env = "HAMLET_TRAIN_OUT")]
    pub out: PathBuf,
    /// Checkpoint to start from (required for tcl, hamlet and multiframe).
    #[arg(long, env = "HAMLET_TRAIN_INIT")]
    pub init: Option<PathBuf>,
    /// Model configuration of a base run without --init: `tiny` (hamlet-tiny) or a config.json.
    #[arg(long, env = "HAMLET_TRAIN_CONFIG", default_value = "tiny")]
    pub config: String,
    /// scene and base with --init: keep the init checkpoint's normalization (`stats.json`)
    /// instead of computing it from --data. For fine-tuning a trained policy on other data: its
    /// action head and memory were trained on the init's normalization, and every later stage
    /// inherits this one. (tcl, hamlet and multiframe always keep the init's.)
    #[arg(long, env = "HAMLET_TRAIN_KEEP_STATS")]
    pub keep_stats: bool,
    /// Optimizer steps in total [default: 2000].
    #[arg(long, env = "HAMLET_TRAIN_STEPS")]
    pub steps: Option<u64>,
    /// Samples (TCL: anchors) per step [default: 16].
    #[arg(long, env = "HAMLET_TRAIN_BATCH")]
    pub batch: Option<usize>,
    /// Peak learning rate [default: 1e-4].
    #[arg(long, env = "HAMLET_TRAIN_LR")]
    pub lr: Option<f64>,
    /// Seed of the initialisation, batch order, noise and augmentations [default: 0].
    #[arg(long, env = "HAMLET_TRAIN_SEED")]
    pub seed: Option<u64>,
    /// AdamW weight decay [default: 1e-5].
    #[arg(long, env = "HAMLET_TRAIN_WEIGHT_DECAY")]
    pub weight_decay: Option<f64>,
    /// Fraction of the steps spent warming the learning rate up [default: 0.05].
    #[arg(long, env = "HAMLET_TRAIN_WARMUP_RATIO")]
    pub warmup_ratio: Option<f64>,
    /// Clip the global gradient norm to this (0: no clipping) [default: 1.0].
    #[arg(long, env = "HAMLET_TRAIN_MAX_GRAD_NORM")]
    pub max_grad_norm: Option<f64>,
    /// Checkpoints hold an exponential moving average of the trained weights with this decay
    /// (e.g. 0.999: about the last 1000 steps), warmed up as min(D, (1+n)/(10+n)) after n
    /// updates; the stepped weights are kept in training_weights.safetensors for --resume
    /// [default: 0, off: checkpoints hold the stepped weights].
    #[arg(long, env = "HAMLET_TRAIN_EMA_DECAY", value_name = "D")]
    pub ema_decay: Option<f64>,
    /// T, steps of history (hamlet and multiframe) [default: the checkpoint's].
    #[arg(long, env = "HAMLET_TRAIN_HISTORY")]
    pub history: Option<usize>,
    /// Steps between two history frames (hamlet and multiframe); stored in the checkpoint's
    /// `hamlet.history_stride`, so serving keeps it (`--actions-per-call` must divide it)
    /// [default: the checkpoint's, else the action horizon].
    #[arg(long, env = "HAMLET_TRAIN_HISTORY_STRIDE")]
    pub history_stride: Option<usize>,
    /// Extra history frames this many steps back, comma-separated, each between 1 and the
    /// stride minus 1 (hamlet and multiframe): e.g. `4` gives the window −48, −32, −16, −4, 0.
    /// Stored in the checkpoint's `hamlet.history_recent`; `--actions-per-call` must divide
    /// each [default: the checkpoint's, else none].
    #[arg(
        long,
        env = "HAMLET_TRAIN_HISTORY_RECENT",
        value_delimiter = ',',
        value_name = "STEPS,…"
    )]
    pub history_recent: Option<Vec<usize>>,
    /// Write a checkpoint every N steps (0: only at the end).
    #[arg(long, env = "HAMLET_TRAIN_CHECKPOINT_EVERY", default_value_t = 500)]
    pub checkpoint_every: u64,
    /// Also keep every checkpoint written (the periodic ones and the last) as a servable copy in
    /// OUT/step-NNNNNN (no optimizer state): the loss does not tell which step is best in
    /// closed loop, so the steps can be evaluated side by side.
    #[arg(long, env = "HAMLET_TRAIN_KEEP_CHECKPOINTS")]
    pub keep_checkpoints: bool,
    /// Stop with a checkpoint once this many steps are done, as if interrupted (continue with
    /// --resume).
    #[arg(long, env = "HAMLET_TRAIN_STOP_AT")]
    pub stop_at: Option<u64>,
    /// Continue the run saved in --out (starts afresh if there is none).
    #[arg(long, env = "HAMLET_TRAIN_RESUME")]
    pub resume: bool,
    /// Also freeze every tensor whose name starts with one of these prefixes, comma-separated
    /// (e.g. `backbone.` trains only the action head, as GR00T N1.5 fine-tunes with its VLM
    /// frozen).
    #[arg(long, env = "HAMLET_TRAIN_FREEZE", value_delimiter = ',')]
    pub freeze: Vec<String>,
    /// Probability, per sample, of hiding the proprioceptive state from the model (flow-matching
    /// stages): the state becomes zeros after normalization, the data's mean. Makes the images
    /// the only source of where to go on those samples [default: 0].
    #[arg(long, env = "HAMLET_TRAIN_STATE_DROPOUT")]
    pub state_dropout: Option<f64>,
    /// With --state-dropout: hide a sample's state as GR00T N1.6 does, by putting a learned mask
    /// token (`action_head.state_mask_token`, made when the init checkpoint lacks it) in place
    /// of its state token, so that a hidden state is not read as a real one at the data's mean
    /// position. Without it the state is zeroed after normalization (how every model before
    /// session 43 was trained).
    #[arg(long, env = "HAMLET_TRAIN_STATE_MASK_TOKEN")]
    pub state_mask_token: bool,
    /// Give the action head the instruction directly (`action_head.instruction_conditioning`):
    /// the mean of the instruction's token embeddings, through a projection that starts at zero
    /// (`action_head.instruction_proj`, made when the init checkpoint lacks it), is added to the
    /// DiT's timestep embedding. For tasks that differ only in their instruction
    /// (Pick-and-Place Twice and Thrice); a checkpoint trained with it keeps it in later stages.
    #[arg(long, env = "HAMLET_TRAIN_INSTRUCTION_CONDITIONING")]
    pub instruction_conditioning: bool,
    /// Flow-matching stages: action dimensions that are rates (a velocity, e.g. `0,1,2` for the
    /// simulator's x, y, z), comma-separated. In the rows of a chunk that run past an episode's
    /// end they are 0 instead of the last action repeated, so the target holds the robot where
    /// the demonstration ended rather than moving on at its last step's speed; the other
    /// dimensions (the gripper command) repeat the last action [default: none, every dimension
    /// repeats, right for pose actions].
    #[arg(
        long,
        env = "HAMLET_TRAIN_HOLD_DIMS",
        value_delimiter = ',',
        value_name = "D,…"
    )]
    pub hold_dims: Vec<usize>,
    /// Flow-matching stages: the first N actions of every chunk weigh W times the others in the
    /// loss (weights scaled to a mean of 1), e.g. 4:3 for a policy served
    /// `--actions-per-call 4`, which executes only those [default: off, every action alike].
    #[arg(long, env = "HAMLET_TRAIN_LEAD_WEIGHT", value_name = "N:W")]
    pub lead_weight: Option<LeadWeight>,
    /// scene (and hamlet with --memory-probe): also regress every object's and site's offset
    /// from the gripper (the scene vector's `P.x`, `P.y` minus the state's `x`, `y`), clipped to
    /// ±R table units: the near field the wrist camera shows, which a grasp needs to within
    /// 0.025 [default: 0, off].
    #[arg(long, env = "HAMLET_TRAIN_GRIPPER_OFFSETS", value_name = "R")]
    pub gripper_offsets: Option<f64>,
    /// hamlet: also train a linear read-out of the memory's output for the current step
    /// (`memory_probe.`) to the scene target of `hamlet train scene` (the scene vector, the
    /// gripper state and, with --gripper-offsets, the offsets), its mean squared error in
    /// normalized units weighing W beside the flow-matching loss. The memory then has to carry
    /// where things are when the current frame hides them (a cube under the cup it is carried
    /// over). Training only: the probe is saved with the checkpoint and never served
    /// [default: 0, off].
    #[arg(long, env = "HAMLET_TRAIN_MEMORY_PROBE", value_name = "W")]
    pub memory_probe: Option<f64>,
    /// Dtype of the frozen backbone's per-frame outputs cached by the hamlet stage and by base
    /// with `--freeze backbone.`: f16 or bf16 halve the cache, the run's largest memory use
    /// (about 25 KB per frame in f32 for hamlet-tiny) [default: f32].
    #[arg(long, env = "HAMLET_TRAIN_CACHE_DTYPE", value_enum)]
    pub cache_dtype: Option<CacheDtype>,
    /// Directory keeping the frozen backbone's per-frame outputs between runs (hamlet, and base
    /// with `--freeze backbone.`): a later run over the same frames, backbone, tokenizer and
    /// cache dtype reads them instead of computing them. Not part of the run's configuration:
    /// a run gives the same result bit for bit with or without it.
    #[arg(long, env = "HAMLET_TRAIN_FEATURE_CACHE")]
    pub feature_cache: Option<PathBuf>,
    /// Compute threads (default: candle's, RAYON_NUM_THREADS / CANDLE_NUM_THREADS or the core
    /// count). On a busy machine 1 can be faster: candle's element-wise pool spin-waits.
    #[arg(long, env = "HAMLET_TRAIN_THREADS")]
    pub threads: Option<usize>,
    /// No progress bar (it is also hidden when stderr is not a terminal).
    #[arg(long, env = "HAMLET_TRAIN_NO_PROGRESS")]
    pub no_progress: bool,
}

impl TrainArgs {
    /// Defaults for everything but the data and the output directory.
    pub fn new(data: Vec<PathBuf>, out: PathBuf) -> Self {
        TrainArgs {
            data,
            data_repeat: Vec::new(),
            trim_end: Vec::new(),
            out,
            init: None,
            config: "tiny".into(),
            keep_stats: false,
            steps: None,
            batch: None,
            lr: None,
            seed: None,
            weight_decay: None,
            warmup_ratio: None,
            max_grad_norm: None,
            ema_decay: None,
            history: None,
            history_stride: None,
            history_recent: None,
            checkpoint_every: 500,
            keep_checkpoints: false,
            stop_at: None,
            resume: false,
            freeze: Vec::new(),
            state_dropout: None,
            state_mask_token: false,
            instruction_conditioning: false,
            hold_dims: Vec::new(),
            lead_weight: None,
            gripper_offsets: None,
            memory_probe: None,
            cache_dtype: None,
            feature_cache: None,
            threads: None,
            no_progress: false,
        }
    }
}
