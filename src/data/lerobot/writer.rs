//! Writes the same layout the simulator's recorder writes: for tests, fixtures, and tools that
//! convert recordings. PNG frames, snappy-compressed parquet.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use arrow_array::builder::{BinaryBuilder, StringBuilder};
use arrow_array::types::Float32Type;
use arrow_array::{ArrayRef, Float32Array, Int64Array, ListArray, RecordBatch, StructArray};
use arrow_schema::{DataType, Field, Fields};
use image::RgbImage;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use serde_json::json;

use super::*;

/// One episode to write. Every episode of a dataset must have the same cameras and widths.
#[derive(Debug, Clone)]
pub struct EpisodeData {
    pub task: String,
    /// `[frame][state_dim]`.
    pub states: Vec<Vec<f32>>,
    /// `[frame][action_dim]`.
    pub actions: Vec<Vec<f32>>,
    /// `[frame][env_state_dim]`, or empty: no `observation.environment_state` column.
    pub env_states: Vec<Vec<f32>>,
    /// camera name → one image per frame.
    pub images: BTreeMap<String, Vec<RgbImage>>,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> DataError + '_ {
    move |cause| DataError::Io {
        path: path.into(),
        cause,
    }
}

/// Writes a complete dataset (meta files and one parquet per episode) under `dir`.
pub fn write_dataset(dir: &Path, fps: f64, episodes: &[EpisodeData]) -> Result<(), DataError> {
    let first = episodes.first().ok_or_else(|| DataError::Incompatible {
        path: dir.into(),
        problem: "no episodes to write".into(),
    })?;
    let state_dim = first.states.first().map_or(0, Vec::len);
    let action_dim = first.actions.first().map_or(0, Vec::len);
    let mut features = serde_json::Map::new();
    for (cam, imgs) in &first.images {
        let (h, w) = imgs.first().map_or((0, 0), |i| (i.height(), i.width()));
        features.insert(
            format!("{IMAGE_PREFIX}{cam}"),
            json!({"dtype": "image", "shape": [h, w, 3], "names": ["height", "width", "channel"]}),
        );
    }
    features.insert(
        STATE.into(),
        json!({"dtype": "float32", "shape": [state_dim], "names": null}),
    );
    features.insert(
        ACTION.into(),
        json!({"dtype": "float32", "shape": [action_dim], "names": null}),
    );
    if let Some(row) = first.env_states.first() {
        features.insert(
            ENV_STATE.into(),
            json!({"dtype": "float32", "shape": [row.len()], "names": null}),
        );
    }
    features.insert(
        TIMESTAMP.into(),
        json!({"dtype": "float32", "shape": [1], "names": null}),
    );
    for k in [FRAME_INDEX, EPISODE_INDEX, INDEX, TASK_INDEX] {
        features.insert(
            k.into(),
            json!({"dtype": "int64", "shape": [1], "names": null}),
        );
    }
    let mut tasks: Vec<&str> = Vec::new();
    for e in episodes {
        if !tasks.contains(&e.task.as_str()) {
            tasks.push(&e.task);
        }
    }
    let chunks_size = 1000;
    let data_path = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet";
    let total_frames: usize = episodes.iter().map(|e| e.states.len()).sum();
    let info = json!({
        "codebase_version": CODEBASE_VERSION,
        "robot_type": "hamlet_sim",
        "total_episodes": episodes.len(),
        "total_frames": total_frames,
        "total_tasks": tasks.len(),
        "total_videos": 0,
        "total_chunks": episodes.len().div_ceil(chunks_size),
        "chunks_size": chunks_size,
        "fps": fps,
        "splits": {"train": format!("0:{}", episodes.len())},
        "data_path": data_path,
        "video_path": null,
        "features": features,
    });
    let meta = dir.join("meta");
    std::fs::create_dir_all(&meta).map_err(io(&meta))?;
    let write = |name: &str, text: String| {
        let p = meta.join(name);
        std::fs::write(&p, text).map_err(io(&p))
    };
    write(
        "info.json",
        serde_json::to_string_pretty(&info).unwrap_or_default(),
    )?;
    write(
        "tasks.jsonl",
        tasks
            .iter()
            .enumerate()
            .map(|(i, t)| json!({"task_index": i, "task": t}).to_string() + "\n")
            .collect(),
    )?;
    write(
        "episodes.jsonl",
        episodes
            .iter()
            .enumerate()
            .map(|(i, e)| {
                json!({"episode_index": i, "tasks": [e.task], "length": e.states.len()}).to_string()
                    + "\n"
            })
            .collect(),
    )?;
    write(
        "episodes_stats.jsonl",
        episodes
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let st = |rows: &[Vec<f32>]| {
                    let s = crate::data::stats::feature_stats(rows.iter().map(Vec::as_slice), rows.first().map_or(0, Vec::len));
                    json!({"min": s.min, "max": s.max, "mean": s.mean, "std": s.std, "count": [rows.len()]})
                };
                json!({"episode_index": i, "stats": {STATE: st(&e.states), ACTION: st(&e.actions)}}).to_string() + "\n"
            })
            .collect(),
    )?;
    let mut index = 0;
    for (i, e) in episodes.iter().enumerate() {
        let task_index = tasks.iter().position(|t| *t == e.task).unwrap_or(0);
        let batch = episode_batch(e, i, index, task_index)?;
        let rel = format_data_path(data_path, i / chunks_size, i).unwrap_or_default();
        write_parquet(&dir.join(rel), &batch)?;
        index += e.states.len();
    }
    Ok(())
}

