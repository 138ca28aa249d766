//! `hamlet train --feature-cache DIR`: the frozen backbone's per-frame outputs kept on disk, so
//! that a later run over the same frames reads them instead of computing them again.
//!
//! Filling the in-memory cache ([`super::cache`]) is most of a hamlet-stage run on this project's
//! data (a few hundred frames per second through hamlet-tiny's backbone on two cores, against
//! half a million frames), and successive runs of a DAgger loop share nearly all of their frames
//! and their frozen backbone. The store keeps exactly the values the cache computed, chunk by
//! chunk (the cache's fixed chunks), so a run that reads them is bit for bit the run that
//! computed them.
//!
//! Layout: `DIR/<backbone key>/<dataset key>/e<episode>-f<first frame>.safetensors`, one file per
//! chunk holding `prefix.<i>` and `moments.<i>` for its i-th frame, in the cache dtype.
//! - The backbone key hashes everything a frame's features depend on besides the frame: every
//!   `backbone.` tensor (as the f32 values the stage computes with), the vision and language
//!   configs and the moment-token count, the tokenizer file, the cache dtype, the chunk length
//!   and [`FORMAT`]. Another backbone, tokenizer or dtype therefore never reads these files.
//! - The dataset key hashes every file of the dataset directory (relative path and content), so
//!   a dataset re-recorded into the same directory gets new keys, and a moved one keeps its own.
//!
//! Files are written to a temporary name and renamed, so a killed run leaves no half-written
//! chunk. A chunk file that does not read back as expected is reported and computed again.
//! Nothing ever deletes files: remove `DIR` (or one backbone key under it) to reclaim the space.

use std::cell::Cell;
use std::collections::HashMap;
use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor};

use crate::data::{FrameRef, LeRobotDataset};
use crate::model::config::PolicyConfig;

use super::cache::CHUNK;
use super::stages::FrameFeatures;
use super::TrainError;

/// Bumped whenever the stored values or the file layout change meaning (for example a change to
/// how the backbone computes its outputs), so that older stores are never read.
pub const FORMAT: u32 = 1;

/// Prefix of the tensors whose values the stored features depend on.
const BACKBONE_PREFIX: &str = "backbone.";

/// The on-disk feature store of one run (one backbone, one tokenizer, one cache dtype).
pub struct FeatureStore {
    /// Per dataset of the run (in `--data` order): its directory under `dir`.
    datasets: Vec<PathBuf>,
    dtype: DType,
    /// Frames read from disk so far.
    loaded: Cell<usize>,
}

/// What the features of a frame depend on besides the frame itself.
pub struct BackboneIdentity<'a> {
    pub tensors: &'a HashMap<String, Tensor>,
    pub config: &'a PolicyConfig,
    pub tokenizer_file: &'a Path,
    pub dtype: DType,
}

impl FeatureStore {
    /// Opens (creating) the store under `root` for `identity`, keying each of `datasets`.
    pub fn open(
        root: &Path,
        identity: &BackboneIdentity<'_>,
        datasets: &[LeRobotDataset],
    ) -> Result<Self, TrainError> {
        let dir = root.join(backbone_key(identity)?);
        let mut keyed = Vec::with_capacity(datasets.len());
        for d in datasets {
            let sub = dir.join(dataset_key(d.root())?);
            fs::create_dir_all(&sub).map_err(|e| io_error(&sub, e))?;
            keyed.push(sub);
        }
        tracing::info!("feature cache: {}", dir.display());
        Ok(FeatureStore {
            datasets: keyed,
            dtype: identity.dtype,
            loaded: Cell::new(0),
        })
    }

    /// Frames read from disk so far.
    pub fn loaded_frames(&self) -> usize {
        self.loaded.get()
    }

    fn chunk_file(&self, chunk: &[FrameRef]) -> Result<PathBuf, TrainError> {
        let first = chunk
            .first()
            .ok_or_else(|| TrainError::Invalid("feature cache: an empty chunk".into()))?;
        let dir = self.datasets.get(first.dataset).ok_or_else(|| {
            TrainError::Invalid(format!("feature cache: no dataset {}", first.dataset))
        })?;
        Ok(dir.join(format!(
            "e{:06}-f{:06}.safetensors",
            first.episode, first.frame
        )))
    }

    /// The stored features of `chunk`, or `None` when there are none (or they do not read back
    /// as this run expects: the file is then computed again and overwritten).
    pub fn load(&self, chunk: &[FrameRef]) -> Result<Option<Vec<FrameFeatures>>, TrainError> {
        let path = self.chunk_file(chunk)?;
        if !path.exists() {
            return Ok(None);
        }
        match read_chunk(&path, chunk.len(), self.dtype) {
            Ok(values) => {
                self.loaded.set(self.loaded.get() + values.len());
                Ok(Some(values))
            }
            Err(problem) => {
                tracing::warn!(
                    "feature cache: {}: {problem}; computing the chunk again",
                    path.display()
                );
                Ok(None)
            }
        }
    }

