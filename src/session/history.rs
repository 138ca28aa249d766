//! Per-episode history: a fixed-length FIFO of per-step entries that the policy reads and
//! advances, kept outside the model so that one `Arc<Policy>` serves every episode.
//!
//! In `hamlet` mode an entry is the step's n_m moment outputs m'_t ([n_m, d]); in
//! `multi_frame` mode it is the step's preprocessed camera images ([V, H, W, 3]); in
//! `single_frame` mode the FIFO has length 1 and is never read.

use std::collections::VecDeque;

use candle_core::{Result, Tensor};

/// The last `capacity` entries of an episode, oldest first.
///
/// Seeded at the first push by repeating that entry `capacity` times (the authors' inference
/// code does the same, and it matches training samples clamped at the episode start).
#[derive(Debug, Clone)]
pub struct EpisodeMemory {
    capacity: usize,
    entries: VecDeque<Tensor>,
    pushes: u64,
}

impl EpisodeMemory {
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        EpisodeMemory {
            capacity,
            entries: VecDeque::with_capacity(capacity),
            pushes: 0,
        }
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// True before the first step.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// How many distinct steps the window holds (1 after the seed, at most `capacity`).
    pub fn filled(&self) -> usize {
        (self.pushes as usize).min(self.capacity)
    }

    /// The window as it would be after pushing `entry`, without changing `self`: the policy
    /// computes with this and commits with [`EpisodeMemory::push`] only once the step succeeded.
    pub fn window_with(&self, entry: &Tensor) -> Vec<Tensor> {
        if self.entries.is_empty() {
            return vec![entry.clone(); self.capacity];
        }
        let mut window: Vec<Tensor> = self.entries.iter().skip(1).cloned().collect();
        window.push(entry.clone());
        window
    }

    /// Appends `entry`, dropping the oldest; the first push fills the whole window with it.
    pub fn push(&mut self, entry: Tensor) {
        if self.entries.is_empty() {
            self.entries
                .extend(std::iter::repeat_n(entry, self.capacity));
        } else {
            self.entries.pop_front();
            self.entries.push_back(entry);
        }
        self.pushes += 1;
    }

    /// Entries oldest first.
    pub fn entries(&self) -> impl Iterator<Item = &Tensor> {
        self.entries.iter()
    }

    /// Bytes held by the window's tensors (what the `hamlet_episode_memory_bytes` gauge sums).
    pub fn bytes(&self) -> usize {
        self.entries
            .iter()
            .map(|t| t.elem_count() * t.dtype().size_in_bytes())
            .sum()
    }

    /// Entries concatenated along dimension 0, oldest first.
    pub fn stacked(&self) -> Result<Option<Tensor>> {
        if self.entries.is_empty() {
            return Ok(None);
        }
        let v: Vec<&Tensor> = self.entries.iter().collect();
        Tensor::cat(&v, 0).map(Some)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    fn entry(v: f32) -> Tensor {
        Tensor::full(v, (2, 3), &Device::Cpu).unwrap()
    }

    fn firsts(m: &EpisodeMemory) -> Vec<f32> {
        m.entries()
            .map(|t| t.flatten_all().unwrap().to_vec1::<f32>().unwrap()[0])
            .collect()
    }

    #[test]
    fn first_push_seeds_the_whole_window() {
        let mut m = EpisodeMemory::new(4);
        assert!(m.is_empty());
        assert_eq!(m.filled(), 0);
        m.push(entry(7.0));
        assert_eq!(firsts(&m), vec![7.0; 4]);
        assert_eq!(m.filled(), 1);
        assert_eq!(m.stacked().unwrap().unwrap().dims(), &[8, 3]);
    }

    #[test]
    fn later_pushes_roll_oldest_out() {
        let mut m = EpisodeMemory::new(3);
        for v in [1.0, 2.0, 3.0, 4.0] {
            m.push(entry(v));
        }
        assert_eq!(firsts(&m), vec![2.0, 3.0, 4.0]);
        assert_eq!(m.filled(), 3);
        assert_eq!(m.bytes(), 3 * 6 * 4);
    }

    #[test]
    fn window_with_does_not_mutate() {
        let mut m = EpisodeMemory::new(3);
        let w: Vec<f32> = m
            .window_with(&entry(5.0))
            .iter()
            .map(|t| t.to_vec2::<f32>().unwrap()[0][0])
            .collect();
        assert_eq!(w, vec![5.0; 3]);
        assert!(m.is_empty());
        m.push(entry(1.0));
        m.push(entry(2.0));
        let w: Vec<f32> = m
            .window_with(&entry(9.0))
            .iter()
            .map(|t| t.to_vec2::<f32>().unwrap()[0][0])
            .collect();
        assert_eq!(w, vec![1.0, 2.0, 9.0]);
        assert_eq!(firsts(&m), vec![1.0, 1.0, 2.0]);
    }
}