/// The record batch of one episode, with the columns and types the recorder writes.
pub fn episode_batch(
    e: &EpisodeData,
    episode_index: usize,
    first_index: usize,
    task_index: usize,
) -> Result<RecordBatch, DataError> {
    let n = e.states.len();
    let list = |rows: &[Vec<f32>]| -> ArrayRef {
        Arc::new(ListArray::from_iter_primitive::<Float32Type, _, _>(
            rows.iter().map(|r| Some(r.iter().map(|&x| Some(x)))),
        ))
    };
    let mut columns: Vec<(String, ArrayRef)> = Vec::new();
    for (cam, imgs) in &e.images {
        let pngs = imgs.iter().map(encode_png).collect::<Vec<_>>();
        columns.push((format!("{IMAGE_PREFIX}{cam}"), image_column(&pngs)));
    }
    columns.push((STATE.into(), list(&e.states)));
    columns.push((ACTION.into(), list(&e.actions)));
    if !e.env_states.is_empty() {
        columns.push((ENV_STATE.into(), list(&e.env_states)));
    }
    columns.push((
        TIMESTAMP.into(),
        Arc::new(Float32Array::from_iter_values(
            (0..n).map(|i| i as f32 / 10.0),
        )),
    ));
    let ints = |f: &dyn Fn(usize) -> usize| -> ArrayRef {
        Arc::new(Int64Array::from_iter_values((0..n).map(|i| f(i) as i64)))
    };
    columns.push((FRAME_INDEX.into(), ints(&|i| i)));
    columns.push((EPISODE_INDEX.into(), ints(&|_| episode_index)));
    columns.push((INDEX.into(), ints(&|i| first_index + i)));
    columns.push((TASK_INDEX.into(), ints(&|_| task_index)));
    RecordBatch::try_from_iter(columns).map_err(|cause| DataError::Arrow {
        path: "<episode batch>".into(),
        cause,
    })
}

/// An image column, `struct<bytes: binary, path: string>`, from encoded images.
pub fn image_column(encoded: &[Vec<u8>]) -> ArrayRef {
    let mut bytes = BinaryBuilder::new();
    let mut paths = StringBuilder::new();
    for (i, b) in encoded.iter().enumerate() {
        bytes.append_value(b);
        paths.append_value(format!("frame_{i:06}.png"));
    }
    let fields = Fields::from(vec![
        Field::new("bytes", DataType::Binary, true),
        Field::new("path", DataType::Utf8, true),
    ]);
    Arc::new(StructArray::new(
        fields,
        vec![Arc::new(bytes.finish()), Arc::new(paths.finish())],
        None,
    ))
}

pub fn encode_png(img: &RgbImage) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    // Encoding an in-memory RGB8 buffer into a Vec cannot fail.
    let _ = img.write_to(&mut out, image::ImageFormat::Png);
    out.into_inner()
}

/// Writes one record batch as a snappy-compressed parquet file (what pyarrow writes).
pub fn write_parquet(path: &Path, batch: &RecordBatch) -> Result<(), DataError> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(io(parent))?;
    }
    let file = File::create(path).map_err(io(path))?;
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .build();
    let pq = |cause| DataError::Parquet {
        path: path.into(),
        cause,
    };
    let mut w = ArrowWriter::try_new(file, batch.schema(), Some(props)).map_err(pq)?;
    w.write(batch).map_err(pq)?;
    w.close().map_err(pq)?;
    Ok(())
}
