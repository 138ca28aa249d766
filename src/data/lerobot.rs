//! Reader (and a small writer) for the LeRobot v2.1 on-disk layout of DESIGN §5:
//! `meta/info.json`, `meta/episodes.jsonl`, `meta/tasks.jsonl`, `meta/episodes_stats.jsonl` and
//! one parquet file per episode under `data_path`.
//!
//! [`LeRobotDataset::open`] loads the metadata and every episode into memory and checks them
//! against each other, so a malformed recording fails at start-up with the file, the column
//! and expected vs found, not in the middle of training.
//!
//! Frames are kept as their PNG bytes and decoded to RGB8 when a sample asks for them: the
//! compressed frames are about a tenth of the decoded size (a 50-episode, 2-camera, 64×64
//! dataset is ~250 MB decoded), decoding a 64×64 PNG costs tens of microseconds (nothing next
//! to a model step), and stage 2 caches backbone features so it decodes each frame once anyway.
//! Every frame is still decoded once at open, so a corrupt image is reported there.
//!
//! `meta/episodes_stats.jsonl` is not read: normalization statistics are computed from the
//! frames themselves ([`crate::data::stats`]), which also covers several datasets at once.

pub mod writer;

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::cast::AsArray;
use arrow_array::types::{Float32Type, Float64Type, Int32Type, Int64Type};
use arrow_array::{Array, ArrayRef};
use arrow_schema::DataType;
use image::RgbImage;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use serde::Deserialize;

use super::DataError;

/// Prefix of image features and columns: `observation.images.<camera>`.
pub const IMAGE_PREFIX: &str = "observation.images.";
pub const STATE: &str = "observation.state";
/// Optional: the simulator's privileged scene vector (LeRobot's name for environment state),
/// read for vision pretraining (`hamlet train scene`), never a policy input.
pub const ENV_STATE: &str = "observation.environment_state";
pub const ACTION: &str = "action";
pub const TIMESTAMP: &str = "timestamp";
pub const FRAME_INDEX: &str = "frame_index";
pub const EPISODE_INDEX: &str = "episode_index";
pub const INDEX: &str = "index";
pub const TASK_INDEX: &str = "task_index";

/// The layout version this reader implements.
pub const CODEBASE_VERSION: &str = "v2.1";

/// One feature of `meta/info.json`.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
pub struct Feature {
    pub dtype: String,
    pub shape: Vec<usize>,
    /// A list of names, a dict of lists, or null, depending on the recorder: kept as written.
    #[serde(default)]
    pub names: serde_json::Value,
}

/// The fields of `meta/info.json` this reader uses; others are ignored.
#[derive(Debug, Clone, Deserialize)]
struct InfoJson {
    codebase_version: String,
    fps: f64,
    features: BTreeMap<String, Feature>,
    total_episodes: usize,
    total_frames: usize,
    chunks_size: usize,
    data_path: String,
}

#[derive(Debug, Clone, Deserialize)]
struct EpisodeJson {
    episode_index: usize,
    #[serde(default)]
    tasks: Vec<String>,
    length: usize,
}

#[derive(Debug, Clone, Deserialize)]
struct TaskJson {
    task_index: usize,
    task: String,
}

/// One camera of a dataset, from its `observation.images.<name>` feature.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CameraInfo {
    pub name: String,
    pub height: u32,
    pub width: u32,
}

/// One episode, fully in memory. Rows are frames in `frame_index` order.
#[derive(Debug, Clone)]
pub struct Episode {
    pub episode_index: usize,
    /// The parquet file it was read from (named in decode errors).
    pub file: PathBuf,
    /// The episode's tasks as listed in `meta/episodes.jsonl`.
    pub tasks: Vec<String>,
    len: usize,
    state_dim: usize,
    action_dim: usize,
    /// Width of `observation.environment_state` (0: the dataset has none).
    env_state_dim: usize,
    states: Vec<f32>,
    actions: Vec<f32>,
    env_states: Vec<f32>,
    timestamps: Vec<f32>,
    task_indices: Vec<usize>,
    /// `[camera][frame]` PNG bytes, cameras in [`LeRobotDataset::cameras`] order.
    images: Vec<Vec<Arc<[u8]>>>,
}

impl Episode {
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// `observation.state` of one frame. Panics if `frame >= len()` (a caller bug, not data).
    pub fn state(&self, frame: usize) -> &[f32] {
        &self.states[frame * self.state_dim..(frame + 1) * self.state_dim]
    }
    /// `action` of one frame. Panics if `frame >= len()`.
    pub fn action(&self, frame: usize) -> &[f32] {
        &self.actions[frame * self.action_dim..(frame + 1) * self.action_dim]
    }
    /// `observation.environment_state` of one frame, if the dataset has it. Panics if
    /// `frame >= len()`.
    pub fn env_state(&self, frame: usize) -> Option<&[f32]> {
        let d = self.env_state_dim;
        (d > 0).then(|| &self.env_states[frame * d..(frame + 1) * d])
    }
    /// All states, row-major `[len, state_dim]`.
    pub fn states(&self) -> &[f32] {
        &self.states
    }
    /// All actions, row-major `[len, action_dim]`.
    pub fn actions(&self) -> &[f32] {
        &self.actions
    }
    pub fn timestamp(&self, frame: usize) -> f32 {
        self.timestamps[frame]
    }
    pub fn task_index(&self, frame: usize) -> usize {
        self.task_indices[frame]
    }
    /// The PNG bytes of one camera's frame.
    pub fn png(&self, camera: usize, frame: usize) -> &[u8] {
        &self.images[camera][frame]
    }
}