    /// Stores the features of `chunk` (one per frame, in order).
    pub fn save(&self, chunk: &[FrameRef], values: &[FrameFeatures]) -> Result<(), TrainError> {
        let path = self.chunk_file(chunk)?;
        let mut tensors = HashMap::with_capacity(2 * values.len());
        for (i, v) in values.iter().enumerate() {
            tensors.insert(format!("prefix.{i}"), v.prefix.contiguous()?);
            tensors.insert(format!("moments.{i}"), v.moments.contiguous()?);
        }
        let tmp = path.with_extension(format!("tmp-{}", std::process::id()));
        candle_core::safetensors::save(&tensors, &tmp).map_err(|e| {
            TrainError::Invalid(format!(
                "feature cache: cannot write {}: {e}",
                tmp.display()
            ))
        })?;
        fs::rename(&tmp, &path).map_err(|e| io_error(&path, e))
    }
}

/// The features of a `frames`-frame chunk from `path`, checked against what the run expects.
fn read_chunk(path: &Path, frames: usize, dtype: DType) -> Result<Vec<FrameFeatures>, String> {
    let mut tensors = candle_core::safetensors::load(path, &Device::Cpu)
        .map_err(|e| format!("unreadable ({e})"))?;
    if tensors.len() != 2 * frames {
        return Err(format!(
            "holds {} tensors, expected {} (prefix and moments of {frames} frames)",
            tensors.len(),
            2 * frames
        ));
    }
    let mut take = |name: String| -> Result<Tensor, String> {
        let t = tensors
            .remove(&name)
            .ok_or_else(|| format!("no tensor {name}"))?;
        if t.dtype() != dtype || t.rank() != 2 {
            return Err(format!(
                "{name} is a {:?} tensor of shape {:?}, expected a 2-D {dtype:?} one",
                t.dtype(),
                t.dims()
            ));
        }
        Ok(t)
    };
    (0..frames)
        .map(|i| {
            Ok(FrameFeatures {
                prefix: take(format!("prefix.{i}"))?,
                moments: take(format!("moments.{i}"))?,
            })
        })
        .collect()
}

/// Hex key of everything the stored features depend on besides the frame.
pub fn backbone_key(identity: &BackboneIdentity<'_>) -> Result<String, TrainError> {
    let mut h = blake3::Hasher::new();
    h.update(format!("hamlet feature cache v{FORMAT}; chunk {CHUNK}; ").as_bytes());
    h.update(format!("dtype {:?}; ", identity.dtype).as_bytes());
    let cfg = identity.config;
    let shape = serde_json::to_string(&(&cfg.vision, &cfg.language, cfg.hamlet.moment_tokens))
        .map_err(|e| TrainError::Invalid(format!("feature cache: config: {e}")))?;
    h.update(shape.as_bytes());
    let tokenizer =
        fs::read(identity.tokenizer_file).map_err(|e| io_error(identity.tokenizer_file, e))?;
    h.update(&(tokenizer.len() as u64).to_le_bytes());
    h.update(&tokenizer);
    let mut names: Vec<&String> = identity
        .tensors
        .keys()
        .filter(|n| n.starts_with(BACKBONE_PREFIX))
        .collect();
    names.sort();
    for name in names {
        let t = identity.tensors[name].to_dtype(DType::F32)?.flatten_all()?;
        h.update(format!("{name} {:?}; ", identity.tensors[name].dims()).as_bytes());
        for v in t.to_vec1::<f32>()? {
            h.update(&v.to_le_bytes());
        }
    }
    Ok(short_hex(&h.finalize()))
}

/// Hex key of a dataset directory's content: every file's relative path and bytes.
pub fn dataset_key(root: &Path) -> Result<String, TrainError> {
    let mut files = Vec::new();
    list_files(root, root, &mut files)?;
    files.sort();
    let mut h = blake3::Hasher::new();
    let mut buf = vec![0u8; 1 << 16];
    for rel in files {
        let path = root.join(&rel);
        let mut f = fs::File::open(&path).map_err(|e| io_error(&path, e))?;
        h.update(rel.to_string_lossy().as_bytes());
        h.update(&[0]);
        h.update(
            &f.metadata()
                .map_err(|e| io_error(&path, e))?
                .len()
                .to_le_bytes(),
        );
        loop {
            let n = f.read(&mut buf).map_err(|e| io_error(&path, e))?;
            if n == 0 {
                break;
            }
            h.update(&buf[..n]);
        }
    }
    Ok(short_hex(&h.finalize()))
}

fn list_files(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), TrainError> {
    for entry in fs::read_dir(dir).map_err(|e| io_error(dir, e))? {
        let path = entry.map_err(|e| io_error(dir, e))?.path();
        if path.is_dir() {
            list_files(root, &path, out)?;
        } else if let Ok(rel) = path.strip_prefix(root) {
            out.push(rel.to_path_buf());
        }
    }
    Ok(())
}

/// 128 bits of a hash: plenty against accidental collisions, short enough for a path.
fn short_hex(hash: &blake3::Hash) -> String {
    hash.to_hex()[..32].to_string()
}

/// Names the flag: a failing cache directory is the user's setting, not the training data.
fn io_error(path: &Path, e: std::io::Error) -> TrainError {
    TrainError::Invalid(format!("--feature-cache: {}: {e}", path.display()))
}
