//! Per-frame outputs of a frozen part of the model, computed once and reused.
//!
//! Stage 2 (hamlet) freezes the whole backbone, so a frame's prefix features and moment outputs
//! never change: each frame is a target once per epoch and a history frame up to T − 1 more
//! times, and with the cache it runs through the backbone once in the whole run. Stage 1 (tcl)
//! caches the frozen vision tower's image tokens of anchors and negatives the same way.
//!
//! Frames are computed in fixed chunks — up to [`CHUNK`] consecutive frames of one episode, always
//! the same ones — rather than as whatever a batch happens to miss. A batched forward pass is not
//! guaranteed to give a row the same bits whatever else is in the batch, so fixed chunks make
//! every cached value a pure function of its frame; that is what lets a resumed run, which starts
//! with an empty cache, reproduce an uninterrupted one bit for bit. Chunks of neighbouring frames
//! are also what a T-frame sample with stride k needs next.

use std::collections::{BTreeSet, HashMap};

use crate::data::FrameRef;

/// Frames per computed chunk.
pub const CHUNK: usize = 16;

/// A cache of `V` per frame.
pub struct FrameCache<V> {
    values: HashMap<FrameRef, V>,
    chunk: usize,
    computed_frames: usize,
    compute_seconds: f64,
}

impl<V: Clone> Default for FrameCache<V> {
    fn default() -> Self {
        Self::new(CHUNK)
    }
}

impl<V: Clone> FrameCache<V> {
    pub fn new(chunk: usize) -> Self {
        FrameCache {
            values: HashMap::new(),
            chunk: chunk.max(1),
            computed_frames: 0,
            compute_seconds: 0.0,
        }
    }

    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Frames that went through `compute` so far (each exactly once).
    pub fn computed_frames(&self) -> usize {
        self.computed_frames
    }

    /// Seconds spent in `compute` so far: the cache's one-off cost, apart from the steps'.
    pub fn compute_seconds(&self) -> f64 {
        self.compute_seconds
    }

    /// The frames of the chunk holding `f`, in an episode of `episode_len` frames.
    pub fn chunk_of(&self, f: FrameRef, episode_len: usize) -> Vec<FrameRef> {
        let start = f.frame / self.chunk * self.chunk;
        let end = (start + self.chunk).min(episode_len.max(f.frame + 1));
        (start..end).map(|frame| FrameRef { frame, ..f }).collect()
    }

    /// Values for `frames`, in order. Missing frames are computed chunk by chunk, in sorted chunk
    /// order: `compute(chunk)` must return one value per frame of the chunk, in its order.
    pub fn get_or_compute<E>(
        &mut self,
        frames: &[FrameRef],
        episode_len: impl Fn(FrameRef) -> usize,
        mut compute: impl FnMut(&[FrameRef]) -> Result<Vec<V>, E>,
    ) -> Result<Vec<V>, E>
    where
        E: From<String>,
    {
        let missing: BTreeSet<FrameRef> = frames
            .iter()
            .filter(|f| !self.values.contains_key(f))
            .map(|&f| FrameRef {
                frame: f.frame / self.chunk * self.chunk,
                ..f
            })
            .collect();
        for start in missing {
            let chunk = self.chunk_of(start, episode_len(start));
            let started = std::time::Instant::now();
            let values = compute(&chunk)?;
            self.compute_seconds += started.elapsed().as_secs_f64();
            if values.len() != chunk.len() {
                return Err(E::from(format!(
                    "frame cache: computing {} frames returned {} values",
                    chunk.len(),
                    values.len()
                )));
            }
            self.computed_frames += chunk.len();
            for (f, v) in chunk.into_iter().zip(values) {
                self.values.insert(f, v);
            }
        }
        frames
            .iter()
            .map(|f| {
                self.values
                    .get(f)
                    .cloned()
                    .ok_or_else(|| E::from(format!("frame cache: {f:?} was not computed")))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(episode: usize, frame: usize) -> FrameRef {
        FrameRef {
            dataset: 0,
            episode,
            frame,
        }
    }

    #[test]
    fn computes_fixed_chunks_once_whatever_the_request_order() {
        let run = |requests: &[Vec<FrameRef>]| {
            let mut cache: FrameCache<usize> = FrameCache::new(4);
            let mut calls: Vec<Vec<usize>> = Vec::new();
            for req in requests {
                let got = cache
                    .get_or_compute(
                        req,
                        |_| 10,
                        |chunk| -> Result<Vec<usize>, String> {
                            calls.push(chunk.iter().map(|c| c.frame).collect());
                            Ok(chunk.iter().map(|c| c.frame * 100 + c.episode).collect())
                        },
                    )
                    .unwrap();
                assert_eq!(
                    got,
                    req.iter()
                        .map(|c| c.frame * 100 + c.episode)
                        .collect::<Vec<_>>()
                );
            }
            (calls, cache.computed_frames())
        };
        let (calls, n) = run(&[vec![f(0, 9), f(0, 1)], vec![f(0, 2), f(0, 5)]]);
        assert_eq!(calls, vec![vec![0, 1, 2, 3], vec![8, 9], vec![4, 5, 6, 7]]);
        assert_eq!(n, 10);
        // Another order asks for the same chunks.
        let (mut other, _) = run(&[vec![f(0, 5)], vec![f(0, 8), f(0, 3)]]);
        other.sort();
        assert_eq!(other, vec![vec![0, 1, 2, 3], vec![4, 5, 6, 7], vec![8, 9]]);
    }

    #[test]
    fn a_short_answer_is_an_error() {
        let mut cache: FrameCache<u8> = FrameCache::new(4);
        let err = cache
            .get_or_compute(
                &[f(1, 0)],
                |_| 3,
                |_| -> Result<Vec<u8>, String> { Ok(vec![1]) },
            )
            .unwrap_err();
        assert!(err.contains("3 frames returned 1"), "{err}");
    }
}