/// A LeRobot v2.1 dataset directory, loaded into memory.
#[derive(Debug, Clone)]
pub struct LeRobotDataset {
    root: PathBuf,
    fps: f64,
    features: BTreeMap<String, Feature>,
    cameras: Vec<CameraInfo>,
    state_dim: usize,
    action_dim: usize,
    env_state_dim: usize,
    tasks: BTreeMap<usize, String>,
    episodes: Vec<Episode>,
}

/// A field of a `meta/` file that is missing or wrong, with what was expected.
fn meta_error(path: &Path, field: &str, problem: String) -> DataError {
    DataError::Meta {
        path: path.into(),
        field: field.into(),
        problem,
    }
}

/// `meta/info.json`'s header: the codebase version this reader knows, a usable fps and chunk
/// size, and no video feature (checked before the cameras: a video dataset's parquet files hold
/// no image bytes, and that is the one thing its owner needs to hear).
fn check_info(info: &InfoJson, info_path: &Path) -> Result<(), DataError> {
    let meta = |field: &str, problem: String| meta_error(info_path, field, problem);
    if info.codebase_version != CODEBASE_VERSION {
        return Err(meta(
            "codebase_version",
            format!(
                "expected {CODEBASE_VERSION:?}, found {:?}",
                info.codebase_version
            ),
        ));
    }
    if !(info.fps.is_finite() && info.fps > 0.0) {
        return Err(meta(
            "fps",
            format!("expected a positive number, found {}", info.fps),
        ));
    }
    if info.chunks_size == 0 {
        return Err(meta("chunks_size", "expected at least 1, found 0".into()));
    }
    for (name, f) in &info.features {
        if f.dtype == "video" {
            return Err(DataError::VideoUnsupported {
                path: info_path.into(),
                feature: name.clone(),
            });
        }
    }
    Ok(())
}

/// The `observation.images.<camera>` features, each an RGB image of a stated size.
fn cameras_of(info: &InfoJson, info_path: &Path) -> Result<Vec<CameraInfo>, DataError> {
    let meta = |field: &str, problem: String| meta_error(info_path, field, problem);
    let mut cameras = Vec::new();
    for (name, f) in &info.features {
        let Some(camera) = name.strip_prefix(IMAGE_PREFIX) else {
            continue;
        };
        let field = format!("features.{name}");
        if f.dtype != "image" {
            return Err(meta(
                &field,
                format!("expected dtype \"image\", found {:?}", f.dtype),
            ));
        }
        let (h, w, c) = image_shape(f).ok_or_else(|| {
            meta(
                &field,
                format!("expected shape [height, width, 3], found {:?}", f.shape),
            )
        })?;
        if c != 3 {
            return Err(meta(
                &field,
                format!("expected 3 channels (RGB), found {c}"),
            ));
        }
        cameras.push(CameraInfo {
            name: camera.to_string(),
            height: h,
            width: w,
        });
    }
    if cameras.is_empty() {
        return Err(meta(
            "features",
            format!("no {IMAGE_PREFIX}<camera> feature"),
        ));
    }
    Ok(cameras)
}

/// The lengths of the state and action vectors, and of the environment state (0 without one).
fn vector_dims(info: &InfoJson, info_path: &Path) -> Result<(usize, usize, usize), DataError> {
    let meta = |field: &str, problem: String| meta_error(info_path, field, problem);
    let vector_dim = |key: &str| -> Result<usize, DataError> {
        let field = format!("features.{key}");
        let f = info
            .features
            .get(key)
            .ok_or_else(|| meta("features", format!("missing feature {key:?}")))?;
        if f.dtype != "float32" && f.dtype != "float64" {
            return Err(meta(
                &field,
                format!("expected dtype \"float32\", found {:?}", f.dtype),
            ));
        }
        match f.shape.as_slice() {
            [n] if *n > 0 => Ok(*n),
            other => Err(meta(
                &field,
                format!("expected shape [n] with n ≥ 1, found {other:?}"),
            )),
        }
    };
    let state_dim = vector_dim(STATE)?;
    let action_dim = vector_dim(ACTION)?;
    let env_state_dim = if info.features.contains_key(ENV_STATE) {
        vector_dim(ENV_STATE)?
    } else {
        0
    };
    Ok((state_dim, action_dim, env_state_dim))
}

/// `meta/tasks.jsonl`: task index → instruction, each index once.
fn read_tasks(tasks_path: &Path) -> Result<BTreeMap<usize, String>, DataError> {
    let mut tasks = BTreeMap::new();
    for (line, t) in read_jsonl::<TaskJson>(tasks_path)? {
        if tasks.insert(t.task_index, t.task).is_some() {
            return Err(DataError::Meta {
                path: tasks_path.into(),
                field: format!("line {line}: task_index"),
                problem: format!("task_index {} listed twice", t.task_index),
            });
        }
    }
    Ok(tasks)
}

/// `meta/episodes.jsonl`, sorted by episode index, each once, agreeing with info.json's totals.
fn read_episode_list(
    episodes_path: &Path,
    info: &InfoJson,
    info_path: &Path,
) -> Result<Vec<(usize, EpisodeJson)>, DataError> {
    let meta = |field: &str, problem: String| meta_error(info_path, field, problem);
    let mut listed = read_jsonl::<EpisodeJson>(episodes_path)?;
    listed.sort_by_key(|(_, e)| e.episode_index);
    for pair in listed.windows(2) {
        if pair[0].1.episode_index == pair[1].1.episode_index {
            return Err(DataError::Meta {
                path: episodes_path.into(),
                field: format!("line {}: episode_index", pair[1].0),
                problem: format!("episode_index {} listed twice", pair[1].1.episode_index),
            });
        }
    }
    if listed.len() != info.total_episodes {
        return Err(meta(
            "total_episodes",
            format!(
                "says {}, but meta/episodes.jsonl lists {}",
                info.total_episodes,
                listed.len()
            ),
        ));
    }
    let frames: usize = listed.iter().map(|(_, e)| e.length).sum();
    if frames != info.total_frames {
        return Err(meta(
            "total_frames",
            format!(
                "says {}, but the lengths in meta/episodes.jsonl add up to {frames}",
                info.total_frames
            ),
        ));
    }
    Ok(listed)
}

impl LeRobotDataset {
    /// Reads `dir/meta/*` and every episode's parquet file, checking them against each other.
    pub fn open(dir: impl AsRef<Path>) -> Result<Self, DataError> {
        let root = dir.as_ref().to_path_buf();
        if !root.is_dir() {
            return Err(DataError::Missing {
                path: root,
                problem: "dataset directory does not exist".into(),
            });
        }
        let info_path = root.join("meta/info.json");
        let info: InfoJson = read_json(&info_path)?;
        let meta = |field: &str, problem: String| meta_error(&info_path, field, problem);
        check_info(&info, &info_path)?;
        let cameras = cameras_of(&info, &info_path)?;
        let (state_dim, action_dim, env_state_dim) = vector_dims(&info, &info_path)?;
        let tasks = read_tasks(&root.join("meta/tasks.jsonl"))?;
        let listed = read_episode_list(&root.join("meta/episodes.jsonl"), &info, &info_path)?;

        let layout = Layout {
            cameras: &cameras,
            state_dim,
            action_dim,
            env_state_dim,
            tasks: &tasks,
        };
        let mut episodes = Vec::with_capacity(listed.len());
        for (_, e) in &listed {
            let chunk = e.episode_index / info.chunks_size;
            let rel = format_data_path(&info.data_path, chunk, e.episode_index)
                .map_err(|problem| meta("data_path", problem))?;
            let file = root.join(rel);
            episodes.push(read_episode(&file, e, &layout)?);
        }
        Ok(LeRobotDataset {
            root,
            fps: info.fps,
            features: info.features,
            cameras,
            state_dim,
            action_dim,
            env_state_dim,
            tasks,
            episodes,
        })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }
    pub fn fps(&self) -> f64 {
        self.fps
    }
    /// The features of `meta/info.json`, as written.
    pub fn features(&self) -> &BTreeMap<String, Feature> {
        &self.features
    }
    /// Cameras sorted by name.
    pub fn cameras(&self) -> &[CameraInfo] {
        &self.cameras
    }
    /// Position of a camera in [`Self::cameras`].
    pub fn camera_index(&self, name: &str) -> Option<usize> {
        self.cameras.iter().position(|c| c.name == name)
    }
    pub fn state_dim(&self) -> usize {
        self.state_dim
    }
    /// Width of `observation.environment_state` (0: the dataset has none).
    pub fn env_state_dim(&self) -> usize {
        self.env_state_dim
    }
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }
    /// `meta/tasks.jsonl`: task_index → instruction.
    pub fn tasks(&self) -> &BTreeMap<usize, String> {
        &self.tasks
    }
    /// Episodes in `episode_index` order.
    pub fn episodes(&self) -> &[Episode] {
        &self.episodes
    }
    pub fn num_frames(&self) -> usize {
        self.episodes.iter().map(Episode::len).sum()
    }
    /// The instruction of one frame (its `task_index` in `meta/tasks.jsonl`; checked at open).
    pub fn instruction(&self, episode: usize, frame: usize) -> &str {
        let t = self.episodes[episode].task_index(frame);
        self.tasks.get(&t).map(String::as_str).unwrap_or("")
    }
    /// Decodes one frame of one camera (position in [`Self::cameras`]) to RGB8.
    pub fn image(
        &self,
        episode: usize,
        camera: usize,
        frame: usize,
    ) -> Result<RgbImage, DataError> {
        let ep = &self.episodes[episode];
        let cam = &self.cameras[camera];
        decode_png(ep.png(camera, frame), cam).map_err(|problem| DataError::Cell {
            path: ep.file.clone(),
            row: frame,
            column: format!("{IMAGE_PREFIX}{}", cam.name),
            problem,
        })
    }
}

/// `[h, w, c]` (LeRobot's order, `names` = height, width, channel), or `[c, h, w]` when the
/// names say so.
fn image_shape(f: &Feature) -> Option<(u32, u32, usize)> {
    let [a, b, c] = f.shape.as_slice() else {
        return None;
    };
    let chw = f
        .names
        .as_array()
        .and_then(|n| n.first())
        .and_then(|n| n.as_str())
        .is_some_and(|n| n.starts_with("channel"));
    let (h, w, ch) = if chw { (*b, *c, *a) } else { (*a, *b, *c) };
    Some((u32::try_from(h).ok()?, u32::try_from(w).ok()?, ch))
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, DataError> {
    let text = read_text(path)?;
    serde_json::from_str(&text).map_err(|cause| DataError::Json {
        path: path.into(),
        line: None,
        cause,
    })
}

/// Non-empty lines of a JSON-lines file, each with its 1-based line number.
fn read_jsonl<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<(usize, T)>, DataError> {
    let text = read_text(path)?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let v = serde_json::from_str(line).map_err(|cause| DataError::Json {
            path: path.into(),
            line: Some(i + 1),
            cause,
        })?;
        out.push((i + 1, v));
    }
    Ok(out)
}

fn read_text(path: &Path) -> Result<String, DataError> {
    std::fs::read_to_string(path).map_err(|cause| {
        if cause.kind() == std::io::ErrorKind::NotFound {
            DataError::Missing {
                path: path.into(),
                problem: "file not found (required by the LeRobot v2.1 layout)".into(),
            }
        } else {
            DataError::Io {
                path: path.into(),
                cause,
            }
        }
    })
}

/// Expands `data_path` (`"data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"`):
/// Python `str.format` fields `{name}` and `{name:0Nd}` for the two names LeRobot uses.
pub fn format_data_path(
    template: &str,
    episode_chunk: usize,
    episode_index: usize,
) -> Result<String, String> {
    let mut out = String::new();
    let mut rest = template;
    while let Some(open) = rest.find('{') {
        out.push_str(&rest[..open]);
        let after = &rest[open + 1..];
        let close = after
            .find('}')
            .ok_or_else(|| format!("unclosed '{{' in {template:?}"))?;
        let field = &after[..close];
        let (name, spec) = field.split_once(':').unwrap_or((field, ""));
        let value = match name {
            "episode_chunk" => episode_chunk,
            "episode_index" => episode_index,
            other => {
                return Err(format!(
                "unknown field {{{other}}} in {template:?} (expected episode_chunk, episode_index)"
            ))
            }
        };
        let digits = spec.strip_suffix('d').unwrap_or(spec);
        if digits.is_empty() {
            out.push_str(&value.to_string());
        } else {
            let width: usize = digits.trim_start_matches('0').parse().map_err(|_| {
                format!("unsupported format spec {spec:?} in {template:?} (expected like 03d)")
            })?;
            out.push_str(&format!("{value:0width$}"));
        }
        rest = &after[close + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

/// What every episode file must agree with.
struct Layout<'a> {
    cameras: &'a [CameraInfo],
    state_dim: usize,
    action_dim: usize,
    /// 0: no `observation.environment_state` column expected.
    env_state_dim: usize,
    tasks: &'a BTreeMap<usize, String>,
}

/// Reads and checks one episode's parquet file: every column's presence and type first (so
/// the message is about the column, not its first row), then the rows, batch by batch.
fn read_episode(file: &Path, listed: &EpisodeJson, layout: &Layout) -> Result<Episode, DataError> {
    let f = File::open(file).map_err(|cause| {
        if cause.kind() == std::io::ErrorKind::NotFound {
            DataError::Missing {
                path: file.into(),
                problem: format!("parquet file of episode {} not found", listed.episode_index),
            }
        } else {
            DataError::Io {
                path: file.into(),
                cause,
            }
        }
    })?;
    let builder =
        ParquetRecordBatchReaderBuilder::try_new(f).map_err(|cause| DataError::Parquet {
            path: file.into(),
            cause,
        })?;
    check_schema(builder.schema(), file, layout)?;
    let reader = builder.build().map_err(|cause| DataError::Parquet {
        path: file.into(),
        cause,
    })?;
    let n_cams = layout.cameras.len();
    let mut ep = Episode {
        episode_index: listed.episode_index,
        file: file.into(),
        tasks: listed.tasks.clone(),
        len: 0,
        state_dim: layout.state_dim,
        action_dim: layout.action_dim,
        env_state_dim: layout.env_state_dim,
        states: Vec::with_capacity(listed.length * layout.state_dim),
        actions: Vec::with_capacity(listed.length * layout.action_dim),
        env_states: Vec::with_capacity(listed.length * layout.env_state_dim),
        timestamps: Vec::with_capacity(listed.length),
        task_indices: Vec::with_capacity(listed.length),
        images: vec![Vec::with_capacity(listed.length); n_cams],
    };
    for batch in reader {
        let batch = batch.map_err(|cause| DataError::Arrow {
            path: file.into(),
            cause,
        })?;
        append_batch(&mut ep, &batch, file, listed, layout)?;
    }
    if ep.len != listed.length {
        return Err(DataError::Incompatible {
            path: file.into(),
            problem: format!(
                "has {} rows, but meta/episodes.jsonl gives episode {} length {}",
                ep.len, listed.episode_index, listed.length
            ),
        });
    }
    Ok(ep)
}

fn column_error(file: &Path, column: &str, problem: String) -> DataError {
    DataError::Column {
        path: file.into(),
        column: column.into(),
        problem,
    }
}

/// The columns `layout` needs, each present with the type the reader decodes.
fn check_schema(
    schema: &arrow_schema::Schema,
    file: &Path,
    layout: &Layout,
) -> Result<(), DataError> {
    let col_err = |column: &str, problem: String| column_error(file, column, problem);
    let present = || {
        schema
            .fields()
            .iter()
            .map(|f| f.name().as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let field_type = |column: &str| -> Result<DataType, DataError> {
        schema
            .field_with_name(column)
            .map(|f| f.data_type().clone())
            .map_err(|_| col_err(column, format!("missing (columns present: {})", present())))
    };
    for c in layout.cameras {
        let column = format!("{IMAGE_PREFIX}{}", c.name);
        let t = field_type(&column)?;
        let ok = matches!(&t, DataType::Struct(fields)
            if fields.iter().any(|f| f.name() == "bytes" && matches!(f.data_type(), DataType::Binary | DataType::LargeBinary)));
        if !ok {
            return Err(col_err(
                &column,
                format!("expected struct<bytes: binary, path: string>, found {t}"),
            ));
        }
    }
    let env_state = (layout.env_state_dim > 0).then_some(ENV_STATE);
    for column in [STATE, ACTION].into_iter().chain(env_state) {
        let t = field_type(column)?;
        if !is_float_list(&t) {
            return Err(col_err(
                column,
                format!("expected list<float32>, found {t}"),
            ));
        }
    }
    {
        let t = field_type(TIMESTAMP)?;
        if !matches!(t, DataType::Float32 | DataType::Float64) {
            return Err(col_err(TIMESTAMP, format!("expected float32, found {t}")));
        }
    }
    for column in [FRAME_INDEX, EPISODE_INDEX, INDEX, TASK_INDEX] {
        let t = field_type(column)?;
        if !matches!(t, DataType::Int64 | DataType::Int32) {
            return Err(col_err(column, format!("expected int64, found {t}")));
        }
    }
    Ok(())
}

/// Appends one record batch's rows to `ep`, checking every cell: frames in order from 0, the
/// file's own episode index, known task indices, decodable images of the camera's size.
fn append_batch(
    ep: &mut Episode,
    batch: &arrow_array::RecordBatch,
    file: &Path,
    listed: &EpisodeJson,
    layout: &Layout,
) -> Result<(), DataError> {
    let row0 = ep.len;
    let cell = |row: usize, column: &str, problem: String| DataError::Cell {
        path: file.into(),
        row: row0 + row,
        column: column.into(),
        problem,
    };
    let column = |name: &str| -> Result<&ArrayRef, DataError> {
        batch
            .column_by_name(name)
            .ok_or_else(|| column_error(file, name, "missing from a record batch".into()))
    };
    append_floats(column(STATE)?, layout.state_dim, &mut ep.states, |r, p| {
        cell(r, STATE, p)
    })?;
    append_floats(
        column(ACTION)?,
        layout.action_dim,
        &mut ep.actions,
        |r, p| cell(r, ACTION, p),
    )?;
    if layout.env_state_dim > 0 {
        append_floats(
            column(ENV_STATE)?,
            layout.env_state_dim,
            &mut ep.env_states,
            |r, p| cell(r, ENV_STATE, p),
        )?;
    }
    let ts = column(TIMESTAMP)?;
    for r in 0..batch.num_rows() {
        ep.timestamps
            .push(scalar_f64(ts, r).ok_or_else(|| cell(r, TIMESTAMP, "null".into()))? as f32);
    }
    let frame_index = column(FRAME_INDEX)?;
    let episode_index = column(EPISODE_INDEX)?;
    let task_index = column(TASK_INDEX)?;
    for r in 0..batch.num_rows() {
        let fi = scalar_i64(frame_index, r).ok_or_else(|| cell(r, FRAME_INDEX, "null".into()))?;
        if fi != (row0 + r) as i64 {
            return Err(cell(
                r,
                FRAME_INDEX,
                format!(
                    "expected {} (frames must be stored in order, from 0), found {fi}",
                    row0 + r
                ),
            ));
        }
        let ei =
            scalar_i64(episode_index, r).ok_or_else(|| cell(r, EPISODE_INDEX, "null".into()))?;
        if ei != listed.episode_index as i64 {
            return Err(cell(
                r,
                EPISODE_INDEX,
                format!(
                    "expected {} (the episode this file belongs to), found {ei}",
                    listed.episode_index
                ),
            ));
        }
        let ti = scalar_i64(task_index, r).ok_or_else(|| cell(r, TASK_INDEX, "null".into()))?;
        let known = usize::try_from(ti)
            .ok()
            .filter(|t| layout.tasks.contains_key(t));
        let Some(ti) = known else {
            let have: BTreeSet<_> = layout.tasks.keys().collect();
            return Err(cell(
                r,
                TASK_INDEX,
                format!("task_index {ti} is not in meta/tasks.jsonl (which has {have:?})"),
            ));
        };
        ep.task_indices.push(ti);
    }
    for (ci, cam) in layout.cameras.iter().enumerate() {
        let name = format!("{IMAGE_PREFIX}{}", cam.name);
        let bytes = image_bytes(column(&name)?).ok_or_else(|| {
            column_error(
                file,
                &name,
                "expected struct<bytes: binary, path: string>".into(),
            )
        })?;
        for r in 0..batch.num_rows() {
            let png = bytes(r).ok_or_else(|| {
                cell(
                    r,
                    &name,
                    "no image bytes (path-only images are not supported)".into(),
                )
            })?;
            decode_png(png, cam).map_err(|p| cell(r, &name, p))?;
            ep.images[ci].push(Arc::from(png));
        }
    }
    ep.len += batch.num_rows();
    Ok(())
}

fn is_float_list(t: &DataType) -> bool {
    let item = match t {
        DataType::List(f) | DataType::LargeList(f) | DataType::FixedSizeList(f, _) => f.data_type(),
        _ => return false,
    };
    matches!(item, DataType::Float32 | DataType::Float64)
}

/// Appends each row's list of floats, checking its length is `dim`.
fn append_floats(
    col: &ArrayRef,
    dim: usize,
    out: &mut Vec<f32>,
    cell: impl Fn(usize, String) -> DataError,
) -> Result<(), DataError> {
    for r in 0..col.len() {
        if col.is_null(r) {
            return Err(cell(r, "null".into()));
        }
        let row: ArrayRef = if let Some(l) = col.as_list_opt::<i32>() {
            l.value(r)
        } else if let Some(l) = col.as_list_opt::<i64>() {
            l.value(r)
        } else if let Some(l) = col.as_fixed_size_list_opt() {
            l.value(r)
        } else {
            return Err(cell(
                r,
                format!("expected list<float32>, found {}", col.data_type()),
            ));
        };
        if row.len() != dim {
            return Err(cell(
                r,
                format!(
                    "expected {dim} values (the shape in meta/info.json), found {}",
                    row.len()
                ),
            ));
        }
        if row.null_count() > 0 {
            return Err(cell(r, "contains null values".into()));
        }
        let start = out.len();
        if let Some(v) = row.as_primitive_opt::<Float32Type>() {
            out.extend_from_slice(v.values());
        } else if let Some(v) = row.as_primitive_opt::<Float64Type>() {
            out.extend(v.values().iter().map(|&x| x as f32));
        } else {
            return Err(cell(
                r,
                format!("expected float32 values, found {}", row.data_type()),
            ));
        }
        if let Some(i) = out[start..].iter().position(|x| !x.is_finite()) {
            return Err(cell(
                r,
                format!("value {i} is {} (must be finite)", out[start + i]),
            ));
        }
    }
    Ok(())
}

fn scalar_i64(col: &ArrayRef, r: usize) -> Option<i64> {
    if col.is_null(r) {
        return None;
    }
    if let Some(a) = col.as_primitive_opt::<Int64Type>() {
        Some(a.value(r))
    } else {
        col.as_primitive_opt::<Int32Type>()
            .map(|a| a.value(r) as i64)
    }
}

fn scalar_f64(col: &ArrayRef, r: usize) -> Option<f64> {
    if col.is_null(r) {
        return None;
    }
    if let Some(a) = col.as_primitive_opt::<Float32Type>() {
        Some(a.value(r) as f64)
    } else {
        col.as_primitive_opt::<Float64Type>().map(|a| a.value(r))
    }
}

/// Row accessor for the `bytes` field of an image struct column (None for a null cell).
fn image_bytes<'a>(col: &'a ArrayRef) -> Option<impl Fn(usize) -> Option<&'a [u8]> + 'a> {
    let s = col.as_struct_opt()?;
    let b = s.column_by_name("bytes")?;
    let small = b.as_binary_opt::<i32>();
    let large = b.as_binary_opt::<i64>();
    if small.is_none() && large.is_none() {
        return None;
    }
    Some(move |r: usize| {
        if s.is_null(r) || b.is_null(r) {
            return None;
        }
        match (small, large) {
            (Some(a), _) => Some(a.value(r)),
            (_, Some(a)) => Some(a.value(r)),
            _ => None,
        }
    })
}

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

/// Decodes a PNG frame to RGB8 and checks its size against the camera's feature shape.
fn decode_png(bytes: &[u8], cam: &CameraInfo) -> Result<RgbImage, String> {
    if !bytes.starts_with(&PNG_SIGNATURE) {
        let head: Vec<String> = bytes.iter().take(8).map(|b| format!("{b:02x}")).collect();
        let guess = image::guess_format(bytes)
            .map(|f| format!(" ({f:?}?)"))
            .unwrap_or_default();
        return Err(format!(
            "not a PNG image: expected the PNG signature, found bytes [{}]{guess}",
            head.join(" ")
        ));
    }
    let img = image::load_from_memory_with_format(bytes, image::ImageFormat::Png)
        .map_err(|e| format!("cannot decode PNG: {e}"))?;
    if img.height() != cam.height || img.width() != cam.width {
        return Err(format!(
            "expected a {}×{} image (height×width, from meta/info.json), found {}×{}",
            cam.height,
            cam.width,
            img.height(),
            img.width()
        ));
    }
    Ok(img.into_rgb8())
}

/// A synthetic episode in `hamlet-tiny`'s embodiment (cameras `table` and `wrist` at 64×64,
/// state and action width 4) whose values say where they come from: state and action rows are
/// `[frame, tag, 0, 0]` and `[frame + 0.5, tag, 0, 0]`, the environment state is
/// `[(3·frame mod 256)/255, tag]`, and pixel (0, 0) of every camera is
/// `[frame % 256, tag as u8, camera]`. For tests of the data layer and of the trainer.
pub fn synthetic_episode(task: &str, len: usize, tag: f32) -> writer::EpisodeData {
    let mut images = BTreeMap::new();
    for (ci, cam) in ["table", "wrist"].into_iter().enumerate() {
        let frames = (0..len)
            .map(|f| {
                RgbImage::from_fn(64, 64, |x, y| {
                    if x == 0 && y == 0 {
                        image::Rgb([(f % 256) as u8, tag as u8, ci as u8])
                    } else {
                        image::Rgb([
                            (x * 4) as u8,
                            (y * 4) as u8,
                            ((f * 3 + ci * 50) % 256) as u8,
                        ])
                    }
                })
            })
            .collect();
        images.insert(cam.to_string(), frames);
    }
    writer::EpisodeData {
        task: task.into(),
        states: (0..len).map(|f| vec![f as f32, tag, 0.0, 0.0]).collect(),
        actions: (0..len)
            .map(|f| vec![f as f32 + 0.5, tag, 0.0, 0.0])
            .collect(),
        // A scene vector the images determine: the table image's blue channel, and the tag.
        env_states: (0..len)
            .map(|f| vec![((f * 3) % 256) as f32 / 255.0, tag])
            .collect(),
        images,
    }
}

#[cfg(test)]
mod tests {
    use super::writer::*;
    use super::*;
    use arrow_array::types::Float32Type;
    use arrow_array::ListArray;

    fn write(dir: &Path, lens: &[usize]) {
        let eps: Vec<_> = lens
            .iter()
            .enumerate()
            .map(|(i, &n)| synthetic_episode("pick the cube", n, i as f32))
            .collect();
        write_dataset(dir, 10.0, &eps).unwrap();
    }

    fn episode0(dir: &Path) -> PathBuf {
        dir.join("data/chunk-000/episode_000000.parquet")
    }

    /// Rewrites episode 0's parquet with column `name` replaced (or removed when `None`).
    fn rewrite_column(dir: &Path, name: &str, replacement: Option<ArrayRef>) {
        let e = synthetic_episode("pick the cube", 20, 0.0);
        let batch = episode_batch(&e, 0, 0, 0).unwrap();
        let mut cols: Vec<(String, ArrayRef)> = Vec::new();
        for (f, c) in batch.schema().fields().iter().zip(batch.columns()) {
            if f.name() == name {
                if let Some(r) = &replacement {
                    cols.push((name.into(), r.clone()));
                }
            } else {
                cols.push((f.name().clone(), c.clone()));
            }
        }
        write_parquet(
            &episode0(dir),
            &arrow_array::RecordBatch::try_from_iter(cols).unwrap(),
        )
        .unwrap();
    }

    fn open_err(dir: &Path) -> String {
        let e = LeRobotDataset::open(dir).unwrap_err().to_string();
        eprintln!("{e}");
        e
    }

    #[test]
    fn reads_what_the_writer_wrote() {
        let tmp = tempfile::tempdir().unwrap();
        write(tmp.path(), &[20, 33]);
        let d = LeRobotDataset::open(tmp.path()).unwrap();
        assert_eq!(d.fps(), 10.0);
        let names: Vec<_> = d.cameras().iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["table", "wrist"]);
        assert_eq!((d.state_dim(), d.action_dim()), (4, 4));
        assert_eq!(d.episodes().len(), 2);
        assert_eq!(d.num_frames(), 53);
        let ep = &d.episodes()[1];
        assert_eq!(ep.len(), 33);
        assert_eq!(ep.state(7), &[7.0, 1.0, 0.0, 0.0]);
        assert_eq!(ep.action(32), &[32.5, 1.0, 0.0, 0.0]);
        assert_eq!(ep.tasks, vec!["pick the cube".to_string()]);
        assert_eq!(d.instruction(1, 5), "pick the cube");
        let img = d.image(1, 1, 9).unwrap();
        assert_eq!(img.dimensions(), (64, 64));
        assert_eq!(img.get_pixel(0, 0).0, [9, 1, 1]);
        assert_eq!(img.get_pixel(3, 2).0, [12, 8, (9 * 3 + 50) as u8]);
    }

    #[test]
    fn reads_the_optional_environment_state() {
        let tmp = tempfile::tempdir().unwrap();
        write(tmp.path(), &[20, 33]);
        let d = LeRobotDataset::open(tmp.path()).unwrap();
        assert_eq!(d.env_state_dim(), 2);
        assert_eq!(d.episodes()[1].env_state(9), Some(&[27.0 / 255.0, 1.0][..]));
        // A dataset without the feature (and column) reads as before, with no scene vector.
        let plain = tempfile::tempdir().unwrap();
        let mut e = synthetic_episode("pick the cube", 20, 0.0);
        e.env_states.clear();
        write_dataset(plain.path(), 10.0, &[e]).unwrap();
        let d = LeRobotDataset::open(plain.path()).unwrap();
        assert_eq!(d.env_state_dim(), 0);
        assert_eq!(d.episodes()[0].env_state(3), None);
    }

    #[test]
    fn rejects_an_environment_state_the_info_promises_but_the_file_lacks() {
        let tmp = tempfile::tempdir().unwrap();
        write(tmp.path(), &[20]);
        rewrite_column(tmp.path(), ENV_STATE, None);
        let e = open_err(tmp.path());
        assert!(
            e.contains("episode_000000.parquet")
                && e.contains("observation.environment_state")
                && e.contains("missing"),
            "{e}"
        );
    }

    #[test]
    fn data_path_template_expands_like_python_format() {
        let t = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet";
        assert_eq!(
            format_data_path(t, 1, 1042).unwrap(),
            "data/chunk-001/episode_001042.parquet"
        );
        assert_eq!(
            format_data_path("e{episode_index}.parquet", 0, 7).unwrap(),
            "e7.parquet"
        );
        assert!(format_data_path("{video_key}/x", 0, 0)
            .unwrap_err()
            .contains("video_key"));
    }

    #[test]
    fn rejects_missing_info_json() {
        let tmp = tempfile::tempdir().unwrap();
        write(tmp.path(), &[20]);
        std::fs::remove_file(tmp.path().join("meta/info.json")).unwrap();
        let e = open_err(tmp.path());
        assert!(
            e.contains("meta/info.json") && e.contains("not found"),
            "{e}"
        );
    }

    #[test]
    fn rejects_video_features() {
        let tmp = tempfile::tempdir().unwrap();
        write(tmp.path(), &[20]);
        let p = tmp.path().join("meta/info.json");
        let text = std::fs::read_to_string(&p).unwrap();
        let mut info: serde_json::Value = serde_json::from_str(&text).unwrap();
        info["features"]["observation.images.wrist"]["dtype"] = "video".into();
        std::fs::write(&p, info.to_string()).unwrap();
        let e = open_err(tmp.path());
        assert!(
            e.contains("meta/info.json")
                && e.contains("observation.images.wrist")
                && e.contains("video features are not supported yet"),
            "{e}"
        );
    }

    #[test]
    fn rejects_a_missing_column() {
        let tmp = tempfile::tempdir().unwrap();
        write(tmp.path(), &[20]);
        rewrite_column(tmp.path(), ACTION, None);
        let e = open_err(tmp.path());
        assert!(
            e.contains("episode_000000.parquet")
                && e.contains("column \"action\"")
                && e.contains("missing"),
            "{e}"
        );
    }

    #[test]
    fn rejects_a_state_of_the_wrong_length() {
        let tmp = tempfile::tempdir().unwrap();
        write(tmp.path(), &[20]);
        let short: ArrayRef = Arc::new(ListArray::from_iter_primitive::<Float32Type, _, _>(
            (0..20).map(|f| Some(vec![Some(f as f32); if f == 3 { 3 } else { 4 }])),
        ));
        rewrite_column(tmp.path(), STATE, Some(short));
        let e = open_err(tmp.path());
        assert!(
            e.contains("episode_000000.parquet")
                && e.contains("row 3")
                && e.contains("observation.state"),
            "{e}"
        );
        assert!(
            e.contains("expected 4 values") && e.contains("found 3"),
            "{e}"
        );
    }

    #[test]
    fn rejects_a_non_png_image() {
        let tmp = tempfile::tempdir().unwrap();
        write(tmp.path(), &[20]);
        let e = synthetic_episode("pick the cube", 20, 0.0);
        let mut encoded: Vec<Vec<u8>> = e.images["table"].iter().map(encode_png).collect();
        let mut jpeg = std::io::Cursor::new(Vec::new());
        e.images["table"][5]
            .write_to(&mut jpeg, image::ImageFormat::Jpeg)
            .unwrap();
        encoded[5] = jpeg.into_inner();
        rewrite_column(
            tmp.path(),
            "observation.images.table",
            Some(image_column(&encoded)),
        );
        let e = open_err(tmp.path());
        assert!(
            e.contains("episode_000000.parquet")
                && e.contains("row 5")
                && e.contains("observation.images.table"),
            "{e}"
        );
        assert!(e.contains("not a PNG"), "{e}");
    }

    #[test]
    fn rejects_an_image_of_the_wrong_size() {
        let tmp = tempfile::tempdir().unwrap();
        write(tmp.path(), &[20]);
        let e = synthetic_episode("pick the cube", 20, 0.0);
        let mut encoded: Vec<Vec<u8>> = e.images["wrist"].iter().map(encode_png).collect();
        encoded[0] = encode_png(&RgbImage::new(32, 64));
        rewrite_column(
            tmp.path(),
            "observation.images.wrist",
            Some(image_column(&encoded)),
        );
        let e = open_err(tmp.path());
        assert!(
            e.contains("row 0") && e.contains("expected a 64×64") && e.contains("found 64×32"),
            "{e}"
        );
    }

    #[test]
    fn rejects_a_column_of_the_wrong_type() {
        let tmp = tempfile::tempdir().unwrap();
        write(tmp.path(), &[20]);
        rewrite_column(
            tmp.path(),
            TASK_INDEX,
            Some(Arc::new(arrow_array::StringArray::from(vec!["0"; 20]))),
        );
        let e = open_err(tmp.path());
        assert!(
            e.contains("column \"task_index\"")
                && e.contains("expected int64")
                && e.contains("Utf8"),
            "{e}"
        );
    }

    #[test]
    fn rejects_meta_that_disagrees_with_the_files() {
        let tmp = tempfile::tempdir().unwrap();
        write(tmp.path(), &[20, 25]);
        // length in episodes.jsonl vs rows of the file
        let p = tmp.path().join("meta/episodes.jsonl");
        let text = std::fs::read_to_string(&p)
            .unwrap()
            .replace("\"length\":20", "\"length\":21");
        std::fs::write(&p, text).unwrap();
        let e = open_err(tmp.path());
        assert!(
            e.contains("meta/info.json") && e.contains("total_frames"),
            "{e}"
        );
        let p2 = tmp.path().join("meta/info.json");
        let text = std::fs::read_to_string(&p2)
            .unwrap()
            .replace("\"total_frames\": 45", "\"total_frames\": 46");
        std::fs::write(&p2, text).unwrap();
        let e = open_err(tmp.path());
        assert!(
            e.contains("episode_000000.parquet")
                && e.contains("has 20 rows")
                && e.contains("length 21"),
            "{e}"
        );
        // a missing episode file
        std::fs::write(
            &p,
            std::fs::read_to_string(&p)
                .unwrap()
                .replace("\"length\":21", "\"length\":20"),
        )
        .unwrap();
        std::fs::write(
            &p2,
            std::fs::read_to_string(&p2)
                .unwrap()
                .replace("\"total_frames\": 46", "\"total_frames\": 45"),
        )
        .unwrap();
        std::fs::remove_file(tmp.path().join("data/chunk-000/episode_000001.parquet")).unwrap();
        let e = open_err(tmp.path());
        assert!(
            e.contains("episode_000001.parquet") && e.contains("not found"),
            "{e}"
        );
    }

    #[test]
    fn rejects_bad_jsonl_with_its_line() {
        let tmp = tempfile::tempdir().unwrap();
        write(tmp.path(), &[20]);
        let p = tmp.path().join("meta/tasks.jsonl");
        std::fs::write(
            &p,
            "{\"task_index\": 0, \"task\": \"pick the cube\"}\n{\"task_index\": 1}\n",
        )
        .unwrap();
        let e = open_err(tmp.path());
        assert!(
            e.contains("meta/tasks.jsonl line 2") && e.contains("task"),
            "{e}"
        );
    }

    #[test]
    fn rejects_another_codebase_version() {
        let tmp = tempfile::tempdir().unwrap();
        write(tmp.path(), &[20]);
        let p = tmp.path().join("meta/info.json");
        let text = std::fs::read_to_string(&p)
            .unwrap()
            .replace("\"v2.1\"", "\"v3.0\"");
        std::fs::write(&p, text).unwrap();
        let e = open_err(tmp.path());
        assert!(
            e.contains("codebase_version") && e.contains("v3.0") && e.contains("v2.1"),
            "{e}"
        );
    }
}
